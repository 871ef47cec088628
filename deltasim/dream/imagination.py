"""Batched imagination: N independent dream rows stepped together by one tokenizer and one world model.

Each row is its own episode with its own KV-cache length (`RowKVCache`), so one row can start over or
slide its context window without touching the others and without a Python loop over rows. Per imagined
step, for all rows at once (K transformer calls, as in the reference; K + 1 with `reward_position="outcome"`,
whose pay is read at z^K by `WorldModel.peek_outcome` after the tokens are drawn):

    [z^K_t, I_t, a_t] -> reward, termination, z^1 logits;  z^1..z^{K-1} -> z^2..z^K logits
    decoder(x_t, a_t, z) -> x_{t+1};  I-CNN(x_{t+1}) -> I_{t+1}     (z^K_{t+1}, I_{t+1} wait for a_{t+1})

so between steps every row's cache ends just before the last Δ-token of its latest block, and
`pending_tokens` / `iembs` hold what the next action call feeds first (`WorldModel.prime(open_block=True)`
leaves a fresh row in the same state). When a row's cache cannot take another block, it is re-primed from
its most recent `window_keep` blocks (a sliding window: the memory of the last blocks is kept, never
wiped). The CNNs (decoder, I-token CNN, burn-in encoder) run in row chunks of `cnn_chunk` rows.

With achievement memory (`WorldModelConfig.num_achievements` > 0) each row also carries the achievements its
episode has unlocked (`unlocked`, from the start context, then from its own imagined unlocks): every action call
feeds them, an imagined step's reward is the reward head's value plus 1 per unlock sampled among the others,
and an unlocked achievement is never paid again in that row's episode.

With `WorldModelConfig.frames_given_pay` the pay is drawn at the action (the unlock head's events, the rest reward by
sign) and the Δ-tokens are drawn given it (`deltasim.models.pay_input`); each block's pay is kept with it for
re-primes, and a start context's pay comes from its recorded rewards and events (`StartContexts.pays`).
"""

from __future__ import annotations

import numpy as np
import torch

from deltasim.dream.starts import StartContexts
from deltasim.models.block_padding import canonical_padding
from deltasim.models.cnn_inference import in_row_chunks
from deltasim.models.pay_input import drawn_pays
from deltasim.models.sampling import sample_categorical
from deltasim.models.world_model import WorldModel


