// DICOM series: files found in folders, lists and DICOMDIRs are grouped into volumes (by
// SeriesInstanceUID, then echo time and image type), sorted along the slice normal and
// checked (one size, one orientation, even spacing, no tilt); the affine is built from
// ImageOrientationPatient / ImagePositionPatient / PixelSpacing and the measured slice step,
// in LPS, then turned into RAS (x and y negated) as NIfTI has it.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <set>
#include <tuple>

#include "dicom_file.hpp"
#include "io_util.hpp"
#include "voxfuse/dicom.hpp"
#include "voxfuse/errors.hpp"

namespace voxfuse {

namespace fs = std::filesystem;
using dicom_detail::FileInfo;
using dicom_detail::Frame;
using io_detail::num;

namespace {

using Vec3 = std::array<double, 3>;
double dot(const Vec3& a, const Vec3& b) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}
Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
Vec3 sub(const Vec3& a, const Vec3& b) {
  return {a[0] - b[0], a[1] - b[1], a[2] - b[2]};
}
Vec3 scaled(const Vec3& a, double s) {
  return {a[0] * s, a[1] * s, a[2] * s};
}

std::string file_name(const std::string& path) {
  return fs::path(path).filename().string();
}

// "sagittal", or "oblique (12.3 deg from axial)", and the axes' directions ("axes PIR").
std::string orientation_text(const Vec3& normal_lps, const Affine& ras) {
  const char* planes[3] = {"sagittal", "coronal", "axial"};
  int best = 0;
  for (int a = 1; a < 3; ++a)
    if (std::fabs(normal_lps[a]) > std::fabs(normal_lps[best])) best = a;
  const double off = std::acos(std::min(1.0, std::fabs(normal_lps[best]))) * 180 / M_PI;
  std::string s =
      off < 0.01 ? planes[best]
                 : "oblique (" + num(std::round(off * 10) / 10) + " deg from " + planes[best] + ")";
  std::string axes;
  for (int c = 0; c < 3; ++c) {
    int r = 0;
    for (int k = 1; k < 3; ++k)
      if (std::fabs(ras[4 * k + c]) > std::fabs(ras[4 * r + c])) r = k;
    axes += ras[4 * r + c] >= 0 ? "RAS"[r] : "LPI"[r];
  }
  return s + ", axes " + axes;
}

// Sorts the frames along the normal, checks them and sets grid, orientation and slices;
// a failed check sets `problem` instead.
void build_geometry(std::vector<Frame> frames, DicomSeries& s) {
  const Frame& f0 = frames[0];
  for (const Frame& f : frames) {
    const std::string where = file_name(f0.file) + " and " + file_name(f.file);
    if (f.rows != f0.rows || f.cols != f0.cols) {
      s.problem = "slices of different sizes (" + std::to_string(f0.cols) + "x" +
                  std::to_string(f0.rows) + " and " + std::to_string(f.cols) + "x" +
                  std::to_string(f.rows) + " in " + where + ")";
      return;
    }
    for (int i = 0; i < 6; ++i) {
      if (std::fabs(f.iop[i] - f0.iop[i]) > 1e-4) {
        s.problem = "mixed orientations (ImageOrientationPatient differs in " + where + ")";
        return;
      }
    }
    for (int i = 0; i < 2; ++i) {
      if (std::fabs(f.pixel_spacing[i] - f0.pixel_spacing[i]) > 1e-4 * f0.pixel_spacing[i]) {
        s.problem = "mixed pixel spacings in " + where;
        return;
      }
    }
  }
  const Vec3 row = {f0.iop[0], f0.iop[1], f0.iop[2]}, col = {f0.iop[3], f0.iop[4], f0.iop[5]};
  if (std::fabs(dot(row, row) - 1) > 1e-3 || std::fabs(dot(col, col) - 1) > 1e-3 ||
      std::fabs(dot(row, col)) > 1e-3 || !(f0.pixel_spacing[0] > 0 && f0.pixel_spacing[1] > 0)) {
    s.problem = "invalid geometry in " + file_name(f0.file) +
                " (ImageOrientationPatient not two orthogonal unit vectors, or PixelSpacing <= 0)";
    return;
  }
  const Vec3 n = cross(row, col);
  auto dist = [&](const Frame& f) { return dot({f.ipp[0], f.ipp[1], f.ipp[2]}, n); };
  std::stable_sort(frames.begin(), frames.end(),
                   [&](const Frame& a, const Frame& b) { return dist(a) < dist(b); });
  const size_t N = frames.size();
  Vec3 step_vec = scaled(n, f0.slice_step > 0 ? f0.slice_step : 1.0);
  if (N > 1) {
    std::vector<double> gaps;
    for (size_t k = 0; k + 1 < N; ++k) gaps.push_back(dist(frames[k + 1]) - dist(frames[k]));
    std::vector<double> sorted = gaps;
    std::sort(sorted.begin(), sorted.end());
    const double typical = sorted[sorted.size() / 2];
    if (sorted.front() < 1e-3) {
      std::set<long long> at;
      for (const Frame& f : frames) at.insert(std::llround(dist(f) * 100));
      s.problem = std::to_string(N) + " images at " + std::to_string(at.size()) +
                  " positions (several volumes in one series, e.g. a time series): not one "
                  "3D volume";
      return;
    }
    for (size_t k = 0; k < gaps.size(); ++k) {
      if (std::fabs(gaps[k] - typical) <= kDicomSpacingTolerance * typical) continue;
      const std::string between =
          file_name(frames[k].file) + " and " + file_name(frames[k + 1].file);
      if (gaps[k] > 1.5 * typical) {
        s.problem = "missing slice(s): a gap of " + num(gaps[k]) + " mm between " + between +
                    " where the slice step is " + num(typical) + " mm (about " +
                    std::to_string(std::lround(gaps[k] / typical) - 1) + " slice(s) missing)";
      } else {
        s.problem = "uneven slice spacing: gaps from " + num(sorted.front()) + " to " +
                    num(sorted.back()) + " mm (" + between + " are " + num(gaps[k]) +
                    " mm apart; tolerance " + num(kDicomSpacingTolerance * 100) + "%)";
      }
      return;
    }
    // The measured step: first to last position, which must run along the normal.
    const Vec3 first = {frames[0].ipp[0], frames[0].ipp[1], frames[0].ipp[2]};
    const Vec3 span =
        sub({frames[N - 1].ipp[0], frames[N - 1].ipp[1], frames[N - 1].ipp[2]}, first);
    const double along = dot(span, n);
    const Vec3 lateral = sub(span, scaled(n, along));
    const double tilt = std::atan2(std::sqrt(dot(lateral, lateral)), along) * 180 / M_PI;
    if (tilt > kDicomTiltToleranceDeg) {
      s.problem = "gantry tilt or sheared slices: the positions run " + num(tilt) +
                  " deg off the slice normal (GantryDetectorTilt " + num(f0.gantry_tilt) +
                  "; tolerance " + num(kDicomTiltToleranceDeg) + " deg)";
      return;
    }
    step_vec = scaled(span, 1.0 / double(N - 1));
  }
  // LPS affine: columns are i (along a row), j (down a column), k (slice) and the origin.
  const Vec3 ex = scaled(row, f0.pixel_spacing[1]), ey = scaled(col, f0.pixel_spacing[0]);
  Grid& g = s.grid;
  g.dims = {f0.cols, f0.rows, int64_t(N)};
  g.spacing = {f0.pixel_spacing[1], f0.pixel_spacing[0], std::sqrt(dot(step_vec, step_vec))};
  g.sform_code = g.qform_code = 1;
  for (int r = 0; r < 3; ++r) {
    const double flip = r < 2 ? -1 : 1;  // LPS -> RAS
    g.affine[4 * r + 0] = flip * ex[r];
    g.affine[4 * r + 1] = flip * ey[r];
    g.affine[4 * r + 2] = flip * step_vec[r];
    g.affine[4 * r + 3] = flip * frames[0].ipp[r];
  }
  s.orientation = orientation_text(n, g.affine);
  for (const Frame& f : frames) s.slices.push_back({f.file, f.frame, f.slope, f.inter});
}

// Every file under the paths: folders recursively (in name order), files as given.
struct Found {
  std::string path;
  bool named;  // given by the user (errors) rather than found in a folder (warnings)
};
std::vector<Found> list_files(const std::vector<std::string>& paths) {
  std::vector<Found> out;
  for (const auto& p : paths) {
    std::error_code ec;
    if (fs::is_directory(p, ec)) {
      std::vector<std::string> files;
      for (const auto& e : fs::recursive_directory_iterator(p, ec))
        if (e.is_regular_file(ec)) files.push_back(e.path().string());
      std::sort(files.begin(), files.end());
      for (auto& f : files)
        if (dicom_detail::looks_like_dicom(f)) out.push_back({f, false});
    } else if (fs::is_regular_file(p, ec)) {
      if (!dicom_detail::looks_like_dicom(p)) throw Error(p + ": not a DICOM file");
      out.push_back({p, true});
    } else {
      throw Error(p + ": no such file or folder");
    }
  }
  return out;
}

double series_number_value(const std::string& s) {
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  return end == s.c_str() ? 1e300 : v;
}

}  // namespace

