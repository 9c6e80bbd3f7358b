// bench/classify: speed and accuracy of the neighbourhood-weighted mixture.
//   bench_classify speed     ms per EM iteration (E-step + statistics + host M-step) and
//                            Mvoxel/s on SRI24 (n=3, K=3) and a synthetic 256^3 study (n=3, K=4),
//                            plain, weighted, weighted with the bias field's step and weighted
//                            with the outlier class on the last channel (the
//                            model's figures are the E-step's), with achieved GB/s and GFLOP/s from
//                            a model of the kernels' traffic and arithmetic, and the outlier
//                            class's cost as the ratio of alternating weighted iterations with
//                            and without it. In the same run (unless --no-peers):
//                            scikit-learn on the SRI24 voxels.
//   bench_classify accuracy  Dice per tissue on SRI24 for T1 alone and T1+PD+T2, plain and
//                            weighted, under noise 0/5/10% and bias 0/30% (bench/peers/common.py
//                            formulas).
//   bench_classify agreement Dice of the argmax and fraction MAE against the fuzzy truth of
//                            BrainWeb (T1) and the ICBM152 prior maps (T1+T2+PD).
//   bench_classify storage   what u16 / u8 probability maps cost in Dice, error and bytes.
//   bench_classify sweep     the same for strengths, neighbourhoods and self-inclusion of the
//                            neighbourhood term (how the defaults were chosen).
//   bench_classify front     mean Dice against seconds per fit on SRI24 (T1+PD+T2) for the
//                            plain mixture, the weighted one at several strengths and
//                            neighbourhoods, iteration caps, u8/u16 maps and initialisation
//                            subsamples (the speed/accuracy front; --reps N, --quick).
//   bench_classify stability Dice under noise 0-15 % and bias 0-40 % on SRI24 (T1, T1+PD+T2)
//                            and against the kidney phantom's tissue contrast, for the
//                            product's k-means (em::kmeans_labels), the plain and the weighted
//                            mixture (--quick: fewer points).
//   bench_classify ensemble  the channel-subset ensemble (off, marginal, refit) on SRI24
//                            T1+PD+T2 (Dice per tissue against its labels) and ICBM152 (Dice of
//                            the argmax against the priors' argmax): the fit's seconds and the
//                            ensemble stage's, medians of --reps rounds whose modes alternate.
// Usage: bench_classify [MODE] [--quick] [--reps N] [--no-peers]   (MODE: speed by default)
// Prints one JSON object. Data: $VOXFUSE_DATA or ../shared/data.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <random>
#include <string>

#include "bench_util.hpp"
#include "classify/em_internal.hpp"
#include "voxfuse/classify.hpp"
#include "voxfuse/degrade.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/io.hpp"
#include "voxfuse/phantom.hpp"

using namespace voxfuse;

