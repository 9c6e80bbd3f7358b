// DICOM input through GDCM: a folder, a list of files or a DICOMDIR becomes one volume per
// series (split by echo time or image type where one series holds several volumes), slices
// sorted along their normal, Rescale Slope/Intercept applied, the affine in RAS as NIfTI has
// it. Classic one-file-per-slice and enhanced multi-frame files alike.
#pragma once

#include <string>
#include <vector>

#include "voxfuse/volume.hpp"

namespace voxfuse {

/// One 2D image of a series: a classic file, or frame `frame` (0-based) of a multi-frame one.
struct DicomSlice {
  std::string file;
  int frame = 0;
  double slope = 1, inter = 0;  ///< Rescale Slope / Intercept of this image
};

/// A volume found in DICOM files: one series, or one echo / image type of a series.
struct DicomSeries {
  std::string id;  ///< SeriesNumber, with ".K" (1-based) when the series splits into volumes
  std::string uid, number, description, modality, frame_of_reference, image_type;
  double echo_time = -1;           ///< ms, -1 when absent
  Grid grid;                       ///< dims, spacing, RAS affine (sform/qform code 1, scanner)
  std::string orientation;         ///< "axial", "sagittal", "coronal" or "oblique (N deg)", + axes
  std::vector<DicomSlice> slices;  ///< sorted along the slice normal (k = 0 first)
  std::string problem;             ///< why it cannot be read as a volume ("" when it can)
};

/// Largest relative deviation of a slice gap from the mean step (uneven spacing beyond it is
/// refused; gaps of about twice the step and more are reported as missing slices), and the
/// largest gantry tilt / slice shear accepted, in degrees.
constexpr double kDicomSpacingTolerance = 0.01;
constexpr double kDicomTiltToleranceDeg = 0.1;

/// True for what read_dicom takes: a folder, a DICOMDIR, a file in DICOM format (the DICM
/// preamble or a .dcm name), each optionally followed by "#SELECTOR".
bool is_dicom_input(const std::string& path);

/// Scans folders (recursively), files and DICOMDIRs for image series, in SeriesNumber order.
/// Images without geometry (secondary captures) and non-image objects are skipped with a
/// warning; a series that cannot form a volume carries its `problem`. Throws Error when a
/// named file is not a DICOM image, or when no image series is found.
std::vector<DicomSeries> scan_dicom(const std::vector<std::string>& paths);

/// Reads a scanned series' voxels. Throws Error "SERIES: problem".
Volume read_dicom_series(const DicomSeries& series);

/// Reads "PATH" (exactly one series there) or "PATH#SELECTOR" (a series id as `voxfuse info`
/// lists it, e.g. 5 or 8.2, a SeriesNumber or a SeriesInstanceUID), and its
/// FrameOfReferenceUID into frame_of_reference when given. Throws Error.
Volume read_dicom(const std::string& spec, std::string* frame_of_reference = nullptr);

/// A one-line name for messages: "PATH series 8.2 (gre_field_mapping)".
std::string dicom_series_name(const DicomSeries& series);

}  // namespace voxfuse
