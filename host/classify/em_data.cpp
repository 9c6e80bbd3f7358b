// The classifier's view of a study: masked, finite voxels, normalised per channel, placed in
// a padded box around the mask; subsamples; the neighbourhood stencil.
#include <algorithm>
#include <cmath>
#include <random>

#include "classify/em_internal.hpp"
#include "core/parallel.hpp"
#include "voxfuse/errors.hpp"

namespace voxfuse::em {

Data prepare(const Study& study, std::vector<std::string>* warnings) {
  const int n = static_cast<int>(study.channel_count());
  if (n < 1 || n > VF_EM_MAX_CHANNELS)
    throw Error("classify: " + std::to_string(n) + " channels given (1 to " +
                std::to_string(VF_EM_MAX_CHANNELS) + " supported)");
  const Grid& g = study.grid;
  const int64_t N = g.voxels();
  std::vector<std::vector<float>> ch(n);
  parallel_for(n, [&](int c) { ch[c] = study.channels[c].to_float(); });
  // Inside: the study's mask, else any channel non-zero (skull-stripped images are 0 outside).
  std::vector<uint8_t> inside(N, 0);
  if (study.mask) {
    inside = study.mask_bytes();
  } else {
    for (int64_t i = 0; i < N; ++i)
      for (int c = 0; c < n && !inside[i]; ++c) inside[i] = ch[c][i] != 0.0f;
  }
  Data d;
  d.n = n;
  d.spacing = g.spacing;
  std::array<int64_t, 3> lo = {g.dims[0], g.dims[1], g.dims[2]}, hi = {-1, -1, -1};
  for (int64_t z = 0, i = 0; z < g.dims[2]; ++z)
    for (int64_t y = 0; y < g.dims[1]; ++y)
      for (int64_t x = 0; x < g.dims[0]; ++x, ++i) {
        if (!inside[i]) continue;
        bool finite = true;
        for (int c = 0; c < n; ++c) finite = finite && std::isfinite(ch[c][i]);
        if (!finite) {
          ++d.excluded_nonfinite;
          continue;
        }
        d.grid_index.push_back(i);
        const int64_t p[3] = {x, y, z};
        for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], p[a]), hi[a] = std::max(hi[a], p[a]);
      }
  d.voxels = static_cast<int64_t>(d.grid_index.size());
  if (d.voxels == 0)
    throw Error(study.channels[0].source + ": the mask holds no voxel with finite values");
  if (d.excluded_nonfinite > 0 && warnings)
    warnings->push_back(std::to_string(d.excluded_nonfinite) +
                        " voxels with NaN or Inf values were left out of the mask");
  // Box around the mask with (at least) one voxel of padding on every side.
  for (int a = 0; a < 3; ++a) d.box_dims[a] = hi[a] - lo[a] + 3, d.box_origin[a] = lo[a] - 1;
  // Rows padded so the kernels' vectors never straddle two rows.
  d.box_dims[0] = (d.box_dims[0] + VF_EM_ROW_ALIGN - 1) / VF_EM_ROW_ALIGN * VF_EM_ROW_ALIGN;
  if (d.box_voxels() * VF_EM_MAX_CLASSES >= (int64_t(1) << 31))
    throw Error("classify: the mask's bounding box is too large for 32-bit indexing");
  d.box_index.resize(d.voxels);
  d.x.resize(d.voxels * n);
  for (int64_t v = 0; v < d.voxels; ++v) {
    const int64_t i = d.grid_index[v];
    const int64_t x = i % g.dims[0], y = (i / g.dims[0]) % g.dims[1],
                  z = i / (g.dims[0] * g.dims[1]);
    d.box_index[v] = static_cast<int32_t>(
        (x - lo[0] + 1) + d.box_dims[0] * ((y - lo[1] + 1) + d.box_dims[1] * (z - lo[2] + 1)));
  }
  // Normalise each channel by its in-mask mean and standard deviation (double sums).
  d.centre.assign(n, 0.0);
  d.scale.assign(n, 1.0);
  // (The sums one channel per thread; x in slabs of voxels, each thread its own rows.)
  std::vector<uint8_t> constant(n, 0);
  parallel_for(n, [&](int c) {
    double s = 0, s2 = 0;
    for (int64_t v = 0; v < d.voxels; ++v) s += ch[c][d.grid_index[v]];
    const double mean = s / d.voxels;
    for (int64_t v = 0; v < d.voxels; ++v) s2 += std::pow(ch[c][d.grid_index[v]] - mean, 2);
    const double sd = std::sqrt(s2 / d.voxels);
    d.centre[c] = mean;
    if (sd > 0)
      d.scale[c] = sd;
    else
      constant[c] = 1;
  });
  parallel_slabs(d.voxels, [&](int64_t v0, int64_t v1) {
    for (int64_t v = v0; v < v1; ++v)
      for (int c = 0; c < n; ++c)
        d.x[v * n + c] = static_cast<float>((ch[c][d.grid_index[v]] - d.centre[c]) / d.scale[c]);
  });
  for (int c = 0; c < n; ++c)
    if (constant[c] && warnings)
      warnings->push_back("channel " + std::to_string(c + 1) + " is constant inside the mask");
  return d;
}

