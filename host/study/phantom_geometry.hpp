// The phantom's anatomy as analytic shapes: a bean-shaped kidney (cortex, medullary pyramids,
// sinus fat, collecting system) in perirenal fat, in a soft-tissue background. Internal to
// host/study: phantom_fractions.cpp samples it on the voxel grid, phantom.cpp renders it.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <vector>

#include "core/parallel.hpp"
#include "voxfuse/volume.hpp"

namespace voxfuse::phantom {

struct Vec3 {
  double x, y, z;
};

/// Solid axis-aligned ellipsoid.
struct Ellipsoid {
  Ellipsoid(const Vec3& c, const Vec3& semi);
  bool contains(const Vec3& p) const;
  Vec3 c, inv_semi;
};

/// Cylinder with hemispherical ends (a calyx or a ureter segment).
struct Capsule {
  Capsule(const Vec3& a, const Vec3& b, double r);
  bool contains(const Vec3& p) const;
  Vec3 a, ab;
  double r, inv_len2;
  Vec3 lo, hi;  ///< bounding box
};

/// A cone with convex sides from a wide base to a narrow apex (a medullary pyramid).
struct Cone {
  Cone(const Vec3& base, const Vec3& apex, double r_base, double r_apex);
  bool contains(const Vec3& p) const;
  Vec3 base, axis;  ///< axis = apex - base
  double r_base, r_apex, inv_len2;
  Vec3 mid;
  double bound2;  ///< squared radius of a bounding sphere about mid
};

/// The default field of view (mm), the paper's 132x119x155 study at 0.65x0.65x0.8 mm. The
/// anatomy is laid out in this frame and stretched per axis to any other field of view.
constexpr std::array<double, 3> kCanonicalFov = {132 * 0.65, 119 * 0.65, 155 * 0.8};

/// The scene in the canonical frame (mm, origin at the centre of the field of view; the
/// kidney's long axis is z and its hilum faces -x).
class Anatomy {
 public:
  /// Anatomy stretched to a field of view of fov mm (centred on the origin).
  explicit Anatomy(const std::array<double, 3>& fov = kCanonicalFov);
  /// Tissue label (voxfuse::PhantomTissue) at world point p (mm, centred frame).
  int label(const Vec3& p) const;
  /// Same, for a point already in the canonical frame.
  int label_canonical(const Vec3& q) const;
  /// World mm -> canonical mm scale per axis (canonical = world * to_canonical).
  const Vec3& to_canonical() const { return to_canonical_; }

 private:
  bool in_collecting(const Vec3& q) const;

  Vec3 to_canonical_;
  Ellipsoid fat_, kidney_, notch_, sinus_, pelvis_;
  Vec3 collecting_lo_, collecting_hi_;  ///< bounding box of the pelvis, calyces and cups
  std::vector<Cone> pyramids_;
  std::vector<Capsule> calyces_;  ///< tubes from the papillae to the pelvis
  std::vector<Ellipsoid> cups_;   ///< minor calyces cupping the papillae
  std::vector<Capsule> ureter_;
};

/// Partial-volume fractions [tissue][voxel] (each a multiple of 1/S^3) and the argmax labels.
struct Sampled {
  std::vector<std::vector<float>> fractions;
  std::vector<uint8_t> labels;
};

/// Samples the anatomy, stretched to grid's field of view and centred on it, with s x s x s
/// sub-samples in every voxel that is not pure (every voxel when skip_pure is false: the
/// slow reference the tests compare the corner test with).
Sampled sample_fractions(const Grid& grid, int s, bool skip_pure = true);

using voxfuse::parallel_slabs;  ///< core/parallel.hpp

}  // namespace voxfuse::phantom
