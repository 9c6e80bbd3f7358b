// Starting models for EM, on a subsample: the user's means, a one-channel mixture lifted to
// every channel, or seeded k-means++ restarts of which the best likelihood wins, each refined
// by a short plain EM (double, host). Also the BIC and ICL used by --classes auto.
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "classify/em_internal.hpp"
#include "core/parallel.hpp"
#include "voxfuse/errors.hpp"

namespace voxfuse::em {
namespace {

double dist2(const float* x, const std::vector<double>& c, int n) {
  double s = 0;
  for (int j = 0; j < n; ++j) s += (x[j] - c[j]) * (x[j] - c[j]);
  return s;
}

int nearest(const float* x, const std::vector<std::vector<double>>& centres, int n) {
  int best = 0;
  double best_d = dist2(x, centres[0], n);
  for (size_t k = 1; k < centres.size(); ++k) {
    const double d = dist2(x, centres[k], n);
    if (d < best_d) best_d = d, best = static_cast<int>(k);
  }
  return best;
}

// Weights, means and covariances of a hard assignment to the nearest centre.
Model model_from_centres(const Data& s, std::vector<std::vector<double>> centres, double floor) {
  const int n = s.n, K = static_cast<int>(centres.size());
  Stats st(n, K);
  for (int64_t v = 0; v < s.voxels; ++v) {
    const float* x = &s.x[v * n];
    const int k = nearest(x, centres, n);
    st.r[k] += 1;
    for (int a = 0; a < n; ++a) {
      st.rx[k * n + a] += x[a];
      for (int c = 0; c < n; ++c) st.rxx[(k * n + a) * n + c] += x[a] * x[c];
    }
  }
  Model m;
  m.n = n;
  m.K = K;
  m.mean = centres;
  m.cov.assign(K, std::vector<double>(n * n, 0.0));
  m.weight.assign(K, 1.0 / K);
  for (int k = 0; k < K; ++k) {
    for (int a = 0; a < n; ++a) m.cov[k][a * n + a] = 0.1;  // used only if the cell is empty
    if (st.r[k] < n + 1) continue;
    m.weight[k] = st.r[k] / s.voxels;
    for (int a = 0; a < n; ++a) m.mean[k][a] = st.rx[k * n + a] / st.r[k];
    for (int a = 0; a < n; ++a)
      for (int c = 0; c < n; ++c)
        m.cov[k][a * n + c] = st.rxx[(k * n + a) * n + c] / st.r[k] - m.mean[k][a] * m.mean[k][c] +
                              (a == c ? floor : 0.0);
  }
  double w = 0;
  for (double x : m.weight) w += x;
  for (double& x : m.weight) x /= w;
  return m;
}

// k-means++ seeding (D^2 sampling) followed by Lloyd iterations.
std::vector<std::vector<double>> kmeans(const Data& s, int K, std::mt19937_64& rng, int* distinct) {
  const int n = s.n;
  std::vector<std::vector<double>> c;
  auto point = [&](int64_t v) { return std::vector<double>(&s.x[v * n], &s.x[v * n] + n); };
  c.push_back(point(static_cast<int64_t>(rng() % static_cast<uint64_t>(s.voxels))));
  std::vector<double> d2(s.voxels);
  *distinct = 1;
  for (int k = 1; k < K; ++k) {
    double total = 0;
    for (int64_t v = 0; v < s.voxels; ++v) {
      d2[v] = std::numeric_limits<double>::infinity();
      for (const auto& cc : c) d2[v] = std::min(d2[v], dist2(&s.x[v * n], cc, n));
      total += d2[v];
    }
    if (!(total > 0)) {  // every voxel sits on a centre: fewer distinct values than classes
      c.push_back(c.back());
      continue;
    }
    double pick = std::uniform_real_distribution<double>(0, total)(rng);
    int64_t v = 0;
    for (; v < s.voxels - 1 && pick > d2[v]; ++v) pick -= d2[v];
    c.push_back(point(v));
    ++*distinct;
  }
  for (int it = 0; it < 50; ++it) {
    std::vector<std::vector<double>> sum(K, std::vector<double>(n, 0.0));
    std::vector<double> cnt(K, 0.0);
    for (int64_t v = 0; v < s.voxels; ++v) {
      const int k = nearest(&s.x[v * n], c, n);
      cnt[k] += 1;
      for (int a = 0; a < n; ++a) sum[k][a] += s.x[v * n + a];
    }
    double moved = 0;
    for (int k = 0; k < K; ++k) {
      if (cnt[k] == 0) continue;
      for (int a = 0; a < n; ++a) {
        const double m = sum[k][a] / cnt[k];
        moved = std::max(moved, std::fabs(m - c[k][a]));
        c[k][a] = m;
      }
    }
    if (moved < 1e-4) break;
  }
  return c;
}

// One channel's values as a histogram: bin centres x, counts w (bins of `width`).
struct Histogram {
  std::vector<double> x, w;
  double width = 1;
};

Histogram histogram(const std::vector<float>& v, int bins) {
  const auto [lo, hi] = std::minmax_element(v.begin(), v.end());
  Histogram h;
  h.width = std::max((double(*hi) - *lo) / bins, 1e-12);
  h.x.resize(bins);
  h.w.assign(bins, 0.0);
  for (int b = 0; b < bins; ++b) h.x[b] = *lo + (b + 0.5) * h.width;
  for (float x : v) h.w[std::min(bins - 1, int((x - *lo) / h.width))] += 1;
  return h;
}

// A 1D mixture fitted by EM on a histogram (each bin's count weighs its centre; the bins'
// own spread, width^2 / 12, is added to every variance). Returns the log-likelihood, or -inf
// when a class empties.
double fit_histogram(const Histogram& h, Model* m, double floor, int iterations) {
  const int K = m->K, B = static_cast<int>(h.x.size());
  std::vector<double> r(static_cast<size_t>(B) * K);
  double prev = -std::numeric_limits<double>::infinity(), ll = prev;
  for (int it = 0; it < iterations; ++it) {
    ll = 0;
    for (int b = 0; b < B; ++b) {
      if (h.w[b] == 0) continue;
      double mx = -std::numeric_limits<double>::infinity();
      for (int k = 0; k < K; ++k) {
        const double v = m->cov[k][0], d = h.x[b] - m->mean[k][0];
        r[b * K + k] = std::log(m->weight[k]) - 0.5 * std::log(2 * M_PI * v) - 0.5 * d * d / v;
        mx = std::max(mx, r[b * K + k]);
      }
      double sum = 0;
      for (int k = 0; k < K; ++k) sum += r[b * K + k] = std::exp(r[b * K + k] - mx);
      for (int k = 0; k < K; ++k) r[b * K + k] /= sum;
      ll += h.w[b] * (mx + std::log(sum));
    }
    if (std::fabs(ll - prev) <= 1e-7 * std::fabs(ll)) break;
    prev = ll;
    double total = 0;
    for (double w : h.w) total += w;
    for (int k = 0; k < K; ++k) {
      double n = 0, sx = 0, sxx = 0;
      for (int b = 0; b < B; ++b) {
        const double q = h.w[b] * r[b * K + k];
        n += q, sx += q * h.x[b], sxx += q * h.x[b] * h.x[b];
      }
      if (!(n >= 2)) return -std::numeric_limits<double>::infinity();
      m->weight[k] = n / total;
      m->mean[k][0] = sx / n;
      m->cov[k][0] =
          std::max(sxx / n - m->mean[k][0] * m->mean[k][0], 0.0) + h.width * h.width / 12 + floor;
    }
  }
  return ll;
}

// k-means++ on a histogram (D^2 sampling weighted by the counts, then Lloyd iterations): a
// 1D model with the clusters' weights, means and variances.
Model kmeans_histogram(const Histogram& h, int K, std::mt19937_64& rng, double floor) {
  const int B = static_cast<int>(h.x.size());
  std::vector<double> c, d2(B);
  auto pick = [&](const std::vector<double>& p) {
    double total = 0;
    for (double q : p) total += q;
    double u = std::uniform_real_distribution<double>(0, total)(rng);
    int b = 0;
    for (; b < B - 1 && u > p[b]; ++b) u -= p[b];
    return h.x[b];
  };
  c.push_back(pick(h.w));
  for (int k = 1; k < K; ++k) {
    for (int b = 0; b < B; ++b) {
      double m = std::numeric_limits<double>::infinity();
      for (double cc : c) m = std::min(m, (h.x[b] - cc) * (h.x[b] - cc));
      d2[b] = h.w[b] * m;
    }
    c.push_back(pick(d2));
  }
  std::vector<int> lab(B, 0);
  for (int it = 0; it < 50; ++it) {
    for (int b = 0; b < B; ++b)
      for (int k = 1; k < K; ++k)
        if (std::fabs(h.x[b] - c[k]) < std::fabs(h.x[b] - c[lab[b]])) lab[b] = k;
    std::vector<double> n(K, 0), s(K, 0);
    for (int b = 0; b < B; ++b) n[lab[b]] += h.w[b], s[lab[b]] += h.w[b] * h.x[b];
    for (int k = 0; k < K; ++k)
      if (n[k] > 0) c[k] = s[k] / n[k];
  }
  Model m;
  m.n = 1;
  m.K = K;
  std::vector<double> n(K, 0), s(K, 0), ss(K, 0);
  for (int b = 0; b < B; ++b)
    n[lab[b]] += h.w[b], s[lab[b]] += h.w[b] * h.x[b], ss[lab[b]] += h.w[b] * h.x[b] * h.x[b];
  double total = 0;
  for (double q : n) total += q;
  for (int k = 0; k < K; ++k) {
    const double mean = n[k] > 0 ? s[k] / n[k] : c[k];
    const double var = n[k] > 1 ? ss[k] / n[k] - mean * mean : 0.0;
    m.mean.push_back({mean});
    m.cov.push_back({std::max(var, 0.0) + h.width * h.width / 12 + floor});
    m.weight.push_back(std::max(n[k], 1.0) / std::max(total, 1.0));
  }
  return m;
}

// A start from one channel alone: the likeliest 1D mixture of channel c (from quantile means
// and from k-means++ starts, `restarts` of them, drawn from rng; fitted on the channel's
// histogram), whose posteriors then give the n-dimensional means, covariances and weights.
// *entropy: the 1D posteriors' mean entropy per voxel over log K (0: every voxel certain,
// 1: no separation at all).
Model one_channel_start(const Data& s, int K, const ClassifyOptions& o, int c, int restarts,
                        std::mt19937_64& rng, double* entropy) {
  std::vector<float> values(s.voxels);
  for (int64_t v = 0; v < s.voxels; ++v) values[v] = s.x[v * s.n + c];
  const Histogram h = histogram(values, 1024);
  std::vector<float> sorted = values;
  std::sort(sorted.begin(), sorted.end());
  Model m1;
  m1.n = 1;
  m1.K = K;
  for (int k = 0; k < K; ++k) {
    m1.mean.push_back({sorted[static_cast<size_t>((k + 0.5) / K * (s.voxels - 1))]});
    m1.cov.push_back({1.0 / (K * K) + o.covariance_floor});
    m1.weight.push_back(1.0 / K);
  }
  std::vector<Model> starts{m1};
  for (int r = 0; r < restarts; ++r)
    starts.push_back(kmeans_histogram(h, K, rng, o.covariance_floor));
  double best_ll = -std::numeric_limits<double>::infinity();
  for (Model& m : starts) {
    const double ll = fit_histogram(h, &m, o.covariance_floor, 200);
    if (ll > best_ll) best_ll = ll, m1 = m;
  }
  // Posteriors of the whole subsample's channel c.
  Data all;
  all.n = 1;
  all.voxels = s.voxels;
  all.x = std::move(values);
  std::vector<double> post(s.voxels * static_cast<int64_t>(m1.K));
  NeighbourhoodOptions none;
  none.weighting = Weighting::None;
  reference_estep(all, m1, Covariance::Diagonal, none, false, {}, &post);
  if (entropy) {
    double h = 0;
    for (double r : post)
      if (r > 0) h -= r * std::log(r);
    *entropy = m1.K > 1 ? h / (s.voxels * std::log(double(m1.K))) : 0.0;
  }
  Model start;
  start.n = s.n;
  start.K = m1.K;
  start.mean.assign(m1.K, std::vector<double>(s.n, 0.0));
  start.cov.assign(m1.K, std::vector<double>(s.n * s.n, 0.0));
  start.weight.assign(m1.K, 1.0 / m1.K);
  return mstep(reference_stats(s, m1.K, post), start, o.covariance, o.covariance_floor, nullptr,
               nullptr);
}

}  // namespace

std::vector<uint8_t> kmeans_labels(const Data& d, int K, uint64_t seed) {
  std::mt19937_64 rng(seed);
  int distinct = 0;
  auto c = kmeans(d, K, rng, &distinct);
  std::vector<int> order(K);
  for (int k = 0; k < K; ++k) order[k] = k;
  std::sort(order.begin(), order.end(), [&](int a, int b) { return c[a][0] < c[b][0]; });
  std::vector<uint8_t> rank(K);
  for (int r = 0; r < K; ++r) rank[order[r]] = static_cast<uint8_t>(r + 1);
  std::vector<uint8_t> labels(d.voxels);
  for (int64_t v = 0; v < d.voxels; ++v) labels[v] = rank[nearest(&d.x[v * d.n], c, d.n)];
  return labels;
}

namespace {

// The user's means, normalised like the data; covariances from a nearest-mean split.
Model means_start(const Data& s, const ClassifyOptions& o, const Data& d) {
  std::vector<std::vector<double>> c;
  for (const auto& m : o.init_means) {
    std::vector<double> z(d.n);
    for (int a = 0; a < d.n; ++a) z[a] = (m[a] - d.centre[a]) / d.scale[a];
    c.push_back(z);
  }
  return model_from_centres(s, c, o.covariance_floor);
}

// The k-means objective: the sum of squared distances to the nearest centre.
double inertia(const Data& s, const std::vector<std::vector<double>>& c) {
  double sum = 0;
  for (int64_t v = 0; v < s.voxels; ++v)
    sum += dist2(&s.x[v * s.n], c[nearest(&s.x[v * s.n], c, s.n)], s.n);
  return sum;
}

// k-means++ restarts (seeded one after the other from one generator: cheap, and the same
// starts for a seed as ever) and (K > 1, with_quantile) the first-channel quantile start, each
// refined by a short plain EM side by side on the host's cores; the best log-likelihood wins
// (the first of equals, as in order). In the race of every start (Init::Best, where the full
// EM follows), only the restart of least inertia is refined.
Model kmeans_start(const Data& s, int K, const ClassifyOptions& o, bool with_quantile,
                   std::vector<std::string>* warnings) {
  const int drawn = std::max(1, o.init_restarts);
  std::mt19937_64 rng(o.seed);
  std::vector<std::vector<std::vector<double>>> centres(drawn);
  std::vector<int> distinct(drawn, K);
  for (int r = 0; r < drawn; ++r) centres[r] = kmeans(s, K, rng, &distinct[r]);
  int most_distinct = *std::max_element(distinct.begin(), distinct.end());
  if (o.init == Init::Best && drawn > 1) {
    std::vector<double> e(drawn);
    parallel_for(drawn, [&](int r) { e[r] = inertia(s, centres[r]); });
    const int least = int(std::min_element(e.begin(), e.end()) - e.begin());
    centres = {centres[least]};
    distinct = {distinct[least]};
  }
  const int restarts = static_cast<int>(centres.size());
  const int candidates = restarts + (K > 1 && with_quantile ? 1 : 0);
  std::vector<Model> fitted(candidates);
  std::vector<double> ll(candidates, -std::numeric_limits<double>::infinity());
  std::mt19937_64 unused(o.seed);  // the quantile start draws nothing
  parallel_for(candidates, [&](int c) {
    const Model m = c < restarts ? model_from_centres(s, centres[c], o.covariance_floor)
                                 : one_channel_start(s, K, o, 0, 0, unused, nullptr);
    fitted[c] = reference_fit(s, m, o.covariance, o.covariance_floor, 30, 1e-5, &ll[c]);
  });
  Model best;
  double best_ll = -std::numeric_limits<double>::infinity();
  for (int c = 0; c < candidates; ++c)
    if (fitted[c].K == K && ll[c] > best_ll) best_ll = ll[c], best = fitted[c];
  if (best.K == 0) best = fitted[0];  // keep something even if every start lost a class
  if (most_distinct < K && warnings)
    warnings->push_back("the data hold only " + std::to_string(most_distinct) +
                        " distinct starting points for " + std::to_string(K) + " classes");
  return best;
}

// One start per channel (or the given one), in order of decreasing entropy (the channel that
// separates best last). No n-channel refinement on the host: the full EM follows.
std::vector<Start> channel_starts(const Data& s, int K, const ClassifyOptions& o) {
  std::vector<Start> out;
  for (int c = 0; c < s.n; ++c)
    if (o.init_channel < 0 || c == o.init_channel) {
      Start st;
      st.name = "channel " + std::to_string(c + 1);
      st.channel = c;
      out.push_back(std::move(st));
    }
  // Side by side: each channel draws from its own generator, seeded alike.
  parallel_for(static_cast<int>(out.size()), [&](int i) {
    std::mt19937_64 rng(o.seed);
    out[i].model =
        one_channel_start(s, K, o, out[i].channel, o.init_restarts, rng, &out[i].entropy);
  });
  std::stable_sort(out.begin(), out.end(),
                   [](const Start& a, const Start& b) { return a.entropy > b.entropy; });
  return out;
}

}  // namespace

std::vector<Start> starts(const Data& d, int K, const ClassifyOptions& o,
                          std::vector<std::string>* warnings) {
  if (o.init_channel >= d.n)
    throw Error("classify: --init-channel " + std::to_string(o.init_channel + 1) + " of " +
                std::to_string(d.n) + " channels");
  const Data s = subsample(d, o.init_subsample, o.seed);
  if (!o.init_means.empty()) return {Start{means_start(s, o, d), "given means"}};
  // The likeliest plain mixture need not be the tissues: on a noisy multichannel brain it
  // spends a class on the mask's dark edge voxels (partial volume with the outside), and the
  // k-means++ starts run into that, where a start from one channel keeps the tissues apart.
  // But one channel can mislead as well (PD under a strong bias field), so by default every
  // start is taken through the full neighbourhood-weighted EM and its objective decides.
  std::vector<Start> out;
  if (o.init == Init::KMeans || K == 1 || (o.init == Init::Best && o.init_channel < 0))
    // Beside the one-channel starts, the first channel's quantile start adds nothing.
    out.push_back(Start{kmeans_start(s, K, o, o.init != Init::Best, warnings), "k-means++"});
  if (K > 1 && o.init != Init::KMeans) {
    std::vector<Start> ch = channel_starts(s, K, o);
    if (o.init == Init::Channel) ch.erase(ch.begin(), ch.end() - 1);  // the best entropy only
    for (auto& c : ch) out.push_back(std::move(c));
  }
  return out;
}

Model initialise(const Data& d, int K, const ClassifyOptions& o,
                 std::vector<std::string>* warnings) {
  // One start, without the full EM: the best-entropy channel's (or the k-means++ start).
  ClassifyOptions one = o;
  if (one.init == Init::Best) one.init = Init::Channel;
  std::vector<Start> st = starts(d, K, one, warnings);
  for (auto it = st.rbegin(); it != st.rend(); ++it)
    if (it->model.K == K) return it->model;
  return st.back().model;
}

Criteria subsample_criteria(const Data& d, int K, const ClassifyOptions& o) {
  ClassifyOptions oo = o;
  oo.init_restarts = std::min(o.init_restarts, 2);
  const Data s = subsample(d, o.init_subsample, o.seed);
  Model m = initialise(s, K, oo, nullptr);
  double ll = 0;
  m = reference_fit(s, m, o.covariance, o.covariance_floor, 60, 1e-6, &ll);
  const int n = d.n;
  const double full = n * (n + 1) / 2.0;
  const double per_class = n + 1 +
                           (o.covariance == Covariance::Full       ? full
                            : o.covariance == Covariance::Diagonal ? n
                                                                   : 0.0);
  const double params = m.K * per_class - 1 + (o.covariance == Covariance::Tied ? full : 0.0);
  Criteria c;
  c.bic = -2.0 * ll + params * std::log(static_cast<double>(s.voxels));
  // ICL adds twice the posteriors' entropy: a class that only reshapes a non-Gaussian tissue
  // overlaps its neighbour, and its voxels' uncertain posteriors cost what its likelihood
  // gains (Biernacki, Celeux & Govaert 2000).
  std::vector<double> post(s.voxels * static_cast<int64_t>(m.K));
  NeighbourhoodOptions none;
  none.weighting = Weighting::None;
  reference_estep(s, m, o.covariance, none, false, {}, &post);
  double entropy = 0;
  for (double r : post)
    if (r > 0) entropy -= r * std::log(r);
  c.icl = c.bic + 2.0 * entropy;
  return c;
}

}  // namespace voxfuse::em
