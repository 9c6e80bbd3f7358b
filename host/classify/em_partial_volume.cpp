// Partial-volume (mixel) classes, after FSL FAST's mixel model: a voxel on the border of two
// tissues holds part of each, so its value is a mixture of both classes' values. One mixel
// class per pair of neighbouring pure classes (equal parts) takes those voxels, which would
// otherwise widen the pure classes (the darkest one most: CSF swallows the CSF / GM border).
// Its mean and covariance follow the pure classes' at every M-step; only its weight is
// fitted. The outputs fold each mixel back into its two classes, half to each.
#include <algorithm>
#include <cmath>
#include <limits>

#include "classify/em_internal.hpp"

namespace voxfuse::em {

namespace {

// Voxels noise_variance samples (every stride-th masked voxel, three axes each).
constexpr int64_t kNoiseSample = 200000;

// Bhattacharyya distance between classes a and b of m.
double bhattacharyya(const Model& m, int a, int b, Covariance cov) {
  const int n = m.n;
  std::vector<double> s(n * n);
  for (int i = 0; i < n * n; ++i) s[i] = 0.5 * (m.cov[a][i] + m.cov[b][i]);
  const Covariance form = cov == Covariance::Diagonal ? Covariance::Diagonal : Covariance::Full;
  // log det Sigma = -2 (log_norm + n/2 log 2 pi).
  auto log_det = [&](const Factor& f) {
    return -2.0 * (f.log_norm + 0.5 * n * std::log(2 * M_PI));
  };
  const Factor fs = factor(s, n, form), fa = factor(m.cov[a], n, form),
               fb = factor(m.cov[b], n, form);
  std::vector<float> x(n);
  for (int c = 0; c < n; ++c) x[c] = static_cast<float>(m.mean[a][c]);
  // log_gaussian(x | mu_b, S) = log_norm - q / 2, so q = 2 (log_norm - log_gaussian).
  const double q = 2.0 * (fs.log_norm - log_gaussian(x.data(), m.mean[b], fs, n));
  return 0.125 * q + 0.5 * (log_det(fs) - 0.5 * (log_det(fa) + log_det(fb)));
}

}  // namespace

std::vector<std::array<int, 2>> neighbouring_pairs(const Model& m, Covariance cov) {
  const int P = m.pure();
  std::vector<std::array<int, 2>> pairs;
  if (P < 2) return pairs;
  // Prim's algorithm over the complete graph of the pure classes.
  std::vector<bool> in(P, false);
  std::vector<double> best(P, std::numeric_limits<double>::infinity());
  std::vector<int> from(P, -1);
  best[0] = 0;
  for (int step = 0; step < P; ++step) {
    int u = -1;
    for (int k = 0; k < P; ++k)
      if (!in[k] && (u < 0 || best[k] < best[u])) u = k;
    in[u] = true;
    if (from[u] >= 0) pairs.push_back({std::min(u, from[u]), std::max(u, from[u])});
    for (int k = 0; k < P; ++k)
      if (!in[k]) {
        const double dist = bhattacharyya(m, u, k, cov);
        if (dist < best[k]) best[k] = dist, from[k] = u;
      }
  }
  std::sort(pairs.begin(), pairs.end());
  return pairs;
}

double noise_separation(const Model& m, int a, int b, const std::vector<double>& noise) {
  double q = 0;
  for (int c = 0; c < m.n; ++c) {
    const double e = m.mean[a][c] - m.mean[b][c];
    q += e * e / std::max(noise[c], 1e-12);
  }
  return std::sqrt(q);
}

void set_mix_terms(Model* m, double floor) {
  const int P = m->pure(), n = m->n;
  for (size_t i = 0; i < m->mix.size(); ++i) {
    const int a = m->mix[i][0], b = m->mix[i][1], k = P + static_cast<int>(i);
    for (int c = 0; c < n; ++c) m->mean[k][c] = 0.5 * (m->mean[a][c] + m->mean[b][c]);
    for (int r = 0; r < n; ++r)
      for (int c = 0; c < n; ++c)
        m->cov[k][r * n + c] =
            0.25 * (m->cov[a][r * n + c] + m->cov[b][r * n + c]) +
            (r == c ? floor + (m->mix_noise.empty() ? 0.0 : 0.5 * m->mix_noise[c]) : 0.0);
  }
}

Model with_mixes(const Model& m, const std::vector<std::array<int, 2>>& pairs, double start) {
  Model out = m;
  if (pairs.empty()) return out;
  const int P = m.pure();
  out.mix.clear();
  out.mean.resize(P);
  out.cov.resize(P);
  out.weight.resize(P);
  out.K = P;
  const int outlier = m.outlier;
  out.outlier = -1;
  for (const auto& p : pairs) {
    const double wa = out.weight[p[0]] * start, wb = out.weight[p[1]] * start;
    out.weight[p[0]] -= wa;
    out.weight[p[1]] -= wb;
    out.mean.push_back(m.mean[p[0]]);
    out.cov.push_back(m.cov[p[0]]);
    out.weight.push_back(wa + wb);
    out.mix.push_back(p);
    ++out.K;
  }
  set_mix_terms(&out, 0.0);
  if (outlier >= 0) {
    out.mean.push_back(m.mean.back());
    out.cov.push_back(m.cov.back());
    out.weight.push_back(m.weight.back());
    out.outlier = outlier;
    ++out.K;
  }
  return out;
}

void fold_mixes(Model* m, std::vector<float>* post, std::vector<uint8_t>* labels) {
  if (m->mix.empty()) return;
  const int K = m->K, P = m->pure(), X = static_cast<int>(m->mix.size()), N = K - X;
  const size_t V = labels->size();
  std::vector<float> out(V * N);
  for (size_t v = 0; v < V; ++v) {
    const float* src = &(*post)[v * K];
    float* dst = &out[v * N];
    for (int k = 0; k < P; ++k) dst[k] = src[k];
    for (int i = 0; i < X; ++i) {
      dst[m->mix[i][0]] += 0.5f * src[P + i];
      dst[m->mix[i][1]] += 0.5f * src[P + i];
    }
    if (N > P) dst[N - 1] = src[K - 1];  // the outlier class
    (*labels)[v] = uint8_t(1 + std::max_element(dst, dst + N) - dst);
  }
  *post = std::move(out);
  for (int i = 0; i < X; ++i) {
    m->weight[m->mix[i][0]] += 0.5 * m->weight[P + i];
    m->weight[m->mix[i][1]] += 0.5 * m->weight[P + i];
  }
  m->mean.erase(m->mean.begin() + P, m->mean.begin() + P + X);
  m->cov.erase(m->cov.begin() + P, m->cov.begin() + P + X);
  m->weight.erase(m->weight.begin() + P, m->weight.begin() + P + X);
  m->K = N;
  m->mix.clear();
}

std::vector<double> noise_variance(const Data& d) {
  const int n = d.n;
  const int64_t B = d.box_voxels();
  std::vector<int32_t> at(B, -1);
  for (int64_t v = 0; v < d.voxels; ++v) at[d.box_index[v]] = int32_t(v);
  const int64_t step[3] = {1, d.box_dims[0], d.box_dims[0] * d.box_dims[1]};
  // Every stride-th voxel: about kNoiseSample pairs per axis fix the median to well under 1 %.
  const int64_t stride = std::max<int64_t>(1, d.voxels / kNoiseSample);
  std::vector<std::vector<float>> diff(n);
  for (auto& e : diff) e.reserve(3 * (d.voxels / stride + 1));
  for (int64_t v = 0; v < d.voxels; v += stride)
    for (int a = 0; a < 3; ++a) {
      const int64_t b = d.box_index[v] + step[a];
      if (b >= B || at[b] < 0) continue;
      for (int c = 0; c < n; ++c)
        diff[c].push_back(std::fabs(d.x[v * n + c] - d.x[int64_t(at[b]) * n + c]));
    }
  std::vector<double> out(n, 0.0);
  for (int c = 0; c < n; ++c) {
    auto& e = diff[c];
    if (e.empty()) continue;
    std::nth_element(e.begin(), e.begin() + e.size() / 2, e.end());
    const double s = e[e.size() / 2] / 0.6745;
    out[c] = 0.5 * s * s;
  }
  return out;
}

Model pure_classes(const Model& m) {
  Model out = m;
  const int P = m.pure();
  out.K = P;
  out.mean.resize(P);
  out.cov.resize(P);
  out.weight.resize(P);
  out.mix.clear();
  out.outlier = -1;
  return out;
}

}  // namespace voxfuse::em
