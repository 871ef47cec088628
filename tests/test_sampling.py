"""Gumbel-max categorical sampling: the right distribution, reproducible, greedy at 0, no host reads."""

import pytest
import torch

from deltasim.models.sampling import sample_categorical


def test_frequencies_match_softmax_at_each_temperature():
    logits = torch.tensor([[2.0, 0.0, -1.0, 1.0]]).expand(40_000, 4)
    for temperature in (1.0, 0.5, 2.0):
        gen = torch.Generator().manual_seed(0)
        samples = sample_categorical(logits, gen, temperature)
        freq = torch.bincount(samples, minlength=4).float() / len(samples)
        expected = torch.softmax(logits[0] / temperature, dim=-1)
        assert torch.allclose(freq, expected, atol=0.01), (temperature, freq, expected)


def test_greedy_reproducible_and_shapes():
    logits = torch.randn(3, 5, 7, generator=torch.Generator().manual_seed(1))
    assert torch.equal(sample_categorical(logits, None, 0.0), logits.argmax(-1))
    a = sample_categorical(logits, torch.Generator().manual_seed(5))
    b = sample_categorical(logits, torch.Generator().manual_seed(5))
    assert a.shape == (3, 5) and a.dtype == torch.int64 and torch.equal(a, b)
    with pytest.raises(ValueError, match="temperature"):
        sample_categorical(logits, None, -1.0)


def test_no_scalar_reads():
    logits = torch.randn(64, 1024)
    gen = torch.Generator().manual_seed(0)
    with torch.profiler.profile(activities=[torch.profiler.ProfilerActivity.CPU]) as prof:
        sample_categorical(logits, gen)
    names = {evt.key for evt in prof.key_averages()}
    assert not names & {"aten::item", "aten::_local_scalar_dense"}
