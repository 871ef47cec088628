"""Frames drawn given the pay (`WorldModelConfig.frames_given_pay`): the pay enters z^1's prediction and input and
nothing before it, a zero pay input changes nothing, the cached step equals the full forward pass, the losses feed
the real pay, the rest reward is drawn by sign with the head's mean as expectation, the dream keeps each block's
pay for its re-primes, and a stage run warm-starts such a model from a file without it."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch

from deltasim.config import make_config
from deltasim.data.unlocks import NUM_ACHIEVEMENTS
from deltasim.dream.imagination import BatchedImagination
from deltasim.dream.starts import StartContexts
from deltasim.models.build import build_components
from deltasim.models.pay_input import drawn_pays, pay_width, real_pays
from deltasim.models.world_model import WorldModel

K, A, P = 4, NUM_ACHIEVEMENTS, NUM_ACHIEVEMENTS + 2
CLOSE = dict(rtol=0, atol=1e-5)


def config(pay: bool = True, targets: str = "every"):
    c = make_config("tiny")
    c.world_model.num_achievements = A
    c.world_model.unlock_targets = targets
    c.world_model.frames_given_pay = pay
    return c


def inputs(b: int, t: int, seed: int = 0) -> dict:
    g = torch.Generator().manual_seed(seed)
    return dict(frames=torch.rand(b, t, 3, 64, 64, generator=g), actions=torch.randint(0, 17, (b, t), generator=g),
                tokens=torch.randint(0, 64, (b, t, K), generator=g), unlocked=torch.rand(b, t, A, generator=g) < 0.3)


def random_pays(b: int, t: int, seed: int = 1) -> torch.Tensor:
    return (torch.rand(b, t, P, generator=torch.Generator().manual_seed(seed)) < 0.3).float()


def pay_model(scale: float = 0.5) -> WorldModel:
    torch.manual_seed(0)
    wm = WorldModel(config().world_model).eval()
    for layer in (wm.pay.query, wm.pay.embed):
        torch.nn.init.normal_(layer.weight, std=scale)
    return wm


def test_the_pay_moves_its_blocks_deltas_and_nothing_before_them() -> None:
    torch.manual_seed(0)
    paper = WorldModel(config(pay=False).world_model).eval()
    wm = WorldModel(config().world_model).eval()
    wm.load_state_dict({**paper.state_dict(), **{k: v for k, v in wm.state_dict().items() if k.startswith("pay.")}})
    x, pays = inputs(2, 4), random_pays(2, 4)
    with torch.no_grad():
        ref, zero = paper(**x), wm(**x, pays=pays)  # a zero pay input: the paper's predictions
        for name in ("logits_tokens", "logits_rewards", "logits_ends", "logits_unlocks"):
            torch.testing.assert_close(getattr(zero, name), getattr(ref, name))
        wm = pay_model()
        base = wm(**x, pays=pays)
        changed = pays.clone()
        changed[:, 2] = 1.0 - changed[:, 2]  # only block 2's pay
        moved = wm(**x, pays=changed)
    for name in ("logits_rewards", "logits_ends", "logits_unlocks"):  # read at the action, before the pay
        torch.testing.assert_close(getattr(moved, name)[:, :3], getattr(base, name)[:, :3])
    torch.testing.assert_close(moved.logits_tokens[:, :2], base.logits_tokens[:, :2])
    for k in range(K):  # z^1 through the query, z^2..z^K through z^1's input
        assert (moved.logits_tokens[:, 2, k] - base.logits_tokens[:, 2, k]).abs().max() > 1e-3, k
    with pytest.raises(ValueError, match="pays must be"):
        wm(**x, pays=pays[..., :-1])
    with pytest.raises(ValueError, match="reward_position"):
        c = config().world_model
        c.reward_position = "outcome"
        WorldModel(c)


def test_the_cached_step_given_the_pay_equals_the_full_pass() -> None:
    wm = pay_model()
    x, pays = inputs(3, 4, seed=2), random_pays(3, 4, seed=3)
    with torch.no_grad():
        full = wm(**x, pays=pays)
        cache = wm.new_cache(3, "cpu")
        # blocks 0, 1 primed (the last one open), then block 2 step by step.
        wm.prime(cache, None, x["actions"][:, :2], x["tokens"][:, :2], open_block=True,
                 frame_embeddings=wm.embed_frame(x["frames"][:, :3]), unlocked=x["unlocked"][:, :2],
                 pays=pays[:, :2])
        out = wm.step_action(cache, x["actions"][:, 2], last_tokens=x["tokens"][:, 1, -1],
                             frame_embeddings=wm.embed_frame(x["frames"][:, 2]), unlocked=x["unlocked"][:, 2])
        assert out.logits_token is None  # z^1 is drawn given the pay, not from the action state alone
        torch.testing.assert_close(out.logits_rewards, full.logits_rewards[:, 2], **CLOSE)
        logits = [wm.first_token_logits(out.hidden, pays[:, 2])]
        for k in range(1, K):
            logits.append(wm.step_token(cache, x["tokens"][:, 2, k - 1], pays[:, 2] if k == 1 else None))
        torch.testing.assert_close(torch.stack(logits, 1), full.logits_tokens[:, 2], **CLOSE)
        wm.prime(cache, None, x["actions"][:, :1], x["tokens"][:, :1], pays=pays[:, :1],
                 frame_embeddings=wm.embed_frame(x["frames"][:, :2]), unlocked=x["unlocked"][:, :1])
        wm.step_action(cache, x["actions"][:, 1], unlocked=x["unlocked"][:, 1])
        with pytest.raises(ValueError, match="pays go with z"):
            wm.step_token(cache, x["tokens"][:, 1, 0])  # z^1 without its pay


def test_the_losses_feed_the_real_pay() -> None:
    wm = pay_model()
    b, t = 2, 5
    x = inputs(b, t, seed=4)
    rewards = torch.zeros(b, t)
    mask, terminated = torch.ones(b, t, dtype=torch.bool), torch.zeros(b, t, dtype=torch.bool)
    none = torch.zeros(b, t, A, dtype=torch.bool)

    def losses(rewards, events):
        return wm.compute_loss(x["frames"], x["actions"], rewards, terminated, mask, x["tokens"][:, :-1],
                               x["unlocked"] & False, none, events)

    base = losses(rewards, none)
    hurt = rewards.clone()
    hurt[0, 1] = -0.2  # a health fall: the rest reward's sign changes the Δ-token prediction of block 1
    assert losses(hurt, none).latents != base.latents
    event = none.clone()
    event[1, 2, 3] = True  # an event (a repeat: unlocks unchanged) moves the Δ-tokens too
    assert losses(rewards, event).latents != base.latents
    last = none.clone()
    last[1, -1, 3] = True  # the last block has no next frame in the segment: its pay is not fed
    torch.testing.assert_close(losses(rewards, last).latents, base.latents)


def test_real_and_drawn_pays_and_start_context_pays() -> None:
    rest = torch.tensor([[-0.1, 0.0, 0.1, float("nan")]])
    events = torch.zeros(1, 4, A, dtype=torch.bool)
    events[0, 2, 5] = True
    pays = real_pays(rest, events)
    assert pays.shape == (1, 4, pay_width(A))
    assert pays[0, :, -2].tolist() == [1, 0, 0, 0] and pays[0, :, -1].tolist() == [0, 0, 1, 0]
    assert pays[0, 2, 5] == 1 and pays[0, :, :A].sum() == 1
    torch.testing.assert_close(drawn_pays(events[0], torch.tensor([-1, 0, 1, 0])), pays[0])
    # Contexts: the first unlocks that `unlocked` shows count as events and come off the reward.
    unlocked = torch.zeros(1, 4, A, dtype=torch.bool)
    unlocked[0, 2:, 7] = True  # achievement 7 first unlocked by action 1
    contexts = StartContexts(torch.zeros(1, 4, 64, 64, 3, dtype=torch.uint8), torch.zeros(1, 3, dtype=torch.long),
                             torch.tensor([[False, True, True, True]]), unlocked,
                             torch.tensor([[0.0, 0.9, -0.1]]), events[:, :3])
    got = contexts.pays(A, "every", "cpu")
    assert got[0, 0].sum() == 0  # a padded transition pays nothing
    assert got[0, 1, 7] == 1 and got[0, 1, -2:].tolist() == [1, 0]  # unlock 7, rest 0.9 - 1 = -0.1
    assert got[0, 2, -2] == 1 and got[0, 2, 5] == 1 and got[0, 2].sum() == 2  # a recorded repeat event
    assert got[0, 1].sum() == 2
    assert contexts.pays(A, "first", "cpu")[0, 2, 5] == 0  # `first` targets: only first unlocks are events
    back = StartContexts.from_tensors(contexts.to_tensors())
    torch.testing.assert_close(back.rewards, contexts.rewards)
    assert torch.equal(back.events, contexts.events)
    unknown = StartContexts(contexts.frames, contexts.actions, contexts.mask, unlocked)
    assert unknown.pays(A, "every", "cpu")[0, :, -2:].sum() == 0  # no rewards recorded: no sign read


def test_the_rest_reward_is_drawn_by_sign_around_the_heads_mean() -> None:
    wm = pay_model()
    two_hot = wm.two_hot
    target = 0.3 * two_hot.encode(torch.tensor(-0.1)) + 0.7 * two_hot.encode(torch.tensor(0.0))  # (C,)
    logits = target.clamp_min(1e-12).log().expand(20000, -1)
    rewards, signs = wm.imagined_rest_signs(logits, torch.Generator().manual_seed(0))
    assert set(signs.unique().tolist()) == {-1, 0}
    assert (rewards[signs == 0] == 0).all() and (rewards[signs < 0] < -0.05).all()
    mean = wm.expected_rewards(logits[:1])[0]
    assert abs(rewards.mean() - mean) < 0.01  # about the head's mean, -0.03
    assert abs((signs < 0).float().mean() - 0.3 * float(two_hot.encode(torch.tensor(-0.1))[126])) < 0.02


def dream_contexts(rows: int) -> StartContexts:
    g = torch.Generator().manual_seed(0)
    frames = torch.randint(0, 255, (rows, 3, 64, 64, 3), generator=g, dtype=torch.uint8)
    return StartContexts(frames, torch.randint(0, 17, (rows, 2), generator=g), torch.ones(rows, 3, dtype=torch.bool),
                         torch.zeros(rows, 3, A, dtype=torch.bool), torch.tensor([[-0.1, 0.0]] * rows),
                         torch.zeros(rows, 2, A, dtype=torch.bool))


def test_the_dream_draws_its_deltas_given_the_pay_it_keeps() -> None:
    torch.manual_seed(0)
    components = build_components(config())
    wm = components.world_model
    for layer in (wm.pay.query, wm.pay.embed):
        torch.nn.init.normal_(layer.weight, std=0.5)
    torch.nn.init.normal_(wm.head_rewards[-1].weight, std=0.5)  # a head that pays health changes
    torch.nn.init.constant_(wm.head_unlocks[-1].bias, -1.0)  # and frequent events
    dream = BatchedImagination(components.tokenizer, wm, 3, torch.device("cpu"))
    dream.start_rows(np.arange(3), dream_contexts(3))
    assert dream.history.pays[:, 0, -2].tolist() == [1, 1, 1]  # the context's health fall
    g = torch.Generator().manual_seed(5)
    signs = []
    for t in range(12):  # past the tiny context: re-primes from the kept pays
        r, _ = dream.step(torch.full((3,), t % 17, dtype=torch.long), g)
        pays = dream.history.last_pays(np.arange(3), 1)[:, 0]  # (3, P): the step's pay
        rest = r - dream.last_unlocks.sum(-1).float()
        assert torch.equal(rest < -0.05, pays[:, -2] > 0) and torch.equal(rest > 0.05, pays[:, -1] > 0)
        assert (pays[:, :A].bool() | ~dream.last_unlocks).all()  # a paid unlock is one of the drawn events
        signs.append(pays[:, -2:])
    assert dream.reprimes > 0
    assert torch.stack(signs).sum() > 0 and (torch.stack(signs) == 0).any()
    # The dream's next z^1 logits are the full pass's over its own kept blocks and pays.
    history, rows = dream.history, np.arange(3)
    n = int(dream.cache.host_lengths[0] + 1) // wm.tokens_per_block  # blocks in the cache, the last one open
    iembs, actions, tokens = history.last(rows, n)
    with torch.no_grad():
        cache = wm.new_cache(3, "cpu")
        wm.prime(cache, None, actions, tokens, frame_embeddings=torch.cat([iembs, dream.iembs[:, None]], 1),
                 open_block=True, unlocked=history.last_unlocked(rows, n), pays=history.last_pays(rows, n))
        dream_cache = dream.cache
        probe = torch.zeros(3, dtype=torch.long)
        ref = wm.step_action(cache, probe, last_tokens=tokens[:, -1, -1], frame_embeddings=dream.iembs,
                             unlocked=dream.unlocked)
        got = wm.step_action(dream_cache, probe, last_tokens=dream.pending_tokens, frame_embeddings=dream.iembs,
                             unlocked=dream.unlocked)
    torch.testing.assert_close(got.hidden, ref.hidden, **CLOSE)


def test_a_stage_run_warm_starts_a_pay_model(crafter_store, tiny_ckpt, tmp_path) -> None:
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    from deltasim.checkpoint import load_checkpoint
    from deltasim.training.warm_start import load_world_model
    from deltasim.training.world_model_stage import WorldModelStageConfig, train_world_model

    before = load_checkpoint(tiny_ckpt)
    c = copy.deepcopy(before.config.world_model)
    c.frames_given_pay = True
    wm = WorldModel(c).eval()
    load_world_model(before, wm)  # from a file without a pay input: zero maps
    assert all(float(w.abs().max()) == 0 for k, w in wm.state_dict().items() if k.startswith("pay."))
    out = tmp_path / "pay.safetensors"
    stage = WorldModelStageConfig(data=crafter_store, out=out, preset="tiny", device="cpu", tokenizer_steps=0,
                                  world_model_steps=3, eval_every=100, eval_batches=1, progress=False,
                                  init_from=tiny_ckpt, init_components=("tokenizer", "world_model"),
                                  frames_given_pay=True)
    train_world_model(stage)
    after = load_checkpoint(out)
    assert after.config.world_model.frames_given_pay and not before.config.world_model.frames_given_pay
    assert any(float(w.abs().max()) > 0 for k, w in after.state_dict("world_model").items() if k.startswith("pay."))
    env = gym.make("DeltaIris-Crafter-v0", ckpt=out, device="cpu")
    assert env.unwrapped.vector_env.dream.world_model.pay is not None
    check_env(env.unwrapped)
