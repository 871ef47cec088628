// SiLU(GroupNorm(x)) in one write pass over a float32 channels_last (N, H, W, C) tensor, for CPU inference.
//
// PyTorch runs GroupNorm (statistics + affine) and SiLU (an accurate exp per element) as two ops with an
// intermediate tensor; here two read-only passes take each group's mean and centred variance (vectorised
// over C, the contiguous axis), and one pass writes silu(x * scale + shift) with ATen's faster vectorised
// exp (exp_u20). Rows (samples) run in parallel.
// Built on first use by deltasim/models/fused_norm.py; autograd never reaches it (no-grad callers only).
#include <torch/extension.h>

#include <ATen/Parallel.h>
#include <ATen/cpu/vec/vec.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace {

using Vec = at::vec::Vectorized<float>;
constexpr int64_t kBlock = 64;  // pixels summed in float before folding into the double totals

// Per-channel sum of (x - center)^power over `pixels` rows of `channels` floats (power 1 or 2).
template <int power>
void channel_sums(const float* x, int64_t pixels, int64_t channels, const float* center, double* total) {
  std::vector<float> block(channels);
  for (int64_t p0 = 0; p0 < pixels; p0 += kBlock) {
    std::fill(block.begin(), block.end(), 0.f);
    const int64_t p1 = std::min(pixels, p0 + kBlock);
    for (int64_t p = p0; p < p1; ++p) {
      const float* row = x + p * channels;
      int64_t c = 0;
      for (; c + Vec::size() <= channels; c += Vec::size()) {
        const Vec v = Vec::loadu(row + c) - Vec::loadu(center + c);
        (Vec::loadu(block.data() + c) + (power == 1 ? v : v * v)).store(block.data() + c);
      }
      for (; c < channels; ++c) {
        const float v = row[c] - center[c];
        block[c] += power == 1 ? v : v * v;
      }
    }
    for (int64_t c = 0; c < channels; ++c) total[c] += block[c];
  }
}

}  // namespace

torch::Tensor group_norm_silu(const torch::Tensor& x, int64_t groups, const torch::Tensor& weight,
                              const torch::Tensor& bias, double eps) {
  TORCH_CHECK(x.dim() == 4 && x.scalar_type() == at::kFloat && x.device().is_cpu(),
              "group_norm_silu: x must be a 4-D float32 CPU tensor");
  TORCH_CHECK(x.is_contiguous(at::MemoryFormat::ChannelsLast), "group_norm_silu: x must be channels_last");
  const int64_t n_rows = x.size(0), channels = x.size(1), pixels = x.size(2) * x.size(3);
  TORCH_CHECK(groups > 0 && channels % groups == 0, "group_norm_silu: channels must divide into groups");
  TORCH_CHECK(weight.numel() == channels && bias.numel() == channels, "group_norm_silu: affine size");
  const auto w = weight.contiguous().to(at::kFloat), b = bias.contiguous().to(at::kFloat);
  auto y = torch::empty_like(x, at::MemoryFormat::ChannelsLast);
  const float* xp = x.data_ptr<float>();
  float* yp = y.data_ptr<float>();
  const float* wp = w.data_ptr<float>();
  const float* bp = b.data_ptr<float>();
  const int64_t per_group = channels / groups;
  at::parallel_for(0, n_rows, 1, [&](int64_t begin, int64_t end) {
    std::vector<double> sum(channels);
    const std::vector<float> zero(channels, 0.f);  // the centre of the first statistics pass
    std::vector<float> group_mean(channels), scale(channels), shift(channels);
    for (int64_t n = begin; n < end; ++n) {
      const float* xn = xp + n * pixels * channels;
      float* yn = yp + n * pixels * channels;
      // Two passes for the statistics, as GroupNorm's maths wants: group means, then centred squares
      // (a one-pass E[x^2] - mean^2 loses the variance of channels whose mean is large against their spread).
      std::fill(sum.begin(), sum.end(), 0.0);
      channel_sums<1>(xn, pixels, channels, zero.data(), sum.data());
      const double count = static_cast<double>(pixels * per_group);
      for (int64_t g = 0; g < groups; ++g) {
        double mean = 0.0;
        for (int64_t d = 0; d < per_group; ++d) mean += sum[g * per_group + d];
        mean /= count;
        for (int64_t d = 0; d < per_group; ++d) group_mean[g * per_group + d] = static_cast<float>(mean);
      }
      std::fill(sum.begin(), sum.end(), 0.0);
      channel_sums<2>(xn, pixels, channels, group_mean.data(), sum.data());
      for (int64_t g = 0; g < groups; ++g) {
        double var = 0.0;  // biased, as GroupNorm
        for (int64_t d = 0; d < per_group; ++d) var += sum[g * per_group + d];
        const float rstd = static_cast<float>(1.0 / std::sqrt(var / count + eps));
        for (int64_t d = 0; d < per_group; ++d) {
          const int64_t c = g * per_group + d;
          scale[c] = rstd * wp[c];
          shift[c] = bp[c] - group_mean[c] * scale[c];
        }
      }
      const Vec one(1.f);
      for (int64_t p = 0; p < pixels; ++p) {
        const float* row = xn + p * channels;
        float* out = yn + p * channels;
        int64_t c = 0;
        for (; c + Vec::size() <= channels; c += Vec::size()) {
          const Vec v = Vec::loadu(row + c) * Vec::loadu(scale.data() + c) + Vec::loadu(shift.data() + c);
          (v / (one + v.neg().exp_u20())).store(out + c);
        }
        for (; c < channels; ++c) {
          const float v = row[c] * scale[c] + shift[c];
          out[c] = v / (1.f + std::exp(-v));
        }
      }
    }
  });
  return y;
}

PYBIND11_MODULE(TORCH_EXTENSION_NAME, m) {
  m.def("group_norm_silu", &group_norm_silu, "SiLU(GroupNorm(x)) for channels_last float32 CPU tensors");
}