class BlockHistory:
    """Ring buffer of each row's most recent blocks (I-token, action, Δ-tokens) for sliding re-primes."""

    def __init__(self, rows: int, capacity: int, num_tokens: int, embed_dim: int | None, device,
                 num_achievements: int = 0, pay_width: int = 0) -> None:
        self.capacity = capacity
        self.actions = torch.zeros(rows, capacity, dtype=torch.long, device=device)
        self.pays = torch.zeros(rows, capacity, pay_width, device=device)  # (N, capacity, P); P = 0 without
        self.unlocked = torch.zeros(rows, capacity, num_achievements, dtype=torch.bool, device=device)
        self.tokens = torch.zeros(rows, capacity, num_tokens, dtype=torch.long, device=device)
        self.iembs = None if embed_dim is None else torch.zeros(rows, capacity, embed_dim, device=device)
        self.count = np.zeros(rows, dtype=np.int64)  # blocks appended since the row's start (host)
        self.device = device

    def append(self, iembs: torch.Tensor | None, actions: torch.Tensor, tokens: torch.Tensor,
               unlocked: torch.Tensor | None = None, pays: torch.Tensor | None = None) -> None:
        """One block for every row: I (N, E) | None, actions (N,), tokens (N, K), unlocked (N, A) | None, pays
        (N, P) | None."""
        rows = torch.arange(len(self.count), device=self.device)
        slot = torch.as_tensor(self.count % self.capacity, device=self.device)
        self.actions[rows, slot] = actions
        if pays is not None:
            self.pays[rows, slot] = pays
        if unlocked is not None:
            self.unlocked[rows, slot] = unlocked
        self.tokens[rows, slot] = tokens
        if self.iembs is not None:
            self.iembs[rows, slot] = iembs.to(self.iembs.dtype)
        self.count += 1

    def set_rows(self, rows: np.ndarray, iembs: torch.Tensor | None, actions: torch.Tensor,
                 tokens: torch.Tensor, unlocked: torch.Tensor | None = None, pays: torch.Tensor | None = None) -> None:
        """Restart `rows` with n blocks: I (R, n, E) | None, actions (R, n), tokens (R, n, K), unlocked
        (R, n, A) | None, pays (R, n, P) | None."""
        n = min(actions.shape[1], self.capacity)
        rows_dev = torch.as_tensor(rows, device=self.device)
        self.actions[rows_dev, :n] = actions[:, -n:] if n else self.actions[rows_dev, :0]
        if pays is not None and n:
            self.pays[rows_dev, :n] = pays[:, -n:]
        if unlocked is not None and n:
            self.unlocked[rows_dev, :n] = unlocked[:, -n:]
        self.tokens[rows_dev, :n] = tokens[:, -n:] if n else self.tokens[rows_dev, :0]
        if self.iembs is not None and n:
            self.iembs[rows_dev, :n] = iembs[:, -n:].to(self.iembs.dtype)
        self.count[rows] = n

    def _slots(self, rows: np.ndarray, k: int) -> tuple[torch.Tensor, torch.Tensor]:
        """Index tensors (R, 1) rows and (R, k) ring slots of the last k blocks of `rows`, in order."""
        if np.any(self.count[rows] < k):
            raise ValueError(f"BlockHistory: rows {rows} hold fewer than {k} blocks")
        slots = (self.count[rows, None] - k + np.arange(k)) % self.capacity  # (R, k)
        return torch.as_tensor(rows, device=self.device)[:, None], torch.as_tensor(slots, device=self.device)

    def last(self, rows: np.ndarray, k: int) -> tuple[torch.Tensor | None, torch.Tensor, torch.Tensor]:
        """The last k blocks of `rows` in order: I (R, k, E) | None, actions (R, k), tokens (R, k, K) (their
        unlocked bits: `last_unlocked`)."""
        rows_dev, slots_dev = self._slots(rows, k)
        iembs = None if self.iembs is None else self.iembs[rows_dev, slots_dev]
        return iembs, self.actions[rows_dev, slots_dev], self.tokens[rows_dev, slots_dev]

    def last_unlocked(self, rows: np.ndarray, k: int) -> torch.Tensor:
        """The unlocked bits (R, k, A) of the last k blocks of `rows`, in order."""
        return self.unlocked[self._slots(rows, k)]

    def last_pays(self, rows: np.ndarray, k: int) -> torch.Tensor:
        """The pays (R, k, P) of the last k blocks of `rows`, in order."""
        return self.pays[self._slots(rows, k)]


