// The channel-subset ensemble (a random-subspace ensemble, Ho 1998, over every subset rather
// than random ones): the probabilities of the whole study averaged with those of each proper
// subset of its channels that holds the best-separating channel (the one whose start
// separates the classes best, so that every subset can tell all K classes apart) and, with an
// outlier class, its channel.
// - Marginal (em::marginal_ensemble, called by em::fit on its final model): each subset's
//   posteriors from the model's marginal on its channels, by the E-step kernel on the fit's
//   corrected channels with the left-out channels' rows of L^-1 zero.
// - Refit (classify() here): each subset fitted as a study of its own (em::fit), with its own
//   bias field and mixel classes, from the whole study's class means on its channels; with an
//   outlier class each keeps one of its own. Each subset's classes are matched to the whole
//   study's by the overlap of their labels (the outlier class to the outlier class).
// The labels are the average's argmax. The model, starts and trace in the report stay the
// whole study's fit.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>

#include "classify/em_internal.hpp"
#include "core/parallel.hpp"
#include "voxfuse/classify.hpp"
#include "voxfuse/errors.hpp"

namespace voxfuse {
namespace {

using Clock = std::chrono::steady_clock;

// The class of `whole` each class of `member` becomes: the outlier class the outlier class
// (the last of both), the others paired greedily by the most voxels labelled both, each class
// of either once.
std::vector<int> match_classes(const Classification& whole, const Classification& member) {
  const int K = whole.classes;
  std::vector<int64_t> both(size_t(K) * K, 0);
  const auto& a = member.labels.bytes;
  const auto& b = whole.labels.bytes;
  for (size_t i = 0; i < b.size(); ++i)
    if (a[i] != 0 && b[i] != 0) ++both[size_t(a[i] - 1) * K + (b[i] - 1)];
  std::vector<int> to(K, -1);
  std::vector<bool> taken(K, false);
  const bool outlier = whole.outlier.kept;
  if (outlier) to[K - 1] = K - 1, taken[K - 1] = true;
  for (int step = outlier ? 1 : 0; step < K; ++step) {
    int64_t most = -1;
    int ka = 0, kb = 0;
    for (int i = 0; i < K; ++i)
      for (int j = 0; j < K; ++j)
        if (to[i] < 0 && !taken[j] && both[size_t(i) * K + j] > most)
          most = both[size_t(i) * K + j], ka = i, kb = j;
    to[ka] = kb;
    taken[kb] = true;
  }
  return to;
}

// The study of channels `keep` of `study` (its grid and mask).
Study subset(const Study& study, const std::vector<int>& keep) {
  Study s;
  s.grid = study.grid;
  s.mask = study.mask;
  for (int c : keep) {
    s.channels.push_back(study.channels[c]);
    if (size_t(c) < study.names.size()) s.names.push_back(study.names[c]);
  }
  return s;
}

// The labels (argmax, 1-based, inside the mask) and, for u8 / u16 storage, the quantised maps
// of c's probabilities.
void relabel(Classification* c) {
  const int K = c->classes;
  const int64_t G = c->grid.voxels();
  auto& labels = c->labels.bytes;
  parallel_slabs(G, [&](int64_t i0, int64_t i1) {
    for (int64_t i = i0; i < i1; ++i) {
      if (labels[i] == 0) continue;
      int best = 0;
      for (int k = 1; k < K; ++k)
        if (c->probabilities[k * G + i] > c->probabilities[best * G + i]) best = k;
      labels[i] = static_cast<uint8_t>(best + 1);
    }
  });
  if (c->options.storage == ProbabilityType::F32) return;
  std::vector<int64_t> inside;
  for (int64_t i = 0; i < G; ++i)
    if (labels[i] != 0) inside.push_back(i);
  std::vector<float> post(inside.size() * K);
  for (size_t v = 0; v < inside.size(); ++v)
    for (int k = 0; k < K; ++k) post[v * K + k] = c->probabilities[k * G + inside[v]];
  const float scale = c->options.storage == ProbabilityType::U8 ? 255.0f : 65535.0f;
  const std::vector<uint16_t> q = em::quantise(post, K, scale);
  c->quantised.assign(size_t(G) * K, 0);
  for (size_t v = 0; v < inside.size(); ++v)
    for (int k = 0; k < K; ++k) c->quantised[k * G + inside[v]] = q[v * K + k];
}

}  // namespace

namespace em {

// The best-separating channel: the chosen one-channel start's, else the one-channel start
// with the least posterior entropy; -1 when no start was a one-channel start.
int best_channel(const Classification& c) {
  if (c.init_channel >= 0) return c.init_channel;
  int best = -1;
  double least = std::numeric_limits<double>::infinity();
  for (const auto& s : c.starts)
    if (s.channel >= 0 && s.entropy < least) least = s.entropy, best = s.channel;
  return best;
}

std::string ensemble_refused(int n, int best) {
  return n > kEnsembleMostChannels
             ? "at most " + std::to_string(kEnsembleMostChannels) + " channels"
         : best < 0 ? "no one-channel start names the best-separating channel"
                    : "";
}

Model marginal_model(const Model& m, const std::vector<int>& keep, Covariance cov,
                     const ClassifyOptions& o) {
  Model r = m;
  const int n = m.n, s = static_cast<int>(keep.size());
  r.n = s;
  for (int k = 0; k < m.K; ++k) {
    std::vector<double> mean(s), c(size_t(s) * s);
    for (int a = 0; a < s; ++a) {
      mean[a] = m.mean[k][keep[a]];
      for (int b = 0; b < s; ++b) c[size_t(a) * s + b] = m.cov[k][size_t(keep[a]) * n + keep[b]];
    }
    r.mean[k] = std::move(mean);
    r.cov[k] = std::move(c);
  }
  if (!m.mix_noise.empty()) {
    r.mix_noise.clear();
    for (int c : keep) r.mix_noise.push_back(m.mix_noise[c]);
  }
  if (!m.mix.empty()) set_mix_terms(&r, o.covariance_floor);
  if (m.outlier >= 0) {
    const auto at = std::find(keep.begin(), keep.end(), m.outlier);
    if (at == keep.end()) throw Error("classify: internal: a subset without the outlier channel");
    r.outlier = static_cast<int>(at - keep.begin());
    set_outlier_terms(&r, cov, o.outliers);
  }
  return r;
}

std::vector<EmClass> embed_classes(const std::vector<EmClass>& sub, const std::vector<int>& keep) {
  const int s = static_cast<int>(keep.size());
  auto packed = [](int r, int c) { return r * (r + 1) / 2 + c; };  // r >= c
  std::vector<EmClass> out(sub.size());
  for (size_t k = 0; k < sub.size(); ++k) {
    EmClass e{};
    for (int a = 0; a < s; ++a) {
      e.mean[keep[a]] = sub[k].mean[a];
      for (int b = 0; b <= a; ++b)
        e.chol_inv[packed(keep[a], keep[b])] = sub[k].chol_inv[packed(a, b)];
    }
    e.log_norm = sub[k].log_norm;
    e.log_beta = sub[k].log_beta;
    e.beta = sub[k].beta;
    out[k] = e;
  }
  return out;
}

void marginal_ensemble(DeviceEm* em_device, const Data& d, const Model& m, const ClassifyOptions& o,
                       int best, std::vector<float>* post, std::vector<uint8_t>* labels,
                       Classification* out) {
  const int n = d.n, K = m.K;
  const auto t0 = Clock::now();
  const int lesion = m.outlier;
  // With an outlier class the members' tissue shares (each tissue's posterior over the
  // voxel's typicality) are averaged, and the fit's outlier posterior kept: which voxels are
  // atypical is the whole study's call, from every channel.
  const int T = lesion >= 0 ? K - 1 : K;
  std::vector<float> sum(post->size(), 0.0f);
  auto add = [&](const std::vector<float>& p) {
    parallel_slabs(d.voxels, [&](int64_t v0, int64_t v1) {
      for (int64_t v = v0; v < v1; ++v) {
        const float* a = &p[v * K];
        float* s = &sum[v * K];
        const float typical = lesion >= 0 ? 1.0f - a[K - 1] : 1.0f;
        if (typical > 1e-6f) {
          for (int k = 0; k < T; ++k) s[k] += a[k] / typical;
        } else {
          for (int k = 0; k < T; ++k) s[k] += 1.0f / float(T);
        }
      }
    });
  };
  add(*post);
  int fits = 1;
  for (unsigned bits = 0; bits < (1u << n) - 1; ++bits) {
    if (!(bits & (1u << best)) || (lesion >= 0 && !(bits & (1u << lesion)))) continue;
    const auto t1 = Clock::now();
    Classification::EnsembleMember e;
    for (int ch = 0; ch < n; ++ch)
      if (bits & (1u << ch)) e.channels.push_back(ch);
    const Model ms = marginal_model(m, e.channels, o.covariance, o);
    const std::vector<EmClass> cls = embed_classes(device_classes(ms, o.covariance), e.channels);
    double last = em_device->estep(cls, false);
    for (e.iterations = 1; e.iterations < kMarginalIterations; ++e.iterations) {
      const double ll = em_device->estep(cls, true);
      if (std::abs(ll - last) < 1e-5 * std::abs(ll)) break;
      last = ll;
    }
    std::vector<float> p;
    em_device->posteriors(&p);
    add(p);
    ++fits;
    e.used = true;
    e.seconds = std::chrono::duration<double>(Clock::now() - t1).count();
    out->ensemble.push_back(e);
  }
  const float inv = 1.0f / float(fits);
  parallel_slabs(d.voxels, [&](int64_t v0, int64_t v1) {
    for (int64_t v = v0; v < v1; ++v) {
      float* s = &sum[v * K];
      const float typical = lesion >= 0 ? 1.0f - (*post)[v * K + K - 1] : 1.0f;
      if (lesion >= 0) s[K - 1] = (*post)[v * K + K - 1];
      int b = 0;
      for (int k = 0; k < K; ++k) {
        if (k < T) s[k] *= inv * typical;
        if (s[k] > s[b]) b = k;
      }
      (*labels)[v] = uint8_t(b + 1);
    }
  });
  *post = std::move(sum);
  out->seconds["ensemble"] = std::chrono::duration<double>(Clock::now() - t0).count();
}

}  // namespace em

Classification classify(Device& device, const Study& study, const ClassifyOptions& options) {
  Classification c = em::fit(device, study, options);
  const int n = c.channels;
  if (options.ensemble != EnsembleMode::Refit || n < 2) return c;
  const auto t0 = Clock::now();
  const int best = em::best_channel(c);
  // With an outlier class every subset holds its channel too, and keeps an outlier class.
  const int lesion = c.outlier.kept ? c.outlier.channel : -1;
  const std::string why = c.outlier.merged_class
                              ? "not with a tissue class joined to the outlier class"
                              : em::ensemble_refused(n, best);
  if (!why.empty()) {
    c.warnings.push_back("ensemble: " + why + "; the one fit is kept");
    return c;
  }
  ClassifyOptions sub = options;
  sub.ensemble = EnsembleMode::Off;
  sub.classes = c.classes;
  sub.covariance = c.options.covariance;
  sub.covariance_auto = false;
  sub.outliers.mode = lesion >= 0 ? OutlierMode::On : OutlierMode::Off;
  sub.corrected_channels = false;
  sub.init_channel = -1;
  sub.on_iteration = nullptr;
  // Each subset starts from the whole study's classes (their means on its channels): one start
  // instead of a race, 20 % less time on SRI24 for the same maps within 0.0001 Dice.
  sub.init_means.clear();
  for (int k = 0; k < (lesion >= 0 ? c.classes - 1 : c.classes); ++k)
    sub.init_means.push_back(c.model[k].mean);
  const int64_t G = c.grid.voxels();
  const int K = c.classes;
  std::vector<float> sum = c.probabilities;
  int fits = 1;
  // Subsets by bit mask over the channels; each holds `best`, the whole study is not one.
  for (unsigned bits = 0; bits < (1u << n) - 1; ++bits) {
    if (!(bits & (1u << best)) || (lesion >= 0 && !(bits & (1u << lesion)))) continue;
    Classification::EnsembleMember m;
    for (int ch = 0; ch < n; ++ch)
      if (bits & (1u << ch)) m.channels.push_back(ch);
    ClassifyOptions o = sub;
    if (lesion >= 0)
      o.outliers.channel =
          int(std::find(m.channels.begin(), m.channels.end(), lesion) - m.channels.begin());
    for (auto& row : o.init_means) {
      std::vector<double> kept;
      for (int ch : m.channels) kept.push_back(row[ch]);
      row = kept;
    }
    try {
      const Classification r = em::fit(device, subset(study, m.channels), o);
      m.iterations = r.iterations;
      m.seconds = r.seconds.at("total");
      if (r.classes != K) {
        m.skipped = "fitted " + std::to_string(r.classes) + " classes of " + std::to_string(K);
      } else if (lesion >= 0 && !r.outlier.kept) {
        m.skipped = "kept no outlier class";
      } else {
        const std::vector<int> to = match_classes(c, r);
        for (int k = 0; k < K; ++k) {
          float* into = sum.data() + to[k] * G;
          const float* from = r.probabilities.data() + k * G;
          parallel_slabs(G, [&](int64_t i0, int64_t i1) {
            for (int64_t i = i0; i < i1; ++i) into[i] += from[i];
          });
        }
        m.used = true;
        ++fits;
      }
    } catch (const Error& e) {
      m.skipped = e.what();
    }
    if (!m.used) {
      std::string names;
      for (int ch : m.channels) names += (names.empty() ? "" : ", ") + std::to_string(ch + 1);
      c.warnings.push_back("ensemble: the subset of channels {" + names +
                           "} left out: " + m.skipped);
    }
    c.ensemble.push_back(m);
  }
  const float inv = 1.0f / float(fits);
  parallel_slabs(int64_t(sum.size()), [&](int64_t i0, int64_t i1) {
    for (int64_t i = i0; i < i1; ++i) sum[i] *= inv;
  });
  c.probabilities = std::move(sum);
  relabel(&c);
  if (lesion >= 0)
    c.outlier.voxels = std::count(c.labels.bytes.begin(), c.labels.bytes.end(), uint8_t(K));
  const double seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  c.seconds["ensemble"] = seconds;
  c.seconds["total"] += seconds;
  return c;
}

}  // namespace voxfuse