Data subsample(const Data& d, int64_t count, uint64_t seed) {
  if (count >= d.voxels) {
    Data all = d;  // a subsample has no box: posteriors are indexed by voxel
    all.box_index.clear();
    all.grid_index.clear();
    return all;
  }
  // Floyd's algorithm: `count` distinct voxels, sorted, deterministic for a seed.
  std::mt19937_64 rng(seed);
  std::vector<int64_t> pick;
  pick.reserve(count);
  std::vector<uint8_t> taken(d.voxels, 0);
  for (int64_t j = d.voxels - count; j < d.voxels; ++j) {
    const int64_t t = static_cast<int64_t>(rng() % static_cast<uint64_t>(j + 1));
    const int64_t v = taken[t] ? j : t;
    taken[v] = 1;
    pick.push_back(v);
  }
  std::sort(pick.begin(), pick.end());
  Data s;
  s.n = d.n;
  s.voxels = count;
  s.centre = d.centre;
  s.scale = d.scale;
  s.spacing = d.spacing;
  s.x.resize(count * d.n);
  for (int64_t k = 0; k < count; ++k) std::copy_n(&d.x[pick[k] * d.n], d.n, &s.x[k * d.n]);
  return s;
}

Neighbourhood neighbourhood(const Data& d, const NeighbourhoodOptions& o) {
  if (o.connectivity != 6 && o.connectivity != 18 && o.connectivity != 26)
    throw Error("classify: connectivity must be 6, 18 or 26, not " +
                std::to_string(o.connectivity));
  Neighbourhood nb;
  const int64_t sy = d.box_dims[0], sz = d.box_dims[0] * d.box_dims[1];
  for (int dz = -1; dz <= 1; ++dz)
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        const int order = std::abs(dx) + std::abs(dy) + std::abs(dz);
        if (order == 0 && !o.include_self) continue;
        if ((o.connectivity == 6 && order > 1) || (o.connectivity == 18 && order > 2)) continue;
        const double dist =
            std::sqrt(std::pow(dx * d.spacing[0], 2) + std::pow(dy * d.spacing[1], 2) +
                      std::pow(dz * d.spacing[2], 2));
        // The voxel itself weighs as much as its nearest face neighbour.
        const double nearest = std::min({d.spacing[0], d.spacing[1], d.spacing[2]});
        nb.offset.push_back(static_cast<int32_t>(dx + dy * sy + dz * sz));
        nb.step.push_back({dx, dy, dz});
        nb.weight.push_back(
            o.distance_weighted ? static_cast<float>(nearest / (order ? dist : nearest)) : 1.0f);
      }
  return nb;
}

}  // namespace voxfuse::em
