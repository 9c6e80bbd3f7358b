// em::fit(): the neighbourhood-weighted Gaussian mixture fitted by EM (what classify() runs once,
// or once per channel subset: em_ensemble.cpp). The top of the algorithm reads like its math:
// initialise, then repeat { E-step with neighbourhood weights, convergence test, M-step } and
// order the classes; kernels do the per-voxel work.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>

#include "classify/em_internal.hpp"
#include "core/limits.hpp"
#include "core/parallel.hpp"
#include "voxfuse/classify.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/memory.hpp"

namespace voxfuse {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

// The most classes the masked voxels can hold: each needs n + 1 voxels (a mean and a
// spread per channel), below which EM empties it.
int most_classes(const em::Data& d) {
  return static_cast<int>(std::min<int64_t>(d.voxels / (d.n + 1), VF_EM_MAX_CLASSES));
}

std::string count_text(int64_t v, const std::string& noun) {
  return std::to_string(v) + " " + noun + (v == 1 ? "" : noun.back() == 's' ? "es" : "s");
}

int choose_classes(const em::Data& d, const ClassifyOptions& o, Classification* out) {
  const std::string held =
      "the mask holds " + count_text(d.voxels, "voxel") + " with finite values";
  const std::string each = " (each class of " + count_text(d.n, "channel") + " needs at least " +
                           std::to_string(d.n + 1) + ")";
  if (o.classes > 0) {
    if (o.classes > most_classes(d))
      throw Error("classify: " + held + ", too few for " + count_text(o.classes, "class") + each);
    return o.classes;
  }
  if (o.auto_min < 1 || o.auto_max > VF_EM_MAX_CLASSES || o.auto_min > o.auto_max)
    throw Error("classify: --classes auto needs 1 <= min <= max <= 16");
  const int most = std::min(o.auto_max, most_classes(d));
  if (most < o.auto_min)
    throw Error("classify: " + held + ", too few for --classes auto from " +
                count_text(o.auto_min, "class") + each);
  int best = o.auto_min;
  for (int K = o.auto_min; K <= most; ++K) {
    const em::Criteria c = em::subsample_criteria(d, K, o);
    out->bic.emplace_back(K, c.bic);
    out->icl.emplace_back(K, c.icl);
    if (c.icl < out->icl[best - o.auto_min].second) best = K;
  }
  return best;
}

// The model back in the input's units: mean = z * scale + centre, Sigma_ab * scale_a scale_b.
std::vector<GaussianClass> to_input_units(const em::Model& m, const em::Data& d) {
  std::vector<GaussianClass> out(m.K);
  const int n = d.n;
  for (int k = 0; k < m.K; ++k) {
    out[k].weight = m.weight[k];
    out[k].mean.resize(n);
    out[k].covariance.resize(n * n);
    for (int a = 0; a < n; ++a) out[k].mean[a] = m.mean[k][a] * d.scale[a] + d.centre[a];
    for (int a = 0; a < n; ++a)
      for (int b = 0; b < n; ++b)
        out[k].covariance[a * n + b] = m.cov[k][a * n + b] * d.scale[a] * d.scale[b];
  }
  return out;
}

// Relative log-likelihood change at which the fits from several starts stop and are compared.
constexpr double kRaceTolerance = 1e-4;
// How much likelier (nats per voxel) another start's fit must be to replace the
// best-separating channel's.
constexpr double kKeepMargin = 0.05;
// The share of each pure class's weight its mixel classes start with.
constexpr double kMixStart = 0.1;
// The least share of its tissue-fit weight a class keeps through the mixel stage (pure plus
// half of its mixels): SRI24's CSF keeps 0.7 (its border voxels go to the mixels), where a
// mixel that takes a tissue over leaves it far less (0.37 for the kidney phantom's medulla).
constexpr double kMixKeep = 0.5;

// A tissue's share after the mixel stage: its pure weight plus half of each of its mixels'.
double folded_weight(const em::Model& m, int k) {
  double w = m.weight[k];
  for (size_t i = 0; i < m.mix.size(); ++i)
    if (m.mix[i][0] == k || m.mix[i][1] == k) w += 0.5 * m.weight[m.pure() + i];
  return w;
}

// The first tissue class that lost more than half its share of the tissue fit (`before`) to
// the mixel classes of `after`, or -1.
int mixels_took_over(const em::Model& before, const em::Model& after) {
  if (after.mix.empty() || after.pure() != before.K) return -1;
  for (int k = 0; k < before.K; ++k)
    if (folded_weight(after, k) < kMixKeep * before.weight[k]) return k;
  return -1;
}

// How many times a bias step that lowered the log-likelihood may halve its reach
// (em::kBiasStepReach at first) before the field is held.
constexpr int kBiasRetreats = 4;

struct Fit {
  em::Model model;
  std::vector<double> log_likelihood;
  int iterations = 0;
  bool converged = false, whole = false;
  bool joined = false;  ///< stopped on reaching another start's fit (run_em's `joins`)
  std::vector<std::string> warnings;
};

// How close (in the standard deviations of `b`'s classes, and in weight) a fit must come to
// another start's converged fit for its EM to stop as the same fit: EM from there goes on to
// b's fixed point, within the race's tolerance of its log-likelihood, far less than the
// kKeepMargin by which it would have to beat it.
constexpr double kJoinReach = 0.1;

// Whether the model a has come within kJoinReach of b: class by class (each of a's classes
// nearest a different class of b), every mean within kJoinReach standard deviations, every
// variance and weight within a factor exp(2 kJoinReach), and every weight within
// kJoinReach / 5.
bool joins_fit(const em::Model& a, const em::Model& b) {
  if (a.K != b.K || a.n != b.n || a.outlier != b.outlier || a.mix != b.mix) return false;
  const int n = a.n;
  std::vector<bool> taken(b.K, false);
  for (int k = 0; k < a.K; ++k) {
    int nearest = -1;
    double reach = std::numeric_limits<double>::infinity();
    for (int j = 0; j < b.K; ++j) {
      double r = 0;
      for (int c = 0; c < n; ++c) {
        const double vb = b.cov[j][c * n + c], va = a.cov[k][c * n + c];
        if (!(vb > 0 && va > 0)) return false;
        r = std::max({r, std::fabs(a.mean[k][c] - b.mean[j][c]) / std::sqrt(vb),
                      0.5 * std::fabs(std::log(va / vb))});
      }
      if (r < reach) reach = r, nearest = j;
    }
    if (nearest < 0 || taken[nearest] || reach > kJoinReach) return false;
    const double wa = a.weight[k], wb = b.weight[nearest];
    if (!(wa > 0 && wb > 0) || std::fabs(wa - wb) > kJoinReach / 5 ||
        std::fabs(std::log(wa / wb)) > 2 * kJoinReach)
      return false;
    taken[nearest] = true;
  }
  return true;
}

// EM from `start`: E-step (neighbourhood weights from the previous posteriors), then M-step,
// until the relative change of the log-likelihood is below the tolerance. *em_device holds
// the posteriors afterwards (made anew when its class count differs) and *model the model
// they came from.
// With a bias field, the channels are corrected by it; with step_field too, each M-step is
// followed by a Gauss-Newton step of the field from the same posteriors, and the channels
// are corrected again before the next E-step. The step is not an exact M-step, so it can
// lower the log-likelihood (a class spread over two tissues, whose variance the field then
// inflates without bound): such a step is taken back, the E-step done again with the field
// before it, and the largest change of the log field allowed to later steps halved; after
// kBiasRetreats retreats the field is held. (The field is fitted without mixel classes,
// whose M-step is not exact either: with them the log-likelihood falls by itself.)
// With `joins`, EM stops (Fit::joined) once an M-step's model comes within kJoinReach of it.
Fit run_em(Device& device, const em::Data& d, const em::Model& start, const ClassifyOptions& o,
           double tolerance, std::unique_ptr<em::DeviceEm>* em_device, em::Model* model,
           em::BiasField* bias = nullptr, int offset = 0, bool step_field = true,
           const em::Model* joins = nullptr) {
  Fit f;
  *model = start;
  const int mixes = static_cast<int>(model->mix.size());
  if (!*em_device || (*em_device)->classes() != model->K ||
      (*em_device)->outlier() != model->outlier || (*em_device)->mixes() != mixes) {
    *em_device = std::make_unique<em::DeviceEm>(device, d, model->K, o.covariance, o.neighbourhood,
                                                model->outlier, mixes,
                                                *em_device ? (*em_device)->planes() : nullptr);
    if (bias) (*em_device)->apply_bias(*bias);
  }
  std::vector<int> reseeded;
  bool first = true;
  double reach = em::kBiasStepReach;  // the bias step's largest change of u
  EmBias before_step{};               // the field before the last step
  bool stepped = false;
  for (int it = 1; it <= o.max_iterations; ++it) {
    double ll = (*em_device)->estep(*model, !first);
    // (The field steps only between E-steps that both weigh by the neighbourhood, which the
    // first of a run does not; a drop within a tenth of the tolerance is rounding.)
    if (stepped &&
        !(ll >= f.log_likelihood.back() - 0.1 * tolerance * std::fabs(f.log_likelihood.back()))) {
      bias->params = before_step;
      (*em_device)->apply_bias(*bias);
      ll = (*em_device)->estep(*model, !first);
      reach *= 0.5;
    }
    stepped = false;
    if (!std::isfinite(ll))
      throw Error("classify: the log-likelihood is not finite at iteration " + std::to_string(it));
    f.log_likelihood.push_back(ll);
    f.iterations = it;
    if (o.on_iteration) o.on_iteration(offset + it, ll);
    const size_t L = f.log_likelihood.size();
    // Converged only once the neighbourhood term is in play (the first E-step has none).
    if (L >= 3 && std::fabs(ll - f.log_likelihood[L - 2]) <= tolerance * std::fabs(ll)) {
      f.converged = true;
      break;
    }
    if (it == o.max_iterations) break;
    *model = model->outlier >= 0
                 ? em::outlier_mstep((*em_device)->statistics(), *model, o.covariance,
                                     o.covariance_floor, o.outliers, &reseeded, &f.warnings)
                 : em::mstep((*em_device)->statistics(), *model, o.covariance, o.covariance_floor,
                             &reseeded, &f.warnings);
    if (joins && joins_fit(*model, *joins)) {
      f.joined = true;
      break;
    }
    const bool weighted = !first;
    first = false;
    const bool remade = model->K != (*em_device)->classes();
    if (remade) {
      *em_device = std::make_unique<em::DeviceEm>(
          device, d, model->K, o.covariance, o.neighbourhood, model->outlier,
          static_cast<int>(model->mix.size()), (*em_device)->planes());
      first = true;
    }
    // The channels are corrected again only when the field moved (a held field, as in the
    // stages after the field's own, leaves them as they are; a remade device shares them).
    if (bias && step_field && !remade && weighted &&
        reach >= em::kBiasStepReach / (1 << kBiasRetreats)) {
      before_step = bias->params;
      em::bias_step(bias, (*em_device)->bias_terms(*model, *bias), d.n, reach);
      stepped = true;
      (*em_device)->apply_bias(*bias);
    }
  }
  return f;
}

// The field's coefficients and the range of its multipliers over the mask, per channel.
void record_bias(const em::BiasField& field, const em::Data& d, Classification::BiasFit* b) {
  b->coefficients.clear();
  b->range.clear();
  for (int c : b->channels) {
    const float* coef = &field.params.coef[c * VF_BIAS_MAX_TERMS];
    b->coefficients.emplace_back(coef, coef + field.params.terms);
    b->range.push_back(em::bias_range(field, d, c));
  }
}

// The least log-likelihood gain, in nats per masked voxel, for which BiasMode::Auto keeps a
// field. BIC's penalty (about 1e-4 nats per voxel on a brain) lets a field in for any smooth
// misfit of the tissue model: on an exam already corrected by N4 (the MS patient) the field
// gains 0.005-0.011 nats per voxel, moves the multipliers by 3-5 % and costs the lesion class
// up to 0.02 Dice; SRI24 with or without added bias gains 0.04-0.48 with three channels.
constexpr double kBiasLeastGain = 0.02;
// The stage that fits the field and decides on it stops at a tolerance this much looser than
// EM's; the stages after it hold the field. Against fitting it to EM's tolerance and on
// through the mixel stage, SRI24 three channels move by at most 0.004 at every level of
// bench/devset.py (T1 alone by up to 0.006 under a bias), and the command takes 0.3 s less.
constexpr double kBiasStageLooser = 10;

// The bias field, fitted from the chosen fit onwards: EM goes on with a field for each
// channel that can take one. With BiasMode::Auto the field is kept only when it raises the
// log-likelihood by more than BIC's penalty for its coefficients (its Jacobian adds nothing:
// see common/em_bias.h) and by kBiasLeastGain per voxel; otherwise the channels are restored
// and EM goes back to the fit without it. *won and *model end as the kept fit.
// *kept_field takes the field when it is kept, for the stages after it.
void fit_bias(Device& device, const em::Data& d, const ClassifyOptions& o, Fit* won,
              em::Model* model, std::unique_ptr<em::DeviceEm>* em_device, Classification* out,
              std::unique_ptr<em::BiasField>* kept_field) {
  auto& b = out->bias;
  b.channels = em::bias_channels(d);
  if (b.channels.empty()) {
    if (o.bias == BiasMode::On)
      out->warnings.push_back(
          "bias field: no channel takes one (each has more than 1 % of its masked values below "
          "0)");
    return;
  }
  em::BiasField field = em::bias_field(d, o.bias_order, b.channels);
  field.shared = b.shared = o.bias_shared;
  const em::Model before = *model;
  Fit f = run_em(device, d, before, o, o.tolerance * kBiasStageLooser, em_device, model, &field,
                 won->iterations);
  b.iterations = f.iterations;
  b.gain = f.log_likelihood.back() - won->log_likelihood.back();
  b.penalty = 0.5 * field.params.terms * double(b.shared ? 1 : b.channels.size()) *
              std::log(double(d.voxels));
  b.least_gain = kBiasLeastGain * double(d.voxels);
  b.kept = o.bias == BiasMode::On || (b.gain > b.penalty && b.gain >= b.least_gain);
  record_bias(field, d, &b);  // a field not kept is reported as it was fitted
  if (!b.kept) {
    std::fill(std::begin(field.params.coef), std::end(field.params.coef), 0.0f);
    (*em_device)->apply_bias(field);
    f = run_em(device, d, before, o, o.tolerance, em_device, model, nullptr,
               won->iterations + b.iterations);
  }
  won->iterations += b.iterations + (b.kept ? 0 : f.iterations);
  won->log_likelihood.insert(won->log_likelihood.end(), f.log_likelihood.begin(),
                             f.log_likelihood.end());
  won->converged = f.converged;
  for (auto& w : f.warnings) won->warnings.push_back(w);
  if (b.kept) *kept_field = std::make_unique<em::BiasField>(field);
}

// The kept field: its coefficients and ranges
// in the report and, with ClassifyOptions::corrected_channels, the corrected channels on the
// whole grid, the field held at its value on the mask's bounding box outside it (the
// polynomial is not extrapolated).
void report_final_bias(const Study& study, const em::Data& d, const ClassifyOptions& o,
                       const em::BiasField& field, Classification* out) {
  auto& b = out->bias;
  record_bias(field, d, &b);
  if (!o.corrected_channels) return;
  const Grid& g = study.grid;
  const double lo[3] = {field.params.origin[0], field.params.origin[1], field.params.origin[2]};
  double hi[3];
  for (int a = 0; a < 3; ++a)
    hi[a] = field.params.inv_half[a] > 0 ? lo[a] + 2.0 / field.params.inv_half[a] : lo[a];
  for (int c = 0; c < d.n; ++c) {
    std::vector<float> v = study.channels[c].to_float();
    if (std::find(b.channels.begin(), b.channels.end(), c) != b.channels.end())
      parallel_slabs(g.dims[2], [&](int64_t z0, int64_t z1) {
        for (int64_t z = z0; z < z1; ++z)
          for (int64_t y = 0; y < g.dims[1]; ++y)
            for (int64_t x = 0; x < g.dims[0]; ++x) {
              const int64_t p[3] = {x, y, z};
              double q[3];
              for (int a = 0; a < 3; ++a)
                q[a] = std::clamp(double(p[a] - d.box_origin[a]), lo[a], hi[a]);
              v[x + g.dims[0] * (y + g.dims[1] * z)] *=
                  float(em::bias_multiplier(field, c, q[0], q[1], q[2]));
            }
      });
    out->corrected.push_back(Volume::from_float(g, v));
  }
}

// A tissue class that is itself atypical (em::atypical_class: a tumour a tissue class
// took whole) joins the outlier class: its posteriors are added to the outlier's, the class
// is removed and the labels are taken again. Returns whether one was.
bool merge_atypical(em::Model* m, std::vector<float>* post, std::vector<uint8_t>* labels,
                    const OutlierOptions& oo, Classification* out) {
  if (m->outlier < 0) return false;
  em::Model t = *m;
  t.K -= 1;
  t.mean.pop_back();
  t.cov.pop_back();
  t.weight.pop_back();
  const int a = em::atypical_class(t, m->outlier, em::outlier_distance(m->n, oo.tail));
  if (a < 0) return false;
  const int K = m->K, N = K - 1;
  std::vector<float> p(labels->size() * N);
  for (size_t v = 0; v < labels->size(); ++v) {
    const float* src = &(*post)[v * K];
    float* dst = &p[v * N];
    for (int k = 0, j = 0; k < K; ++k)
      if (k != a) dst[j++] = src[k];
    dst[N - 1] += src[a];
    (*labels)[v] = uint8_t(1 + std::max_element(dst, dst + N) - dst);
  }
  *post = std::move(p);
  m->weight.back() += m->weight[a];
  m->mean.erase(m->mean.begin() + a);
  m->cov.erase(m->cov.begin() + a);
  m->weight.erase(m->weight.begin() + a);
  m->K = N;
  out->outlier.merged_class = true;
  out->warnings.push_back("outliers: a tissue class atypical on the lesion channel (its mean " +
                          std::string("beyond the outlier distance of the heaviest class) ") +
                          "joined the lesion class");
  return true;
}

}  // namespace

