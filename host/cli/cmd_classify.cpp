// `voxfuse classify FILE... --classes K --mask M --out DIR`: the neighbourhood-weighted
// Gaussian mixture; writes probability maps, labels, classes.png and report.json.
#include <cstdio>
#include <sstream>

#include "cli/commands.hpp"
#include "cli/grid_options.hpp"
#include "cli/option_checks.hpp"
#include "voxfuse/classify.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/grids.hpp"
#include "voxfuse/progress.hpp"
#include "voxfuse/study.hpp"

namespace voxfuse::cli {
namespace {

// "282,752,697;492,763,500" -> K rows of n means.
std::vector<std::vector<double>> parse_means(const std::string& text) {
  std::vector<std::vector<double>> out;
  std::stringstream rows(text);
  std::string row;
  while (std::getline(rows, row, ';')) {
    std::vector<double> m;
    std::stringstream cols(row);
    std::string v;
    while (std::getline(cols, v, ',')) {
      try {
        size_t used = 0;
        m.push_back(std::stod(v, &used));
        if (used != v.size()) throw std::invalid_argument(v);
      } catch (const std::exception&) {
        throw Error("--init-means: \"" + v + "\" is not a number");
      }
    }
    out.push_back(m);
  }
  return out;
}

}  // namespace

void add_classify(CLI::App& app, Globals& g) {
  auto* cmd = app.add_subcommand(
      "classify",
      "Classify aligned channels into tissue probabilities (neighbourhood-weighted GMM)");
  struct Opts {
    std::vector<std::string> files;
    std::string mask, out = "voxfuse-classes", classes = "3", covariance = "diag",
                      weighting = "prior", storage = "f32", means, raw, init = "best",
                      bias = "auto", bias_field = "shared", grid, interpolation = "trilinear",
                      outliers = "auto", partial_volume = "auto", ensemble = "marginal";
    bool same_frame = false;
    std::vector<std::string> transforms;
    int init_channel = 0, lesion_channel = 0;
    ClassifyOptions o;
  };
  auto p = std::make_shared<Opts>();
  auto& o = p->o;
  cmd->add_option("files", p->files,
                  "Channels (NIfTI, raw, or a DICOM series: DIR, DICOMDIR or .dcm holding one "
                  "series, or PATH#ID with ID as `voxfuse info PATH` lists it, a SeriesNumber or "
                  "a SeriesInstanceUID), on one grid or each on its own in one world frame")
      ->required();
  cmd->add_option("--grid", p->grid,
                  "Reference grid of volumes on their own grids: a channel (file, name or "
                  "1-based number), mask, finest, or mm=X (X mm voxels over the default's box); "
                  "default: the finest channel covering the mask");
  add_interpolation_option(cmd, p->interpolation);
  add_transform_option(cmd, p->transforms);
  add_same_frame_flag(cmd, p->same_frame);
  cmd->add_option("--mask", p->mask,
                  "Mask volume (non-zero = inside); default: voxels where any channel is non-zero");
  cmd->add_option("-o,--out", p->out, "Output folder")->capture_default_str();
  cmd->add_option("-k,--classes", p->classes, "Number of classes K (1-16), or auto (smallest ICL)")
      ->capture_default_str();
  cmd->add_option("--auto-range", o.auto_min, "Smallest K tried by --classes auto")
      ->check(in(limits::kClasses))
      ->capture_default_str();
  cmd->add_option("--auto-max", o.auto_max, "Largest K tried by --classes auto")
      ->check(in(limits::kClasses))
      ->capture_default_str();
  cmd->add_option("--covariance", p->covariance,
                  "full, diag, tied (one full covariance shared by every class) or auto (the "
                  "smallest ICL of the three)")
      ->capture_default_str();
  cmd->add_option("--weighting", p->weighting, "Neighbourhood term: none, paper, prior, potts")
      ->capture_default_str();
  cmd->add_option("-s,--strength", o.neighbourhood.strength,
                  "Strength s of the neighbourhood term (prior: at most 1)")
      ->check(in(limits::kStrength))
      ->capture_default_str();
  cmd->add_option("--connectivity", o.neighbourhood.connectivity, "6, 18 or 26")
      ->check(CLI::IsMember({6, 18, 26}))
      ->capture_default_str();
  cmd->add_flag("--include-self", o.neighbourhood.include_self, "Count the voxel itself in W");
  cmd->add_flag("!--equal-weights", o.neighbourhood.distance_weighted,
                "Weigh neighbours equally instead of by 1 / physical distance");
  cmd->add_option("--max-iter", o.max_iterations, "Maximum EM iterations")
      ->check(in(limits::kMaxIterations))
      ->capture_default_str();
  cmd->add_option("--tol", o.tolerance, "Relative log-likelihood change to stop at")
      ->check(in(limits::kTolerance))
      ->capture_default_str();
  cmd->add_option("--seed", o.seed, "Seed of the subsample and the k-means++ starts")
      ->capture_default_str();
  cmd->add_option("--init-subsample", o.init_subsample,
                  "Voxels the k-means++ starts and start-up EM run on (fewer: faster start)")
      ->check(in(limits::kInitSubsample))
      ->capture_default_str();
  cmd->add_option("--init", p->init,
                  "Start: best (full EM from the k-means++ start and from each channel's "
                  "one-channel start; the highest penalised likelihood wins), channel (the "
                  "channel that separates the classes best) or kmeans")
      ->capture_default_str();
  cmd->add_option("--init-channel", p->init_channel,
                  "The channel (1-based) the one-channel start uses; 0: every / the best")
      ->check(in(limits::kInitChannel))
      ->capture_default_str();
  cmd->add_option("--init-restarts", o.init_restarts,
                  "k-means++ starts tried by --init kmeans (plus one first-channel start)")
      ->check(in(limits::kInitRestarts))
      ->capture_default_str();
  cmd->add_option("--init-means", p->means,
                  "Starting means, classes split by ';', channels by ','");
  cmd->add_option(
         "--bias", p->bias,
         "Bias field inside EM: off, on (a smooth multiplicative field per channel "
         "of intensities, at most 1 % of them below 0) or auto (fitted, kept when it gains more "
         "than BIC's penalty and 0.02 nats per voxel)")
      ->capture_default_str();
  cmd->add_option("--bias-field", p->bias_field,
                  "shared (one field for every channel of intensities: the receive coil's, "
                  "common to the sequences of one exam) or per-channel")
      ->check(CLI::IsMember({"shared", "per-channel"}))
      ->capture_default_str();
  cmd->add_option("--bias-order", o.bias_order, "Polynomial degree of the log bias field")
      ->check(in(limits::kBiasOrder))
      ->capture_default_str();
  cmd->add_flag("--write-corrected", o.corrected_channels,
                "Write the bias-corrected channels (corrected_<c>.nii.gz) when a field is kept");
  cmd->add_option("--outliers", p->outliers,
                  "Outlier (lesion) class: off, on, or auto (on when a channel is named FLAIR, "
                  "T2F or T2); kept when it holds enough of the mask")
      ->capture_default_str();
  cmd->add_option("--lesion-channel", p->lesion_channel,
                  "The channel (1-based) lesions are bright on; 0: by the channels' names")
      ->check(in(limits::kInitChannel))
      ->capture_default_str();
  cmd->add_option("--outlier-tail", o.outliers.tail,
                  "Chi-square tail probability of the Mahalanobis distance from the tissue "
                  "classes beyond which the outlier class wins")
      ->check(in(limits::kOutlierTail))
      ->capture_default_str();
  cmd->add_option("--outlier-margin", o.outliers.margin,
                  "How far above the brightest tissue class (in its standard deviations) on the "
                  "lesion channel a voxel becomes a lesion candidate")
      ->check(in(limits::kOutlierMargin))
      ->capture_default_str();
  cmd->add_option("--partial-volume", p->partial_volume,
                  "Partial-volume classes: on (a mixel class of equal parts between each pair "
                  "of neighbouring classes, folded back into them in the outputs), off, or auto "
                  "(only between classes 4 noise sd apart, and not with an outlier class)")
      ->capture_default_str();
  cmd->add_option("--ensemble", p->ensemble,
                  "Channel-subset ensemble: the probabilities averaged over the study and every "
                  "subset of its channels that holds the best-separating one (and the lesion "
                  "channel of an outlier class), up to 4 channels: marginal (each subset's "
                  "posteriors from the fitted model's marginal on its channels), refit (each "
                  "subset fitted anew, about 3x the time) or off")
      ->capture_default_str();
  cmd->add_option("--prob-type", p->storage, "Probability maps as f32, u16 or u8")
      ->capture_default_str();
  cmd->add_option("--raw", p->raw,
                  "Layout of raw inputs without a sidecar: DIMS:TYPE[:SPACING][:be]");
  cmd->callback([p, &g] {
    auto& o = p->o;
    if (p->classes == "auto") {
      o.classes = 0;
    } else {
      size_t used = 0;
      try {
        o.classes = std::stoi(p->classes, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used == 0 || used != p->classes.size())
        throw Error("--classes: \"" + p->classes + "\" is neither a number nor auto");
      limits::require("--classes", o.classes, limits::kClasses);
    }
    if (o.auto_min > o.auto_max)
      throw Error("--auto-range: " + std::to_string(o.auto_min) + " is above --auto-max " +
                  std::to_string(o.auto_max));
    if (p->covariance != "full" && p->covariance != "diag" && p->covariance != "tied" &&
        p->covariance != "auto")
      throw Error("--covariance: \"" + p->covariance + "\" (full, diag, tied or auto)");
    o.covariance_auto = p->covariance == "auto";
    o.covariance = p->covariance == "full"   ? Covariance::Full
                   : p->covariance == "tied" ? Covariance::Tied
                                             : Covariance::Diagonal;
    if (p->init != "best" && p->init != "channel" && p->init != "kmeans")
      throw Error("--init: \"" + p->init + "\" (best, channel or kmeans)");
    o.init = p->init == "best" ? Init::Best : p->init == "channel" ? Init::Channel : Init::KMeans;
    o.init_channel = p->init_channel - 1;
    o.bias = parse_bias_mode(p->bias, "--bias");
    o.bias_shared = p->bias_field == "shared";
    o.outliers.mode = parse_outlier_mode(p->outliers, "--outliers");
    o.outliers.channel = p->lesion_channel - 1;
    o.partial_volume = parse_partial_volume_mode(p->partial_volume, "--partial-volume");
    o.ensemble = parse_ensemble_mode(p->ensemble, "--ensemble");
    o.neighbourhood.weighting = parse_weighting(p->weighting);
    o.storage = parse_probability_type(p->storage);
    if (!p->means.empty()) o.init_means = parse_means(p->means);
    StudyOptions so;
    if (!p->raw.empty()) so.raw_spec = parse_raw_spec(p->raw);
    const Interpolation method = parse_interpolation(p->interpolation);
    GridOptions go;
    go.same_frame = p->same_frame;
    for (const std::string& t : p->transforms) go.transforms.push_back(parse_volume_transform(t));
    Progress progress("classify", 4, g.quiet);
    progress.step("reading " + std::to_string(p->files.size()) + " channels");
    Study study = load_study_on_grids(p->files, p->mask, so, go);
    const bool resampling = on_own_grids(study) || !p->grid.empty();
    progress.step(resampling ? "opening the OpenCL device, resampling onto the reference grid"
                             : "opening the OpenCL device");
    auto device = Device::open(g.device);
    if (resampling) {
      const Grid ref = reference_grid(study, p->grid);
      study = resample_study(*device, study, ref, method);
    }
    progress.step("EM on " + device->info().name);
    const Classification c = classify(*device, study, o);
    progress.step("writing results");
    const auto files = write_classification(*device, c, p->out);
    progress.done();
    for (const auto& w : c.warnings) warn(w);
    std::printf(
        "voxfuse classify: K=%d, %d iterations (%s), %lld voxels, %.2f s in EM; wrote %zu files to "
        "%s\n",
        c.classes, c.iterations, c.converged ? "converged" : "not converged",
        (long long)c.masked_voxels, c.seconds.at("em"), files.size(), p->out.c_str());
  });
}

}  // namespace voxfuse::cli
