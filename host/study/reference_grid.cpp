// The reference grid of a study on its own grids (--grid) and the study resampled onto it.
#include <algorithm>
#include <cmath>

#include "voxfuse/affine.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/grids.hpp"

namespace voxfuse {

namespace {

constexpr double kSameGridMm = 1e-3;
constexpr double kMaxReferenceVoxels = 2147483647.0;  // 32-bit voxel indices downstream

double voxel_volume(const Grid& g) {
  const Affine& a = g.affine;
  return std::fabs(a[0] * (a[5] * a[10] - a[6] * a[9]) - a[1] * (a[4] * a[10] - a[6] * a[8]) +
                   a[2] * (a[4] * a[9] - a[5] * a[8]));
}

// True when box `outer` holds box `inner`, with `slack` mm to spare.
bool holds(const std::array<std::array<double, 3>, 2>& outer,
           const std::array<std::array<double, 3>, 2>& inner, double slack) {
  for (int a = 0; a < 3; ++a)
    if (inner[0][a] < outer[0][a] - slack || inner[1][a] > outer[1][a] + slack) return false;
  return true;
}

// The finest channel among `candidates` (the first of equals).
int finest(const Study& s, const std::vector<int>& candidates) {
  int best = candidates.front();
  for (int c : candidates)
    if (voxel_volume(s.channels[c].grid) < voxel_volume(s.channels[best].grid) * (1 - 1e-9))
      best = c;
  return best;
}

// The default: the finest channel whose box holds the mask's (within half its largest voxel
// side), else the finest channel.
int default_channel(const Study& s) {
  std::vector<int> all, covering;
  for (int c = 0; c < int(s.channels.size()); ++c) all.push_back(c);
  if (!s.mask) return finest(s, all);
  const auto mb = world_box(s.mask->grid);
  for (int c : all) {
    const Grid& g = s.channels[c].grid;
    const double slack = 0.5 * std::cbrt(voxel_volume(g));
    if (holds(world_box(g), mb, slack)) covering.push_back(c);
  }
  return finest(s, covering.empty() ? all : covering);
}

// X mm cubes over base's box, on base's axes.
Grid cubes_over(const Grid& base, double mm) {
  Grid g = base;
  std::array<double, 3> corner = base.world(-0.5, -0.5, -0.5);
  double voxels = 1;
  for (int a = 0; a < 3; ++a) {
    const double len =
        std::sqrt(base.affine[a] * base.affine[a] + base.affine[4 + a] * base.affine[4 + a] +
                  base.affine[8 + a] * base.affine[8 + a]);
    const double extent = len * double(base.dims[a]);
    g.dims[a] = std::max<int64_t>(1, int64_t(std::ceil(extent / mm - 1e-6)));
    voxels *= double(g.dims[a]);
    for (int r = 0; r < 3; ++r) {
      g.affine[r * 4 + a] = base.affine[r * 4 + a] / len * mm;
      corner[r] += 0.5 * g.affine[r * 4 + a];
    }
    g.spacing[a] = mm;
  }
  if (voxels > kMaxReferenceVoxels)
    throw Error("--grid mm=" + std::to_string(mm) + ": " + std::to_string(int64_t(voxels)) +
                " voxels, too many");
  for (int r = 0; r < 3; ++r) g.affine[r * 4 + 3] = corner[r];
  return g;
}

}  // namespace

Grid reference_grid(const Study& s, const std::string& spec) {
  if (s.channels.empty()) throw Error("study: no channels given");
  if (spec.empty()) return s.channels[default_channel(s)].grid;
  if (spec == "finest") {
    std::vector<int> all;
    for (int c = 0; c < int(s.channels.size()); ++c) all.push_back(c);
    return s.channels[finest(s, all)].grid;
  }
  if (spec.rfind("mm=", 0) == 0) {
    double mm = 0;
    size_t used = 0;
    try {
      mm = std::stod(spec.substr(3), &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != spec.size() - 3 || !(mm >= 0.05 && mm <= 100))
      throw Error("--grid: \"" + spec + "\": mm= takes a voxel size from 0.05 to 100 mm");
    return cubes_over(s.channels[default_channel(s)].grid, mm);
  }
  const int v = find_volume(s, spec, "--grid");
  return v < 0 ? s.mask->grid : s.channels[v].grid;
}

Study resample_study(Device& device, const Study& s, const Grid& grid, Interpolation method) {
  auto on = [&](const Volume& v) { return grid_difference(grid, v.grid) <= kSameGridMm; };
  bool all_on = true;
  for (const Volume& c : s.channels) all_on = all_on && on(c);
  if (all_on && (!s.mask || on(*s.mask)) && grid_difference(grid, s.grid) <= kSameGridMm) return s;
  const size_t N = size_t(grid.voxels());
  Study out;
  out.grid = grid;
  out.names = s.names;
  std::vector<uint8_t> valid(N, 1);
  for (const Volume& c : s.channels) {
    if (on(c)) {
      Volume kept = c;
      kept.grid = grid;
      out.channels.push_back(std::move(kept));
      continue;
    }
    Resampled r = resample(device, c, grid, method);
    for (size_t i = 0; i < N; ++i) valid[i] &= r.valid[i];
    out.channels.push_back(std::move(r.values));
  }
  std::vector<uint8_t> inside(N, 0);
  if (s.mask) {
    Volume m = *s.mask;
    std::vector<float> f = m.to_float();
    for (float& x : f) x = x != 0.0f && !std::isnan(x) ? 1.0f : 0.0f;
    Volume ones = Volume::from_float(m.grid, f);
    ones.source = m.source;
    if (on(m)) {
      for (size_t i = 0; i < N; ++i) inside[i] = f[i] != 0.0f;
    } else {
      const Resampled r = resample(device, ones, grid, Interpolation::Trilinear);
      const float* v = reinterpret_cast<const float*>(r.values.bytes.data());
      for (size_t i = 0; i < N; ++i) inside[i] = r.valid[i] && v[i] >= 0.5f;
    }
  } else {
    // The classifier's default mask (any channel non-zero), inside every channel.
    std::vector<std::vector<float>> ch;
    for (const Volume& c : out.channels) ch.push_back(c.to_float());
    for (size_t i = 0; i < N; ++i)
      for (const auto& c : ch) inside[i] = inside[i] || (c[i] != 0.0f);
  }
  const bool every_valid = std::all_of(valid.begin(), valid.end(), [](uint8_t b) { return b; });
  if (s.mask || !every_valid) {
    std::vector<float> m(N);
    for (size_t i = 0; i < N; ++i) m[i] = inside[i] && valid[i] ? 1.0f : 0.0f;
    Volume mask = Volume::from_float_as(grid, m, DataType::U8);
    mask.source = s.mask ? s.mask->source : "mask";
    out.mask = std::move(mask);
  }
  return out;
}

}  // namespace voxfuse
