// Noise and bias for stability sweeps (formulas in bench/peers/common.py's docstring).
#include "voxfuse/degrade.hpp"

#include <algorithm>
#include <cmath>

#include "voxfuse/errors.hpp"

namespace voxfuse {
namespace {

uint64_t splitmix(uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

// One standard normal per (seed, channel, voxel): Box-Muller on two hashed uniforms.
double normal(uint64_t seed, int channel, int64_t voxel) {
  const uint64_t h =
      splitmix(seed ^ splitmix(uint64_t(channel) * 0x1000003ull ^ splitmix(uint64_t(voxel))));
  const uint64_t h2 = splitmix(h);
  const double u1 = ((h >> 11) + 0.5) * (1.0 / 9007199254740992.0);
  const double u2 = (h2 >> 11) * (1.0 / 9007199254740992.0);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
}

// numpy's default (linear) percentile of the sorted values.
double percentile99(std::vector<float> v) {
  std::sort(v.begin(), v.end());
  const double h = 0.99 * double(v.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(h)), hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (h - double(lo)) * (double(v[hi]) - double(v[lo]));
}

double axis(int64_t m, int64_t n) {
  return std::cos(M_PI * (n > 1 ? double(m) / double(n - 1) : 0.0));
}

}  // namespace

double bias_shape(const Grid& g, int64_t i, int64_t j, int64_t k) {
  return ((axis(i, g.dims[0]) + axis(j, g.dims[1])) + axis(k, g.dims[2])) / 3.0;
}

Study degrade(const Study& study, const Degradation& d) {
  if (!study.mask) throw Error("degrade: the study needs a mask");
  const std::vector<uint8_t> inside = study.mask_bytes();
  const Grid& g = study.grid;
  Study out = study;
  for (size_t c = 0; c < study.channels.size(); ++c) {
    std::vector<float> x = study.channels[c].to_float(), in;
    for (int64_t i = 0; i < g.voxels(); ++i)
      if (inside[i]) in.push_back(x[i]);
    if (in.empty()) throw Error("degrade: the mask is empty");
    const double sd = d.noise_pct / 100.0 * percentile99(in);
    for (int64_t k = 0, i = 0; k < g.dims[2]; ++k)
      for (int64_t j = 0; j < g.dims[1]; ++j)
        for (int64_t ii = 0; ii < g.dims[0]; ++ii, ++i) {
          if (!inside[i]) continue;
          const double b = 1.0 + d.bias_pct / 100.0 * bias_shape(g, ii, j, k);
          const double z = d.noise_pct > 0 ? normal(d.seed, int(c), i) : 0.0;
          x[i] = static_cast<float>(x[i] * b + sd * z);
        }
    out.channels[c] = Volume::from_float(g, x);
    out.channels[c].source = study.channels[c].source;
  }
  return out;
}

}  // namespace voxfuse
