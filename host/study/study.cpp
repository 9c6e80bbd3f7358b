// Studies: aligned channels on one grid plus an optional mask, with the alignment checks and
// the interleaved float view the kernels consume.
#include "voxfuse/study.hpp"

#include <cmath>
#include <filesystem>
#include <future>

#include "voxfuse/errors.hpp"

namespace voxfuse {

namespace {

// The name a message uses for a volume.
std::string label(const Volume& v) {
  return v.source.empty() ? "(unnamed volume)" : v.source;
}

// "t1" from "dir/t1.nii.gz", "t1.rawb.gz", "t1.nii".
std::string stem_of(const std::string& path) {
  std::string name = std::filesystem::path(path).filename().string();
  for (const char* ext : {".gz", ".nii", ".hdr", ".rawb", ".raw"}) {
    const std::string e = ext;
    if (name.size() > e.size() && name.compare(name.size() - e.size(), e.size(), e) == 0)
      name.resize(name.size() - e.size());
  }
  return name;
}

}  // namespace

// A study on its volumes' own grids (grids.hpp) has no single-grid view: refused, never read
// out of bounds.
void require_one_grid(const Study& s) {
  for (const Volume& c : s.channels)
    if (c.grid.dims != s.grid.dims)
      throw Error(label(c) + ": lies on its own grid; resample the study onto one grid first");
  if (s.mask && s.mask->grid.dims != s.grid.dims)
    throw Error(label(*s.mask) + ": lies on its own grid; resample the study onto one grid first");
}

std::vector<float> Study::interleaved() const {
  require_one_grid(*this);
  const size_t n = channels.size();
  const int64_t voxels = grid.voxels();
  std::vector<float> x(size_t(voxels) * n);
  // One channel at a time (to_float dispatches on the type once), scattered to v*n + c.
  for (size_t c = 0; c < n; ++c) {
    const std::vector<float> f = channels[c].to_float();
    for (int64_t v = 0; v < voxels; ++v) x[size_t(v) * n + c] = f[size_t(v)];
  }
  return x;
}

// 1 inside (non-zero, not NaN), 0 outside; no mask means every voxel is inside.
std::vector<uint8_t> Study::mask_bytes() const {
  require_one_grid(*this);
  if (!mask) return std::vector<uint8_t>(size_t(grid.voxels()), 1);
  const std::vector<float> m = mask->to_float();
  std::vector<uint8_t> out(m.size());
  for (size_t i = 0; i < m.size(); ++i)
    out[i] = m[i] != 0.0f && !std::isnan(m[i]) ? 1 : 0;  // NaN: outside
  return out;
}

// Grids must agree within the tolerance, and b must hold the bytes its grid promises.
void check_aligned(const Volume& a, const Volume& b, double tolerance_mm) {
  std::string what;
  const double diff = grid_difference(a.grid, b.grid, &what);
  if (!(diff <= tolerance_mm))
    throw Error(label(b) + ": not aligned with " + label(a) + ": " + what);
  const int64_t need = b.voxels() * int64_t(type_size(b.type));
  if (int64_t(b.bytes.size()) != need)
    throw Error(label(b) + ": holds " + std::to_string(b.bytes.size()) + " bytes, its grid needs " +
                std::to_string(need));
}

// Assembles channels and mask, naming unnamed ones, then checks every grid against channel 0.
Study make_study(std::vector<Volume> channels, std::vector<std::string> names,
                 std::optional<Volume> mask, double tolerance_mm) {
  if (channels.empty()) throw Error("study: no channels given");
  if (names.empty()) {
    for (size_t c = 0; c < channels.size(); ++c) {
      const std::string& src = channels[c].source;
      names.push_back(src.empty() ? "channel" + std::to_string(c) : stem_of(src));
    }
  }
  if (names.size() != channels.size()) {
    throw Error("study: " + std::to_string(names.size()) + " names for " +
                std::to_string(channels.size()) + " channels");
  }
  // Unnamed in-memory volumes take their channel name, so messages can say which one failed.
  for (size_t c = 0; c < channels.size(); ++c) {
    if (channels[c].source.empty()) channels[c].source = names[c];
  }
  if (mask && mask->source.empty()) mask->source = "mask";
  for (size_t c = 0; c < channels.size(); ++c)
    check_aligned(channels[0], channels[c], tolerance_mm);
  if (mask) check_aligned(channels[0], *mask, tolerance_mm);

  // The study's grid is channel 0's; all others matched it above.
  Study s;
  s.grid = channels[0].grid;
  s.channels = std::move(channels);
  s.names = std::move(names);
  s.mask = std::move(mask);
  return s;
}

// Reads each file (raw ones through options.raw_spec or their sidecar) into make_study.
Study load_study(const std::vector<std::string>& paths, const std::string& mask_path,
                 const StudyOptions& options) {
  if (paths.empty()) throw Error("study: no channel files given");
  // The files are read side by side (decompression dominates), then checked in order, so the
  // first bad file in the list is the one reported.
  std::vector<std::string> all = paths;
  if (!mask_path.empty()) all.push_back(mask_path);
  std::vector<std::future<Volume>> reads;
  for (const std::string& p : all)
    reads.push_back(
        std::async(std::launch::async, [&options, p] { return read_volume(p, options.raw_spec); }));
  std::vector<Volume> channels;
  std::vector<std::string> names;
  for (size_t i = 0; i < paths.size(); ++i) {
    channels.push_back(reads[i].get());
    names.push_back(stem_of(paths[i]));
    check_aligned(channels.front(), channels.back(), options.tolerance_mm);
  }
  std::optional<Volume> mask;
  if (!mask_path.empty()) mask = reads.back().get();
  return make_study(std::move(channels), std::move(names), std::move(mask), options.tolerance_mm);
}

}  // namespace voxfuse
