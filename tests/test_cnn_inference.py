"""Inference-time CNN layout and chunking: same numbers, restored weights, and the dream uses them."""

import gymnasium as gym
import numpy as np
import pytest
import torch

import deltasim  # noqa: F401  (registers the dream envs)
from deltasim.config import ConvNetConfig
from deltasim.models.cnn_inference import channels_last_convs, convert_channels_last, in_row_chunks
from deltasim.models.conv import FrameEncoder


def _encoder() -> FrameEncoder:
    torch.manual_seed(0)
    return FrameEncoder(3, 4, ConvNetConfig(channels=8, norm_groups=4)).eval()


def _layouts(module) -> list[bool]:
    return [m.weight.is_contiguous() for m in module.modules() if isinstance(m, torch.nn.Conv2d)]


def test_channels_last_convs_same_output_and_restores_weights():
    net, x = _encoder(), torch.rand(6, 3, 64, 64)
    params_before = [id(p) for p in net.parameters()]
    with torch.no_grad():
        expected = net(x)
        with channels_last_convs(net):
            conv = next(m for m in net.modules() if isinstance(m, torch.nn.Conv2d) and m.kernel_size == (3, 3))
            assert conv.weight.is_contiguous(memory_format=torch.channels_last)
            assert not conv.weight.is_contiguous()
            inside = net(x)
    assert torch.allclose(inside, expected, atol=1e-5)
    assert all(_layouts(net)), "weights must be contiguous again after the block"
    assert [id(p) for p in net.parameters()] == params_before  # optimizers keep their references


def test_channels_last_convs_leaves_converted_weights_and_disabled_is_noop():
    net = _encoder()
    with channels_last_convs(net, enabled=False):
        assert all(_layouts(net))
    convert_channels_last(net)
    with channels_last_convs(net):
        pass
    conv = next(m for m in net.modules() if isinstance(m, torch.nn.Conv2d) and m.kernel_size == (3, 3))
    assert conv.weight.is_contiguous(memory_format=torch.channels_last)  # left as the owner set it


def test_in_row_chunks_equals_one_call():
    net, x = _encoder(), torch.rand(10, 3, 64, 64)
    with torch.no_grad():
        whole = net(x)
        for chunk in (None, 0, 3, 4, 10, 64):
            assert torch.allclose(in_row_chunks(net, chunk, x), whole, atol=1e-5), chunk
        pair = in_row_chunks(lambda a, b: a + b, 3, torch.arange(7), torch.arange(7))
    assert pair.tolist() == [2 * i for i in range(7)]
    with pytest.raises(ValueError, match="disagree"):
        in_row_chunks(lambda a, b: a, 2, torch.zeros(4), torch.zeros(5))
    with pytest.raises(ValueError, match=">= 0"):
        in_row_chunks(net, -1, x)


def test_dream_layout_and_chunks_do_not_change_the_dream(tiny_ckpt):
    """The CPU fast path (channels_last, 2-row chunks, fused GroupNorm + SiLU) gives the plain path's step, to
    float rounding.

    Only the first step is compared: a decoder amplifies a one-level pixel difference in its previous
    frame (the tiny one by ~15 levels), so later frames of two float-different runs need not agree."""
    runs = []
    for kwargs in (
        {"channels_last": False, "cnn_chunk": 0, "fused_norm": False},
        {"channels_last": True, "cnn_chunk": 2, "fused_norm": True},
    ):
        env = gym.make_vec("DeltaIris-Crafter-v0", num_envs=5, ckpt=tiny_ckpt, temperature=0.0, **kwargs)
        first, _ = env.reset(seed=3)
        iembs = env.dream.iembs.clone()
        obs, rewards, *_ = env.step(np.arange(5))
        runs.append((first, iembs, obs.astype(np.int16), rewards, env.dream.history.tokens.clone()))
    (first_a, iembs_a, obs_a, rew_a, tok_a), (first_b, iembs_b, obs_b, rew_b, tok_b) = runs
    assert np.array_equal(first_a, first_b)
    # I-tokens of the burn-in frames: PyTorch's fp32 GroupNorm loses ~1e-3 on flat-coloured frames (channels
    # with mean >> spread) where the fused kernel stays within ~1e-5 of float64 (test_fused_norm.py)
    assert torch.allclose(iembs_a, iembs_b, atol=2e-3)
    assert np.allclose(rew_a, rew_b, atol=1e-4) and torch.equal(tok_a, tok_b)
    assert np.abs(obs_a - obs_b).max() <= 1  # at most one 1/255 rounding step apart


