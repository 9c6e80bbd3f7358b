// The built-in default scene: a seeded procedural CT uroscan of a kidney (seed 000, section
// 4.1: three registered phases, four tissues), sampled on an anisotropic grid.
//
// Choices:
// - Grid: dims x spacing as given; the affine is diag(spacing) with the origin chosen so the
//   volume is centred on 0 mm, so world coordinates are the anatomy's coordinates. The
//   anatomy (phantom_geometry.cpp) is laid out for the default 85.8 x 77.35 x 124 mm field
//   of view and stretched per axis to the grid's, so a small grid still holds every tissue.
//   The geometry does not depend on the seed: the seed only draws the noise.
// - Fractions: labels are evaluated at the voxel corners and centre; where all nine agree the
//   voxel is pure, otherwise it is supersampled S x S x S at sub-voxel centres (in mm, so the
//   anisotropic spacing is respected). A fraction is count / S^3, so the fractions of a voxel
//   sum to 1 up to float rounding (exactly when S is a power of two). A structure thinner
//   than a voxel that touches no corner or centre is missed; the anatomy has none at the
//   default grid. labels = argmax of the counts, ties to the lower label.
// - Intensity (HU) of voxel v in phase p: clean = sum_k f_k mu_k(p) (partial volume); then the
//   bias field multiplies the attenuation, (clean + 1000) * (1 + bias * g(v)) - 1000, with
//   g = 2 cx cy cz - 1 in [-1, 1], each c a low-frequency cosine of the normalised position
//   in the field of view, the same field in every phase (bias = 0 skips it exactly); then
//   Gaussian noise of sd noise_hu; stored as int16, rounded, clamped to [-1024, 3071].
// - Contrast: mu_k(p) = m(p) + contrast * (mu_k(p) - m(p)), m(p) the mean of the five table
//   values of phase p, so every difference between tissues scales by `contrast` (stability
//   sweeps: where a classifier fails as tissues become alike); 1 uses the table as it is.
// - Noise is counter-based: splitmix64(seed, phase, voxel) -> two uniforms -> Box-Muller, so
//   the output does not depend on loop order or threads (std::normal_distribution is
//   implementation-defined and sequential). Threads split z-slabs; results are identical.
//
// HU table [unenhanced, nephrographic, excretory]:
//   background (soft tissue)   45   110    95
//   fat                      -100   -95   -95
//   cortex                     35   175   120
//   medulla                    30   130   165
//   collecting (urine)         10    25   650
// No single phase separates the four tissues at the default noise (12 HU): unenhanced only
// isolates fat (cortex, medulla and urine lie within 25 HU); in the nephrographic phase the
// urine is still unopacified and cortex and medulla are only 45 HU (3.75 sd) apart; in the
// excretory phase the collecting system stands out but medulla has overtaken the cortex by
// 45 HU. The cortex-medulla contrast flips sign between the nephrographic and excretory
// phases, so the three phases together separate every pair by at least 5 sd.
#include "voxfuse/phantom.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>

#include "core/limits.hpp"
#include "study/phantom_geometry.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/io.hpp"
#include "voxfuse/memory.hpp"

