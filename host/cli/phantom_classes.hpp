// The phantom's classification as `demo` and `serve` make it: EM started at the tissues'
// table of HU (CT numbers are calibrated), and each class matched to its tissue.
#pragma once

#include <algorithm>
#include <cmath>
#include <vector>

#include "voxfuse/classify.hpp"
#include "voxfuse/phantom.hpp"

namespace voxfuse::cli {

/// The phantom's four tissues (fat, cortex, medulla, collecting system) in its mask, EM
/// started at their HU means (voxfuse classify --init-means does the same).
inline ClassifyOptions phantom_classify_options(const Phantom& ph) {
  ClassifyOptions co;
  co.classes = kPhantomTissues - 1;
  for (int t = 1; t < kPhantomTissues; ++t)
    co.init_means.push_back({ph.means[t][0], ph.means[t][1], ph.means[t][2]});
  return co;
}

// The class -> tissue assignment (classes are unnamed) that puts each fitted mean nearest to
// a tissue's true HU means: the best of all K! permutations, K = 4.
inline std::vector<int> match_tissues(const Classification& c, const Phantom& ph) {
  std::vector<int> perm(c.classes), best;
  for (int k = 0; k < c.classes; ++k) perm[k] = k + 1;  // class k -> tissue perm[k]
  double best_cost = 1e300;
  do {
    double cost = 0;
    for (int k = 0; k < c.classes; ++k)
      for (int ch = 0; ch < c.channels; ++ch)
        cost += std::pow(c.model[k].mean[ch] - ph.means[perm[k]][ch], 2);
    if (cost < best_cost) best_cost = cost, best = perm;
  } while (std::next_permutation(perm.begin(), perm.end()));
  return best;
}

}  // namespace voxfuse::cli
