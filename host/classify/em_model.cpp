// Model algebra of the mixture on the host, in double: Cholesky factors, the M-step with a
// covariance floor and empty-class handling, and the device layout of a model.
#include <algorithm>
#include <cmath>

#include "classify/em_internal.hpp"
#include "voxfuse/errors.hpp"

namespace voxfuse::em {

Factor factor(const std::vector<double>& cov, int n, Covariance c) {
  std::vector<double> L(n * n, 0.0);
  for (int r = 0; r < n; ++r) {
    if (c == Covariance::Diagonal) {
      L[r * n + r] = std::sqrt(std::max(cov[r * n + r], 1e-300));
      continue;
    }
    for (int k = 0; k <= r; ++k) {
      double s = cov[r * n + k];
      for (int j = 0; j < k; ++j) s -= L[r * n + j] * L[k * n + j];
      // The floor keeps Sigma positive definite; the guard only catches rounding.
      L[r * n + k] = r == k ? std::sqrt(std::max(s, 1e-300)) : s / L[k * n + k];
    }
  }
  // Forward substitution column by column: L^-1 is lower triangular too.
  Factor f;
  f.diagonal = c == Covariance::Diagonal;
  f.inv_l.assign(n * n, 0.0);
  for (int col = 0; col < n; ++col)
    for (int r = col; r < n; ++r) {
      double s = r == col ? 1.0 : 0.0;
      for (int j = col; j < r; ++j) s -= L[r * n + j] * f.inv_l[j * n + col];
      f.inv_l[r * n + col] = s / L[r * n + r];
    }
  f.log_norm = -0.5 * n * std::log(2.0 * M_PI);
  for (int r = 0; r < n; ++r) f.log_norm -= std::log(L[r * n + r]);
  return f;
}

double log_gaussian(const float* x, const std::vector<double>& mean, const Factor& f, int n) {
  double q = 0;
  if (f.diagonal) {
    for (int r = 0; r < n; ++r) {
      const double y = f.inv_l[r * n + r] * (x[r] - mean[r]);
      q += y * y;
    }
    return f.log_norm - 0.5 * q;
  }
  for (int r = 0; r < n; ++r) {
    double y = 0;
    for (int c = 0; c <= r; ++c) y += f.inv_l[r * n + c] * (x[c] - mean[c]);
    q += y * y;
  }
  return f.log_norm - 0.5 * q;
}

namespace {

// A class is empty when it holds fewer voxels than it has free mean parameters plus one.
bool empty_class(double nk, int n) {
  return !(nk >= n + 1.0);
}

// Splits class `big` in two along its channel of largest variance; the halves take its weight.
void split_into(Model& m, int big, int target) {
  const int n = m.n;
  int c = 0;
  for (int j = 1; j < n; ++j)
    if (m.cov[big][j * n + j] > m.cov[big][c * n + c]) c = j;
  const double sd = std::sqrt(m.cov[big][c * n + c]);
  m.mean[target] = m.mean[big];
  m.mean[target][c] += 0.5 * sd;
  m.mean[big][c] -= 0.5 * sd;
  m.cov[target] = m.cov[big];
  m.weight[target] = m.weight[big] = 0.5 * m.weight[big];
}

// Tied: every class takes the pooled within-class covariance sum_k N_k Sigma_k / N (the
// classes' own covariances before their floor), floored once.
// Mixel classes take no part: their covariance follows the pure classes' (set_mix_terms).
void pool_covariances(const Stats& s, Model* m, double floor) {
  const int n = s.n, K = s.K, P = m->pure(), X = static_cast<int>(m->mix.size());
  auto mixel = [&](int k) { return k >= P && k < P + X; };
  std::vector<double> pooled(n * n, 0.0);
  double total = 0;
  for (int k = 0; k < K; ++k) {
    if (empty_class(s.r[k], n) || mixel(k)) continue;
    total += s.r[k];
    for (int r = 0; r < n; ++r)
      for (int c = 0; c < n; ++c)
        pooled[r * n + c] += s.rxx[(k * n + r) * n + c] - s.r[k] * m->mean[k][r] * m->mean[k][c];
  }
  if (!(total > 0)) return;
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c)
      pooled[r * n + c] = pooled[r * n + c] / total + (r == c ? floor : 0.0);
  for (int r = 0; r < n; ++r) pooled[r * n + r] = std::max(pooled[r * n + r], floor);
  for (int k = 0; k < K; ++k)
    if (!empty_class(s.r[k], n) && !mixel(k)) m->cov[k] = pooled;
}

}  // namespace