def test_dream_restores_weights_of_models_it_does_not_own(tiny_ckpt):
    from deltasim.checkpoint import load_checkpoint
    from deltasim.dream.dream_env import DreamVectorEnv
    from deltasim.dream.registration import load_components
    from deltasim.dream.starts import StartBank, StartContexts

    ckpt = load_checkpoint(tiny_ckpt)
    comps = load_components(ckpt, "cpu")
    env = DreamVectorEnv(comps.tokenizer, comps.world_model, StartBank(StartContexts.from_tensors(ckpt.tensors)),
                         num_envs=3)
    assert env.channels_last and env.fused_norm and env.dream.cnn_chunk == 32  # the CPU defaults
    env.reset(seed=0)
    env.step(np.zeros(3, dtype=np.int64))
    assert all(_layouts(comps.tokenizer)) and all(_layouts(comps.world_model))


def test_training_row_chunks_same_values_and_gradients(monkeypatch):
    """With gradients on CPU a FrameEncoder runs in row chunks; outputs and every gradient equal one call."""
    import deltasim.models.conv as conv

    net, x = _encoder().train(), torch.rand(40, 3, 64, 64)
    monkeypatch.setattr(conv, "CPU_CHUNK_BYTES", 8 * 64 * 64 * 4 * 16)  # 16 rows of a width-8 map
    assert conv.cpu_row_chunk(x, net.channels) == 16
    with torch.no_grad():
        assert conv.cpu_row_chunk(x, net.channels) == 0  # inference callers chunk themselves

    def run() -> tuple[torch.Tensor, list[torch.Tensor]]:
        net.zero_grad()
        out = net(x)
        (out * torch.linspace(-1, 1, out.numel()).reshape(out.shape)).sum().backward()
        return out.detach(), [p.grad.clone() for p in net.parameters()]

    calls = []
    hook = net.net.register_forward_hook(lambda module, args, out: calls.append(args[0].shape[0]))
    chunked, chunked_grads = run()
    assert calls == [16, 16, 8]
    monkeypatch.setattr(conv, "CPU_CHUNK_BYTES", 0)
    calls.clear()
    whole, whole_grads = run()
    hook.remove()
    assert calls == [40]
    assert torch.allclose(chunked, whole, atol=1e-5)
    for a, b in zip(chunked_grads, whole_grads, strict=True):
        assert (a - b).norm() <= 1e-4 * b.norm()  # summation order differs: float rounding only


def _trainer_pair(kind: str, crafter_store):
    """Two identical trainers of the tiny preset (NCHW and the CPU training layout) and one real batch."""
    import copy

    from deltasim.config import make_config
    from deltasim.data.sampler import SegmentSampler
    from deltasim.data.store import EpisodeStore
    from deltasim.models.build import build_components
    from deltasim.training.component_trainer import TokenizerTrainer, WorldModelTrainer

    config = make_config("tiny")
    # The max-pixel loss term sends its whole gradient to one pixel: a rounding-level difference between the
    # layouts can move the maximum to another pixel and change the gradient by a few %, so it is off here.
    config.tokenizer.max_pixel_weight = 0.0
    torch.manual_seed(0)
    components = build_components(config)
    sampler = SegmentSampler(EpisodeStore.open(crafter_store), "train", alpha=5.0, seed=0)
    trainers = []
    for layout in (False, True):
        tokenizer = copy.deepcopy(components.tokenizer)
        if kind == "tokenizer":
            trainer = TokenizerTrainer(tokenizer, config.tokenizer_optim, torch.device("cpu"), False)
        else:
            trainer = WorldModelTrainer(copy.deepcopy(components.world_model), tokenizer, config.world_model_optim,
                                        torch.device("cpu"), False)
        trainer.cpu_layout = layout
        trainers.append(trainer)
    optim = config.tokenizer_optim if kind == "tokenizer" else config.world_model_optim
    return trainers, sampler.sample(kind, optim.batch_size, optim.seq_len)


