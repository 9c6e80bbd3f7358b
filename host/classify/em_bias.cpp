// The bias field inside EM (kernels/em_bias.cl, common/em_bias.h): its polynomial basis on
// the mask's box, the Gauss-Newton step of its coefficients from the kernel's block sums,
// the device calls, and the scalar references the tests hold the kernels against.
#include <algorithm>
#include <cmath>

#include "classify/em_internal.hpp"
#include "voxfuse/errors.hpp"

namespace voxfuse::em {
namespace {

// em_bias_terms reads a block's rows as one aligned float8.
static_assert(VF_BIAS_BLOCK == 8 && VF_EM_ROW_ALIGN % VF_BIAS_BLOCK == 0, "bias block rows");

std::array<int64_t, 3> box_position(const Data& d, int64_t box_index) {
  const int64_t X = d.box_dims[0], Y = d.box_dims[1];
  return {box_index % X, (box_index / X) % Y, box_index / (X * Y)};
}

// Cholesky solve of the symmetric positive definite system A x = b (n small), in place.
bool solve_spd(std::vector<double> A, std::vector<double>* b, int n) {
  for (int j = 0; j < n; ++j) {
    double s = A[j * n + j];
    for (int k = 0; k < j; ++k) s -= A[j * n + k] * A[j * n + k];
    if (!(s > 0)) return false;
    A[j * n + j] = std::sqrt(s);
    for (int i = j + 1; i < n; ++i) {
      double t = A[i * n + j];
      for (int k = 0; k < j; ++k) t -= A[i * n + k] * A[j * n + k];
      A[i * n + j] = t / A[j * n + j];
    }
  }
  auto& x = *b;
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < i; ++k) x[i] -= A[i * n + k] * x[k];
    x[i] /= A[i * n + i];
  }
  for (int i = n - 1; i >= 0; --i) {
    for (int k = i + 1; k < n; ++k) x[i] -= A[k * n + i] * x[k];
    x[i] /= A[i * n + i];
  }
  return true;
}

}  // namespace

std::vector<int> bias_channels(const Data& d) {
  std::vector<int> out;
  for (int c = 0; c < d.n; ++c) {
    const double offset = d.centre[c] / d.scale[c];
    int64_t negative = 0;
    for (int64_t v = 0; v < d.voxels; ++v) negative += d.x[v * d.n + c] + offset < 0;
    if (negative <= d.voxels / 100) out.push_back(c);
  }
  return out;
}

