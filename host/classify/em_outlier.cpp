// The outlier class (common/em_outlier.h): which channel is lesion-sensitive, the class's
// parameters from the tissue classes, the M-step with it (tissue statistics weighted by the
// typicality, which the E-step already folds into their posteriors) and its reference.
#include <algorithm>
#include <cctype>
#include <cmath>

#include "classify/em_internal.hpp"
#include "voxfuse/errors.hpp"

namespace voxfuse::em {

namespace {

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// A tissue model's log density at Mahalanobis distance kappa, averaged with the weights.
double log_lambda(const Model& m, int tissues, Covariance cov, double kappa) {
  double sum = 0, w = 0;
  for (int k = 0; k < tissues; ++k) {
    const Factor f = factor(m.cov[k], m.n, cov);
    sum += m.weight[k] * std::exp(f.log_norm - 0.5 * kappa * kappa);
    w += m.weight[k];
  }
  return std::log(std::max(sum / std::max(w, 1e-300), 1e-300));
}

// The name's words: runs of letters and digits ("T2_FLAIR.nii" -> t2, flair, nii).
std::vector<std::string> words(const std::string& name) {
  std::vector<std::string> out(1);
  for (char c : lower(name)) {
    if (std::isalnum(static_cast<unsigned char>(c)))
      out.back() += c;
    else if (!out.back().empty())
      out.emplace_back();
  }
  return out;
}

}  // namespace

double outlier_distance(int n, double tail) {
  // Q(n/2, x/2), the chi-square upper tail, from the series of the lower incomplete gamma.
  auto upper = [n](double x) {
    const double a = 0.5 * n, h = 0.5 * x;
    if (h <= 0) return 1.0;
    double term = 1.0 / a, sum = term;
    for (int k = 1; k < 500 && term > 1e-17 * sum; ++k) sum += term *= h / (a + k);
    return 1.0 - std::exp(a * std::log(h) - h - std::lgamma(a)) * sum;
  };
  double lo = 0, hi = 400;
  for (int i = 0; i < 100; ++i) {
    const double mid = 0.5 * (lo + hi);
    (upper(mid) > tail ? lo : hi) = mid;
  }
  return std::sqrt(0.5 * (lo + hi));
}

int lesion_channel(const std::vector<std::string>& names) {
  // A word, not a substring: "T1_regtoFLAIR" is a T1 registered to a FLAIR.
  for (const auto& keys :
       {std::vector<std::string>{"flair", "t2f", "t2flair"}, std::vector<std::string>{"t2", "t2w"}})
    for (size_t c = 0; c < names.size(); ++c)
      for (const auto& w : words(names[c]))
        if (std::find(keys.begin(), keys.end(), w) != keys.end()) return static_cast<int>(c);
  return -1;
}

void set_outlier_terms(Model* m, Covariance cov, const OutlierOptions& o) {
  if (m->outlier < 0) return;
  const int T = m->K - 1, L = m->outlier;
  int bright = 0;
  for (int k = 1; k < T; ++k)
    if (m->mean[k][L] > m->mean[bright][L]) bright = k;
  const double sd = std::sqrt(std::max(m->cov[bright][L * m->n + L], 1e-300));
  m->outlier_tau = m->mean[bright][L] + o.margin * sd;
  m->outlier_slope = o.sharpness / sd;
  m->outlier_log_lambda = log_lambda(*m, T, cov, outlier_distance(m->n, o.tail));
}

int atypical_class(const Model& m, int channel, double kappa) {
  if (m.K < 3 || channel < 0) return -1;
  int bright = 0, heavy = 0;
  for (int k = 1; k < m.K; ++k) {
    if (m.mean[k][channel] > m.mean[bright][channel]) bright = k;
    if (m.weight[k] > m.weight[heavy]) heavy = k;
  }
  const double sd = std::sqrt(m.cov[heavy][channel * m.n + channel]);
  return bright != heavy && m.mean[bright][channel] - m.mean[heavy][channel] > kappa * sd ? bright
                                                                                          : -1;
}

Model with_outlier(const Model& tissues, int channel, Covariance cov, const OutlierOptions& o) {
  Model m = tissues;
  const double start = o.start_weight;
  m.K += 1;
  m.outlier = channel;
  // Its Gaussian (mean and covariance) is only reported; start it at the brightest class.
  int bright = 0;
  for (int k = 1; k < m.K - 1; ++k)
    if (m.mean[k][channel] > m.mean[bright][channel]) bright = k;
  m.mean.push_back(m.mean[bright]);
  m.cov.push_back(m.cov[bright]);
  double rest = 0;
  for (double w : m.weight) rest += w;
  for (double& w : m.weight) w *= (1.0 - start) / std::max(rest, 1e-300);
  m.weight.push_back(start);
  set_outlier_terms(&m, cov, o);
  return m;
}

Model outlier_mstep(const Stats& s, const Model& previous, Covariance cov, double floor,
                    const OutlierOptions& o, std::vector<int>* reseeded,
                    std::vector<std::string>* warnings) {
  const int n = s.n, T = s.K - 1;
  Stats t(n, T);
  std::copy(s.r.begin(), s.r.begin() + T, t.r.begin());
  std::copy(s.rx.begin(), s.rx.begin() + T * n, t.rx.begin());
  std::copy(s.rxx.begin(), s.rxx.begin() + T * n * n, t.rxx.begin());
  Model tp = previous;
  tp.K = T;
  tp.outlier = -1;
  tp.mean.resize(T);
  tp.cov.resize(T);
  tp.weight.resize(T);
  Model m = mstep(t, tp, cov, floor, reseeded, warnings);
  double total = 0;
  for (double r : s.r) total += r;
  const double tissue = total - s.r[T];
  for (double& w : m.weight) w *= tissue / std::max(total, 1e-300);
  // The outlier class's Gaussian, for the report: its mean and the diagonal of its spread.
  const double no = std::max(s.r[T], 1e-12);
  std::vector<double> mean(n), c(n * n, 0.0);
  for (int a = 0; a < n; ++a) mean[a] = s.rx[T * n + a] / no;
  for (int a = 0; a < n; ++a)
    c[a * n + a] = std::max(s.rxx[(T * n + a) * n + a] / no - mean[a] * mean[a], 0.0) + floor;
  m.K = T + 1;
  m.outlier = previous.outlier;
  m.mean.push_back(s.r[T] > 0 ? mean : previous.mean.back());
  m.cov.push_back(s.r[T] > 0 ? c : previous.cov.back());
  m.weight.push_back(std::max(s.r[T] / std::max(total, 1e-300), 1e-9));
  set_outlier_terms(&m, cov, o);
  return m;
}

double reference_outlier_log(const float* x, const Model& m, bool with_beta) {
  const int L = m.outlier;
  const double z = m.outlier_slope * (double(x[L]) - m.outlier_tau);
  const double log_sigmoid = std::min(z, 0.0) - std::log1p(std::exp(-std::fabs(z)));
  return m.outlier_log_lambda + log_sigmoid + (with_beta ? std::log(m.weight.back()) : 0.0);
}

}  // namespace voxfuse::em

namespace voxfuse::em {

std::vector<uint16_t> quantise(const std::vector<float>& post, int K, float scale) {
  std::vector<uint16_t> out(post.size());
  std::vector<float> rem(K);
  for (size_t v = 0; v + K <= post.size(); v += K) {
    int total = 0;
    for (int k = 0; k < K; ++k) {
      const float s = std::clamp(post[v + k], 0.0f, 1.0f) * scale;
      out[v + k] = static_cast<uint16_t>(std::floor(s));
      rem[k] = s - float(out[v + k]);
      total += out[v + k];
    }
    for (int missing = int(scale) - total; missing > 0; --missing) {
      const int m = int(std::max_element(rem.begin(), rem.end()) - rem.begin());
      out[v + m] += 1;
      rem[m] = -1.0f;
    }
  }
  return out;
}

}  // namespace voxfuse::em