Classification em::fit(Device& device, const Study& study, const ClassifyOptions& options) {
  using namespace limits;
  ClassifyOptions o = options;  // --covariance auto settles o.covariance below
  if (o.classes != 0) require("classify: classes", o.classes, kClasses);
  require("classify: strength", o.neighbourhood.strength, kStrength);
  require("classify: max iterations", o.max_iterations, kMaxIterations);
  require("classify: tolerance", o.tolerance, kTolerance);
  require("classify: covariance floor", o.covariance_floor, Range{0, 1, true, false});
  require("classify: init subsample", double(o.init_subsample), kInitSubsample);
  require("classify: init restarts", o.init_restarts, kInitRestarts);
  require("classify: bias order", o.bias_order, kBiasOrder);
  require("classify: outlier tail", o.outliers.tail, kOutlierTail);
  require("classify: outlier margin", o.outliers.margin, kOutlierMargin);
  for (const auto& m : o.init_means)
    for (double v : m) require("classify: init means", v, Range{-3.4e38, 3.4e38});
  Classification out;
  out.options = o;
  out.grid = study.grid;
  out.device = device.describe();
  const auto t0 = Clock::now();
  // Memory, up front: gathering the voxels (every channel as floats, then the masked ones
  // normalised, with their indices), then EM and its outputs once the mask's size is known.
  const uint64_t N = uint64_t(study.grid.voxels()), n = study.channel_count();
  require_memory("classify", N * (4 * n + 1) + N * (4 * n + 12));
  const em::Data d = em::prepare(study, &out.warnings);
  {
    const uint64_t M = uint64_t(d.voxels), B = uint64_t(d.box_voxels()),
                   K = uint64_t(2 * (o.classes > 0 ? o.classes : o.auto_max + 1));
    const uint64_t quantised = o.storage == ProbabilityType::F32 ? 0 : 2 * K * N;
    // The marginal ensemble: the average and one subset's posteriors.
    const uint64_t ensemble = o.ensemble == EnsembleMode::Marginal && n >= 2 ? 8 * M * K : 0;
    require_memory("classify",
                   M * (4 * K + 1) + N * (4 * K + 5) + quantised + ensemble + B * 4 * (n + 1),
                   B * (4 * n + 4 + 8 * K) + M * 4, &device);
  }
  if (o.init_channel >= d.n)
    throw Error("classify: --init-channel " + std::to_string(o.init_channel + 1) + " of " +
                std::to_string(d.n) + " channels");
  out.channels = d.n;
  out.masked_voxels = d.voxels;
  out.excluded_nonfinite = d.excluded_nonfinite;
  out.seconds["prepare"] = since(t0);

  const double s = o.neighbourhood.strength;
  const bool prior = o.neighbourhood.weighting == Weighting::Prior;
  if (!(s >= 0) || (prior && s > 1))
    throw Error(std::string("classify: --strength ") + std::to_string(s) + " is out of range for " +
                weighting_name(o.neighbourhood.weighting) + " (" + (prior ? "0 to 1" : ">= 0") +
                ")");

  // Initialise: K (given or by ICL), then the starting models.
  auto t = Clock::now();
  const int K = choose_classes(d, o, &out);
  if (K < 1 || K > VF_EM_MAX_CLASSES)
    throw Error("classify: " + std::to_string(K) + " classes asked for (1 to 16 supported)");
  if (o.covariance_auto) {
    // The covariance form with the smallest ICL at this K, on the same subsample fits.
    double best = std::numeric_limits<double>::infinity();
    for (Covariance c : {Covariance::Diagonal, Covariance::Tied, Covariance::Full}) {
      ClassifyOptions oc = o;
      oc.covariance = c;
      const em::Criteria cr = em::subsample_criteria(d, K, oc);
      out.covariance_candidates.push_back({c, cr.bic, cr.icl});
      if (cr.icl < best) best = cr.icl, o.covariance = c;
    }
    out.options.covariance = o.covariance;
  }
  // The outlier class: on the given lesion channel, else the one named so; with a given K it
  // is one of the K classes (K - 1 tissues), with --classes auto one more than ICL's K.
  int lesion = -1;
  if (o.outliers.mode != OutlierMode::Off) {
    lesion = o.outliers.channel >= 0 ? o.outliers.channel : em::lesion_channel(study.names);
    if (lesion >= d.n)
      throw Error("classify: --lesion-channel " + std::to_string(lesion + 1) + " of " +
                  std::to_string(d.n) + " channels");
    if (lesion < 0 && o.outliers.mode == OutlierMode::On)
      throw Error(
          "classify: --outliers on needs --lesion-channel (no channel is named FLAIR, "
          "T2F or T2)");
    const int tissues = o.classes > 0 ? K - 1 : K;
    if (lesion >= 0 && o.classes == 0 && K + 1 > VF_EM_MAX_CLASSES) {
      out.warnings.push_back("outliers: no outlier class on top of " + std::to_string(K) +
                             " classes (at most " + std::to_string(VF_EM_MAX_CLASSES) + ")");
      lesion = -1;
    }
    if (lesion >= 0 && tissues < 2) {
      if (o.outliers.mode == OutlierMode::On)
        throw Error(
            "classify: --outliers on needs at least 3 classes (2 tissues and the "
            "outlier class)");
      lesion = -1;
    }
  }
  // Given means are the tissue classes' (with an outlier class, K - 1 of the K).
  const int Kt = lesion >= 0 && o.classes > 0 ? K - 1 : K;
  if (!o.init_means.empty() && (static_cast<int>(o.init_means.size()) != Kt ||
                                std::any_of(o.init_means.begin(), o.init_means.end(),
                                            [&](auto& m) { return (int)m.size() != d.n; })))
    throw Error("classify: --init-means needs " + std::to_string(Kt) + " means of " +
                std::to_string(d.n) + " values" +
                (Kt != K ? " (the tissue classes; the outlier class is the last of " +
                               std::to_string(K) + ")"
                         : ""));
  const std::vector<em::Start> starts = em::starts(d, Kt, o, &out.warnings);
  out.seconds["initialise"] = since(t);

  // EM from each start, to a looser tolerance when there are several; the highest final
  // (penalised) log-likelihood wins, and its model is then refined to the tolerance. The fit
  // of a start that lost a class competes only if every start did.
  t = Clock::now();
  // The posterior sets are made once, for the most classes the stages can reach: the tissues,
  // a mixel class per neighbouring pair (Kt - 1 pairs: a spanning tree) and the outlier
  // class. Each later stage then only clears the planes it adds (on a CPU device, allocating
  // and faulting in SRI24's five-class sets took about 0.12 s).
  const int most =
      std::min(VF_EM_MAX_CLASSES, Kt + (o.partial_volume != PartialVolumeMode::Off ? Kt - 1 : 0) +
                                      (lesion >= 0 ? 1 : 0));
  std::unique_ptr<em::DeviceEm> em_device = std::make_unique<em::DeviceEm>(
      device, d, Kt, o.covariance, o.neighbourhood, -1, 0, nullptr, most);
  em::Model model;
  size_t best = 0;
  const double race = starts.size() > 1 ? std::max(o.tolerance, kRaceTolerance) : o.tolerance;
  // The best-separating channel's start (the last one-channel start, pref) runs first; a
  // later start that reaches its fit stops there, as it could not beat it by kKeepMargin.
  const size_t pref = starts.size() - 1;
  const bool joining = starts.size() > 1 && starts[pref].channel >= 0;
  std::vector<Fit> fits(starts.size());
  for (size_t r = 0; r < starts.size(); ++r) {
    const size_t i = joining ? (r == 0 ? pref : r - 1) : r;
    const em::Model* target = joining && r > 0 && fits[pref].whole ? &fits[pref].model : nullptr;
    fits[i] =
        run_em(device, d, starts[i].model, o, race, &em_device, &model, nullptr, 0, true, target);
    fits[i].whole = model.K == Kt;
    fits[i].model = model;
  }
  out.starts.resize(starts.size());
  for (size_t i = 0; i < starts.size(); ++i) {
    const Fit& f = fits[i];
    out.starts[i] = {
        starts[i].name, starts[i].channel, starts[i].entropy, f.log_likelihood.back(), f.iterations,
        false,          f.joined};
    if (i == 0 || (f.whole && (!fits[best].whole ||
                               f.log_likelihood.back() > fits[best].log_likelihood.back())))
      best = i;
  }
  // The best-separating channel's start (the last one-channel start) is kept unless another
  // fit is likelier by more than kKeepMargin nats per voxel: at high noise the weighted
  // objective can favour a class spent on partial-volume edge voxels by a little (0.023 on
  // SRI24 at 12 % noise), where a wrong start loses by far more (0.13 under a 40 % bias).
  if (starts[pref].channel >= 0 && best != pref && fits[pref].whole &&
      (out.starts[best].log_likelihood - out.starts[pref].log_likelihood) <=
          kKeepMargin * double(d.voxels))
    best = pref;
  Fit won = std::move(fits[best]);
  model = won.model;
  if (starts.size() > 1) {
    const int raced = won.iterations;
    won = run_em(device, d, won.model, o, o.tolerance, &em_device, &model, nullptr, raced);
    won.iterations += raced;
  }
  // A kept bias field corrects the channels of the stages after it (each makes a new device
  // EM, which starts from the uncorrected channels); they hold it as fitted.
  std::unique_ptr<em::BiasField> field;
  if (o.bias != BiasMode::Off) fit_bias(device, d, o, &won, &model, &em_device, &out, &field);
  std::vector<Classification::MixelFit> mixels;
  if (o.partial_volume != PartialVolumeMode::Off && Kt >= 2) {
    // EM goes on from the tissue fit with a mixel class between each pair of neighbouring
    // classes that Auto keeps (at most 16 classes in all).
    const std::vector<double> noise = em::noise_variance(d);
    std::vector<std::array<int, 2>> pairs;
    for (const auto& p : em::neighbouring_pairs(model, o.covariance)) {
      Classification::MixelFit m{p, em::noise_separation(model, p[0], p[1], noise), false, 0};
      m.kept = o.partial_volume == PartialVolumeMode::On ||
               (lesion < 0 && m.separation >= kMixSeparation);
      if (m.kept) pairs.push_back(p);
      mixels.push_back(m);
    }
    const int total = Kt + int(pairs.size()) + (lesion >= 0 ? 1 : 0);
    if (total > VF_EM_MAX_CLASSES) {
      out.warnings.push_back("partial volume: no mixel classes on top of " + std::to_string(Kt) +
                             " classes (at most " + std::to_string(VF_EM_MAX_CLASSES) + " in all)");
      for (auto& m : mixels) m.kept = false;
    } else if (!pairs.empty()) {
      const em::Model tissues = model;
      em::Model start = em::with_mixes(model, pairs, kMixStart);
      start.mix_noise = noise;
      em::set_mix_terms(&start, o.covariance_floor);
      Fit f = run_em(device, d, start, o, o.tolerance, &em_device, &model, field.get(),
                     won.iterations, false);
      won.iterations += f.iterations;
      won.log_likelihood.insert(won.log_likelihood.end(), f.log_likelihood.begin(),
                                f.log_likelihood.end());
      won.converged = f.converged;
      for (auto& w : f.warnings) won.warnings.push_back(w);
      // Mixels are there for the border voxels: where one took a tissue over instead (a class
      // that a mixel pairs lost more than half its share, pure plus half of its mixels, to
      // them), the study is fitted without mixels.
      const int taken = mixels_took_over(tissues, model);
      if (taken >= 0 && o.partial_volume == PartialVolumeMode::Auto) {
        out.warnings.push_back(
            "partial volume: the mixel classes took class " + std::to_string(taken + 1) +
            " over (its share fell from " + std::to_string(tissues.weight[taken]) + " to " +
            std::to_string(folded_weight(model, taken)) + "): fitted without them");
        for (auto& m : mixels) m.kept = false;
        Fit g = run_em(device, d, tissues, o, o.tolerance, &em_device, &model, field.get(),
                       won.iterations, false);
        won.iterations += g.iterations;
        won.log_likelihood.insert(won.log_likelihood.end(), g.log_likelihood.begin(),
                                  g.log_likelihood.end());
        won.converged = g.converged;
      }
    }
  }
  if (lesion >= 0) {
    // EM goes on from the tissue fit with the outlier class; kept when it holds enough of
    // the mask, else the study has no atypical tissue and is fitted without it (K classes).
    out.outlier.tried = true;
    out.outlier.channel = lesion;
    Fit f = run_em(device, d, em::with_outlier(model, lesion, o.covariance, o.outliers), o,
                   o.tolerance, &em_device, &model, field.get(), won.iterations, false);
    out.outlier.fraction = model.outlier >= 0 ? model.weight.back() : 0;
    const em::Model tissues = em::pure_classes(model);
    const bool atypical =
        model.outlier >= 0 &&
        em::atypical_class(tissues, lesion, em::outlier_distance(d.n, o.outliers.tail)) >= 0;
    if (model.outlier < 0 || (out.outlier.fraction < o.outliers.min_fraction && !atypical)) {
      ClassifyOptions plain = options;
      plain.outliers.mode = OutlierMode::Off;
      Classification c = em::fit(device, study, plain);
      c.options.outliers = options.outliers;
      c.outlier = out.outlier;
      c.warnings.insert(c.warnings.begin(),
                        "outliers: the outlier class held " + std::to_string(out.outlier.fraction) +
                            " of the mask (below " + std::to_string(o.outliers.min_fraction) +
                            "): no atypical tissue");
      c.seconds["total"] = since(t0);
      return c;
    }
    out.outlier.kept = true;
    won.iterations += f.iterations;
    won.log_likelihood.insert(won.log_likelihood.end(), f.log_likelihood.begin(),
                              f.log_likelihood.end());
    won.converged = f.converged;
    for (auto& w : f.warnings) won.warnings.push_back(w);
  }
  if (field) report_final_bias(study, d, o, *field, &out);
  out.starts[best].chosen = true;
  out.init_channel = starts[best].channel;
  out.log_likelihood = won.log_likelihood;
  out.iterations = won.iterations;
  out.converged = won.converged;
  for (auto& w : won.warnings) out.warnings.push_back(w);
  out.seconds["em"] = since(t);

  // Results: posteriors and labels, classes ordered by the mean of the first channel.
  t = Clock::now();
  std::vector<float> post;
  std::vector<uint8_t> lab;
  em_device->results(&post, &lab);
  if (o.ensemble == EnsembleMode::Marginal && d.n >= 2) {
    // The channel-subset ensemble from this fit's model (em_ensemble.cpp).
    const int best_channel = em::best_channel(out);
    const std::string why = em::ensemble_refused(d.n, best_channel);
    if (why.empty())
      em::marginal_ensemble(em_device.get(), d, model, o, best_channel, &post, &lab, &out);
    else
      out.warnings.push_back("ensemble: " + why + "; the one fit is kept");
  }
  for (size_t i = 0; i < model.mix.size(); ++i)
    for (auto& m : mixels)
      if (m.classes == model.mix[i]) m.weight = model.weight[model.pure() + i];
  if (model.mix.empty())
    for (auto& m : mixels) m.kept = false;  // dropped with a removed class
  const bool folded = !model.mix.empty();
  em::fold_mixes(&model, &post, &lab);
  const bool merged = merge_atypical(&model, &post, &lab, o.outliers, &out);
  const int Kf = model.K;
  std::vector<int> order(Kf);
  std::iota(order.begin(), order.end(), 0);
  const int sorted_classes = model.outlier >= 0 ? Kf - 1 : Kf;  // the outlier class stays last
  if (o.init_means.empty())
    std::stable_sort(order.begin(), order.begin() + sorted_classes,
                     [&](int a, int b) { return model.mean[a][0] < model.mean[b][0]; });
  std::vector<int> rank(Kf);
  for (int k = 0; k < Kf; ++k) rank[order[k]] = k;
  em::Model sorted = model;
  for (int k = 0; k < Kf; ++k) {
    sorted.mean[k] = model.mean[order[k]];
    sorted.cov[k] = model.cov[order[k]];
    sorted.weight[k] = model.weight[order[k]];
  }
  out.classes = Kf;
  out.model = to_input_units(sorted, d);
  // (Not when a tissue class joined the outlier class: its pairs name a class gone.)
  if (merged) mixels.clear();
  for (auto& m : mixels) {
    m.classes = {std::min(rank[m.classes[0]], rank[m.classes[1]]),
                 std::max(rank[m.classes[0]], rank[m.classes[1]])};
    out.partial_volume.push_back(m);
  }
  const int64_t G = study.grid.voxels();
  out.probabilities.assign(static_cast<size_t>(G) * Kf, 0.0f);
  std::vector<uint8_t> labels(G, 0);
  // (In slabs of the masked voxels, whose grid indices ascend: each thread its own voxels.)
  parallel_slabs(d.voxels, [&](int64_t v0, int64_t v1) {
    for (int64_t v = v0; v < v1; ++v) {
      const int64_t i = d.grid_index[v];
      for (int k = 0; k < Kf; ++k) out.probabilities[rank[k] * G + i] = post[v * Kf + k];
      labels[i] = static_cast<uint8_t>(rank[lab[v] - 1] + 1);
    }
  });
  if (o.storage != ProbabilityType::F32) {
    const float scale = o.storage == ProbabilityType::U8 ? 255.0f : 65535.0f;
    const std::vector<uint16_t> q = merged || folded || !out.ensemble.empty()
                                        ? em::quantise(post, Kf, scale)
                                        : em_device->quantised(scale);
    out.quantised.assign(static_cast<size_t>(G) * Kf, 0);
    for (int64_t v = 0; v < d.voxels; ++v)
      for (int k = 0; k < Kf; ++k) out.quantised[rank[k] * G + d.grid_index[v]] = q[v * Kf + k];
  }
  if (model.outlier >= 0) {
    for (int k = 0; k < Kf; ++k)
      out.class_names.push_back(k == Kf - 1 ? "lesion" : "class " + std::to_string(k + 1));
    out.outlier.voxels = std::count(labels.begin(), labels.end(), uint8_t(Kf));
  }
  out.labels.grid = study.grid;
  out.labels.type = DataType::U8;
  out.labels.bytes = std::move(labels);
  // (The marginal ensemble has its own entry.)
  out.seconds["results"] = since(t) - (out.seconds.count("ensemble") ? out.seconds["ensemble"] : 0);
  out.seconds["total"] = since(t0);
  return out;
}

}  // namespace voxfuse