Model mstep(const Stats& s, const Model& previous, Covariance cov, double floor,
            std::vector<int>* reseeded, std::vector<std::string>* warnings) {
  const int n = s.n, K = s.K;
  double total = 0;
  for (int k = 0; k < K; ++k) total += s.r[k];
  Model m = previous;
  // Mixel classes (em_partial_volume.cpp) keep only their weight, never emptied.
  const int P = m.pure(), X = static_cast<int>(m.mix.size());
  std::vector<int> empty;
  for (int k = 0; k < K; ++k) {
    if (k >= P && k < P + X) {
      m.weight[k] = std::max(s.r[k] / total, 1e-9);
      continue;
    }
    if (empty_class(s.r[k], n)) {
      empty.push_back(k);
      continue;
    }
    const double nk = s.r[k];
    m.weight[k] = nk / total;
    for (int c = 0; c < n; ++c) m.mean[k][c] = s.rx[k * n + c] / nk;
    for (int r = 0; r < n; ++r)
      for (int c = 0; c < n; ++c) {
        double v = s.rxx[(k * n + r) * n + c] / nk - m.mean[k][r] * m.mean[k][c];
        if (cov == Covariance::Diagonal && r != c) v = 0;
        // Floor: a fraction of the channel's variance (1 in normalised units) on the diagonal.
        if (r == c) v = std::max(v, 0.0) + floor;
        m.cov[k][r * n + c] = v;
      }
  }
  if (cov == Covariance::Tied) pool_covariances(s, &m, floor);
  set_mix_terms(&m, floor);
  if (empty.empty()) return m;
  // Re-seed each empty class once by splitting the heaviest class; remove it the second time.
  std::vector<int> remove;
  for (int k : empty) {
    const bool again = reseeded && std::count(reseeded->begin(), reseeded->end(), k) > 0;
    if (again || K - static_cast<int>(remove.size()) <= 1) {
      remove.push_back(k);
      if (warnings)
        warnings->push_back("class " + std::to_string(k + 1) + " emptied twice and was removed");
      continue;
    }
    int big = -1;
    for (int j = 0; j < K; ++j)
      if (std::find(empty.begin(), empty.end(), j) == empty.end() && !(j >= P && j < P + X) &&
          (big < 0 || m.weight[j] > m.weight[big]))
        big = j;
    if (big < 0) {
      remove.push_back(k);
      continue;
    }
    split_into(m, big, k);
    if (reseeded) reseeded->push_back(k);
    if (warnings)
      warnings->push_back("class " + std::to_string(k + 1) +
                          " emptied and was re-seeded by splitting class " +
                          std::to_string(big + 1));
  }
  // The last class is never removed: with too few voxels for any class, the fullest one
  // keeps its previous parameters.
  if (static_cast<int>(remove.size()) == K) {
    auto fullest = std::max_element(remove.begin(), remove.end(),
                                    [&](int a, int b) { return s.r[a] < s.r[b]; });
    remove.erase(fullest);
  }
  // A pure class removed takes the mixel classes with it (their pairs no longer hold).
  if (!remove.empty() && X > 0) {
    for (int i = 0; i < X; ++i) remove.push_back(P + i);
    m.mix.clear();
    if (warnings) warnings->push_back("partial-volume classes dropped with the removed class");
  }
  std::sort(remove.rbegin(), remove.rend());
  for (int k : remove) {
    m.mean.erase(m.mean.begin() + k);
    m.cov.erase(m.cov.begin() + k);
    m.weight.erase(m.weight.begin() + k);
    --m.K;
  }
  set_mix_terms(&m, floor);
  double wsum = 0;
  for (double w : m.weight) wsum += w;
  for (double& w : m.weight) w /= wsum;
  return m;
}

std::vector<EmClass> device_classes(const Model& m, Covariance cov) {
  const int n = m.n;
  std::vector<EmClass> out(m.K);
  for (int k = 0; k < m.K; ++k) {
    EmClass e{};
    const Factor f = factor(m.cov[k], n, cov);
    for (int c = 0; c < n; ++c) e.mean[c] = static_cast<float>(m.mean[k][c]);
    for (int r = 0, t = 0; r < n; ++r)
      for (int c = 0; c <= r; ++c, ++t) e.chol_inv[t] = static_cast<float>(f.inv_l[r * n + c]);
    e.log_norm = static_cast<float>(f.log_norm);
    e.beta = static_cast<float>(m.weight[k]);
    e.log_beta = static_cast<float>(std::log(std::max(m.weight[k], 1e-300)));
    out[k] = e;
  }
  if (m.outlier >= 0) {  // the outlier class's terms (common/em_outlier.h)
    EmClass& o = out.back();
    o.mean[m.outlier] = static_cast<float>(m.outlier_tau);
    o.chol_inv[VF_OUTLIER_DIAG(m.outlier)] = static_cast<float>(m.outlier_slope);
    o.log_norm = static_cast<float>(m.outlier_log_lambda);
  }
  return out;
}

}  // namespace voxfuse::em