@pytest.mark.parametrize("kind", ["tokenizer", "world_model"])
def test_training_layout_steps_equal_nchw_steps(kind, crafter_store, monkeypatch):
    """The CPU training layout (channels_last convs + the fused GroupNorm + SiLU backward) gives the NCHW
    trainer's loss and gradients, uses the kernel's backward, and leaves the weights NCHW."""
    from deltasim.models import fused_norm

    calls = []
    real_apply = fused_norm.GroupNormSiLU.apply
    monkeypatch.setattr(fused_norm.GroupNormSiLU, "apply", lambda *a: calls.append(1) or real_apply(*a))
    (plain, fast), batch = _trainer_pair(kind, crafter_store)
    results = []
    for trainer in (plain, fast):
        torch.manual_seed(0)  # the same random draws (codebook revival, open-loop rows) for both
        results.append(trainer.train_step(batch))
    assert results[1].loss == pytest.approx(results[0].loss, rel=1e-4, abs=1e-6)
    assert results[1].grad_norm == pytest.approx(results[0].grad_norm, rel=1e-3)
    assert calls, "the training layout must run the fused kernel with autograd"
    assert all(_layouts(fast.module)), "weights must be contiguous again after the step"
    # Weights are compared through their gradients (Adam's first step is ~lr * sign(grad)), as one vector: some
    # entries are zero by construction (biases before the batch-standardised codes) and hold rounding noise.
    grads = [torch.cat([p.grad.flatten() for p in t.module.parameters() if p.grad is not None]) for t in (plain, fast)]
    assert float((grads[1] - grads[0]).norm()) < 0.01 * float(grads[0].norm())
    n_calls = len(calls)
    fast.cpu_layout = False
    fast.train_step(batch)
    assert len(calls) == n_calls  # off: PyTorch's ops only


def test_actor_critic_trains_in_the_layout_with_equal_gradients(tiny_ckpt, crafter_store, monkeypatch):
    """The actor-critic's encoder trains channels_last with the kernel's backward: same loss and gradients as
    NCHW from the same seeds, and its weights NCHW again after the update."""
    import copy

    from deltasim.checkpoint import load_checkpoint
    from deltasim.config import make_config
    from deltasim.data.sampler import SegmentSampler
    from deltasim.data.store import EpisodeStore
    from deltasim.dream.registration import load_components
    from deltasim.dream.starts import StoreStarts
    from deltasim.models import fused_norm
    from deltasim.models.actor_critic import ActorCritic
    from deltasim.training.actor_critic_trainer import ActorCriticTrainer

    calls = []
    real_apply = fused_norm.GroupNormSiLU.apply
    monkeypatch.setattr(fused_norm.GroupNormSiLU, "apply", lambda *a: calls.append(1) or real_apply(*a))
    components = load_components(load_checkpoint(tiny_ckpt), "cpu")
    config = make_config("tiny").actor_critic
    torch.manual_seed(0)
    net = ActorCritic(config)
    results, trainers = [], []
    for layout in (False, True):
        sampler = SegmentSampler(EpisodeStore.open(crafter_store), "train", alpha=5.0, seed=0)  # same starts
        trainer = ActorCriticTrainer(copy.deepcopy(net), components.tokenizer, components.world_model,
                                     StoreStarts(sampler, config.burn_in), config, "cpu", seed=0)
        trainer.cpu_layout = layout
        results.append(trainer.train_step())
        trainers.append(trainer)
    assert calls and all(_layouts(trainers[1].online))
    assert results[1].loss == pytest.approx(results[0].loss, rel=1e-3, abs=1e-5)
    assert results[1].grad_norm == pytest.approx(results[0].grad_norm, rel=1e-3)
    grads = [[p.grad for p in t.online.encoder.parameters()] for t in trainers]
    for a, b in zip(*grads[::-1], strict=True):
        torch.testing.assert_close(a.contiguous(), b, atol=1e-4 * results[0].grad_norm, rtol=1e-3)
