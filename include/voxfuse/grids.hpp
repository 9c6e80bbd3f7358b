// Studies whose volumes lie on their own grids: each keeps its grid and voxel-to-world
// affine; they must share one world frame and overlap. Classification runs on one reference
// grid, the other volumes resampled onto it (resample.hpp).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "voxfuse/device.hpp"
#include "voxfuse/resample.hpp"
#include "voxfuse/study.hpp"

namespace voxfuse {

/// An affine from a registration tool for one volume of a study (transform.hpp).
struct VolumeTransform {
  std::string volume;     ///< the channel (its file, name or 1-based number) or "mask"
  std::string file;       ///< the transform file
  std::string reference;  ///< FSL FLIRT: the -ref image its matrix was estimated against
};

/// Parses "VOLUME=FILE" or "VOLUME=FILE,REFERENCE" (--transform); throws Error.
VolumeTransform parse_volume_transform(const std::string& text);

struct GridOptions {
  /// The user vouches that every volume is in one world frame (DICOM frames of reference
  /// and NIfTI xform codes are then not compared).
  bool same_frame = false;
  /// Composed into the named volumes' voxel-to-world affines before any check.
  std::vector<VolumeTransform> transforms;
};

/// The world frame a volume's affine maps to: "frame of reference UID" when a DICOM
/// FrameOfReferenceUID is known, else by its NIfTI codes (sform's, else qform's): "scanner"
/// (scanner or aligned; raw volumes too), "Talairach", "MNI", "template", or "" (code 0:
/// voxel grid only, no world frame).
std::string world_frame(const Volume& v, const std::string& frame_of_reference = "");

/// Checks that b can join a on its own grid: the same world frame (unless same_frame; two
/// frames of reference are compared when both are known, else the NIfTI codes) and world
/// boxes that overlap; throws Error naming both files.
void check_same_world(const Volume& a, const std::string& frame_a, const Volume& b,
                      const std::string& frame_b, bool same_frame);

/// True when a channel or the mask lies on a grid other than the study's (channel 0's).
bool on_own_grids(const Study& s, double tolerance_mm = 1e-3);

/// make_study for volumes on their own grids: grids equal to channel 0's within 1e-3 mm
/// are checked as make_study does, the others by check_same_world. frames: the DICOM frames
/// of reference of the channels then the mask ("" where unknown; empty: none known).
Study make_study_on_grids(std::vector<Volume> channels, std::vector<std::string> names,
                          std::optional<Volume> mask, const GridOptions& options,
                          const std::vector<std::string>& frames = {});
/// load_study for volumes on their own grids (DICOM series carry their frame of reference).
Study load_study_on_grids(const std::vector<std::string>& paths, const std::string& mask_path,
                          const StudyOptions& study_options, const GridOptions& options);

/// Composes each transform into the voxel-to-world affine of the volume it names (channels
/// by file, name or 1-based number, or "mask"); throws Error naming the file.
void apply_transforms(std::vector<Volume>& channels, const std::vector<std::string>& names,
                      std::optional<Volume>& mask, const std::vector<VolumeTransform>& transforms);

/// The channel `volume` names (a file as given, a channel name, or a 1-based number), or -1
/// for "mask"; throws Error listing the names.
int find_volume(const Study& s, const std::string& volume, const std::string& what);

/// The reference grid `spec` names: a volume (find_volume), "finest" (the channel with the
/// smallest voxels), "mm=X" (X mm cubes over the default's box, on its axes) or "" (the
/// default: the finest channel whose box holds the mask's, or the finest one). Throws Error.
Grid reference_grid(const Study& s, const std::string& spec);

/// The study on `grid`: every channel resampled there on the device (a channel already on
/// it is kept as it is), the mask resampled trilinearly and kept at >= 0.5. Reference voxels
/// outside any channel are left out: without a mask, the new mask holds the voxels inside
/// every channel where some channel is non-zero (the classifier's own default). Returns
/// `s` itself when nothing lies on another grid.
Study resample_study(Device& device, const Study& s, const Grid& grid,
                     Interpolation method = Interpolation::Trilinear);

}  // namespace voxfuse
