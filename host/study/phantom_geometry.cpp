// The phantom's anatomy: analytic primitives and the tissue label at a point.
//
// Canonical frame (mm, the default 85.8 x 77.35 x 124 mm field of view centred on 0; the
// kidney's long axis is z, its hilum faces -x, y is antero-posterior):
//   perirenal fat  ellipsoid c (-2, 0, 0), semi-axes 39 x 33 x 58
//   kidney         ellipsoid c (3, 0, 0), semi-axes 26 x 21 x 50, minus the hilum notch
//                  (ellipsoid c (-23, 0, 0), 11 x 9 x 17) which leaves the bean shape
//   cortex         the kidney minus everything below: a ~6 mm shell plus the columns
//                  between the pyramids
//   pyramids       8 convex cones in an anterior and a posterior row (4 each, at 22 and
//                  62 degrees above and below the equator), bases (r 8.5 mm) on the inner
//                  surface of the 6 mm cortex, apices (papillae, r 3 mm) reaching into the sinus
//   renal sinus    fat, ellipsoid c (-10, 0, 0), 12 x 9 x 26, open to the notch
//   collecting     renal pelvis (ellipsoid c (-14, 0, 0), 7 x 4.5 x 9), one minor calyx per
//                  papilla (a 3.5 mm cup and a 1.8 mm tube to the pelvis) and the ureter
//                  (two 2.2 mm capsules running medially then down through the fat)
//   background     soft tissue outside the fat ellipsoid
// Priority where shapes overlap: collecting > medulla > sinus fat > cortex > fat > background.
// Any other field of view stretches this frame per axis, so every grid holds every tissue.
#include "study/phantom_geometry.hpp"

#include <algorithm>
#include <cmath>

#include "voxfuse/phantom.hpp"

