"""Inverse-CDF categorical sampling: the right distribution, reproducible, greedy at 0, no host reads."""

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


def test_impossible_classes_never_drawn_and_batched_rows_independent():
    logits = torch.tensor([[-float("inf"), 0.0, -float("inf"), 0.0], [3.0, -float("inf"), 0.0, -float("inf")]])
    logits = logits[:, None].expand(2, 20_000, 4)  # (2 groups, 20k rows, 4 classes)
    samples = sample_categorical(logits, torch.Generator().manual_seed(3))  # (2, 20000)
    assert samples.shape == (2, 20_000)
    assert set(samples[0].unique().tolist()) == {1, 3} and set(samples[1].unique().tolist()) == {0, 2}
    assert abs((samples[0] == 1).float().mean().item() - 0.5) < 0.02
    assert abs((samples[1] == 0).float().mean().item() - torch.softmax(torch.tensor([3.0, 0.0]), 0)[0].item()) < 0.02
