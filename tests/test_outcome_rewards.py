"""Rewards read at the outcome (`WorldModelConfig.reward_position="outcome"`): the reward and unlock heads read
z^K's state, cached imagination peeks at z^K and rewinds, the losses skip steps without a next frame, the dream
draws the same frames as the action-position readout, and heads-only fine-tuning keeps the rest."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from deltasim.config import make_config
from deltasim.data.unlocks import NUM_ACHIEVEMENTS
from deltasim.dream.imagination import BatchedImagination
from deltasim.dream.starts import StartContexts
from deltasim.models.build import build_components
from deltasim.models.world_model import WorldModel

K, A = 4, NUM_ACHIEVEMENTS
CLOSE = dict(rtol=0, atol=1e-5)


def config(position: str = "outcome"):
    c = make_config("tiny")
    c.world_model.num_achievements = A
    c.world_model.reward_position = position
    return c


def inputs(b: int, t: int, seed: int = 0) -> dict:
    g = torch.Generator().manual_seed(seed)
    return dict(frames=torch.rand(b, t, 3, 64, 64, generator=g), actions=torch.randint(0, 17, (b, t), generator=g),
                tokens=torch.randint(0, 64, (b, t, K), generator=g), unlocked=torch.rand(b, t, A, generator=g) < 0.3)


def model(position: str = "outcome") -> WorldModel:
    torch.manual_seed(0)
    wm = WorldModel(config(position).world_model).eval()
    torch.nn.init.normal_(wm.head_unlocks[-1].weight, std=0.5)  # heads that differ from position to position
    torch.nn.init.normal_(wm.head_rewards[-1].weight, std=0.5)
    return wm


def test_heads_read_the_last_delta_token_not_the_action() -> None:
    outcome, action = model("outcome"), model("action")
    x = inputs(2, 4, seed=1)
    with torch.no_grad():
        out, ref = outcome(**x), action(**x)  # the same weights, read at other positions
        torch.testing.assert_close(out.logits_tokens, ref.logits_tokens)
        torch.testing.assert_close(out.logits_ends, ref.logits_ends)
        assert (out.logits_rewards - ref.logits_rewards).abs().max() > 1e-3
        h = out.hidden.reshape(2, 4, outcome.tokens_per_block, -1)
        torch.testing.assert_close(out.logits_rewards, outcome.head_rewards(h[:, :, -1]))
        torch.testing.assert_close(out.logits_unlocks, outcome.head_unlocks(h[:, :, -1]))
        changed = dict(x, tokens=x["tokens"].clone())
        changed["tokens"][:, 2, K - 1] = (changed["tokens"][:, 2, K - 1] + 1) % 64  # only z^K of block 2
        moved = outcome(**changed).logits_rewards
        assert (moved[:, 2] - out.logits_rewards[:, 2]).abs().max() > 1e-4  # the pay of block 2 sees its z^K
        torch.testing.assert_close(moved[:, :2], out.logits_rewards[:, :2])
    with pytest.raises(ValueError, match="reward_position"):
        c = config().world_model
        c.reward_position = "frame"
        WorldModel(c)


@pytest.mark.parametrize("rows", [False, True])
def test_peek_matches_the_full_forward_and_leaves_the_cache(rows: bool) -> None:
    wm = model()
    x = inputs(2, 5, seed=2)
    n = 2
    with torch.no_grad():
        full = wm(**x)
        cache = wm.new_row_cache(2, "cpu") if rows else wm.new_cache(2, "cpu")
        scratch = wm.new_cache(2, "cpu")
        wm.prime(scratch, None, x["actions"][:, :n], x["tokens"][:, :n], open_block=True,
                 frame_embeddings=wm.embed_frame(x["frames"][:, : n + 1]), unlocked=x["unlocked"][:, :n])
        if rows:
            cache.load_rows(np.arange(2), scratch)
        else:
            cache = scratch
        for t in range(n - 1, 5):
            if t >= n:
                step = wm.step_action(cache, x["actions"][:, t], frame_embeddings=wm.embed_frame(x["frames"][:, t]),
                                      last_tokens=x["tokens"][:, t - 1, K - 1], unlocked=x["unlocked"][:, t])
                torch.testing.assert_close(step.logits_ends, full.logits_ends[:, t], **CLOSE)
                assert step.logits_rewards is None and step.logits_unlocks is None  # read at z^K, not here
                torch.testing.assert_close(step.logits_token, full.logits_tokens[:, t, 0], **CLOSE)
                for k in range(1, K):
                    logits = wm.step_token(cache, x["tokens"][:, t, k - 1])
                    torch.testing.assert_close(logits, full.logits_tokens[:, t, k], **CLOSE)
            length = cache.length
            peek = wm.peek_outcome(cache, x["tokens"][:, t, K - 1])
            assert cache.length == length  # rewound: the next step_action feeds z^K again
            torch.testing.assert_close(peek.logits_rewards, full.logits_rewards[:, t], **CLOSE)
            torch.testing.assert_close(peek.logits_unlocks, full.logits_unlocks[:, t], **CLOSE)
        with pytest.raises(ValueError, match="before z\\^K"):
            wm.step_action(cache, x["actions"][:, 0], frame_embeddings=wm.embed_frame(x["frames"][:, 0]),
                           last_tokens=x["tokens"][:, 0, K - 1])
            wm.peek_outcome(cache, x["tokens"][:, 0, 0])
    with pytest.raises(ValueError, match="reward_position='action'"):
        model("action").peek_outcome(cache, x["tokens"][:, 0, 0])


def test_losses_skip_the_steps_without_a_next_frame() -> None:
    x = inputs(2, 6, seed=3)
    terminated = torch.zeros(2, 6, dtype=torch.bool)
    no_unlocks = torch.zeros(2, 6, A, dtype=torch.bool)
    mask = torch.ones(2, 6, dtype=torch.bool)
    mask[1, 4:] = False  # row 1 ends at its step 3: no next frame for it in the segment

    def reward_loss(wm: WorldModel, rewards: torch.Tensor) -> float:
        with torch.no_grad():
            return float(wm.compute_loss(x["frames"], x["actions"], rewards, terminated, mask, x["tokens"][:, :-1],
                                         x["unlocked"], no_unlocks).rewards)

    base = torch.zeros(2, 6)
    for position, counts in (("outcome", False), ("action", True)):
        wm = model(position)
        for b, t in ((0, 5), (1, 3)):  # the segment's last step, the episode's last real step
            changed = base.clone()
            changed[b, t] = -0.2
            assert (reward_loss(wm, changed) != reward_loss(wm, base)) == counts, (position, b, t)
        changed = base.clone()
        changed[0, 2] = -0.2
        assert reward_loss(wm, changed) != reward_loss(wm, base)


def start_contexts(rows: int) -> StartContexts:
    g = torch.Generator().manual_seed(0)
    frames = torch.randint(0, 255, (rows, 3, 64, 64, 3), generator=g, dtype=torch.uint8)
    return StartContexts(frames, torch.randint(0, 17, (rows, 2), generator=g), torch.ones(rows, 3, dtype=torch.bool),
                         torch.zeros(rows, 3, A, dtype=torch.bool))


def dream_run(components, position: str, steps: int) -> tuple[BatchedImagination, torch.Tensor, torch.Tensor]:
    wm = components.world_model
    wm.config.reward_position = position
    dream = BatchedImagination(components.tokenizer, wm, 3, torch.device("cpu"))
    dream.start_rows(np.arange(3), start_contexts(3))
    g = torch.Generator().manual_seed(5)
    frames, rewards = [], []
    for t in range(steps):
        r, _ = dream.step(torch.full((3,), t % 17, dtype=torch.long), g)
        frames.append(dream.frames.clone())
        rewards.append(r)
    return dream, torch.stack(frames), torch.stack(rewards)


def test_the_dream_draws_the_same_frames_and_pays_at_the_outcome() -> None:
    torch.manual_seed(0)
    components = build_components(config("action"))
    torch.nn.init.normal_(components.world_model.head_rewards[-1].weight, std=0.5)
    action, frames_a, rewards_a = dream_run(components, "action", 12)  # past the tiny context: re-primes too
    outcome, frames_o, rewards_o = dream_run(components, "outcome", 12)
    assert outcome.reprimes > 0
    torch.testing.assert_close(frames_o, frames_a)  # peek + rewind change no frame
    assert (rewards_o - rewards_a).abs().max() > 1e-3  # the pay is read elsewhere
    # The outcome pay of the last step is the reward head on z^K of the dream's own last block.
    dream, _, rewards = dream_run(components, "outcome", 3)
    wm, history, rows = components.world_model, dream.history, np.arange(3)
    n = int(history.count[0])
    iembs, actions, tokens = history.last(rows, n)
    with torch.no_grad():
        cache = wm.new_cache(3, "cpu")
        wm.prime(cache, None, actions, tokens, frame_embeddings=torch.cat([iembs, iembs[:, -1:]], 1), open_block=True,
                 unlocked=history.last_unlocked(rows, n))
        peek = wm.peek_outcome(cache, tokens[:, -1, -1])
    paid = rewards[-1] - dream.last_unlocks.sum(-1).float()
    torch.testing.assert_close(wm.imagined_rewards(peek.logits_rewards), paid, **CLOSE)


def test_heads_only_fine_tuning_keeps_the_rest(crafter_store, tiny_ckpt, tmp_path) -> None:
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    from deltasim.checkpoint import load_checkpoint
    from deltasim.training.world_model_stage import WorldModelStageConfig, train_world_model

    with pytest.raises(ValueError, match="--world-model-heads-only"):
        WorldModelStageConfig(data=crafter_store, world_model_heads_only=True)
    out = tmp_path / "heads.safetensors"
    stage = WorldModelStageConfig(data=crafter_store, out=out, preset="tiny", device="cpu", tokenizer_steps=0,
                                  world_model_steps=3, eval_every=100, eval_batches=1, progress=False,
                                  init_from=tiny_ckpt, init_components=("tokenizer", "world_model"),
                                  reward_position="outcome", world_model_heads_only=True)
    train_world_model(stage)
    before, after = load_checkpoint(tiny_ckpt), load_checkpoint(out)
    assert after.config.world_model.reward_position == "outcome"
    assert before.config.world_model.reward_position == "action"  # old files load with the paper's readout
    old_weights = before.state_dict("world_model")
    moved = {name for name, w in after.state_dict("world_model").items() if not torch.equal(w, old_weights[name])}
    assert moved and all(name.split(".")[0] in ("head_rewards", "head_ends", "head_unlocks") for name in moved)
    env = gym.make("DeltaIris-Crafter-v0", ckpt=out, device="cpu")  # the file's dream pays at the outcome
    assert env.unwrapped.vector_env.dream.world_model.config.reward_position == "outcome"
    check_env(env.unwrapped)
