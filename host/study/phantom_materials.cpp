// The phantom's materials: the named tissues' defaults (tissue_materials.cpp) in tissue order.
#include <vector>

#include "voxfuse/errors.hpp"
#include "voxfuse/phantom.hpp"

namespace voxfuse {

namespace {

std::vector<Material> materials(bool surface) {
  std::vector<Material> m(kPhantomTissues);
  for (int t = 0; t < kPhantomTissues; ++t) {
    const Material* known = tissue_material(phantom_tissue_name(t), surface);
    if (!known) throw Error(std::string("phantom: no material for ") + phantom_tissue_name(t));
    m[t] = *known;
  }
  return m;
}

}  // namespace

std::vector<Material> phantom_materials() {
  return materials(false);
}

std::vector<Material> phantom_surface_materials() {
  return materials(true);
}

}  // namespace voxfuse