std::string dicom_series_name(const DicomSeries& s) {
  std::string where =
      s.slices.empty() ? std::string("DICOM") : fs::path(s.slices[0].file).parent_path().string();
  return where + " series " + s.id + (s.description.empty() ? "" : " (" + s.description + ")");
}

std::vector<DicomSeries> scan_dicom(const std::vector<std::string>& paths) {
  std::string what;
  for (const auto& p : paths) what += (what.empty() ? "" : " ") + p;
  // Frames of every image file, once each (a DICOMDIR adds the files it names).
  std::vector<Frame> frames;
  std::set<std::string> seen;
  int non_image = 0, unreadable = 0;
  std::string non_image_example;
  std::vector<Found> files = list_files(paths);
  for (size_t i = 0; i < files.size(); ++i) {
    const Found f = files[i];
    std::error_code ec;
    if (!seen.insert(fs::weakly_canonical(f.path, ec).string()).second) continue;
    FileInfo info;
    try {
      info = dicom_detail::read_file_info(f.path);
    } catch (const Error& e) {
      if (f.named) throw;
      if (++unreadable == 1) warn(std::string(e.what()) + ": skipped");
      continue;
    }
    if (info.kind == FileInfo::kDicomDir) {
      // A named DICOMDIR stands for its files; one found in a folder adds nothing new.
      if (f.named)
        for (const auto& r : info.referenced) files.push_back({r, true});
    } else if (info.kind == FileInfo::kNonImage) {
      const std::string msg = f.path + ": not an image (" +
                              dicom_detail::sop_class_name(info.sop_class) + ", no pixel data)";
      if (f.named) throw Error(msg);
      if (++non_image == 1) non_image_example = msg;
    } else {
      for (auto& fr : info.frames) frames.push_back(std::move(fr));
    }
  }
  if (unreadable > 1) warn(what + ": " + std::to_string(unreadable) + " unreadable files skipped");
  if (non_image > 0)
    warn(non_image_example + ": skipped" +
         (non_image > 1 ? " (and " + std::to_string(non_image - 1) + " more non-image objects)"
                        : ""));
  // Images without geometry (secondary captures, RGB screenshots) cannot be placed: skipped.
  std::map<std::string, std::pair<int, std::string>> no_geometry;
  std::map<std::tuple<std::string, double, std::string>, std::vector<Frame>> groups;
  for (auto& f : frames) {
    if (!f.has_geometry) {
      auto& e = no_geometry[f.series_number + " (" + f.description + ")"];
      if (e.first++ == 0) e.second = f.file + ", " + dicom_detail::sop_class_name(f.sop_class);
      continue;
    }
    groups[{f.series_uid, f.echo_time, f.image_type}].push_back(std::move(f));
  }
  for (const auto& [series, e] : no_geometry)
    warn("series " + series + ": " + std::to_string(e.first) +
         " image(s) without geometry skipped (" + e.second + ")");
  if (groups.empty()) {
    throw Error(what + ": no image series with geometry found" +
                (non_image ? " (" + std::to_string(non_image) + " non-image objects)" : "") +
                (frames.empty() && non_image == 0 ? " (no DICOM image files)" : ""));
  }
  // One volume per group; a series split into several gets ids NUMBER.1, NUMBER.2, ...
  std::vector<DicomSeries> out;
  std::map<std::string, int> parts;
  for (auto& [key, fr] : groups) ++parts[std::get<0>(key)];
  std::map<std::string, int> next;
  for (auto& [key, fr] : groups) {
    DicomSeries s;
    const Frame& f = fr[0];
    s.uid = f.series_uid;
    s.number = f.series_number;
    s.description = f.description;
    s.modality = f.modality;
    s.frame_of_reference = f.frame_of_reference;
    s.image_type = f.image_type;
    s.echo_time = f.echo_time;
    s.id = s.number.empty() ? "?" : s.number;
    if (parts[s.uid] > 1) s.id += "." + std::to_string(++next[s.uid]);
    const DicomSlice first{f.file, f.frame, f.slope, f.inter};
    build_geometry(std::move(fr), s);
    if (s.slices.empty()) s.slices.push_back(first);  // a refused series: for its name
    out.push_back(std::move(s));
  }
  std::stable_sort(out.begin(), out.end(), [](const DicomSeries& a, const DicomSeries& b) {
    return std::make_tuple(series_number_value(a.number), a.id) <
           std::make_tuple(series_number_value(b.number), b.id);
  });
  return out;
}

}  // namespace voxfuse