namespace {

std::string data_dir() {
  const char* e = std::getenv("VOXFUSE_DATA");
  return e && *e ? e : std::string(VOXFUSE_SOURCE_DIR) + "/../shared/data";
}

Study sri24(const std::vector<std::string>& names) {
  const std::string d = data_dir() + "/sri24/";
  std::vector<std::string> paths;
  for (const auto& n : names) paths.push_back(d + n + ".nii.gz");
  return load_study(paths, d + "tissues.nii.gz");
}

// Background plus three spherical blobs, n = 3 channels, noise sd 20 (like the peers' study).
Study synthetic(int64_t side) {
  Grid g;
  g.dims = {side, side, side};
  const double means[4][3] = {{100, 300, 200}, {400, 150, 500}, {700, 600, 300}, {250, 800, 650}};
  std::mt19937_64 rng(1);
  std::normal_distribution<float> nd(0, 20);
  std::vector<std::vector<float>> ch(3, std::vector<float>(g.voxels()));
  for (int64_t z = 0, i = 0; z < side; ++z)
    for (int64_t y = 0; y < side; ++y)
      for (int64_t x = 0; x < side; ++x, ++i) {
        const double u = double(x) / side, v = double(y) / side, w = double(z) / side;
        int k = 0;
        if ((u - .3) * (u - .3) + (v - .3) * (v - .3) + (w - .5) * (w - .5) < .04) k = 1;
        if ((u - .7) * (u - .7) + (v - .4) * (v - .4) + (w - .5) * (w - .5) < .05) k = 2;
        if ((u - .5) * (u - .5) + (v - .75) * (v - .75) + (w - .4) * (w - .4) < .03) k = 3;
        for (int c = 0; c < 3; ++c) ch[c][i] = float(means[k][c]) + nd(rng);
      }
  std::vector<Volume> vols;
  for (auto& c : ch) vols.push_back(Volume::from_float(g, c));
  return make_study(std::move(vols), {"a", "b", "c"});
}

// Model of one voxel-iteration: DRAM bytes (stencil reads served by cache) and flops.
void cost_model(int n, int K, Covariance cov, int neighbours, double* bytes, double* flops) {
  *bytes = 8.0 * n + 8 + 12.0 * K;
  const double maha = cov == Covariance::Diagonal ? 3.0 * n : n * (n + 1.0) + n;
  const double second = cov == Covariance::Diagonal ? n : n * (n + 1) / 2.0;
  *flops = K * (maha + 4 + 20)                // Gaussian terms, exp and log-sum-exp
           + K * (2.0 * neighbours + 12)      // neighbourhood mean and its log / mix
           + K * (1 + 2.0 * n + 2 * second);  // statistics
}

// One fit's EM on the device, iterated: E-step, statistics, host M-step (with the outlier
// class's M-step where it has one) and, where channels are biased, the bias field's step.
struct SpeedRun {
  SpeedRun(Device& dev, const em::Data& d, const em::Model& m0, const ClassifyOptions& o,
           Weighting weighting, int outlier, bool bias)
      : o(o),
        outlier(outlier),
        m(outlier >= 0 ? em::with_outlier(m0, outlier, o.covariance, o.outliers) : m0),
        nb(neighbourhood(weighting)),
        em_dev(dev, d, m.K, o.covariance, nb, outlier),
        biased(bias ? em::bias_channels(d) : std::vector<int>{}),
        n(d.n) {
    if (!biased.empty()) field = em::bias_field(d, o.bias_order, biased);
  }
  static NeighbourhoodOptions neighbourhood(Weighting w) {
    NeighbourhoodOptions nb;
    nb.weighting = w;
    return nb;
  }
  // Seconds of iteration `it` (the first one starts from the model, not from posteriors).
  double iterate(int it) {
    const double t0 = bench::now_s();
    em_dev.estep(m, it > 0);
    m = outlier >= 0
            ? em::outlier_mstep(em_dev.statistics(), m, o.covariance, o.covariance_floor,
                                o.outliers, nullptr, nullptr)
            : em::mstep(em_dev.statistics(), m, o.covariance, o.covariance_floor, nullptr, nullptr);
    if (!biased.empty()) {
      em::bias_step(&field, em_dev.bias_terms(m, field), n);
      em_dev.apply_bias(field);
    }
    return bench::now_s() - t0;
  }
  const ClassifyOptions& o;
  const int outlier;
  em::Model m;
  const NeighbourhoodOptions nb;
  em::DeviceEm em_dev;
  const std::vector<int> biased;
  const int n;
  em::BiasField field;
};

void speed_case(Device& dev, const char* name, const Study& st, int K, bool first) {
  ClassifyOptions o;
  o.classes = K;
  o.init_restarts = 1;
  std::vector<std::string> warn;
  const em::Data d = em::prepare(st, &warn);
  const em::Model m0 = em::initialise(d, K, o, &warn);
  std::printf(
      "%s    {\"study\": \"%s\", \"voxels\": %lld, \"channels\": %d, \"classes\": %d, \"runs\": "
      "[\n",
      first ? "" : ",\n", name, (long long)d.voxels, d.n, K);
  // Plain, weighted, weighted with the bias field's step after each M-step (--bias), and
  // weighted with the outlier class on the last channel (--outliers: K tissues + 1).
  const Weighting ws[] = {Weighting::None, Weighting::Prior, Weighting::Prior, Weighting::Prior};
  constexpr int kIterations = 12, kWarmUp = 2;
  for (int wi = 0; wi < 4; ++wi) {
    SpeedRun run(dev, d, m0, o, ws[wi], wi == 3 ? d.n - 1 : -1, wi == 2);
    std::vector<double> t;
    for (int it = 0; it < kIterations; ++it) {
      const double s = run.iterate(it);
      if (it >= kWarmUp) t.push_back(s);
    }
    const auto s = bench::stats(t);
    double bytes = 0, flops = 0;
    cost_model(d.n, run.m.K, o.covariance, ws[wi] == Weighting::None ? 0 : 26, &bytes, &flops);
    const double vps = d.voxels / s.median;
    std::printf(
        "      {\"weighting\": \"%s\", \"bias_channels\": %zu, \"outlier_class\": %s, "
        "\"ms_per_iteration\": {\"min\": "
        "%.2f, \"median\": %.2f, \"n\": %d}, \"Mvoxel_per_s\": %.1f, \"GB_per_s\": %.2f, "
        "\"GFLOP_per_s\": %.2f, \"model_bytes_per_voxel\": %.0f, \"model_flops_per_voxel\": "
        "%.0f}%s\n",
        weighting_name(ws[wi]), run.biased.size(), run.outlier >= 0 ? "true" : "false", s.min * 1e3,
        s.median * 1e3, s.n, vps * 1e-6, vps * bytes * 1e-9, vps * flops * 1e-9, bytes, flops,
        wi < 3 ? "," : "");
  }
  // What the outlier class costs, as the ratio of the weighted iteration with it to the one
  // without, the two fits alternating iteration by iteration: each pair runs within
  // milliseconds, so the machine's drift (here as large as the effect) cancels out.
  SpeedRun with(dev, d, m0, o, Weighting::Prior, d.n - 1, false);
  SpeedRun without(dev, d, m0, o, Weighting::Prior, -1, false);
  std::vector<double> ratio;
  for (int it = 0; it < kIterations; ++it) {
    const double a = without.iterate(it), b = with.iterate(it);
    if (it >= kWarmUp) ratio.push_back(b / a);
  }
  const auto r = bench::stats(ratio);
  std::sort(ratio.begin(), ratio.end());
  std::printf(
      "    ], \"outlier_class_over_prior\": {\"min\": %.2f, \"median\": %.2f, \"max\": %.2f, "
      "\"n\": %d, \"how\": \"per alternating pair of weighted iterations, with the outlier "
      "class over without\"}}",
      r.min, r.median, ratio.back(), r.n);
}

double mean3(const double* d) {
  return (d[0] + d[1] + d[2]) / 3;
}

// One classification setting of the sweeps.
struct Variant {
  Weighting weighting;
  double strength;
  int connectivity;
  bool self;
};

void run_grid(Device& dev, const std::vector<Variant>& variants,
              const std::vector<std::pair<double, double>>& degradations, const char* key) {
  const std::vector<std::vector<std::string>> sets = {{"spgr"}, {"spgr", "erly", "late"}};
  bool first = true;
  std::printf("  \"%s\": [\n", key);
  for (const auto& set : sets) {
    const Study clean = sri24(set);
    const Volume truth = *clean.mask;
    for (const auto& [nz, bz] : degradations) {
      const Study st = (nz > 0 || bz > 0) ? degrade(clean, {nz, bz, 1}) : clean;
      for (const Variant& v : variants) {
        ClassifyOptions o;
        o.classes = 3;
        o.neighbourhood.weighting = v.weighting;
        o.neighbourhood.strength = v.strength;
        o.neighbourhood.connectivity = v.connectivity;
        o.neighbourhood.include_self = v.self;
        const double t0 = bench::now_s();
        const Classification c = classify(dev, st, o);
        const double secs = bench::now_s() - t0;
        double d[3];
        for (int k = 0; k < 3; ++k) d[k] = dice(c.labels, truth, k + 1);
        std::printf(
            "%s    {\"channels\": %zu, \"noise_pct\": %g, \"bias_pct\": %g, \"weighting\": \"%s\", "
            "\"strength\": %g, \"connectivity\": %d, \"include_self\": %s, "
            "\"dice\": {\"CSF\": %.3f, \"GM\": %.3f, \"WM\": %.3f, \"mean\": %.3f}, "
            "\"iterations\": %d, \"seconds\": %.2f}",
            first ? "" : ",\n", set.size(), nz, bz, weighting_name(v.weighting), v.strength,
            v.connectivity, v.self ? "true" : "false", d[0], d[1], d[2], mean3(d), c.iterations,
            secs);
        std::fflush(stdout);
        first = false;
      }
    }
  }
  std::printf("\n  ]");
}

// The table: every weighting at one strength, noise 0/5/10 x bias 0/30.
void accuracy(Device& dev) {
  std::vector<std::pair<double, double>> deg;
  for (double nz : {0.0, 5.0, 10.0})
    for (double bz : {0.0, 30.0}) deg.emplace_back(nz, bz);
  run_grid(dev,
           {{Weighting::None, 0, 26, false},
            {Weighting::Paper, 1.0, 26, false},
            {Weighting::Prior, 0.5, 26, false},
            {Weighting::Potts, 1.0, 26, false}},
           deg, "accuracy");
}

// How the defaults were chosen: strengths, neighbourhoods and the voxel itself.
void sweep(Device& dev) {
  run_grid(dev,
           {{Weighting::Prior, 0.25, 26, false},
            {Weighting::Prior, 0.5, 26, false},
            {Weighting::Prior, 0.75, 26, false},
            {Weighting::Prior, 0.5, 6, false},
            {Weighting::Prior, 0.5, 26, true},
            {Weighting::Paper, 0.5, 26, false},
            {Weighting::Potts, 0.5, 26, false}},
           {{0, 0}, {5, 30}, {10, 0}}, "sweep");
}

// Agreement with fuzzy truth: Dice of the argmax and mean absolute error of the fractions,
// inside the mask, for BrainWeb (T1, fuzzy maps 0-255) and ICBM152 (T1+T2+PD, prior maps).
void agreement_case(Device& dev, const char* name, Study st, const std::vector<Volume>& fuzzy,
                    double scale, bool first) {
  const int64_t G = st.grid.voxels();
  std::vector<float> mask(G), truth(G);
  for (int64_t i = 0; i < G; ++i) {
    float sum = 0, best = -1;
    for (size_t k = 0; k < fuzzy.size(); ++k) {
      const float f = fuzzy[k].value(i) / scale;
      sum += f;
      if (f > best) best = f, truth[i] = float(k + 1);
    }
    mask[i] = sum > 0.5f;
    if (!mask[i]) truth[i] = 0;
  }
  st.mask = Volume::from_float_as(st.grid, mask, DataType::U8);
  ClassifyOptions o;
  o.classes = static_cast<int>(fuzzy.size());
  const Classification c = classify(dev, st, o);
  const Volume t = Volume::from_float_as(st.grid, truth, DataType::U8);
  double mae = 0;
  int64_t n = 0;
  for (int64_t i = 0; i < G; ++i) {
    if (!mask[i]) continue;
    for (int k = 0; k < c.classes; ++k)
      mae += std::fabs(c.probabilities[k * G + i] - fuzzy[k].value(i) / scale);
    n += c.classes;
  }
  std::printf("%s    {\"study\": \"%s\", \"channels\": %zu, \"voxels\": %lld, \"dice_argmax\": [",
              first ? "" : ",\n", name, st.channels.size(), (long long)c.masked_voxels);
  for (int k = 1; k <= c.classes; ++k)
    std::printf("%s%.3f", k > 1 ? ", " : "", dice(c.labels, t, k));
  std::printf("], \"fraction_mae\": %.4f}", mae / double(n));
}

void agreement(Device& dev) {
  const std::string d = data_dir();
  std::printf("  \"agreement\": [\n");
  RawSpec spec = parse_raw_spec("91x109x91:u8");
  const std::string bw = d + "/brainweb_mritc/";
  std::vector<Volume> bw_f;
  for (const char* t : {"csf", "gm", "wm"}) bw_f.push_back(read_raw(bw + t + ".rawb.gz", spec));
  agreement_case(dev, "brainweb_mritc", make_study({read_raw(bw + "t1.rawb.gz", spec)}, {"t1"}),
                 bw_f, 255.0, true);
  const std::string ic = d + "/icbm152_avg152/";
  std::vector<Volume> ic_f;
  for (const char* t : {"csf", "grey", "white"})
    ic_f.push_back(read_nifti(ic + "toolbox_FieldMap/" + t + ".nii"));
  agreement_case(dev, "icbm152_avg152",
                 load_study({ic + "canonical/avg152T1.nii", ic + "canonical/avg152T2.nii",
                             ic + "canonical/avg152PD.nii"}),
                 ic_f, 1.0, false);
  std::printf("\n  ]");
}

// The ensemble modes on one study, rounds alternating between them: Dice per class against
// `truth` (labels 1..K inside the mask), the median total and ensemble seconds.
void ensemble_case(Device& dev, const char* name, const Study& st, const Volume& truth, int K,
                   int reps, bool first) {
  const EnsembleMode modes[] = {EnsembleMode::Off, EnsembleMode::Marginal, EnsembleMode::Refit};
  std::vector<double> total[3], stage[3];
  Classification last[3];
  for (int r = 0; r < reps + 1; ++r)  // round 0 builds the kernels and is not timed
    for (int m = 0; m < 3; ++m) {
      ClassifyOptions o;
      o.classes = K;
      o.ensemble = modes[m];
      last[m] = classify(dev, st, o);
      if (r == 0) continue;
      total[m].push_back(last[m].seconds.at("total"));
      stage[m].push_back(last[m].seconds.count("ensemble") ? last[m].seconds.at("ensemble") : 0);
    }
  for (int m = 0; m < 3; ++m) {
    std::printf("%s    {\"study\": \"%s\", \"ensemble\": \"%s\", \"dice\": [",
                first && m == 0 ? "" : ",\n", name, ensemble_name(modes[m]));
    double mean = 0;
    for (int k = 1; k <= K; ++k) {
      const double d = dice(last[m].labels, truth, k);
      mean += d / K;
      std::printf("%s%.4f", k > 1 ? ", " : "", d);
    }
    std::printf(
        "], \"mean_dice\": %.4f, \"subsets\": %zu, \"seconds_total\": %.3f, "
        "\"seconds_ensemble\": %.3f, \"rounds\": %d}",
        mean, last[m].ensemble.size(), bench::stats(total[m]).median, bench::stats(stage[m]).median,
        reps);
  }
}

void ensemble(Device& dev, int reps) {
  const std::string d = data_dir();
  std::printf("  \"ensemble\": [\n");
  const Study sri = sri24({"spgr", "erly", "late"});
  ensemble_case(dev, "sri24", sri, *sri.mask, 3, reps, true);
  // ICBM152: the mask where the priors add up to more than 0.5, the truth their argmax.
  const std::string ic = d + "/icbm152_avg152/";
  Study st = load_study({ic + "canonical/avg152T1.nii", ic + "canonical/avg152T2.nii",
                         ic + "canonical/avg152PD.nii"});
  std::vector<Volume> pri;
  for (const char* t : {"csf", "grey", "white"})
    pri.push_back(read_nifti(ic + "toolbox_FieldMap/" + t + ".nii"));
  const int64_t G = st.grid.voxels();
  std::vector<float> mask(G), truth(G);
  for (int64_t i = 0; i < G; ++i) {
    float sum = 0, best = -1;
    for (size_t k = 0; k < pri.size(); ++k) {
      const float f = pri[k].value(i);
      sum += f;
      if (f > best) best = f, truth[i] = float(k + 1);
    }
    mask[i] = sum > 0.5f;
    if (!mask[i]) truth[i] = 0;
  }
  st.mask = Volume::from_float_as(st.grid, mask, DataType::U8);
  ensemble_case(dev, "icbm152_avg152", st, Volume::from_float_as(st.grid, truth, DataType::U8), 3,
                reps, false);
  std::printf("\n  ]");
}

// What u16 / u8 probability storage costs: Dice of the argmax of the stored maps against the
// truth, the largest error of a probability, bytes per voxel and the written .nii.gz sizes.
void storage(Device& dev) {
  const Study st = sri24({"spgr", "erly", "late"});
  const Volume truth = *st.mask;
  std::printf("  \"storage\": [\n");
  const ProbabilityType types[] = {ProbabilityType::F32, ProbabilityType::U16, ProbabilityType::U8};
  const char* names[] = {"f32", "u16", "u8"};
  for (int ti = 0; ti < 3; ++ti) {
    ClassifyOptions o;
    o.storage = types[ti];
    const Classification c = classify(dev, st, o);
    const int64_t G = c.grid.voxels();
    const double scale = ti == 1 ? 65535.0 : 255.0;
    std::vector<float> lab(G, 0.0f);
    double max_err = 0;
    for (int64_t i = 0; i < G; ++i) {
      if (!c.labels.bytes[i]) continue;
      int best = 0;
      for (int k = 0; k < c.classes; ++k) {
        const double q = ti == 0 ? c.probabilities[k * G + i] : c.quantised[k * G + i] / scale;
        max_err = std::max(max_err, std::fabs(q - c.probabilities[k * G + i]));
        const double qb =
            ti == 0 ? c.probabilities[best * G + i] : c.quantised[best * G + i] / scale;
        if (q > qb) best = k;
      }
      lab[i] = float(best + 1);
    }
    const Volume l = Volume::from_float_as(c.grid, lab, DataType::U8);
    const std::string dir = "/tmp/voxfuse-bench-storage-" + std::string(names[ti]);
    const auto files = write_classification(dev, c, dir);
    long bytes = 0;
    for (int k = 0; k < c.classes; ++k)
      bytes += static_cast<long>(std::filesystem::file_size(files[k]));
    std::filesystem::remove_all(dir);
    std::printf(
        "%s    {\"type\": \"%s\", \"bytes_per_voxel_per_class\": %d, \"max_probability_error\": "
        "%.6f, "
        "\"dice\": [%.4f, %.4f, %.4f], \"prob_files_bytes\": %ld}",
        ti ? ",\n" : "", names[ti],
        ti == 0   ? 4
        : ti == 1 ? 2
                  : 1,
        max_err, dice(l, truth, 1), dice(l, truth, 2), dice(l, truth, 3), bytes);
  }
  std::printf("\n  ]");
}

// scikit-learn's GaussianMixture on the same SRI24 voxels (bench/peers/sklearn_gmm.py), in
// this run; its JSON is embedded as is. Empty when Debian's Python or sklearn is missing.
std::string sklearn_peer(const std::string& args = "--quick") {
  const std::string script = std::string(VOXFUSE_SOURCE_DIR) + "/bench/peers/sklearn_gmm.py";
  const std::string cmd = "VOXFUSE_DATA='" + data_dir() + "' /usr/bin/python3 '" + script + "' " +
                          args + " 2>/dev/null";
  std::unique_ptr<FILE, int (*)(FILE*)> pipe(popen(cmd.c_str(), "r"), pclose);
  if (!pipe) return "";
  std::string out;
  char buf[4096];
  while (size_t n = std::fread(buf, 1, sizeof buf, pipe.get())) out.append(buf, n);
  return out.find('{') == std::string::npos ? "" : out;
}

// Labels 1..K from the stored maps: the argmax of the quantised values for u8/u16 (what a
// reader of the files gets), the classifier's own labels for f32.
Volume stored_labels(const Classification& c) {
  if (c.options.storage == ProbabilityType::F32) return c.labels;
  const int64_t G = c.grid.voxels();
  std::vector<float> lab(G, 0.0f);
  for (int64_t i = 0; i < G; ++i) {
    if (!c.labels.bytes[i]) continue;
    int best = 0;
    for (int k = 1; k < c.classes; ++k)
      if (c.quantised[k * G + i] > c.quantised[best * G + i]) best = k;
    lab[i] = float(best + 1);
  }
  return Volume::from_float_as(c.grid, lab, DataType::U8);
}

std::string sklearn_peer(const std::string& args);

struct FrontCase {
  std::string group, label;
  ClassifyOptions o;
};

// The speed/accuracy front: every case is a whole fit (initialisation, EM, results) timed
// `reps` times; Dice of the (stored) labels against the SRI24 tissues.
void front(Device& dev, int reps, bool quick) {
  const Study st = sri24({"spgr", "erly", "late"});
  const Volume truth = *st.mask;
  std::vector<FrontCase> cases;
  auto add = [&](const std::string& group, const std::string& label, auto edit) {
    FrontCase f{group, label, {}};
    f.o.classes = 3;
    edit(f.o);
    cases.push_back(f);
  };
  add("plain", "plain", [](ClassifyOptions& o) { o.neighbourhood.weighting = Weighting::None; });
  for (int conn : {26, 6})
    for (double s : quick ? std::vector<double>{0.5} : std::vector<double>{0.25, 0.5, 0.75})
      add("prior-" + std::to_string(conn),
          "prior s=" + std::to_string(s).substr(0, 4) + " " + std::to_string(conn) + "-nb",
          [&](ClassifyOptions& o) {
            o.neighbourhood.strength = s;
            o.neighbourhood.connectivity = conn;
          });
  if (!quick) {
    add("paper", "paper s=0.5", [](ClassifyOptions& o) {
      o.neighbourhood.weighting = Weighting::Paper;
      o.neighbourhood.strength = 0.5;
    });
    add("potts", "potts s=0.5", [](ClassifyOptions& o) {
      o.neighbourhood.weighting = Weighting::Potts;
      o.neighbourhood.strength = 0.5;
    });
  }
  for (int it : quick ? std::vector<int>{5, 20} : std::vector<int>{3, 5, 10, 20, 40}) {
    add("iterations-prior", "prior, max " + std::to_string(it) + " it",
        [&](ClassifyOptions& o) { o.max_iterations = it; });
    add("iterations-plain", "plain, max " + std::to_string(it) + " it", [&](ClassifyOptions& o) {
      o.max_iterations = it;
      o.neighbourhood.weighting = Weighting::None;
    });
  }
  add("storage", "prior, u8 maps", [](ClassifyOptions& o) { o.storage = ProbabilityType::U8; });
  if (!quick)
    add("storage", "prior, u16 maps", [](ClassifyOptions& o) { o.storage = ProbabilityType::U16; });
  for (int64_t sub : quick ? std::vector<int64_t>{5000} : std::vector<int64_t>{5000, 20000, 200000})
    add("init", "prior, init " + std::to_string(sub / 1000) + "k x4",
        [&](ClassifyOptions& o) { o.init_subsample = sub; });
  for (int64_t sub : quick ? std::vector<int64_t>{5000} : std::vector<int64_t>{5000, 60000})
    add("init", "prior, init " + std::to_string(sub / 1000) + "k x1", [&](ClassifyOptions& o) {
      o.init_subsample = sub;
      o.init_restarts = 1;
    });

  std::printf("  \"study\": \"sri24\",\n  \"channels\": [\"spgr\", \"erly\", \"late\"],\n");
  std::printf("  \"front\": [\n");
  std::vector<std::string> built;
  for (size_t ci = 0; ci < cases.size(); ++ci) {
    const FrontCase& f = cases[ci];
    // A short untimed fit per kernel variant first, so no case pays for a program build.
    const auto& nb0 = f.o.neighbourhood;
    const std::string variant = std::to_string(int(nb0.weighting)) + "/" +
                                std::to_string(nb0.connectivity) + "/" +
                                std::to_string(int(f.o.storage));
    if (std::find(built.begin(), built.end(), variant) == built.end()) {
      ClassifyOptions w = f.o;
      w.max_iterations = 2;
      w.init_subsample = 1000;
      w.init_restarts = 1;
      classify(dev, st, w);
      built.push_back(variant);
    }
    std::vector<double> t, em_t, init_t;
    double d[3] = {0, 0, 0};
    int iterations = 0;
    int64_t voxels = 0;
    for (int r = 0; r < reps; ++r) {
      const double t0 = bench::now_s();
      const Classification c = classify(dev, st, f.o);
      t.push_back(bench::now_s() - t0);
      em_t.push_back(c.seconds.at("em"));
      init_t.push_back(c.seconds.at("initialise"));
      if (r == 0) {
        const Volume l = stored_labels(c);
        for (int k = 0; k < 3; ++k) d[k] = dice(l, truth, k + 1);
        iterations = c.iterations;
        voxels = c.masked_voxels;
      }
    }
    const auto s = bench::stats(t), se = bench::stats(em_t), si = bench::stats(init_t);
    const auto& nb = f.o.neighbourhood;
    std::printf(
        "%s    {\"group\": \"%s\", \"label\": \"%s\", \"weighting\": \"%s\", \"strength\": %g, "
        "\"connectivity\": %d, \"max_iterations\": %d, \"storage\": \"%s\", "
        "\"init_subsample\": %lld, \"init_restarts\": %d, \"voxels\": %lld, \"iterations\": %d, "
        "\"seconds\": {\"min\": %.3f, \"median\": %.3f, \"n\": %d}, "
        "\"em_seconds_median\": %.3f, \"init_seconds_median\": %.3f, "
        "\"dice\": {\"CSF\": %.4f, \"GM\": %.4f, \"WM\": %.4f, \"mean\": %.4f}}",
        ci ? ",\n" : "", f.group.c_str(), f.label.c_str(), weighting_name(nb.weighting),
        nb.weighting == Weighting::None ? 0.0 : nb.strength, nb.connectivity, f.o.max_iterations,
        f.o.storage == ProbabilityType::F32   ? "f32"
        : f.o.storage == ProbabilityType::U16 ? "u16"
                                              : "u8",
        (long long)f.o.init_subsample, f.o.init_restarts, (long long)voxels, iterations, s.min,
        s.median, s.n, se.median, si.median, d[0], d[1], d[2], mean3(d));
    std::fflush(stdout);
  }
  std::printf("\n  ]");
}

// Dice per tissue 1..T under the one-to-one assignment of classes 1..C (C >= T) to tissues
// that maximises their sum (the phantom's classes are not ordered by the first channel like
// its tissue labels, and a class left over, such as a partial-volume class, counts as wrong).
void best_assignment_dice(const Volume& labels, const Volume& truth, int C, int T,
                          std::vector<double>* per_tissue) {
  const int64_t G = labels.voxels();
  std::vector<std::vector<int64_t>> both(C + 1, std::vector<int64_t>(T + 1, 0));
  std::vector<int64_t> nl(C + 1, 0), nt(T + 1, 0);
  for (int64_t i = 0; i < G; ++i) {
    const int a = labels.bytes[i], b = truth.bytes[i];
    if (a > C || b > T) continue;
    ++both[a][b], ++nl[a], ++nt[b];
  }
  std::vector<int> perm(C);
  for (int k = 0; k < C; ++k) perm[k] = k + 1;
  double best = -1;
  do {  // tissue t gets class perm[t - 1]
    double sum = 0;
    std::vector<double> per(T);
    for (int t = 1; t <= T; ++t) {
      const int c = perm[t - 1];
      const int64_t s = nl[c] + nt[t];
      per[t - 1] = s ? 2.0 * both[c][t] / double(s) : 1.0;
      sum += per[t - 1];
    }
    if (sum > best) best = sum, *per_tissue = per;
  } while (std::next_permutation(perm.begin(), perm.end()));
}

// One method on one study: Dice per tissue (CSF/GM/WM order, or best permutation for the
// phantom) and seconds.
struct MethodResult {
  std::vector<double> dice;
  double seconds = 0;
};

MethodResult run_method(Device& dev, const Study& st, int K, const std::string& method,
                        int permute_tissues) {
  const Volume& truth = *st.mask;
  const double t0 = bench::now_s();
  Volume labels;
  if (method == "kmeans") {
    std::vector<std::string> warn;
    const em::Data d = em::prepare(st, &warn);
    const auto l = em::kmeans_labels(d, K, 1);
    std::vector<float> lab(st.grid.voxels(), 0.0f);
    for (int64_t v = 0; v < d.voxels; ++v) lab[d.grid_index[v]] = l[v];
    labels = Volume::from_float_as(st.grid, lab, DataType::U8);
  } else {
    ClassifyOptions o;
    o.classes = K;
    if (method == "plain") o.neighbourhood.weighting = Weighting::None;
    labels = classify(dev, st, o).labels;
  }
  MethodResult r;
  r.seconds = bench::now_s() - t0;
  if (permute_tissues) {
    best_assignment_dice(labels, truth, K, permute_tissues, &r.dice);
  } else {
    for (int k = 1; k <= K; ++k) r.dice.push_back(dice(labels, truth, k));
  }
  return r;
}

void print_result(bool first, const char* what, double value, const char* set,
                  const std::string& method, const MethodResult& r, const char* names) {
  double mean = 0;
  for (double x : r.dice) mean += x / r.dice.size();
  std::printf("%s    {\"%s\": %g, \"channels\": \"%s\", \"method\": \"%s\", \"dice\": [",
              first ? "" : ",\n", what, value, set, method.c_str());
  for (size_t k = 0; k < r.dice.size(); ++k) std::printf("%s%.4f", k ? ", " : "", r.dice[k]);
  std::printf("], \"tissues\": %s, \"mean_dice\": %.4f, \"seconds\": %.2f}", names, mean,
              r.seconds);
  std::fflush(stdout);
}

void stability(Device& dev, bool quick) {
  const char* methods[] = {"kmeans", "plain", "prior"};
  const std::vector<double> noises =
      quick ? std::vector<double>{0, 7.5, 15} : std::vector<double>{0, 2.5, 5, 7.5, 10, 12.5, 15};
  // Bias 0 is noise 0: the chart takes that point from the noise axis.
  const std::vector<double> biases =
      quick ? std::vector<double>{40} : std::vector<double>{10, 20, 30, 40};
  const char* sri_names = "[\"CSF\", \"GM\", \"WM\"]";
  const std::vector<std::pair<const char*, std::vector<std::string>>> sets = {
      {"T1", {"spgr"}}, {"T1+PD+T2", {"spgr", "erly", "late"}}};
  for (int axis = 0; axis < 2; ++axis) {
    const char* key = axis == 0 ? "noise" : "bias";
    std::printf("%s  \"%s\": [\n", axis ? ",\n" : "", key);
    bool first = true;
    for (const auto& [set, names] : sets) {
      if (quick && names.size() == 1) continue;  // --quick: three channels only
      const Study clean = sri24(names);
      for (double v : axis == 0 ? noises : biases) {
        const Degradation dg{axis == 0 ? v : 0.0, axis == 1 ? v : 0.0, 1};
        const Study st = v > 0 ? degrade(clean, dg) : clean;
        for (const char* m : methods) {
          print_result(first, axis == 0 ? "noise_pct" : "bias_pct", v, set, m,
                       run_method(dev, st, 3, m, 0), sri_names);
          first = false;
        }
      }
    }
    std::printf("\n  ]");
  }
  // The kidney phantom (three phases, fat + kidney mask), its contrast scaled. K = 5: with
  // K = 4 every method spends a class on the fat / soft-tissue partial-volume voxels at the
  // mask's edge and merges cortex and medulla, at full contrast already.
  std::printf(",\n  \"contrast\": [\n");
  bool first = true;
  for (double c : quick ? std::vector<double>{1, 0.35, 0.12}
                        : std::vector<double>{1, 0.5, 0.35, 0.25, 0.18, 0.12}) {
    PhantomParams p;
    p.contrast = c;
    Phantom ph = make_phantom(p);
    // Truth labels 1..4 inside the mask (the mask is fat and kidney).
    Study st = ph.study;
    st.mask = ph.labels;
    for (const char* m : methods) {
      print_result(first, "contrast", c, "unenhanced+nephrographic+excretory", m,
                   run_method(dev, st, 5, m, 4),
                   "[\"fat\", \"cortex\", \"medulla\", \"collecting\"]");
      first = false;
    }
  }
  std::printf(
      "\n  ],\n  \"phantom\": {\"dims\": [132, 119, 155], \"noise_hu\": %.1f, "
      "\"classes\": 5, \"mapping\": \"best one-to-one assignment of 4 of the 5 classes\"}",
      PhantomParams{}.noise_hu);
}

}  // namespace