BiasField bias_field(const Data& d, int order, const std::vector<int>& channels) {
  if (order < 1 || order > VF_BIAS_MAX_ORDER)
    throw Error("classify: --bias-order " + std::to_string(order) + " is out of range (1 to " +
                std::to_string(VF_BIAS_MAX_ORDER) + ")");
  BiasField f;
  f.channels = channels;
  EmBias& p = f.params;
  p.order = order;
  p.row = static_cast<vf_int>(d.box_dims[0]);
  p.rows_y = static_cast<vf_int>(d.box_dims[1]);
  for (int c = 0; c < d.n; ++c) p.offset[c] = static_cast<float>(d.centre[c] / d.scale[c]);
  // [-1, 1] over the mask's extent on each axis.
  std::array<int64_t, 3> lo = {INT64_MAX, INT64_MAX, INT64_MAX}, hi = {0, 0, 0};
  for (int64_t v = 0; v < d.voxels; ++v) {
    const auto q = box_position(d, d.box_index[v]);
    for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], q[a]), hi[a] = std::max(hi[a], q[a]);
  }
  for (int a = 0; a < 3; ++a) {
    p.origin[a] = static_cast<float>(lo[a]);
    p.inv_half[a] = hi[a] > lo[a] ? 2.0f / float(hi[a] - lo[a]) : 0.0f;
  }
  // The monomials' means over the mask (computed with the means at 0, per thread), then
  // each block's centroid.
  for (int a = 0; a < 3; ++a)
    f.blocks[a] = static_cast<int>((d.box_dims[a] + VF_BIAS_BLOCK - 1) / VF_BIAS_BLOCK);
  p.terms = order * (order * order + 6 * order + 11) / 6;
  auto block_of = [&](const std::array<int64_t, 3>& q) {
    return q[0] / VF_BIAS_BLOCK +
           f.blocks[0] * (q[1] / VF_BIAS_BLOCK + int64_t(f.blocks[1]) * (q[2] / VF_BIAS_BLOCK));
  };
  // Row by row (the voxels come in box order): sum_x u^a over a row's mask voxels, then
  // times v^b w^c of the row, so each voxel costs `order` products, not a monomial each.
  std::vector<double> mean(VF_BIAS_MAX_TERMS, 0.0);
  double su[VF_BIAS_MAX_ORDER + 1] = {0};
  int64_t row = -1;
  auto flush = [&] {
    if (row < 0) return;
    float pv[VF_BIAS_MAX_ORDER + 1], pw[VF_BIAS_MAX_ORDER + 1];
    vf_bias_powers(&p, vf_bias_axis(&p, 1, float(row % d.box_dims[1])), pv);
    vf_bias_powers(&p, vf_bias_axis(&p, 2, float(row / d.box_dims[1])), pw);
    int t = 0;
    for (int deg = 1; deg <= order; ++deg)
      for (int a = deg; a >= 0; --a)
        for (int c = deg - a; c >= 0; --c, ++t) mean[t] += su[a] * pv[c] * pw[deg - a - c];
    std::fill(std::begin(su), std::end(su), 0.0);
  };
  for (int64_t v = 0; v < d.voxels; ++v) {
    const int64_t r = d.box_index[v] / d.box_dims[0];
    if (r != row) flush(), row = r;
    const double u = vf_bias_axis(&p, 0, float(d.box_index[v] % d.box_dims[0]));
    double pu = 1;
    for (int a = 0; a <= order; ++a, pu *= u) su[a] += pu;
  }
  flush();
  std::vector<double> centroid(f.block_count() * 4, 0.0);
  for (int64_t v = 0; v < d.voxels; ++v) {
    const auto q = box_position(d, d.box_index[v]);
    const int64_t b = block_of(q);
    for (int a = 0; a < 3; ++a) centroid[b * 4 + a] += double(q[a]);
    centroid[b * 4 + 3] += 1;
  }
  for (int t = 0; t < p.terms; ++t) p.term_mean[t] = static_cast<float>(mean[t] / d.voxels);
  f.block_phi.assign(f.block_count() * p.terms, 0.0);
  for (int64_t b = 0; b < f.block_count(); ++b) {
    const double count = centroid[b * 4 + 3];
    if (count == 0) continue;
    float phi[VF_BIAS_MAX_TERMS];
    vf_bias_monomials(&p, float(centroid[b * 4] / count), float(centroid[b * 4 + 1] / count),
                      float(centroid[b * 4 + 2] / count), phi);
    for (int t = 0; t < p.terms; ++t) f.block_phi[b * p.terms + t] = phi[t];
  }
  return f;
}

double bias_step(BiasField* f, const std::vector<double>& terms, int n, double reach) {
  const int T = f->params.terms;
  const int64_t B = f->block_count();
  double largest = 0;
  const bool shared = f->shared;
  for (int c : f->channels) {
    if (shared && c != f->channels[0]) break;  // one step for all of them
    // Normal equations of the Gauss-Newton step: (sum_b h_b phi_b phi_b^T) d = -sum_b g_b phi_b,
    // with a ridge of 1e-6 of the mean curvature for a well-posed solve.
    std::vector<double> A(T * T, 0.0), rhs(T, 0.0);
    for (int64_t b = 0; b < B; ++b) {
      double g = terms[b * 2 * n + c], h = terms[b * 2 * n + n + c];
      if (shared) {  // the field's u is every channel's: its derivatives add up
        g = h = 0;
        for (int e : f->channels) g += terms[b * 2 * n + e], h += terms[b * 2 * n + n + e];
      }
      if (h <= 0) continue;
      const double* phi = &f->block_phi[b * T];
      for (int i = 0; i < T; ++i) {
        rhs[i] -= g * phi[i];
        for (int j = 0; j <= i; ++j) A[i * T + j] += h * phi[i] * phi[j];
      }
    }
    double trace = 0;
    for (int i = 0; i < T; ++i) trace += A[i * T + i];
    if (!(trace > 0)) continue;
    for (int i = 0; i < T; ++i) {
      A[i * T + i] += 1e-6 * trace / T;
      for (int j = 0; j < i; ++j) A[j * T + i] = A[i * T + j];
    }
    if (!solve_spd(A, &rhs, T)) continue;
    // The step's largest change of u over the blocks; steps beyond `reach` are scaled down.
    double most = 0;
    for (int64_t b = 0; b < B; ++b) {
      double du = 0;
      for (int t = 0; t < T; ++t) du += rhs[t] * f->block_phi[b * T + t];
      most = std::max(most, std::fabs(du));
    }
    const double scale = most > reach ? reach / most : 1.0;
    for (int e : f->channels) {
      if (!shared && e != c) continue;
      for (int t = 0; t < T; ++t)
        f->params.coef[e * VF_BIAS_MAX_TERMS + t] += static_cast<float>(scale * rhs[t]);
    }
    largest = std::max(largest, scale * most);
  }
  return largest;
}

