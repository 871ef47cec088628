// SiLU(GroupNorm(x)) in one write pass over a float32 channels_last (N, H, W, C) tensor, and its backward, on CPU.
//
// PyTorch runs GroupNorm (statistics + affine) and SiLU (an accurate exp per element) as two ops with an
// intermediate tensor; here two read-only passes take each group's mean and centred variance (vectorised
// over C, the contiguous axis), and one pass writes silu(x * scale + shift) with ATen's faster vectorised
// exp (exp_u20). Rows (samples) run in parallel.
// Training: `group_norm_silu_train` also returns each (sample, group)'s mean and 1/std, and
// `group_norm_silu_backward` takes the output gradient to the gradients of x, weight and bias in two passes per
// sample (PyTorch's GroupNorm + SiLU on channels_last maps is 1.3-5x slower than on NCHW ones here).
// Built on first use by deltasim/models/fused_norm.py, which wraps the pair in an autograd Function.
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

namespace {

void check_input(const torch::Tensor& x, int64_t groups, const torch::Tensor& weight, const torch::Tensor& bias) {
  TORCH_CHECK(x.dim() == 4 && x.scalar_type() == at::kFloat && x.device().is_cpu(),
              "group_norm_silu: x must be a 4-D float32 CPU tensor");
  TORCH_CHECK(x.is_contiguous(at::MemoryFormat::ChannelsLast), "group_norm_silu: x must be channels_last");
  TORCH_CHECK(groups > 0 && x.size(1) % groups == 0, "group_norm_silu: channels must divide into groups");
  TORCH_CHECK(weight.numel() == x.size(1) && bias.numel() == x.size(1), "group_norm_silu: affine size");
}

// Mean and 1/std of each group of one sample (xn: pixels x channels), two passes (centred variance).
void group_stats(const float* xn, int64_t pixels, int64_t channels, int64_t groups, double eps,
                 std::vector<double>& sum, std::vector<float>& group_mean, float* mean_out, float* rstd_out) {
  const int64_t per_group = channels / groups;
  const std::vector<float> zero(channels, 0.f);
  // Two passes for the statistics, as GroupNorm's maths wants: group means, then centred squares
  // (a one-pass E[x^2] - mean^2 loses the variance of channels whose mean is large against their spread).
  std::fill(sum.begin(), sum.end(), 0.0);
  channel_sums<1>(xn, pixels, channels, zero.data(), sum.data());
  const double count = static_cast<double>(pixels * per_group);
  for (int64_t g = 0; g < groups; ++g) {
    double mean = 0.0;
    for (int64_t d = 0; d < per_group; ++d) mean += sum[g * per_group + d];
    mean /= count;
    mean_out[g] = static_cast<float>(mean);
    for (int64_t d = 0; d < per_group; ++d) group_mean[g * per_group + d] = static_cast<float>(mean);
  }
  std::fill(sum.begin(), sum.end(), 0.0);
  channel_sums<2>(xn, pixels, channels, group_mean.data(), sum.data());
  for (int64_t g = 0; g < groups; ++g) {
    double var = 0.0;  // biased, as GroupNorm
    for (int64_t d = 0; d < per_group; ++d) var += sum[g * per_group + d];
    rstd_out[g] = static_cast<float>(1.0 / std::sqrt(var / count + eps));
  }
}

// y = silu(x * scale + shift) per channel over one sample's pixels.
void apply_silu(const float* xn, float* yn, int64_t pixels, int64_t channels, const float* scale,
                const float* shift) {
  const Vec one(1.f);
  for (int64_t p = 0; p < pixels; ++p) {
    const float* row = xn + p * channels;
    float* out = yn + p * channels;
    int64_t c = 0;
    for (; c + Vec::size() <= channels; c += Vec::size()) {
      const Vec v = Vec::loadu(row + c) * Vec::loadu(scale + c) + Vec::loadu(shift + c);
      (v / (one + v.neg().exp_u20())).store(out + c);
    }
    for (; c < channels; ++c) {
      const float v = row[c] * scale[c] + shift[c];
      out[c] = v / (1.f + std::exp(-v));
    }
  }
}

// Forward; mean / rstd (N, groups) are written when given (training), else kept in scratch.
torch::Tensor forward_impl(const torch::Tensor& x, int64_t groups, const torch::Tensor& weight,
                           const torch::Tensor& bias, double eps, float* mean_p, float* rstd_p) {
  check_input(x, groups, weight, bias);
  const int64_t n_rows = x.size(0), channels = x.size(1), pixels = x.size(2) * x.size(3);
  const auto w = weight.contiguous().to(at::kFloat), b = bias.contiguous().to(at::kFloat);
  auto y = torch::empty_like(x, at::MemoryFormat::ChannelsLast);
  const float* xp = x.data_ptr<float>();
  float* yp = y.data_ptr<float>();
  const float* wp = w.data_ptr<float>();
  const float* bp = b.data_ptr<float>();
  const int64_t per_group = channels / groups;
  at::parallel_for(0, n_rows, 1, [&](int64_t begin, int64_t end) {
    std::vector<double> sum(channels);
    std::vector<float> group_mean(channels), scale(channels), shift(channels), mean(groups), rstd(groups);
    for (int64_t n = begin; n < end; ++n) {
      const float* xn = xp + n * pixels * channels;
      group_stats(xn, pixels, channels, groups, eps, sum, group_mean, mean.data(), rstd.data());
      for (int64_t c = 0; c < channels; ++c) {
        scale[c] = rstd[c / per_group] * wp[c];
        shift[c] = bp[c] - group_mean[c] * scale[c];
      }
      apply_silu(xn, yp + n * pixels * channels, pixels, channels, scale.data(), shift.data());
      if (mean_p != nullptr) {
        std::copy(mean.begin(), mean.end(), mean_p + n * groups);
        std::copy(rstd.begin(), rstd.end(), rstd_p + n * groups);
      }
    }
  });
  return y;
}

}  // namespace