int main(int argc, char** argv) {
  std::string mode = "speed";
  bool quick = false, no_peers = false;
  int reps = 3;
  CLI::App app{"Speed and accuracy of the neighbourhood-weighted mixture; prints JSON.",
               "bench_classify"};
  app.add_option("mode", mode,
                 "speed (ms per EM iteration, SRI24 and 256^3, with scikit-learn), speed-sri24 "
                 "(SRI24 only), accuracy, sweep, agreement, storage, front, stability or "
                 "ensemble")
      ->check(CLI::IsMember({"speed", "speed-sri24", "accuracy", "sweep", "agreement", "storage",
                             "front", "stability", "ensemble"}))
      ->capture_default_str();
  app.add_flag("--quick", quick, "front, stability: fewer cases (front: one fit each)");
  bench::add_count(app, "--reps", reps, "front: timed fits per case; ensemble: rounds");
  app.add_flag("--no-peers", no_peers, "speed: no scikit-learn run");
  if (auto status = bench::parse_command_line(app, argc, argv)) return *status;
  try {
    auto dev = Device::open();
    std::printf("{\n  \"bench\": \"classify\",\n  \"device\": \"%s\",\n  \"driver\": \"%s\",\n",
                dev->info().name.c_str(), dev->info().driver_version.c_str());
    if (mode == "speed-sri24") {
      std::printf("  \"speed\": [\n");
      speed_case(*dev, "sri24", sri24({"spgr", "erly", "late"}), 3, true);
      std::printf("\n  ]");
    } else if (mode == "speed") {
      std::printf("  \"speed\": [\n");
      speed_case(*dev, "sri24", sri24({"spgr", "erly", "late"}), 3, true);
      speed_case(*dev, "synthetic_256", synthetic(256), 4, false);
      std::printf("\n  ]");
      if (!no_peers) {
        const std::string peer = sklearn_peer();
        std::printf(",\n  \"sklearn\": %s", peer.empty() ? "null" : peer.c_str());
      }
    } else if (mode == "accuracy") {
      accuracy(*dev);
    } else if (mode == "storage") {
      storage(*dev);
    } else if (mode == "agreement") {
      agreement(*dev);
    } else if (mode == "ensemble") {
      ensemble(*dev, reps);
    } else if (mode == "sweep") {
      sweep(*dev);
    } else if (mode == "front") {
      front(*dev, quick ? 1 : reps, quick);
      // scikit-learn's GaussianMixture on the same voxels, in this run: diagonal covariance
      // (voxfuse's default model) and, unless --quick, full (scikit-learn's default).
      for (const char* cov : {"diag", "full"}) {
        if (quick && std::string(cov) == "full") continue;
        const std::string peer = sklearn_peer(
            std::string("--quick --no-synthetic --channel-set T1+PD+T2 --covariance ") + cov);
        std::printf(",\n  \"sklearn_%s\": %s", cov, peer.empty() ? "null" : peer.c_str());
      }
    } else {  // stability (the mode is checked by the parser)
      stability(*dev, quick);
    }
    std::printf("\n}\n");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_classify: %s\n", e.what());
    return 1;
  }
  return 0;
}