class BatchedImagination:
    """The dream's state and its batched step; knows models, not gymnasium."""

    def __init__(self, tokenizer, world_model: WorldModel, num_rows: int, device: torch.device,
                 temperature: float = 1.0, window_keep: int | None = None, cnn_chunk: int | None = None) -> None:
        self.tokenizer, self.world_model = tokenizer.eval(), world_model.eval()
        self.num_rows, self.device, self.temperature = num_rows, device, temperature
        if cnn_chunk is not None and cnn_chunk < 0:
            raise ValueError(f"cnn_chunk must be >= 0 (0: no chunks), got {cnn_chunk}")
        self.cnn_chunk = cnn_chunk
        cfg = world_model.config
        self.tpb, self.use_i = world_model.tokens_per_block, cfg.use_i_tokens
        max_blocks = cfg.transformer.max_blocks
        self.window_keep = window_keep if window_keep is not None else max(1, max_blocks // 2)
        if not 1 <= self.window_keep <= max_blocks - 2:
            raise ValueError(f"window_keep must be in [1, {max_blocks - 2}], got {self.window_keep}")
        self.cache = world_model.new_row_cache(num_rows, device)
        embed_dim = cfg.transformer.embed_dim if self.use_i else None
        self.num_achievements = world_model.num_achievements
        self.pay_width = 0 if world_model.pay is None else world_model.pay.width
        self.history = BlockHistory(num_rows, max_blocks, cfg.tokens_per_frame, embed_dim, device,
                                    self.num_achievements, self.pay_width)
        self.unlocked = torch.zeros(num_rows, self.num_achievements, dtype=torch.bool, device=device)
        """(N, A) achievements each row's episode has unlocked (achievement memory; A = 0 without)."""
        self.last_unlocks = torch.zeros_like(self.unlocked)  # (N, A) what the last step unlocked
        self.paid_unlocks = torch.zeros(self.num_achievements, dtype=torch.long, device=device)
        """(A,) imagined unlocks paid by every step so far, summed over rows (what the dream paid for)."""
        self.imagined_steps = 0  # row-steps so far (num_rows per step)
        self.frames = torch.zeros(num_rows, 3, 64, 64, device=device)  # current x_t per row
        self.iembs = None if embed_dim is None else torch.zeros(num_rows, embed_dim, device=device)  # I_t
        self.pending_tokens = torch.zeros(num_rows, dtype=torch.long, device=device)  # z^K of the last block
        self.reprimes = 0  # rows re-primed by the sliding window (for tests and logs)
        self.last_action_hidden: torch.Tensor | None = None

    def _context_chunk(self, frames_per_row: int) -> int | None:
        """Rows of a context batch per CNN chunk, so that a chunk holds about `cnn_chunk` frames."""
        return self.cnn_chunk and max(1, self.cnn_chunk // frames_per_row)

    @torch.no_grad()
    def start_rows(self, rows: np.ndarray, contexts: StartContexts) -> None:
        """Prime `rows` (R,) with contexts of n >= 1 real burn-in transitions; frame n becomes current."""
        rows = np.asarray(rows, dtype=np.int64)
        if len(rows) == 0:
            return
        wm, n = self.world_model, contexts.burn_in
        frames = contexts.float_frames(self.device)  # (R, n+1, 3, 64, 64)
        actions = contexts.actions.to(self.device)  # (R, n)
        mask = contexts.mask.to(self.device)
        tokens = in_row_chunks(self.tokenizer.burn_in, self._context_chunk(n), frames, actions)  # (R, n, K)
        frames, actions, tokens = canonical_padding(frames, actions, tokens, mask)
        iembs = None
        if self.use_i:
            iembs = in_row_chunks(wm.embed_frame, self._context_chunk(n + 1), frames)  # (R, n+1, E)
        unlocked = contexts.unlocked_bits(self.num_achievements, self.device)  # (R, n+1, A)
        pays = None
        if self.pay_width:
            pays = contexts.pays(self.num_achievements, wm.config.unlock_targets, self.device)  # (R, n, P)
        self._prime_rows(rows, iembs, actions, tokens, unlocked[:, :n], pays)
        self.history.set_rows(rows, None if iembs is None else iembs[:, :n], actions, tokens, unlocked[:, :n], pays)
        rows_dev = torch.as_tensor(rows, device=self.device)
        self.unlocked[rows_dev] = unlocked[:, n]
        self.last_unlocks[rows_dev] = False
        self.frames[rows_dev] = frames[:, n].to(self.frames.dtype)
        self.pending_tokens[rows_dev] = tokens[:, -1, -1]
        if self.use_i:
            self.iembs[rows_dev] = iembs[:, n].to(self.iembs.dtype)

    def _prime_rows(self, rows: np.ndarray, iembs: torch.Tensor | None, actions: torch.Tensor,
                    tokens: torch.Tensor, unlocked: torch.Tensor, pays: torch.Tensor | None = None) -> None:
        """Prime a small cache for `rows` with n blocks, the last one left open, then load it in."""
        scratch = self.world_model.new_cache(len(rows), self.device)
        self.world_model.prime(scratch, None, actions, tokens, frame_embeddings=iembs, open_block=True,
                               unlocked=unlocked if self.num_achievements else None, pays=pays)
        self.cache.load_rows(rows, scratch)

    def _slide_full_rows(self) -> None:
        """Re-prime the rows whose cache cannot take another block from their last `window_keep` blocks."""
        full = np.flatnonzero(self.cache.host_lengths + self.tpb > self.cache.max_tokens)
        if len(full) == 0:
            return
        iembs, actions, tokens = self.history.last(full, self.window_keep)
        if self.use_i:
            current = self.iembs[torch.as_tensor(full, device=self.device)][:, None]  # (R, 1, E)
            iembs = torch.cat([iembs, current], dim=1)
        pays = self.history.last_pays(full, self.window_keep) if self.pay_width else None
        self._prime_rows(full, iembs, actions, tokens, self.history.last_unlocked(full, self.window_keep), pays)
        self.reprimes += len(full)

    def _pay(self, logits_rewards: torch.Tensor, logits_unlocks: torch.Tensor | None, draws: torch.Tensor | None,
             generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor | None]:
        """An imagined step's rewards (N,) (the reward head's value plus 1 per unlock) and unlocks (N, A) | None."""
        wm = self.world_model
        rewards = wm.imagined_rewards(logits_rewards, generator)  # (N,); a sign head samples
        if draws is None:
            return rewards, None
        unlocks = wm.imagined_unlocks(logits_unlocks, self.unlocked, draws=draws)  # (N, A)
        return rewards + unlocks.sum(-1).to(rewards.dtype), unlocks

    def _draw_pay(self, logits_rewards: torch.Tensor, logits_unlocks: torch.Tensor | None,
                  draws: torch.Tensor | None, generator: torch.Generator
                  ) -> tuple[torch.Tensor, torch.Tensor | None, torch.Tensor]:
        """`_pay` for a `frames_given_pay` model: the rest reward drawn by sign; also the pays (N, P) that its
        Δ-tokens are drawn given (the unlock head's events, or with `first` targets the unlocks)."""
        wm = self.world_model
        rewards, signs = wm.imagined_rest_signs(logits_rewards, generator)  # (N,), (N,)
        if draws is None:
            return rewards, None, drawn_pays(None, signs)
        events = wm.imagined_events(logits_unlocks, draws)  # (N, A)
        unlocks = events & ~self.unlocked
        if wm.config.unlock_targets != "every":
            events = unlocks  # the head's targets were first unlocks: that is what the frames were trained on
        return rewards + unlocks.sum(-1).to(rewards.dtype), unlocks, drawn_pays(events, signs)

    @torch.no_grad()
    def step(self, actions: torch.Tensor, generator: torch.Generator,
             random_tokens: bool = False) -> tuple[torch.Tensor, torch.Tensor]:
        """Advance every row by one action (N,) int64; returns (rewards (N,), terminated (N,) bool).

        The new frames are in `self.frames`. `random_tokens=True` replaces the transformer's Δ-tokens by
        uniform draws (the paper's disentanglement figure: what the decoder makes of the action alone).
        """
        wm = self.world_model
        self._slide_full_rows()
        memory = self.num_achievements > 0
        out = wm.step_action(self.cache, actions, last_tokens=self.pending_tokens,
                             frame_embeddings=self.iembs if self.use_i else None,
                             unlocked=self.unlocked if memory else None)  # feeds [z^K, I, a]
        self.last_action_hidden = out.hidden  # (N, E), kept for diagnostics and tests
        unlocked_before = self.unlocked
        outcome = wm.config.reward_position == "outcome"
        draws = None
        if memory:  # drawn here in both modes, so both draw the same random numbers in the same order
            draws = torch.rand(self.unlocked.shape, generator=generator, device=self.unlocked.device)  # (N, A)
        pays = None
        if wm.pay is not None:  # the pay first, then the frame given it
            rewards, unlocks, pays = self._draw_pay(out.logits_rewards, out.logits_unlocks, draws, generator)
        elif not outcome:
            rewards, unlocks = self._pay(out.logits_rewards, out.logits_unlocks, draws, generator)
        self.imagined_steps += self.num_rows
        terminated = wm.imagined_terminations(out.logits_ends, generator)  # (N,)
        sample = sample_categorical
        if random_tokens:
            def sample(logits, gen, _temperature):
                return torch.randint(0, logits.shape[-1], logits.shape[:1], generator=gen, device=logits.device)
        first = out.logits_token if pays is None else wm.first_token_logits(out.hidden, pays)  # (N, vocab)
        tokens = [sample(first, generator, self.temperature)]
        for k in range(1, wm.num_tokens):
            logits = wm.step_token(self.cache, tokens[-1], pays if k == 1 else None)  # z^1 with its pay
            tokens.append(sample(logits, generator, self.temperature))
        tokens = torch.stack(tokens, dim=1)  # (N, K)
        if outcome:  # the pay is read after z^K: it sees what the next frame will show
            peek = wm.peek_outcome(self.cache, tokens[:, -1])
            rewards, unlocks = self._pay(peek.logits_rewards, peek.logits_unlocks, draws, generator)
        if memory:
            self.last_unlocks = unlocks  # (N, A)
            self.unlocked = self.unlocked | unlocks
            self.paid_unlocks += unlocks.sum(0)
        next_frames = in_row_chunks(lambda x, a, z: self.tokenizer.decode_ids(x, a, z, clamp=True),
                                    self.cnn_chunk, self.frames, actions, tokens)  # (N, 3, 64, 64)
        self.history.append(self.iembs, actions, tokens, unlocked_before, pays)
        self.pending_tokens = tokens[:, -1]  # z^K closes the block with the next action call
        if self.use_i:
            self.iembs = in_row_chunks(wm.embed_frame, self.cnn_chunk, next_frames).float()  # I_{t+1}; state stays fp32 under autocast
        self.frames = next_frames.float()
        return rewards, terminated