namespace voxfuse {
namespace {

using phantom::parallel_slabs;
using phantom::Sampled;

constexpr const char* kPhaseNames[3] = {"unenhanced", "nephrographic", "excretory"};
constexpr std::array<std::array<double, 3>, kPhantomTissues> kMeansHu = {{
    {45, 110, 95},     // background
    {-100, -95, -95},  // fat
    {35, 175, 120},    // cortex
    {30, 130, 165},    // medulla
    {10, 25, 650},     // collecting
}};
constexpr double kMinHu = -1024, kMaxHu = 3071;

void check_params(const PhantomParams& p) {
  for (int a = 0; a < 3; ++a) {
    const std::string axis(1, "xyz"[a]);
    limits::require("phantom: dims " + axis, double(p.dims[a]), limits::kPhantomDims);
    limits::require("phantom: spacing " + axis, p.spacing[a], limits::kPhantomSpacing);
  }
  limits::require("phantom: supersample", p.supersample, limits::kPhantomSupersample);
  limits::require("phantom: noise", p.noise_hu, limits::kPhantomNoise);
  limits::require("phantom: contrast", p.contrast, limits::kPhantomContrast);
  limits::require("phantom: bias", p.bias, limits::kPhantomBias);
}

/// dims x spacing, centred on the origin.
Grid centred_grid(const PhantomParams& p) {
  Grid g;
  g.dims = p.dims;
  g.spacing = p.spacing;
  g.affine = affine_from_spacing(p.spacing);
  for (int a = 0; a < 3; ++a) g.affine[4 * a + 3] = -0.5 * double(p.dims[a] - 1) * p.spacing[a];
  return g;
}

// --- Intensities: partial volume, bias, noise ---

uint64_t splitmix64(uint64_t z) {
  z += 0x9E3779B97F4A7C15ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

/// A standard normal deviate that depends only on (stream, voxel).
double gaussian(uint64_t stream, uint64_t voxel) {
  const double inv53 = 1.0 / 9007199254740992.0;                             // 2^-53
  double u1 = (double(splitmix64(stream + 2 * voxel) >> 11) + 0.5) * inv53;  // (0, 1)
  double u2 = double(splitmix64(stream + 2 * voxel + 1) >> 11) * inv53;      // [0, 1)
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
}

/// Bias shape g in [-1, 1] at normalised position u in [-1, 1]^3 (|w| + |phase| < pi/2, so
/// each cosine lies in (0, 1]).
double bias_shape(double ux, double uy, double uz) {
  return 2.0 * std::cos(1.1 * ux + 0.35) * std::cos(0.9 * uy - 0.25) * std::cos(0.8 * uz + 0.2) -
         1.0;
}

/// The HU table with the contrast scaling applied (see the header comment).
std::array<std::array<double, 3>, kPhantomTissues> scaled_means(double contrast) {
  auto m = kMeansHu;
  if (contrast == 1.0) return m;
  for (int p = 0; p < 3; ++p) {
    double centre = 0;
    for (int t = 0; t < kPhantomTissues; ++t) centre += kMeansHu[t][p] / kPhantomTissues;
    for (int t = 0; t < kPhantomTissues; ++t)
      m[t][p] = centre + contrast * (kMeansHu[t][p] - centre);
  }
  return m;
}

std::vector<int16_t> render_phase(const Grid& grid, const Sampled& sampled,
                                  const PhantomParams& params, int phase) {
  const auto means = scaled_means(params.contrast);
  const int64_t nx = grid.dims[0], ny = grid.dims[1], nz = grid.dims[2];
  const uint64_t stream =
      splitmix64(splitmix64(params.seed) ^ (0xD1B54A32D192ED03ull * uint64_t(phase + 1)));
  std::vector<int16_t> out(grid.voxels());
  parallel_slabs(nz, [&](int64_t z0, int64_t z1) {
    for (int64_t z = z0; z < z1; ++z)
      for (int64_t y = 0; y < ny; ++y)
        for (int64_t x = 0; x < nx; ++x) {
          const int64_t v = grid.index(x, y, z);
          double hu = 0;
          for (int t = 0; t < kPhantomTissues; ++t)
            hu += double(sampled.fractions[t][v]) * means[t][phase];
          if (params.bias != 0) {
            // Normalised position of the voxel centre in the field of view.
            double g =
                bias_shape((2.0 * x + 1) / nx - 1, (2.0 * y + 1) / ny - 1, (2.0 * z + 1) / nz - 1);
            hu = (hu + 1000.0) * (1.0 + params.bias * g) - 1000.0;
          }
          if (params.noise_hu > 0) hu += params.noise_hu * gaussian(stream, uint64_t(v));
          out[v] = int16_t(std::lround(std::clamp(hu, kMinHu, kMaxHu)));
        }
  });
  return out;
}

/// A volume on grid of type t holding the n values at data.
template <class T>
Volume make_volume(const Grid& grid, DataType t, const std::vector<T>& data,
                   const std::string& name) {
  Volume v;
  v.grid = grid;
  v.type = t;
  v.bytes.resize(data.size() * sizeof(T));
  std::memcpy(v.bytes.data(), data.data(), v.bytes.size());
  v.source = "phantom:" + name;
  return v;
}

}  // namespace

const char* phantom_tissue_name(int tissue) {
  static const char* kNames[kPhantomTissues] = {"background", "fat", "cortex", "medulla",
                                                "collecting"};
  return tissue >= 0 && tissue < kPhantomTissues ? kNames[tissue] : "unknown";
}

Phantom make_phantom(const PhantomParams& params) {
  check_params(params);
  const Grid grid = centred_grid(params);
  // Five float fractions, three int16 phases with their float renderings, labels and mask at
  // their peak together: about 40 bytes a voxel (34 measured).
  require_memory("phantom " + std::to_string(grid.dims[0]) + "x" + std::to_string(grid.dims[1]) +
                     "x" + std::to_string(grid.dims[2]),
                 40 * uint64_t(grid.voxels()));
  Sampled sampled = phantom::sample_fractions(grid, params.supersample);

  Phantom ph;
  ph.means = scaled_means(params.contrast);
  ph.study.grid = grid;
  for (int p = 0; p < 3; ++p) {
    ph.study.channels.push_back(
        make_volume(grid, DataType::I16, render_phase(grid, sampled, params, p), kPhaseNames[p]));
    ph.study.names.push_back(kPhaseNames[p]);
  }
  std::vector<uint8_t> mask(sampled.labels.size());
  for (size_t i = 0; i < mask.size(); ++i) mask[i] = sampled.labels[i] > 0 ? 1 : 0;
  ph.study.mask = make_volume(grid, DataType::U8, mask, "mask");
  ph.labels = make_volume(grid, DataType::U8, sampled.labels, "labels");
  for (int t = 0; t < kPhantomTissues; ++t) {
    ph.fractions.push_back(make_volume(grid, DataType::F32, sampled.fractions[t],
                                       std::string("fraction_") + phantom_tissue_name(t)));
    std::vector<float>().swap(sampled.fractions[t]);  // free as we go
  }
  return ph;
}

std::vector<std::string> write_phantom(const Phantom& phantom, const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw Error(dir + ": cannot create folder: " + ec.message());
  std::vector<std::string> paths;
  auto write = [&](const std::string& stem, const Volume& v) {
    std::string path = (std::filesystem::path(dir) / (stem + ".nii.gz")).string();
    write_nifti(path, v);
    paths.push_back(path);
  };
  const Study& s = phantom.study;
  for (size_t c = 0; c < s.channels.size(); ++c) write(s.names[c], s.channels[c]);
  write("labels", phantom.labels);
  if (s.mask) write("mask", *s.mask);
  for (size_t t = 0; t < phantom.fractions.size(); ++t)
    write(std::string("fraction_") + phantom_tissue_name(int(t)), phantom.fractions[t]);
  return paths;
}

}  // namespace voxfuse
