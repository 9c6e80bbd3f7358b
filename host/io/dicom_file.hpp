// One DICOM file as the series scanner sees it (not public API): its images' identity,
// geometry and scaling read through GDCM without the pixel data, and the decoded pixels.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "voxfuse/volume.hpp"

namespace voxfuse::dicom_detail {

/// One 2D image: a classic file, or one frame of an enhanced multi-frame file (its
/// per-frame functional groups over the shared ones over the top-level attributes).
struct Frame {
  std::string file;
  int frame = 0;
  std::string series_uid, series_number, description, modality, frame_of_reference;
  std::string image_type, sop_class;
  double echo_time = -1;
  int rows = 0, cols = 0;
  bool has_geometry = false;    // ImageOrientation/PositionPatient and PixelSpacing present
  std::array<double, 6> iop{};  // row direction (along i), column direction (along j), LPS
  std::array<double, 3> ipp{};  // centre of the first voxel, LPS mm
  std::array<double, 2> pixel_spacing{};  // between rows (j), between columns (i)
  double slice_step = 0;                  // SpacingBetweenSlices, else SliceThickness (or 0)
  double slope = 1, inter = 0;
  double gantry_tilt = 0;
};

/// What one file holds.
struct FileInfo {
  enum Kind { kImage, kNonImage, kDicomDir } kind = kImage;
  std::vector<Frame> frames;            // kImage
  std::string sop_class;                // kNonImage: for the warning
  std::vector<std::string> referenced;  // kDicomDir: the image files it names (absolute)
};

/// True when the file starts like DICOM: "DICM" at byte 128, or a bare little-endian data
/// set beginning in group 0008 (old files without the preamble).
bool looks_like_dicom(const std::string& path);

/// Walks every element, item and fragment of the file: all inside it, sequences closed.
/// Throws Error "PATH: not a readable DICOM file (...)". GDCM asserts on such files.
void check_structure(const std::string& path);

/// Reads a file's attributes (up to the pixel data), after check_structure. Throws Error
/// "PATH: problem".
FileInfo read_file_info(const std::string& path);

/// Decoded pixels of every frame of `path` (GDCM decodes the compressed transfer syntaxes),
/// one sample per pixel, host byte order: frames * rows * cols values of `type`.
struct Pixels {
  DataType type = DataType::U16;
  int64_t frames = 0, rows = 0, cols = 0;
  std::vector<uint8_t> bytes;
};
Pixels read_pixels(const std::string& path);

/// The human name of a SOP class ("Secondary Capture Image Storage") or the UID itself.
std::string sop_class_name(const std::string& uid);

}  // namespace voxfuse::dicom_detail
