// Affine transforms written by registration tools, as world (RAS, mm) matrices composed into
// a volume's voxel-to-world affine: ITK / ANTs text (.txt, .tfm), ANTs binary .mat (MATLAB
// v4), FSL FLIRT .mat (scaled-voxel coordinates, with its reference image) and a plain 4x4
// world matrix. docs/inputs-outputs.md gives each convention.
#pragma once

#include <string>

#include "voxfuse/volume.hpp"

namespace voxfuse {

/// The RAS world-to-world matrix that brings `moving` (the volume the file is applied to)
/// into the study's world: the new voxel-to-world affine is result * moving.affine.
/// - ITK / ANTs (text or binary): the file maps fixed to moving points in LPS; the result is
///   its inverse, in RAS.
/// - FSL FLIRT (.mat holding 16 numbers): maps the moving image's scaled-voxel coordinates
///   to those of `flirt_reference` (required), x flipped where an affine's determinant is
///   positive.
/// - any other file of 16 numbers (4 rows): a RAS matrix from the moving volume's world to
///   the study's, used as it is.
/// Throws Error "FILE: problem".
Affine read_transform(const std::string& file, const Grid& moving,
                      const Grid* flirt_reference = nullptr);

}  // namespace voxfuse