torch::Tensor group_norm_silu(const torch::Tensor& x, int64_t groups, const torch::Tensor& weight,
                              const torch::Tensor& bias, double eps) {
  return forward_impl(x, groups, weight, bias, eps, nullptr, nullptr);
}

std::vector<torch::Tensor> group_norm_silu_train(const torch::Tensor& x, int64_t groups, const torch::Tensor& weight,
                                                 const torch::Tensor& bias, double eps) {
  check_input(x, groups, weight, bias);
  auto mean = torch::empty({x.size(0), groups}, x.options());
  auto rstd = torch::empty({x.size(0), groups}, x.options());
  auto y = forward_impl(x, groups, weight, bias, eps, mean.data_ptr<float>(), rstd.data_ptr<float>());
  return {y, mean, rstd};
}

// Gradients of y = silu(z), z = (x - mean_g) * rstd_g * w_c + b_c for one channels_last map batch.
// Pass 1 per sample: dz = dy * silu'(z) (written into dx as scratch) and per-channel sums A_c = sum dz,
// B_c = sum dz * xhat. Then per group S1 = sum_c w_c A_c, S2 = sum_c w_c B_c, M = pixels * channels per group,
// and pass 2: dx = rstd w_c dz - rstd^2 S2 / M * x + (rstd^2 mean S2 - rstd S1) / M.
// dweight = sum over samples of B, dbias = sum of A.
std::vector<torch::Tensor> group_norm_silu_backward(const torch::Tensor& grad_out, const torch::Tensor& x,
                                                    const torch::Tensor& mean, const torch::Tensor& rstd,
                                                    int64_t groups, const torch::Tensor& weight,
                                                    const torch::Tensor& bias) {
  check_input(x, groups, weight, bias);
  const auto dy = grad_out.contiguous(at::MemoryFormat::ChannelsLast);
  TORCH_CHECK(dy.sizes() == x.sizes() && dy.scalar_type() == at::kFloat, "group_norm_silu_backward: grad shape");
  const int64_t n_rows = x.size(0), channels = x.size(1), pixels = x.size(2) * x.size(3);
  const int64_t per_group = channels / groups;
  const auto w = weight.contiguous().to(at::kFloat), b = bias.contiguous().to(at::kFloat);
  const auto mean_c = mean.contiguous(), rstd_c = rstd.contiguous();
  auto dx = torch::empty_like(x, at::MemoryFormat::ChannelsLast);
  auto sums = torch::zeros({n_rows, 2, channels}, x.options().dtype(at::kDouble));  // A, B per sample
  const float* xp = x.data_ptr<float>();
  const float* dyp = dy.data_ptr<float>();
  float* dxp = dx.data_ptr<float>();
  const float* wp = w.data_ptr<float>();
  const float* bp = b.data_ptr<float>();
  const float* mp = mean_c.data_ptr<float>();
  const float* rp = rstd_c.data_ptr<float>();
  double* sp = sums.data_ptr<double>();
  const double count = static_cast<double>(pixels * per_group);
  at::parallel_for(0, n_rows, 1, [&](int64_t begin, int64_t end) {
    std::vector<float> scale(channels), shift(channels), gmean(channels), grstd(channels);
    std::vector<float> block_a(channels), block_b(channels), k1(channels), k0(channels);
    const Vec one(1.f);
    for (int64_t n = begin; n < end; ++n) {
      const float* xn = xp + n * pixels * channels;
      const float* dyn = dyp + n * pixels * channels;
      float* dxn = dxp + n * pixels * channels;
      double* total_a = sp + n * 2 * channels;
      double* total_b = total_a + channels;
      for (int64_t c = 0; c < channels; ++c) {
        const int64_t g = c / per_group;
        gmean[c] = mp[n * groups + g];
        grstd[c] = rp[n * groups + g];
        scale[c] = grstd[c] * wp[c];
        shift[c] = bp[c] - gmean[c] * scale[c];
      }
      for (int64_t p0 = 0; p0 < pixels; p0 += kBlock) {
        std::fill(block_a.begin(), block_a.end(), 0.f);
        std::fill(block_b.begin(), block_b.end(), 0.f);
        const int64_t p1 = std::min(pixels, p0 + kBlock);
        for (int64_t p = p0; p < p1; ++p) {
          const float* row = xn + p * channels;
          const float* grow = dyn + p * channels;
          float* out = dxn + p * channels;
          int64_t c = 0;
          for (; c + Vec::size() <= channels; c += Vec::size()) {
            const Vec xv = Vec::loadu(row + c);
            const Vec z = xv * Vec::loadu(scale.data() + c) + Vec::loadu(shift.data() + c);
            const Vec sig = one / (one + z.neg().exp_u20());
            const Vec dz = Vec::loadu(grow + c) * sig * (one + z * (one - sig));
            dz.store(out + c);
            const Vec xhat = (xv - Vec::loadu(gmean.data() + c)) * Vec::loadu(grstd.data() + c);
            (Vec::loadu(block_a.data() + c) + dz).store(block_a.data() + c);
            (Vec::loadu(block_b.data() + c) + dz * xhat).store(block_b.data() + c);
          }
          for (; c < channels; ++c) {
            const float z = row[c] * scale[c] + shift[c];
            const float sig = 1.f / (1.f + std::exp(-z));
            const float dz = grow[c] * sig * (1.f + z * (1.f - sig));
            out[c] = dz;
            block_a[c] += dz;
            block_b[c] += dz * (row[c] - gmean[c]) * grstd[c];
          }
        }
        for (int64_t c = 0; c < channels; ++c) {
          total_a[c] += block_a[c];
          total_b[c] += block_b[c];
        }
      }
      for (int64_t g = 0; g < groups; ++g) {
        double s1 = 0.0, s2 = 0.0;
        for (int64_t d = 0; d < per_group; ++d) {
          const int64_t c = g * per_group + d;
          s1 += wp[c] * total_a[c];
          s2 += wp[c] * total_b[c];
        }
        const double r = rp[n * groups + g], m = mp[n * groups + g];
        const float c1 = static_cast<float>(-r * r * s2 / count);
        const float c0 = static_cast<float>((r * r * m * s2 - r * s1) / count);
        for (int64_t d = 0; d < per_group; ++d) {
          k1[g * per_group + d] = c1;
          k0[g * per_group + d] = c0;
        }
      }
      for (int64_t p = 0; p < pixels; ++p) {
        const float* row = xn + p * channels;
        float* out = dxn + p * channels;
        int64_t c = 0;
        for (; c + Vec::size() <= channels; c += Vec::size()) {
          const Vec v = Vec::loadu(out + c) * Vec::loadu(scale.data() + c) +  // scale = rstd_g * w_c
                        Vec::loadu(row + c) * Vec::loadu(k1.data() + c) + Vec::loadu(k0.data() + c);
          v.store(out + c);
        }
        for (; c < channels; ++c) out[c] = out[c] * scale[c] + row[c] * k1[c] + k0[c];
      }
    }
  });
  const auto totals = sums.sum(0);  // (2, C)
  const auto dtype = weight.scalar_type();
  return {dx, totals[1].to(dtype), totals[0].to(dtype)};
}

PYBIND11_MODULE(TORCH_EXTENSION_NAME, m) {
  m.def("group_norm_silu", &group_norm_silu, "SiLU(GroupNorm(x)) for channels_last float32 CPU tensors");
  m.def("group_norm_silu_train", &group_norm_silu_train, "SiLU(GroupNorm(x)) and each group's mean and 1/std");
  m.def("group_norm_silu_backward", &group_norm_silu_backward, "grad of x, weight and bias of group_norm_silu");
}
