// The default materials of the tissues known by name (voxfuse/material.hpp).
#include "voxfuse/material.hpp"

namespace voxfuse {

namespace {

struct Named {
  const char* tissue;
  Material volume, surface;
};

const Named kTissues[] = {
    {"background", {{1, 1, 1}, 0.0f}, {{1, 1, 1}, 0.0f}},
    {"fat", {{0.9f, 0.15f, 0.1f}, 0.0f}, {{0.9f, 0.15f, 0.1f}, 0.0f}},
    {"cortex", {{0.1f, 0.8f, 0.2f}, 0.08f}, {{0.1f, 0.8f, 0.2f}, 0.3f}},
    {"medulla", {{0.15f, 0.3f, 1.0f}, 0.15f}, {{0.15f, 0.3f, 1.0f}, 0.5f}},
    {"collecting", {{1, 1, 1}, 0.6f}, {{1, 1, 1}, 0.9f}},
    // A classification's outlier class (a lesion or tumour): warm and dense, so it stands
    // out of the depth-graded tissues around it.
    {"lesion", {{1, 0.8f, 0.1f}, 0.5f}, {{1, 0.8f, 0.1f}, 0.9f}},
};

}  // namespace

const Material* tissue_material(const std::string& tissue, bool surface) {
  for (const Named& n : kTissues)
    if (tissue == n.tissue) return surface ? &n.surface : &n.volume;
  return nullptr;
}

}  // namespace voxfuse