namespace voxfuse::phantom {
namespace {

Vec3 operator+(const Vec3& a, const Vec3& b) {
  return {a.x + b.x, a.y + b.y, a.z + b.z};
}
Vec3 operator-(const Vec3& a, const Vec3& b) {
  return {a.x - b.x, a.y - b.y, a.z - b.z};
}
Vec3 operator*(double s, const Vec3& a) {
  return {s * a.x, s * a.y, s * a.z};
}
Vec3 hadamard(const Vec3& a, const Vec3& b) {
  return {a.x * b.x, a.y * b.y, a.z * b.z};
}
double dot(const Vec3& a, const Vec3& b) {
  return a.x * b.x + a.y * b.y + a.z * b.z;
}
double length2(const Vec3& a) {
  return dot(a, a);
}

constexpr double kPi = 3.14159265358979323846;
constexpr double kCortexMm = 6.0;

}  // namespace

Ellipsoid::Ellipsoid(const Vec3& c_, const Vec3& semi)
    : c(c_), inv_semi{1.0 / semi.x, 1.0 / semi.y, 1.0 / semi.z} {}

bool Ellipsoid::contains(const Vec3& p) const {
  return length2(hadamard(p - c, inv_semi)) <= 1.0;
}

Capsule::Capsule(const Vec3& a_, const Vec3& b, double r_)
    : a(a_), ab(b - a_), r(r_), inv_len2(1.0 / std::max(length2(b - a_), 1e-12)) {
  lo = {std::min(a.x, b.x) - r, std::min(a.y, b.y) - r, std::min(a.z, b.z) - r};
  hi = {std::max(a.x, b.x) + r, std::max(a.y, b.y) + r, std::max(a.z, b.z) + r};
}

bool Capsule::contains(const Vec3& p) const {
  if (p.x < lo.x || p.x > hi.x || p.y < lo.y || p.y > hi.y || p.z < lo.z || p.z > hi.z)
    return false;
  // Distance from p to the segment a-b.
  Vec3 ap = p - a;
  double t = std::clamp(dot(ap, ab) * inv_len2, 0.0, 1.0);
  return length2(ap - t * ab) <= r * r;
}

Cone::Cone(const Vec3& base_, const Vec3& apex, double r_base_, double r_apex_)
    : base(base_),
      axis(apex - base_),
      r_base(r_base_),
      r_apex(r_apex_),
      inv_len2(1.0 / length2(apex - base_)),
      mid(base_ + 0.5 * (apex - base_)) {
  double half = 0.5 * std::sqrt(length2(axis)) + std::max(r_base, r_apex);
  bound2 = half * half;
}

bool Cone::contains(const Vec3& p) const {
  if (length2(p - mid) > bound2) return false;
  // Position t along the axis (0 at the base, 1 at the apex) and squared radial distance.
  Vec3 bp = p - base;
  double t = dot(bp, axis) * inv_len2;
  if (t < 0.0 || t > 1.0) return false;
  // Convex sides: the radius falls as 1 - t^2, like a pyramid's rounded flanks.
  double radius = r_apex + (r_base - r_apex) * (1.0 - t * t);
  return length2(bp - t * axis) <= radius * radius;
}

Anatomy::Anatomy(const std::array<double, 3>& fov)
    : to_canonical_{kCanonicalFov[0] / fov[0], kCanonicalFov[1] / fov[1],
                    kCanonicalFov[2] / fov[2]},
      fat_({-2, 0, 0}, {39, 33, 58}),
      kidney_({3, 0, 0}, {26, 21, 50}),
      notch_({-23, 0, 0}, {11, 9, 17}),
      sinus_({-10, 0, 0}, {12, 9, 26}),
      pelvis_({-14, 0, 0}, {7, 4.5, 9}) {
  const Vec3 kidney_c{3, 0, 0}, sinus_c{-10, 0, 0}, pelvis_c{-14, 0, 0};
  const Vec3 inner{26 - kCortexMm, 21 - kCortexMm, 50 - kCortexMm};
  const Vec3 sinus_semi{12, 9, 26};

  // Pyramids in two rows (psi = +-40 deg), at four latitudes phi, each pointing from the inner
  // surface of the cortex towards the sinus; a minor calyx cups each papilla.
  for (double phi_deg : {-62.0, -22.0, 22.0, 62.0}) {
    for (double psi_deg : {-40.0, 40.0}) {
      double phi = phi_deg * kPi / 180, psi = psi_deg * kPi / 180;
      Vec3 n{std::cos(phi) * std::cos(psi), std::sin(psi), std::sin(phi) * std::cos(psi)};
      Vec3 base = kidney_c + hadamard(n, inner);
      Vec3 apex = sinus_c + 0.9 * hadamard(n, sinus_semi);
      pyramids_.emplace_back(base, apex, 8.5, 3.0);
      Vec3 to_pelvis = pelvis_c - apex;
      Vec3 cup = apex + (1.5 / std::sqrt(length2(to_pelvis))) * to_pelvis;
      cups_.emplace_back(cup, Vec3{3.5, 3.5, 3.5});
      calyces_.emplace_back(cup, pelvis_c, 1.8);
    }
  }
  // Ureter: leaves the pelvis medially, then runs down through the fat.
  ureter_.emplace_back(Vec3{-16, 0, -4}, Vec3{-30, 0, -22}, 2.2);
  ureter_.emplace_back(Vec3{-30, 0, -22}, Vec3{-22, 0, -48}, 2.2);

  // Bounding box of the pelvis, cups and calyces for a quick reject.
  collecting_lo_ = {-21, -4.5, -9};
  collecting_hi_ = {-7, 4.5, 9};
  for (const Capsule& c : calyces_) {
    collecting_lo_ = {std::min(collecting_lo_.x, c.lo.x), std::min(collecting_lo_.y, c.lo.y),
                      std::min(collecting_lo_.z, c.lo.z)};
    collecting_hi_ = {std::max(collecting_hi_.x, c.hi.x), std::max(collecting_hi_.y, c.hi.y),
                      std::max(collecting_hi_.z, c.hi.z)};
  }
  for (const Ellipsoid& e : cups_) {
    Vec3 r{3.5, 3.5, 3.5};
    Vec3 lo = e.c - r, hi = e.c + r;
    collecting_lo_ = {std::min(collecting_lo_.x, lo.x), std::min(collecting_lo_.y, lo.y),
                      std::min(collecting_lo_.z, lo.z)};
    collecting_hi_ = {std::max(collecting_hi_.x, hi.x), std::max(collecting_hi_.y, hi.y),
                      std::max(collecting_hi_.z, hi.z)};
  }
}

bool Anatomy::in_collecting(const Vec3& q) const {
  for (const Capsule& c : ureter_)
    if (c.contains(q)) return true;
  if (q.x < collecting_lo_.x || q.x > collecting_hi_.x || q.y < collecting_lo_.y ||
      q.y > collecting_hi_.y || q.z < collecting_lo_.z || q.z > collecting_hi_.z)
    return false;
  if (pelvis_.contains(q)) return true;
  for (const Ellipsoid& e : cups_)
    if (e.contains(q)) return true;
  for (const Capsule& c : calyces_)
    if (c.contains(q)) return true;
  return false;
}

int Anatomy::label_canonical(const Vec3& q) const {
  // Everything but the background lies inside the perirenal fat ellipsoid.
  if (!fat_.contains(q)) return Background;
  if (in_collecting(q)) return Collecting;
  if (!kidney_.contains(q) || notch_.contains(q)) return Fat;
  for (const Cone& c : pyramids_)
    if (c.contains(q)) return Medulla;
  if (sinus_.contains(q)) return Fat;
  return Cortex;
}

int Anatomy::label(const Vec3& p) const {
  return label_canonical(hadamard(p, to_canonical_));
}

}  // namespace voxfuse::phantom
