// Internal pieces of the EM classifier, shared by the driver (em.cpp), the device side
// (em_device.cpp), the model algebra (em_model.cpp), initialisation (em_init.cpp) and the
// scalar double reference (em_reference.cpp) that the tests compare the kernels with.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "common/em_bias.h"
#include "common/em_outlier.h"
#include "common/em_shared.h"
#include "voxfuse/classify.hpp"

namespace voxfuse::em {

/// The masked voxels, normalised per channel (z = (x - centre) / scale), and where they sit
/// in a box around the mask padded by one voxel (so every neighbour index is valid).
struct Data {
  int n = 0;
  int64_t voxels = 0;
  std::vector<float> x;             ///< voxels * n
  std::vector<int32_t> box_index;   ///< voxels
  std::vector<int64_t> grid_index;  ///< voxels, index into the study's grid
  std::array<int64_t, 3> box_dims = {0, 0, 0};
  std::array<int64_t, 3> box_origin = {0, 0, 0};  ///< grid position of box voxel (0, 0, 0)
  std::array<double, 3> spacing = {1, 1, 1};
  std::vector<double> centre, scale;  ///< per channel
  int64_t excluded_nonfinite = 0;
  int64_t box_voxels() const { return box_dims[0] * box_dims[1] * box_dims[2]; }
};

/// Gathers the in-mask, finite voxels; throws Error when none remain.
Data prepare(const Study& study, std::vector<std::string>* warnings);

/// One fit of the study (host/classify/em.cpp): classify() without the channel-subset
/// ensemble, which classify() (em_ensemble.cpp) builds from several of these.
Classification fit(Device& device, const Study& study, const ClassifyOptions& options);

/// The model in normalised units.
struct Model {
  int n = 0, K = 0;
  std::vector<std::vector<double>> mean;  ///< K x n
  std::vector<std::vector<double>> cov;   ///< K x (n*n)
  std::vector<double> weight;             ///< K
  /// The last class is the outlier class on this channel (common/em_outlier.h); -1: none.
  /// Its terms: tau, slope a and log lambda (set_outlier_terms).
  int outlier = -1;
  double outlier_tau = 0, outlier_slope = 1, outlier_log_lambda = 0;
  /// Partial-volume (mixel) classes: class pure() + i holds equal parts of the pure classes
  /// mix[i]; its mean and covariance follow theirs (em_partial_volume.cpp), only its weight
  /// is its own. They come after the pure classes and before the outlier class.
  std::vector<std::array<int, 2>> mix;
  /// The voxel noise variance per channel (noise_variance), which a mixel keeps whole.
  std::vector<double> mix_noise;
  /// The pure tissue classes: the first pure() classes.
  int pure() const { return K - static_cast<int>(mix.size()) - (outlier >= 0 ? 1 : 0); }
};

/// Sufficient statistics per class: sum r, sum r x (n), sum r x x^T (n*n, full).
struct Stats {
  int n = 0, K = 0;
  std::vector<double> r, rx, rxx;  ///< K, K*n, K*n*n
  Stats(int n_, int K_) : n(n_), K(K_), r(K_), rx(K_ * n_), rxx(K_ * n_ * n_) {}
};

/// M-step: weights, means, covariances (floored; diagonal if asked). A class that empties is
/// re-seeded by splitting the largest class, once; if it empties again it is removed.
Model mstep(const Stats& s, const Model& previous, Covariance cov, double floor,
            std::vector<int>* reseeded, std::vector<std::string>* warnings);

// --- Partial-volume classes (em_partial_volume.cpp) ---

/// The pairs of neighbouring pure classes of m: the edges of the minimum spanning tree of
/// the pure classes under the Bhattacharyya distance (K - 1 pairs; for tissues ordered along
/// one contrast, each class and the next).
std::vector<std::array<int, 2>> neighbouring_pairs(const Model& m, Covariance cov);
/// m (pure classes, then possibly the outlier class) with one mixel class per pair inserted
/// before the outlier class, each starting at weight `start` taken from its two classes.
Model with_mixes(const Model& m, const std::vector<std::array<int, 2>>& pairs, double start);
/// A mixel's mean and covariance from its pure classes: x = (x_a + x_b) / 2 with independent
/// x_a, x_b gives mean (mu_a + mu_b) / 2 and covariance (Sigma_a + Sigma_b) / 4, but a
/// mixel's voxel noise does not average out: half the noise variance (m.mix_noise) is added
/// back, and the floor.
void set_mix_terms(Model* m, double floor);
/// The noise variance of each channel of d, robustly from the differences of neighbouring
/// mask voxels along x, y and z: (median |difference| / 0.6745)^2 / 2, in d's units.
std::vector<double> noise_variance(const Data& d);
/// How many noise standard deviations apart classes a and b are: the Mahalanobis distance of
/// their means under the diagonal noise variance. A mixel sits half of it from each.
double noise_separation(const Model& m, int a, int b, const std::vector<double>& noise);
/// Folds the mixel classes into their pure classes (half of each mixel's posterior and weight
/// to each) and retakes the labels: post (voxels x K) becomes voxels x (K - mixes).
void fold_mixes(Model* m, std::vector<float>* post, std::vector<uint8_t>* labels);
/// The pure classes of m alone (no mixel, no outlier class).
Model pure_classes(const Model& m);

/// A covariance's Cholesky factor L (Sigma = L L^T) as L^-1 (n*n, lower) and the Gaussian's
/// log normalising constant -n/2 log 2 pi - sum log L_rr. Diagonal: only the diagonal is used.
struct Factor {
  std::vector<double> inv_l;
  double log_norm = 0;
  bool diagonal = false;  ///< inv_l is diagonal: log_gaussian skips the zeros
};
Factor factor(const std::vector<double>& cov, int n, Covariance c);
/// log N(x | mean, Sigma) through a factor.
double log_gaussian(const float* x, const std::vector<double>& mean, const Factor& f, int n);

/// Device layout of a model: mean, packed L^-1, log normalising constant, log beta.
std::vector<EmClass> device_classes(const Model& m, Covariance cov);

// --- The channel-subset ensemble (em_ensemble.cpp) ---

class DeviceEm;

/// m's marginal on the channels `keep` (ascending): the classes' means and covariances
/// restricted to them, the mixels' terms taken again from their pure classes', the outlier
/// class's terms taken again on its channel (which `keep` must hold).
Model marginal_model(const Model& m, const std::vector<int>& keep, Covariance cov,
                     const ClassifyOptions& o);
/// The best-separating channel: the chosen one-channel start's, else the one-channel start
/// with the least posterior entropy; -1 when no start was a one-channel start.
int best_channel(const Classification& c);
/// Why the ensemble is not run on n channels with this best-separating channel ("": it is).
std::string ensemble_refused(int n, int best);
/// The E-steps each subset of the marginal ensemble gets at most: one plain, then weighted
/// ones from its own posteriors. On clean SRI24 three channels 3 give the maps of 10 within
/// 0.0002 Dice, 2 within 0.001, 1 (no neighbourhood) 0.007 below.
constexpr int kMarginalIterations = 3;
/// The device classes of a model on the channels `keep` of a study, laid out for all of them: each
/// class's L^-1 has zero rows and columns on the channels left out, so the E-step on all n
/// channels reads the marginal's densities.
std::vector<EmClass> embed_classes(const std::vector<EmClass>& sub, const std::vector<int>& keep);
/// The marginal ensemble: each proper subset of d's channels that holds `best` (and the
/// outlier class's channel, if any) gets the E-step of m's marginal on it, iterated with
/// neighbourhood weights from its own posteriors, on em_device (whose channels are the fit's,
/// corrected by its field); *post (voxels x K, the fit's) becomes the average of the fit's
/// and every subset's posteriors, *labels its argmax. One entry per subset in out->ensemble.
void marginal_ensemble(DeviceEm* em_device, const Data& d, const Model& m, const ClassifyOptions& o,
                       int best, std::vector<float>* post, std::vector<uint8_t>* labels,
                       Classification* out);

/// Offsets (in box indices), steps (dx, dy, dz) and weights of the neighbourhood.
struct Neighbourhood {
  std::vector<int32_t> offset;
  std::vector<std::array<int, 3>> step;
  std::vector<float> weight;
};
Neighbourhood neighbourhood(const Data& d, const NeighbourhoodOptions& o);

/// A starting model and where it came from.
struct Start {
  Model model;
  std::string name;    ///< "k-means++", "channel 2", "given means"
  int channel = -1;    ///< one-channel starts: the channel (0-based)
  double entropy = 0;  ///< one-channel starts: the 1D posteriors' entropy over log K
};

/// The starts EM runs from, each refined by a short plain EM on a subsample: the given means;
/// else by o.init: Best, the k-means++ start and every channel's one-channel start (the
/// best-separating channel last); Channel, the best-separating (or given) channel's; KMeans,
/// the k-means++ start (best plain likelihood of k-means++ restarts and the first-channel
/// quantile start).
std::vector<Start> starts(const Data& d, int K, const ClassifyOptions& o,
                          std::vector<std::string>* warnings);

/// One start without the full EM (for the model-selection fits): the last usable of
/// starts() with Best taken as Channel.
Model initialise(const Data& d, int K, const ClassifyOptions& o,
                 std::vector<std::string>* warnings);

/// The initialisation's k-means (k-means++ seeding, then up to 50 Lloyd iterations) run on
/// every voxel of d, as a baseline classifier (bench_classify stability): a label 1..K per
/// voxel, the clusters ordered by their first-channel centre like the mixture's classes.
std::vector<uint8_t> kmeans_labels(const Data& d, int K, uint64_t seed);

/// BIC and ICL (BIC + 2 x the posteriors' entropy) of a plain mixture with K classes fitted on
/// a subsample (for --classes auto, which takes the smallest ICL).
struct Criteria {
  double bic = 0, icl = 0;
};
Criteria subsample_criteria(const Data& d, int K, const ClassifyOptions& o);

/// A subsample of d (no spatial structure kept): every voxel when d is small enough.
Data subsample(const Data& d, int64_t count, uint64_t seed);

// --- Scalar double references of the kernels ---

/// E-step over all voxels. prev/post hold K values per box voxel; weighting applies only when
/// use_neighbours. Returns the (penalised) log-likelihood.
double reference_estep(const Data& d, const Model& m, Covariance cov,
                       const NeighbourhoodOptions& nb, bool use_neighbours,
                       const std::vector<double>& prev, std::vector<double>* post);
/// diagonal: only the diagonal of sum r x x^T (what a diagonal M-step reads) is summed.
Stats reference_stats(const Data& d, int K, const std::vector<double>& post, bool diagonal = false);
/// A complete plain EM in double (no neighbourhood), for initialisation and tests.
Model reference_fit(const Data& d, Model m, Covariance cov, double floor, int iterations,
                    double tolerance, double* loglik);

/// The bias field (kernels/common/em_bias.h): its parameters as uploaded, the channels that
/// have one, and per block of the box the centred monomials at the centroid of the block's
/// mask voxels (where em_bias_terms' sums are taken to sit).
struct BiasField {
  EmBias params{};
  std::vector<int> channels;
  bool shared = false;  ///< one field for every channel of `channels` (the same coefficients)
  std::array<int, 3> blocks = {0, 0, 0};
  std::vector<double> block_phi;  ///< blocks x params.terms
  int64_t block_count() const { return int64_t(blocks[0]) * blocks[1] * blocks[2]; }
};
/// Channels whose masked values are intensities: at most 1 % below 0 (noise around a dark
/// tissue); a multiplicative field means nothing on values already centred, such as z-scores.
std::vector<int> bias_channels(const Data& d);
/// The basis of a field of the given order (1 to VF_BIAS_MAX_ORDER) on d's box, coefficients 0.
BiasField bias_field(const Data& d, int order, const std::vector<int>& channels);
/// The bias step's largest change of the log field over the blocks at first (0.25: a 28 %
/// change of the multiplier), so that an early step on a poor model cannot run away.
constexpr double kBiasStepReach = 0.25;
/// One Gauss-Newton step of the coefficients from em_bias_terms' block sums (blocks x 2n); a
/// shared field steps once on the channels' sums, a step beyond `reach` scaled down to it.
/// Returns the largest change of any channel's log field at a block.
double bias_step(BiasField* f, const std::vector<double>& terms, int n,
                 double reach = kBiasStepReach);
/// Class means (K x n) and precisions (K x n x n) as em_bias_terms reads them.
void bias_class_terms(const Model& m, Covariance cov, std::vector<float>* mean,
                      std::vector<float>* precision);
/// exp(u_c) at box position (x, y, z).
double bias_multiplier(const BiasField& f, int c, double x, double y, double z);
/// The smallest and largest exp(u_c) over d's mask voxels.
std::pair<double, double> bias_range(const BiasField& f, const Data& d, int c);
/// References of the kernels: block sums from d's (corrected) channels and box-indexed
/// posteriors (K per box voxel); the corrected channels from the uncorrected ones.
std::vector<double> reference_bias_terms(const Data& d, const Model& m, Covariance cov,
                                         const std::vector<double>& post, const BiasField& f);
Data reference_bias_apply(const Data& raw, const BiasField& f);

// --- The outlier class (em_outlier.cpp, common/em_outlier.h) ---

/// The lesion-sensitive channel by name: the first named FLAIR, else T2F, else T2; -1: none.
int lesion_channel(const std::vector<std::string>& names);
/// tau, slope and lambda of m's outlier class from its tissue classes.
void set_outlier_terms(Model* m, Covariance cov, const OutlierOptions& o);
/// kappa: the Mahalanobis distance whose chi-square tail (n degrees of freedom) is `tail`.
double outlier_distance(int n, double tail);
/// A tissue class that is itself atypical: the class brightest on `channel`, when its mean
/// lies more than kappa standard deviations of the heaviest class above that class's; -1: none.
int atypical_class(const Model& m, int channel, double kappa);
/// The tissue model with an outlier class on `channel` appended (weight o.start_weight).
Model with_outlier(const Model& tissues, int channel, Covariance cov, const OutlierOptions& o);
/// M-step of a model with an outlier class: the tissue classes from their (typicality-
/// weighted) statistics, weights over all classes, the outlier class's weight and terms.
Model outlier_mstep(const Stats& s, const Model& previous, Covariance cov, double floor,
                    const OutlierOptions& o, std::vector<int>* reseeded,
                    std::vector<std::string>* warnings);
/// Largest-remainder quantisation of posteriors (voxels x K) to `scale` on the host, as
/// em_labels does on the device.
std::vector<uint16_t> quantise(const std::vector<float>& post, int K, float scale);
/// Reference of vf_em_outlier_log in double.
double reference_outlier_log(const float* x, const Model& m, bool with_beta);

/// The E-step and statistics on the device: data uploaded once, posteriors stay there.
/// Posteriors live in K planes of a padded box (see kernels/em_estep.cl).
/// The study on the device in DeviceEm's padded box: the channels (as the bias field, if
/// any, last corrected them), the mask, the row spans and the voxel indices, and the
/// uncorrected channels once a bias field is applied. They do not depend on the classes, so
/// each stage of one fit takes them over from the last (DeviceEm::planes).
struct EmPlanes {
  cl::Buffer x, mask, span, voxel, raw;
  /// The two posterior sets, post_capacity planes each, of which the first post_zeroed are
  /// cleared outside the mask: a later stage with no more classes takes them over, clearing
  /// only the planes it adds, instead of allocating (and faulting in) sets of its own.
  cl::Buffer post[2];
  int post_capacity = 0, post_zeroed = 0;
};

class DeviceEm {
 public:
  /// outlier: the lesion channel when the last class is the outlier class, else -1.
  /// mixes: the classes K - mixes - (outlier ? 1 : 0) ... that are mixel classes, whose
  /// statistics are their sum r only (their moments follow the pure classes': mstep).
  /// planes: those of an earlier DeviceEm on the same d (the channels are restored from the
  /// uncorrected ones until a bias field is applied again), else made from d. capacity: the
  /// most classes the posterior sets are made for when they are made here (at least K), so
  /// the later stages of a classification can take them over.
  DeviceEm(Device& device, const Data& d, int K, Covariance cov, const NeighbourhoodOptions& nb,
           int outlier = -1, int mixes = 0, std::shared_ptr<EmPlanes> planes = nullptr,
           int capacity = 0);
  std::shared_ptr<EmPlanes> planes() const { return planes_; }
  /// One E-step with model m (use_neighbours false for the first one) followed by the
  /// reduction of its M-step statistics. Returns the (penalised) log-likelihood.
  double estep(const Model& m, bool use_neighbours);
  /// The same with the classes in their device layout (a model embedded from fewer
  /// channels: embed_classes).
  double estep(const std::vector<EmClass>& classes, bool use_neighbours);
  /// The statistics of the last E-step's posteriors.
  Stats statistics();
  /// Posteriors of the masked voxels (voxels * K) and labels (1 + argmax).
  void results(std::vector<float>* post, std::vector<uint8_t>* labels);
  /// The posteriors alone (voxels * K), without the labels.
  void posteriors(std::vector<float>* post);
  /// Largest-remainder quantisation to `scale` (255 or 65535) per voxel, on the device.
  std::vector<uint16_t> quantised(float scale);
  int classes() const { return K_; }
  int outlier() const { return outlier_; }
  int mixes() const { return mixes_; }
  /// The bias field (kernels/em_bias.cl): em_bias_terms' block sums (blocks x 2n) at model m
  /// and the latest posteriors; the channels recomputed from the uncorrected ones.
  std::vector<double> bias_terms(const Model& m, const BiasField& f);
  void apply_bias(const BiasField& f);

 private:
  void labels_kernel(float scale, cl::Buffer& labels, cl::Buffer& quantised);
  /// (Re)builds em_estep for work groups of `group` items and sizes the partials to match.
  void set_group(size_t group);
  Device& device_;
  const Data& d_;
  int K_;
  Covariance cov_;
  NeighbourhoodOptions nb_;
  int outlier_ = -1, mixes_ = 0;
  size_t guard_ = 0, plane_ = 0, rows_ = 0;  ///< box layout (see EmParams)
  size_t group_ = 32, groups_ = 0;           ///< work groups of em_estep (one row per item)
  Stats stats_last_{0, 0};
  std::shared_ptr<EmPlanes> planes_;
  cl::Buffer post_[2], classes_, params_, partial_;
  int current_ = 0;  ///< which post_ set holds the latest posteriors
  cl::Kernel estep_plain_, estep_weighted_, labels_;
  cl::Buffer bias_, bias_mean_, bias_precision_, bias_sums_;  ///< made by the bias field
  cl::Kernel bias_terms_, bias_apply_;
  void upload_bias(const BiasField& f);
  std::string estep_options_, weighted_options_;  ///< em_estep's -D options but VF_GROUP
};

}  // namespace voxfuse::em
