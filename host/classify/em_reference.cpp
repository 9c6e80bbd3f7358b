// Scalar double-precision references of the EM kernels (em_estep.cl, em_stats.cl), written
// straight from the math in the README; the tests hold the kernels against them, and the
// initialisation runs the plain mixture with them on a subsample.
#include <algorithm>
#include <cmath>

#include "classify/em_internal.hpp"

namespace voxfuse::em {

double reference_estep(const Data& d, const Model& m, Covariance cov,
                       const NeighbourhoodOptions& nb, bool use_neighbours,
                       const std::vector<double>& prev, std::vector<double>* post) {
  const int n = d.n, K = m.K;
  std::vector<Factor> f;
  for (int k = 0; k < K; ++k) f.push_back(factor(m.cov[k], n, cov));
  const bool weighted = use_neighbours && nb.weighting != Weighting::None;
  const Neighbourhood stencil = weighted ? neighbourhood(d, nb) : Neighbourhood{};
  const double s = nb.strength;
  double ll = 0;
  std::vector<double> lr(K), w(K), log_weight(K);
  for (int k = 0; k < K; ++k)
    log_weight[k] = weighted && nb.weighting == Weighting::Prior ? 0.0 : std::log(m.weight[k]);
  for (int64_t v = 0; v < d.voxels; ++v) {
    const float* x = &d.x[v * n];
    for (int k = 0; k < K; ++k)
      lr[k] = (m.outlier >= 0 && k == K - 1 ? reference_outlier_log(x, m, false)
                                            : log_gaussian(x, m.mean[k], f[k], n)) +
              log_weight[k];
    if (weighted) {
      // W_ik: weighted mean of the neighbours' previous posteriors over in-mask neighbours.
      std::fill(w.begin(), w.end(), 0.0);
      double total = 0;
      for (size_t j = 0; j < stencil.offset.size(); ++j)
        for (int k = 0; k < K; ++k) {
          const double p = prev[(d.box_index[v] + stencil.offset[j]) * static_cast<int64_t>(K) + k];
          w[k] += stencil.weight[j] * p;
          total += stencil.weight[j] * p;
        }
      for (int k = 0; k < K; ++k) {
        const double W = total > 0 ? w[k] / total : 1.0 / K;
        if (nb.weighting == Weighting::Paper) lr[k] += s * std::log(std::max(W, 1e-6));
        if (nb.weighting == Weighting::Prior)
          lr[k] += std::log(std::max((1 - s) * m.weight[k] + s * W, 1e-30));
        if (nb.weighting == Weighting::Potts) lr[k] += s * W;
      }
    }
    const double mx = *std::max_element(lr.begin(), lr.end());
    double sum = 0;
    for (int k = 0; k < K; ++k) sum += lr[k] = std::exp(lr[k] - mx);
    ll += mx + std::log(sum);
    if (post)
      for (int k = 0; k < K; ++k)
        (*post)[(d.box_index.empty() ? v : d.box_index[v]) * static_cast<int64_t>(K) + k] =
            lr[k] / sum;
  }
  return ll;
}

Stats reference_stats(const Data& d, int K, const std::vector<double>& post, bool diagonal) {
  const int n = d.n;
  Stats s(n, K);
  for (int64_t v = 0; v < d.voxels; ++v) {
    const float* x = &d.x[v * n];
    const int64_t b = d.box_index.empty() ? v : d.box_index[v];
    for (int k = 0; k < K; ++k) {
      const double r = post[b * K + k];
      s.r[k] += r;
      for (int a = 0; a < n; ++a) {
        s.rx[k * n + a] += r * x[a];
        if (diagonal)
          s.rxx[(k * n + a) * n + a] += r * x[a] * x[a];
        else
          for (int c = 0; c < n; ++c) s.rxx[(k * n + a) * n + c] += r * x[a] * x[c];
      }
    }
  }
  return s;
}

Model reference_fit(const Data& d, Model m, Covariance cov, double floor, int iterations,
                    double tolerance, double* loglik) {
  // Posteriors indexed by voxel (a subsample has no box).
  std::vector<double> post(d.voxels * static_cast<int64_t>(m.K));
  NeighbourhoodOptions none;
  none.weighting = Weighting::None;
  double prev = -INFINITY, ll = -INFINITY;
  std::vector<int> reseeded;
  for (int it = 0; it < iterations; ++it) {
    post.resize(d.voxels * static_cast<int64_t>(m.K));
    ll = reference_estep(d, m, cov, none, false, {}, &post);
    if (std::fabs(ll - prev) <= tolerance * std::fabs(ll)) break;
    prev = ll;
    m = mstep(reference_stats(d, m.K, post, cov == Covariance::Diagonal), m, cov, floor, &reseeded,
              nullptr);
  }
  if (loglik) *loglik = ll;
  return m;
}

}  // namespace voxfuse::em
