// Materials of the first paper (colour C_k and opacity alpha_k of a probability volume) and
// the default materials of the tissues voxfuse knows by name.
#pragma once

#include <array>
#include <string>

namespace voxfuse {

/// A material of the first paper: colour C_k and opacity alpha_k of one probability volume.
struct Material {
  std::array<float, 3> colour = {1, 1, 1};
  float opacity = 0;  ///< 0: the volume is neither sampled nor part of the density
};

/// The default material of a tissue known by name: the kidney's "background" and "fat"
/// (transparent; the first paper drops fat too), "cortex", "medulla" and "collecting" (the
/// collecting system, most opaque), coloured as in the demo's slices, and a classification's
/// "lesion" (its outlier class: amber, opacity 0.5, surface 0.9). nullptr for any other
/// name. `surface` gives the opacities for the iso-surface mode instead (per surface, not per
/// mm: cortex 0.3, medulla 0.5, collecting system 0.9, so inner surfaces show through).
const Material* tissue_material(const std::string& tissue, bool surface = false);

}  // namespace voxfuse
