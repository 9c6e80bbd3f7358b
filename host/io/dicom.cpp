// DICOM volumes: a scanned series' pixels assembled slice by slice (Rescale Slope/Intercept
// kept as the volume's scaling when every slice shares it, else applied into float32), and
// "PATH#SELECTOR" naming one series of a folder, a file list or a DICOMDIR.
#include "voxfuse/dicom.hpp"

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <map>

#include "dicom_file.hpp"
#include "io_util.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/io.hpp"

namespace voxfuse {

namespace fs = std::filesystem;

namespace {

// PATH and SELECTOR of "PATH#SELECTOR"; a path that exists as written has no selector.
std::pair<std::string, std::string> split_selector(const std::string& spec) {
  std::error_code ec;
  const size_t hash = spec.rfind('#');
  if (fs::exists(spec, ec) || hash == std::string::npos) return {spec, ""};
  return {spec.substr(0, hash), spec.substr(hash + 1)};
}

std::string id_list(const std::vector<const DicomSeries*>& list) {
  std::string s;
  for (const auto* p : list) s += (s.empty() ? "" : ", ") + p->id;
  return s;
}

}  // namespace

bool is_dicom_input(const std::string& path) {
  const std::string p = split_selector(path).first;
  if (is_nifti_path(p) || is_raw_path(p)) return false;
  std::error_code ec;
  if (fs::is_directory(p, ec)) return true;
  if (!fs::is_regular_file(p, ec)) return false;
  const std::string name = fs::path(p).filename().string();
  return io_detail::ends_with(name, "DICOMDIR") || io_detail::ends_with(name, ".dcm") ||
         dicom_detail::looks_like_dicom(p);
}

Volume read_dicom_series(const DicomSeries& s) {
  const std::string name = dicom_series_name(s);
  if (!s.problem.empty()) throw Error(name + ": " + s.problem);
  const Grid& g = s.grid;
  io_detail::checked_voxels(name, "series", {g.dims.begin(), g.dims.end()});
  // Each file decoded once (an enhanced file holds every frame).
  std::map<std::string, dicom_detail::Pixels> pixels;
  for (const auto& sl : s.slices) {
    if (pixels.count(sl.file)) continue;
    dicom_detail::Pixels p = dicom_detail::read_pixels(sl.file);
    if (p.cols != g.dims[0] || p.rows != g.dims[1])
      throw Error(sl.file + ": pixel data is " + std::to_string(p.cols) + "x" +
                  std::to_string(p.rows) + " where its header says " + std::to_string(g.dims[0]) +
                  "x" + std::to_string(g.dims[1]));
    pixels.emplace(sl.file, std::move(p));
  }
  // One type and one scaling for all slices keeps the stored values; else float32.
  const auto& first = pixels.at(s.slices[0].file);
  bool uniform = true;
  for (const auto& sl : s.slices) {
    uniform = uniform && sl.slope == s.slices[0].slope && sl.inter == s.slices[0].inter &&
              pixels.at(sl.file).type == first.type;
  }
  Volume v;
  v.grid = g;
  v.type = uniform ? first.type : DataType::F32;
  v.source = name;
  if (uniform) v.scl_slope = s.slices[0].slope, v.scl_inter = s.slices[0].inter;
  const size_t es = type_size(v.type);
  const int64_t plane = g.dims[0] * g.dims[1];
  v.bytes.resize(size_t(g.voxels()) * es);
  for (int64_t k = 0; k < g.dims[2]; ++k) {
    const DicomSlice& sl = s.slices[k];
    const auto& p = pixels.at(sl.file);
    if (sl.frame >= p.frames)
      throw Error(sl.file + ": frame " + std::to_string(sl.frame + 1) + " of " +
                  std::to_string(p.frames) + " missing from the pixel data");
    uint8_t* dst = v.bytes.data() + size_t(k * plane) * es;
    if (uniform) {
      std::memcpy(dst, p.bytes.data() + size_t(sl.frame * plane) * es, size_t(plane) * es);
      continue;
    }
    // The slice as a volume of its own scaling: Volume's conversion does the arithmetic.
    Volume one;
    one.grid.dims = {g.dims[0], g.dims[1], 1};
    one.type = p.type;
    one.scl_slope = sl.slope, one.scl_inter = sl.inter;
    const size_t ps = type_size(p.type);
    const uint8_t* src = p.bytes.data() + size_t(sl.frame * plane) * ps;
    one.bytes.assign(src, src + size_t(plane) * ps);
    const std::vector<float> values = one.to_float();
    std::memcpy(dst, values.data(), size_t(plane) * 4);
  }
  return v;
}

Volume read_dicom(const std::string& spec, std::string* frame_of_reference) {
  const auto [path, selector] = split_selector(spec);
  const std::vector<DicomSeries> all = scan_dicom({path});
  std::vector<const DicomSeries*> pick;
  if (selector.empty()) {
    for (const auto& s : all) pick.push_back(&s);
  } else {
    // The listed id first; else every volume of a SeriesNumber or SeriesInstanceUID.
    for (const auto& s : all)
      if (s.id == selector) pick.push_back(&s);
    if (pick.empty())
      for (const auto& s : all)
        if (s.number == selector || s.uid == selector) pick.push_back(&s);
  }
  if (pick.empty()) {
    std::vector<const DicomSeries*> every;
    for (const auto& s : all) every.push_back(&s);
    throw Error(spec + ": no series " + selector + " (found " + id_list(every) + ")");
  }
  if (pick.size() > 1)
    throw Error(spec + ": holds " + std::to_string(pick.size()) + " volumes (series " +
                id_list(pick) + "): pick one as " + path +
                "#ID (voxfuse info lists the ids; a SeriesNumber or SeriesInstanceUID works too)");
  Volume v = read_dicom_series(*pick[0]);
  v.source = spec;
  if (frame_of_reference) *frame_of_reference = pick[0]->frame_of_reference;
  return v;
}

}  // namespace voxfuse
