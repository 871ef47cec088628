"""Optimizer decay split and resumable training state (safetensors, no pickle)."""

import numpy as np
import pytest
import torch
from torch import nn

from deltasim.checkpoint import CheckpointError
from deltasim.config import OptimConfig
from deltasim.training.optim import decay_split, make_adamw, optimizer_step
from deltasim.training.state import load_training_state, rng_state, save_training_state, set_rng_state


def _net() -> nn.Module:
    torch.manual_seed(0)
    return nn.Sequential(
        nn.Conv2d(3, 4, 3), nn.GroupNorm(2, 4), nn.Flatten(), nn.LazyLinear(5), nn.LayerNorm(5)
    )


def _train(net, optimizer, steps, seed):
    gen = torch.Generator().manual_seed(seed)
    for _ in range(steps):
        x = torch.randn(2, 3, 6, 6, generator=gen)
        optimizer_step(net(x).pow(2).mean(), net, optimizer, grad_clip=10.0)


def test_decay_only_on_linear_weights():
    net = _net()
    net(torch.zeros(1, 3, 6, 6))  # materialise the lazy layer
    decay, no_decay = decay_split(net)
    assert [p.shape for p in decay] == [net[3].weight.shape]
    assert len(no_decay) == len(list(net.parameters())) - 1
    groups = make_adamw(net, OptimConfig(weight_decay=0.01)).param_groups
    assert [g["weight_decay"] for g in groups] == [0.01, 0.0]


def test_resume_equals_uninterrupted(tmp_path):
    config = OptimConfig(lr=1e-2)
    straight = _net()
    straight(torch.zeros(1, 3, 6, 6))
    opt = make_adamw(straight, config)
    _train(straight, opt, 3, seed=1)
    path = tmp_path / "state.safetensors"
    save_training_state(path, {"net": opt}, {"step": 3}, modules={"net": straight})
    _train(straight, opt, 3, seed=2)

    fresh = _net()
    fresh(torch.zeros(1, 3, 6, 6))
    fresh_opt = make_adamw(fresh, config)
    extra = load_training_state(path, {"net": fresh_opt}, modules={"net": fresh})
    assert extra == {"step": 3}
    _train(fresh, fresh_opt, 3, seed=2)
    for a, b in zip(straight.parameters(), fresh.parameters(), strict=True):
        assert torch.allclose(a, b, atol=1e-7)


def test_rng_round_trip():
    state = rng_state()
    a = (np.random.rand(), torch.rand(1).item())
    set_rng_state(state)
    assert (np.random.rand(), torch.rand(1).item()) == a


def test_missing_optimizer_and_wrong_file(tmp_path):
    net = _net()
    net(torch.zeros(1, 3, 6, 6))
    path = tmp_path / "state.safetensors"
    save_training_state(path, {"net": make_adamw(net, OptimConfig())}, {})
    with pytest.raises(CheckpointError, match="no optimizer state for 'other'"):
        load_training_state(path, {"other": make_adamw(net, OptimConfig())})
    junk = tmp_path / "junk.safetensors"
    junk.write_bytes(b"\x00" * 4)
    with pytest.raises(CheckpointError, match="junk.safetensors"):
        load_training_state(junk, {})