void bias_class_terms(const Model& m, Covariance cov, std::vector<float>* mean,
                      std::vector<float>* precision) {
  const int n = m.n, K = m.K;
  mean->assign(K * n, 0.0f);
  precision->assign(K * n * n, 0.0f);
  for (int k = 0; k < K; ++k) {
    const Factor f = factor(m.cov[k], n, cov);
    for (int a = 0; a < n; ++a) {
      (*mean)[k * n + a] = static_cast<float>(m.mean[k][a]);
      for (int b = 0; b < n; ++b) {
        double s = 0;  // Lambda = L^-T L^-1
        for (int r = 0; r < n; ++r) s += f.inv_l[r * n + a] * f.inv_l[r * n + b];
        (*precision)[(k * n + a) * n + b] = static_cast<float>(s);
      }
    }
  }
}

double bias_multiplier(const BiasField& f, int c, double x, double y, double z) {
  float phi[VF_BIAS_MAX_TERMS];
  vf_bias_monomials(&f.params, float(x), float(y), float(z), phi);
  return std::exp(double(vf_bias_log_field(&f.params, phi, c)));
}

std::pair<double, double> bias_range(const BiasField& f, const Data& d, int c) {
  // Row by row, as em_bias_apply evaluates the field.
  double lo = INFINITY, hi = -INFINITY;
  float poly[VF_BIAS_MAX_ORDER + 1];
  int64_t row = -1;
  for (int64_t v = 0; v < d.voxels; ++v) {
    const int64_t r = d.box_index[v] / d.box_dims[0];
    if (r != row) {
      row = r;
      vf_bias_row_polynomial(&f.params, float(r % d.box_dims[1]), float(r / d.box_dims[1]), c,
                             poly);
    }
    const float t = vf_bias_axis(&f.params, 0, float(d.box_index[v] % d.box_dims[0]));
    float u = poly[f.params.order];
    for (int a = f.params.order - 1; a >= 0; --a) u = u * t + poly[a];
    lo = std::min(lo, double(u)), hi = std::max(hi, double(u));
  }
  return {std::exp(lo), std::exp(hi)};
}

std::vector<double> reference_bias_terms(const Data& d, const Model& m, Covariance cov,
                                         const std::vector<double>& post, const BiasField& f) {
  const int n = d.n, K = m.K;
  std::vector<float> mean, precision;
  bias_class_terms(m, cov, &mean, &precision);
  std::vector<double> out(f.block_count() * 2 * n, 0.0);
  std::vector<float> r(K), g(n), h(n);
  for (int64_t v = 0; v < d.voxels; ++v) {
    const auto q = box_position(d, d.box_index[v]);
    for (int k = 0; k < K; ++k) r[k] = float(post[int64_t(d.box_index[v]) * K + k]);
    vf_bias_voxel_terms(&d.x[v * n], r.data(), mean.data(), precision.data(), &f.params, n, K,
                        g.data(), h.data());
    const int64_t b =
        q[0] / VF_BIAS_BLOCK +
        f.blocks[0] * (q[1] / VF_BIAS_BLOCK + int64_t(f.blocks[1]) * (q[2] / VF_BIAS_BLOCK));
    for (int c = 0; c < n; ++c) {
      out[b * 2 * n + c] += g[c];
      out[b * 2 * n + n + c] += h[c];
    }
  }
  return out;
}

Data reference_bias_apply(const Data& raw, const BiasField& f) {
  Data d = raw;
  for (int64_t v = 0; v < d.voxels; ++v) {
    const auto q = box_position(d, d.box_index[v]);
    for (int c = 0; c < d.n; ++c) {
      const double o = f.params.offset[c];
      d.x[v * d.n + c] = static_cast<float>(
          (raw.x[v * d.n + c] + o) * bias_multiplier(f, c, q[0], q[1], q[2]) - o);
    }
  }
  return d;
}

