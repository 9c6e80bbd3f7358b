// The built-in default scene: a seeded procedural CT uroscan of a kidney in three phases
// (unenhanced, nephrographic, excretory) with four tissues in a background.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "voxfuse/material.hpp"
#include "voxfuse/study.hpp"
#include "voxfuse/volume.hpp"

namespace voxfuse {

/// Tissue labels; 0 is the background (outside the perirenal fat), excluded by the mask.
enum PhantomTissue : int { Background = 0, Fat = 1, Cortex = 2, Medulla = 3, Collecting = 4 };
constexpr int kPhantomTissues = 5;  ///< including background
const char* phantom_tissue_name(int tissue);

struct PhantomParams {
  std::array<int64_t, 3> dims = {132, 119, 155};
  std::array<double, 3> spacing = {0.65, 0.65, 0.8};  ///< mm; anisotropic like the paper's
  uint64_t seed = 1;
  double noise_hu = 12.0;  ///< Gaussian noise standard deviation (HU)
  double bias = 0.0;       ///< smooth multiplicative bias amplitude (0.1 = +-10%)
  /// Scales every tissue's HU about the phase's mean over the tissues (0 < contrast; 1 = the
  /// table, 0.5 halves every difference between tissues; noise is not scaled).
  double contrast = 1.0;
  int supersample = 4;  ///< sub-samples per axis for partial-volume fractions
};

struct Phantom {
  Study study;                    ///< three channels (i16 HU) + mask (fat and kidney)
  Volume labels;                  ///< u8, the tissue with the largest fraction
  std::vector<Volume> fractions;  ///< f32, one per tissue incl. background; sum to 1
  /// Mean HU of each tissue in each phase, [tissue][phase] (after the contrast scaling).
  std::array<std::array<double, 3>, kPhantomTissues> means{};
};

Phantom make_phantom(const PhantomParams& params);

/// Materials for the phantom's five fractions, in tissue order (tissue_material of each
/// tissue's name): background and fat transparent; cortex, medulla and collecting system
/// coloured as in the demo.
std::vector<Material> phantom_materials();
/// The same colours with the iso-surface mode's opacities (per surface, not per mm): cortex
/// 0.3, medulla 0.5, collecting system 0.9, so inner surfaces show through (Fig. 5).
std::vector<Material> phantom_surface_materials();

/// Writes unenhanced/nephrographic/excretory, labels, mask and fraction_<tissue> NIfTIs into
/// dir (created); returns the paths written.
std::vector<std::string> write_phantom(const Phantom& phantom, const std::string& dir);

/// Signed distance (mm) of a world point to a shape: negative inside. It must not
/// overestimate the true distance (a 1-Lipschitz bound is enough).
using SignedDistance = std::function<double(const std::array<double, 3>& world)>;

/// Partial-volume fractions of an implicit shape on grid: voxels the surface may cross are
/// supersampled S x S x S (in index space, through the affine), others are 0 or 1. The
/// analytic scenes of the surface tests and benchmarks (spheres, tori) are built with it.
std::vector<float> implicit_fractions(const Grid& grid, const SignedDistance& sdf,
                                      int supersample = 4);
/// Signed distances of the analytic test shapes, centred at `centre` (mm).
SignedDistance sphere_distance(const std::array<double, 3>& centre, double radius);
/// A torus around the z axis: major radius R (centre to tube centre), minor radius r.
SignedDistance torus_distance(const std::array<double, 3>& centre, double R, double r);

}  // namespace voxfuse
