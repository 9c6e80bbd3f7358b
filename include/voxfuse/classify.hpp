// Classification of a study into K tissue probabilities with a neighbourhood-weighted Gaussian
// mixture fitted by EM (the first paper's section 3, Eq. 1), on an OpenCL device.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "voxfuse/device.hpp"
#include "voxfuse/study.hpp"
#include "voxfuse/volume.hpp"

namespace voxfuse {

/// Per-class full or diagonal covariances, or one full covariance shared by every class.
enum class Covariance { Full, Diagonal, Tied };
const char* covariance_name(Covariance c);
/// How the neighbourhood weight W_ik enters the E-step (see the README's model section).
enum class Weighting { None, Paper, Prior, Potts };
enum class ProbabilityType { F32, U16, U8 };
/// How EM starts (see em::starts): Best runs the full EM from the k-means++ start and from
/// every channel's one-channel start and keeps the fit of the highest penalised
/// log-likelihood; Channel starts from the one channel that separates the classes best (or
/// ClassifyOptions::init_channel); KMeans from the best of k-means++ restarts.
enum class Init { Best, Channel, KMeans };
const char* init_name(Init i);

/// The bias field inside EM (kernels/common/em_bias.h): On fits a smooth multiplicative field
/// per channel of intensities (at most 1 % of its masked values below 0); Auto (the default)
/// fits it the same way and keeps it only when it raises the log-likelihood by more than BIC's
/// penalty for its coefficients and by at least 0.02 nats per masked voxel (Classification::
/// BiasFit::least_gain).
enum class BiasMode { Off, On, Auto };
const char* bias_name(BiasMode b);

/// The outlier (atypical-tissue) class (kernels/common/em_outlier.h): On adds it on the
/// lesion channel (OutlierOptions::channel, else the channel named FLAIR, T2F or T2); Auto
/// adds it only when a channel is so named; either keeps it only when it holds at least
/// OutlierOptions::min_fraction of the mask.
enum class OutlierMode { Off, On, Auto };
const char* outlier_name(OutlierMode m);

/// Partial-volume (mixel) classes between neighbouring tissue classes: On for every pair;
/// Auto only for pairs whose means lie at least kMixSeparation
/// noise standard deviations apart (a mixel between them can be told from both), and none
/// when an outlier class is tried.
enum class PartialVolumeMode { Off, On, Auto };
const char* partial_volume_name(PartialVolumeMode m);
/// Auto's rule: a mixel's mean must lie at least 2 noise standard deviations from each of its
/// two classes' means.
constexpr double kMixSeparation = 4.0;

/// The channel-subset ensemble (host/classify/em_ensemble.cpp): the probabilities averaged
/// over the whole study and every proper subset of its channels that holds the
/// best-separating channel (and, with a kept outlier class, its channel). Marginal: each
/// subset's posteriors from the fitted model's marginal on its channels (the E-step with
/// neighbourhood weights, iterated, on the same corrected channels); Refit: each subset
/// fitted as a study of its own (its own field, mixels and outlier class), about 3x the time.
enum class EnsembleMode { Off, Marginal, Refit };
const char* ensemble_name(EnsembleMode m);
/// The most channels the ensemble runs on (2^(n-1) - 1 subsets).
constexpr int kEnsembleMostChannels = 4;

struct OutlierOptions {
  OutlierMode mode = OutlierMode::Auto;
  int channel = -1;  ///< lesion channel (0-based); -1: by the channels' names
  /// kappa, the Mahalanobis distance where atypical starts to win, as the chi-square tail
  /// probability of the channel count (0.015: kappa = 3.5 for 4 channels, 2.9 for 2)
  double tail = 0.015;
  double sharpness = 4.0;      ///< slope of the brighter-than-tissue sigmoid, per tissue sd
  double margin = 1.5;         ///< the sigmoid's midpoint above tau, in that class's sd
  double start_weight = 0.01;  ///< beta_O of the first outlier E-step
  double min_fraction = 5e-4;  ///< a smaller outlier class is dropped (no atypical tissue)
};

const char* weighting_name(Weighting w);
Weighting parse_weighting(const std::string& s);
/// "off", "on" or "auto"; otherwise Error `<what>: "<s>" (off, on or auto)`.
BiasMode parse_bias_mode(const std::string& s, const std::string& what);
OutlierMode parse_outlier_mode(const std::string& s, const std::string& what);
PartialVolumeMode parse_partial_volume_mode(const std::string& s, const std::string& what);
EnsembleMode parse_ensemble_mode(const std::string& s, const std::string& what);
ProbabilityType parse_probability_type(const std::string& s);

struct NeighbourhoodOptions {
  Weighting weighting = Weighting::Prior;
  /// s: exponent (paper), prior mix (prior) or Potts beta. 0.97 for the default prior: the
  /// neighbours' vote, with 3 % of the global weights left so no class is ever locked out
  /// (chosen on the whole development set, docs/classification.md).
  double strength = 0.97;
  int connectivity = 26;          ///< 6, 18 or 26
  bool include_self = false;      ///< count the voxel's own previous posterior in W
  bool distance_weighted = true;  ///< weight neighbours by 1 / physical distance
};

struct ClassifyOptions {
  int classes = 3;  ///< K; 0 = choose by ICL over [auto_min, auto_max]
  int auto_min = 2, auto_max = 8;
  Covariance covariance = Covariance::Diagonal;
  /// Choose the covariance form (diagonal, tied, full) by the smallest ICL at the chosen K.
  bool covariance_auto = false;
  NeighbourhoodOptions neighbourhood;
  int max_iterations = 100;
  double tolerance = 1e-5;         ///< on the relative change of the log-likelihood
  double covariance_floor = 1e-3;  ///< fraction of each channel's variance added / kept
  uint64_t seed = 1;
  int64_t init_subsample = 60000;  ///< voxels for k-means++ and the start-up EM
  int init_restarts = 4;           ///< k-means++ starts (Init::KMeans)
  Init init = Init::Best;
  int init_channel = -1;  ///< 0-based channel the one-channel start uses; -1: every / the best
  std::vector<std::vector<double>> init_means;  ///< K x n in input units; empty: k-means++
  /// Storage of the probability maps: u8/u16 are quantised on the device so that each voxel's
  /// K values add up to the full scale exactly.
  ProbabilityType storage = ProbabilityType::F32;
  BiasMode bias = BiasMode::Auto;
  int bias_order = 3;  ///< polynomial degree of the log field (1 to 4)
  /// One field for every channel of intensities (the receive coil's sensitivity, which the
  /// sequences of one exam share); false: a field of its own for each channel.
  bool bias_shared = true;
  bool corrected_channels =
      false;  ///< keep the bias-corrected channels (Classification::corrected)
  OutlierOptions outliers;
  /// Partial-volume classes (host/classify/em_partial_volume.cpp): one mixel class of equal
  /// parts per pair of neighbouring tissue classes, folded back into them in the outputs.
  PartialVolumeMode partial_volume = PartialVolumeMode::Auto;
  /// The channel-subset ensemble (EnsembleMode; at most kEnsembleMostChannels channels).
  EnsembleMode ensemble = EnsembleMode::Marginal;
  /// Progress per iteration (iteration, log-likelihood); may be empty. Each stage after the
  /// first (refinement, bias field, mixel and outlier classes) counts on from the fit it
  /// continues, so the last call carries Classification::iterations.
  std::function<void(int, double)> on_iteration;
};

/// One fitted class in the input's units.
struct GaussianClass {
  std::vector<double> mean;        ///< n
  std::vector<double> covariance;  ///< n x n, row-major
  double weight = 0;               ///< beta_k
};

struct Classification {
  Grid grid;
  int channels = 0, classes = 0;
  std::vector<GaussianClass> model;
  std::vector<float> probabilities;    ///< K planar volumes on grid (0 outside the mask)
  std::vector<uint16_t> quantised;     ///< K planar volumes on grid when storage is u8 / u16
  Volume labels;                       ///< u8: 0 outside the mask, 1..K inside
  std::vector<double> log_likelihood;  ///< trace, one per iteration
  int iterations = 0;
  bool converged = false;
  int64_t masked_voxels = 0;
  int64_t excluded_nonfinite = 0;  ///< NaN / Inf voxels left out of the mask
  std::vector<std::string> warnings;
  std::vector<std::pair<int, double>> bic;  ///< (K, BIC) when K was chosen automatically
  std::vector<std::pair<int, double>> icl;  ///< (K, ICL): the smallest picks K
  struct CovarianceCandidate {
    Covariance covariance;
    double bic, icl;
  };
  std::vector<CovarianceCandidate> covariance_candidates;  ///< with covariance_auto
  /// Every start EM ran from, with its fit's final (penalised) log-likelihood.
  struct StartFit {
    std::string name;
    int channel = -1;    ///< one-channel starts (0-based)
    double entropy = 0;  ///< one-channel starts: 1D posterior entropy over log K
    double log_likelihood = 0;
    int iterations = 0;
    bool chosen = false;
    /// Stopped on reaching the fit of the best-separating channel's start, which runs first
    /// (the same fit, which it could not replace).
    bool joined = false;
  };
  std::vector<StartFit> starts;
  int init_channel = -1;  ///< the chosen start's channel (-1: k-means++ or given means)
  /// The bias field: the channels it was fitted to (0-based), whether it was kept, its
  /// log-likelihood gain over the fit without it, BIC's penalty and the least gain Auto keeps
  /// a field for (both in nats), the iterations it took,
  /// per fitted channel the coefficients and the multiplier's range over the mask.
  struct BiasFit {
    std::vector<int> channels;
    bool shared = false;  ///< one field for all of them (ClassifyOptions::bias_shared)
    bool kept = false;
    double gain = 0, penalty = 0, least_gain = 0;
    int iterations = 0;
    std::vector<std::vector<double>> coefficients;
    std::vector<std::pair<double, double>> range;
  };
  BiasFit bias;
  /// With ClassifyOptions::corrected_channels and a kept field: every channel, the fitted
  /// ones multiplied by their correction field (float32, on the study's grid).
  std::vector<Volume> corrected;
  /// The outlier class: tried (a lesion channel was found or given), kept, its channel
  /// (0-based), its share of the mask's posteriors and its voxels (labels).
  struct OutlierFit {
    bool tried = false, kept = false;
    bool merged_class = false;  ///< an atypical tissue class joined it
    int channel = -1;
    double fraction = 0;
    int64_t voxels = 0;
  };
  OutlierFit outlier;
  /// The partial-volume classes: the neighbouring pairs of classes (0-based, in the output's
  /// order), how far apart they are in noise, whether a mixel class was fitted, and its
  /// weight before it was folded into them (half to each).
  struct MixelFit {
    std::array<int, 2> classes = {0, 0};
    double separation = 0;  ///< noise standard deviations between the two classes' means
    bool kept = false;      ///< fitted (else the pair was too close for Auto)
    double weight = 0;
  };
  std::vector<MixelFit> partial_volume;
  /// The channel-subset ensemble (ClassifyOptions::ensemble): one entry per subset fitted
  /// besides the whole study, its channels (0-based), whether its probabilities were averaged
  /// in (else why not: it lost a class, or its fit failed), its iterations and seconds.
  struct EnsembleMember {
    std::vector<int> channels;
    bool used = false;
    std::string skipped;
    int iterations = 0;
    double seconds = 0;
  };
  std::vector<EnsembleMember> ensemble;
  /// One name per class when a class has a role ("lesion" for the outlier class); else empty.
  std::vector<std::string> class_names;
  std::map<std::string, double> seconds;  ///< time per stage
  std::string device;
  ClassifyOptions options;
};

/// Fits the mixture on the study's masked voxels (mask: the study's, else voxels where any
/// channel is non-zero) and returns probabilities, labels and the model. Throws Error on an
/// empty mask, too many channels or classes, or a study of one constant value per class.
Classification classify(Device& device, const Study& study, const ClassifyOptions& options);

/// Writes prob_<k>.nii.gz (in the options' storage type), labels.nii.gz, classes.png (drawn
/// on device) and report.json into dir; returns the paths.
std::vector<std::string> write_classification(Device& device, const Classification& c,
                                              const std::string& dir,
                                              const std::vector<std::string>& class_names = {});

/// The report as JSON text (means, covariances, weights, K, trace, timings, device).
std::string classification_report(const Classification& c);

/// Dice of label k between two label volumes (restricted to voxels where either is non-zero).
double dice(const Volume& a, const Volume& b, int label);

}  // namespace voxfuse