// --- Device ---

void DeviceEm::upload_bias(const BiasField& f) {
  const int n = d_.n;
  if (bias_terms_.get() == nullptr) {
    const std::string opt = "-DVF_N=" + std::to_string(n) + " -DVF_K=" + std::to_string(K_) +
                            " -DVF_BIAS_ORDER=" + std::to_string(f.params.order);
    bias_terms_ = device_.kernel("em_bias.cl", "em_bias_terms", opt);
    bias_apply_ = device_.kernel("em_bias.cl", "em_bias_apply", opt);
    bias_ = device_.buffer(CL_MEM_READ_ONLY, sizeof(EmBias), "EM bias field");
    bias_mean_ = device_.buffer(CL_MEM_READ_ONLY, size_t(K_) * n * 4, "EM bias class means");
    bias_precision_ =
        device_.buffer(CL_MEM_READ_ONLY, size_t(K_) * n * n * 4, "EM bias class precisions");
    bias_sums_ = device_.buffer(CL_MEM_WRITE_ONLY, size_t(f.block_count()) * 2 * n * 4,
                                "EM bias block sums");
  }
  cl_guard("uploading the bias field", [&] {
    device_.queue().enqueueWriteBuffer(bias_, CL_FALSE, 0, sizeof(EmBias), &f.params);
  });
}

std::vector<double> DeviceEm::bias_terms(const Model& m, const BiasField& f) {
  const int n = d_.n;
  upload_bias(f);
  std::vector<float> mean, precision, sums(f.block_count() * 2 * n);
  bias_class_terms(m, cov_, &mean, &precision);
  cl_guard("summing the bias field's terms (kernel em_bias_terms)", [&] {
    auto& q = device_.queue();
    q.enqueueWriteBuffer(bias_mean_, CL_FALSE, 0, mean.size() * 4, mean.data());
    q.enqueueWriteBuffer(bias_precision_, CL_FALSE, 0, precision.size() * 4, precision.data());
    cl::Kernel& k = bias_terms_;
    k.setArg(0, planes_->x);
    k.setArg(1, planes_->mask);
    k.setArg(2, post_[current_]);
    k.setArg(3, bias_mean_);
    k.setArg(4, bias_precision_);
    k.setArg(5, bias_);
    k.setArg(6, static_cast<cl_int>(plane_));
    k.setArg(7, static_cast<cl_int>(guard_));
    k.setArg(8,
             cl_int4{{cl_int(d_.box_dims[0]), cl_int(d_.box_dims[1]), cl_int(d_.box_dims[2]), 0}});
    k.setArg(9, cl_int4{{f.blocks[0], f.blocks[1], f.blocks[2], 0}});
    k.setArg(10, bias_sums_);
    device_.launch(k, cl::NDRange(size_t(f.block_count())), cl::NullRange, "kernel em_bias_terms");
    q.enqueueReadBuffer(bias_sums_, CL_TRUE, 0, sums.size() * 4, sums.data());
  });
  return std::vector<double>(sums.begin(), sums.end());
}

void DeviceEm::apply_bias(const BiasField& f) {
  upload_bias(f);
  cl_guard("applying the bias field (kernel em_bias_apply)", [&] {
    if (planes_->raw.get() == nullptr) {  // the uncorrected channels, kept from the first field on
      planes_->raw =
          device_.buffer(CL_MEM_READ_ONLY, plane_ * d_.n * 4, "EM uncorrected channel planes");
      device_.queue().enqueueCopyBuffer(planes_->x, planes_->raw, 0, 0, plane_ * d_.n * 4);
    }
    cl::Kernel& k = bias_apply_;
    k.setArg(0, planes_->raw);
    k.setArg(1, planes_->x);
    k.setArg(2, planes_->span);
    k.setArg(3, static_cast<cl_int>(rows_));
    k.setArg(4, static_cast<cl_int>(plane_));
    k.setArg(5, static_cast<cl_int>(guard_));
    k.setArg(6, bias_);
    device_.launch(k, cl::NDRange(rows_), cl::NullRange, "kernel em_bias_apply");
  });
}

}  // namespace voxfuse::em
