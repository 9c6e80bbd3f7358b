// Studies on their own grids: the world-frame and overlap checks, assembling and loading
// such studies, naming their volumes.
#include "voxfuse/grids.hpp"

#include <cstdio>
#include <filesystem>
#include <future>

#include "voxfuse/affine.hpp"
#include "voxfuse/dicom.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/io.hpp"
#include "voxfuse/transform.hpp"

namespace voxfuse {

namespace {

constexpr double kSameGridMm = 1e-3;

std::string label(const Volume& v) {
  return v.source.empty() ? "(unnamed volume)" : v.source;
}

std::string point(const std::array<double, 3>& p) {
  char b[96];
  std::snprintf(b, sizeof b, "%.4g,%.4g,%.4g", p[0], p[1], p[2]);
  return b;
}

// "t1" from "dir/t1.nii.gz", "t1.rawb.gz"; a DICOM "DIR#5" keeps its id ("In#5").
std::string stem_of(const std::string& path) {
  std::string name = std::filesystem::path(path).filename().string();
  for (const char* ext : {".gz", ".nii", ".hdr", ".rawb", ".raw"}) {
    const std::string e = ext;
    if (name.size() > e.size() && name.compare(name.size() - e.size(), e.size(), e) == 0)
      name.resize(name.size() - e.size());
  }
  return name;
}

bool on_grid(const Volume& v, const Grid& g, double tolerance_mm) {
  return grid_difference(g, v.grid) <= tolerance_mm;
}

}  // namespace

std::string world_frame(const Volume& v, const std::string& frame_of_reference) {
  if (!frame_of_reference.empty()) return "frame of reference " + frame_of_reference;
  switch (v.grid.sform_code > 0 ? v.grid.sform_code : v.grid.qform_code) {
    case 1:
    case 2:
      return "scanner";
    case 3:
      return "Talairach";
    case 4:
      return "MNI";
    case 5:
      return "template";
    default:
      return "";
  }
}

void check_same_world(const Volume& a, const std::string& frame_a, const Volume& b,
                      const std::string& frame_b, bool same_frame) {
  if (const char* fault = affine_fault(b.grid.affine))
    throw Error(label(b) + ": its voxel-to-world affine " + fault);
  if (!same_frame) {
    // Frames of reference only when both are known (a DICOM series beside a NIfTI file
    // compares the codes).
    const bool uids = !frame_a.empty() && !frame_b.empty();
    const std::string fa = world_frame(a, uids ? frame_a : ""),
                      fb = world_frame(b, uids ? frame_b : "");
    if (fa.empty() || fb.empty() || fa != fb)
      throw Error(label(b) + ": not in the world frame of " + label(a) + " (" +
                  (fb.empty() ? "unknown" : fb) + " vs " + (fa.empty() ? "unknown" : fa) +
                  "); --same-frame if they are");
  }
  const auto ba = world_box(a.grid), bb = world_box(b.grid);
  for (int i = 0; i < 3; ++i) {
    if (std::min(ba[1][i], bb[1][i]) - std::max(ba[0][i], bb[0][i]) <= kSameGridMm)
      throw Error(label(b) + ": does not overlap " + label(a) + " in the world (boxes " +
                  point(bb[0]) + " to " + point(bb[1]) + " and " + point(ba[0]) + " to " +
                  point(ba[1]) + " mm)");
  }
}

bool on_own_grids(const Study& s, double tolerance_mm) {
  for (const Volume& c : s.channels)
    if (!on_grid(c, s.grid, tolerance_mm)) return true;
  return s.mask && !on_grid(*s.mask, s.grid, tolerance_mm);
}

// Volumes on channel 0's grid get make_study's checks, the others check_same_world's; a
// study on one grid is make_study's own.
Study make_study_on_grids(std::vector<Volume> channels, std::vector<std::string> names,
                          std::optional<Volume> mask, const GridOptions& options,
                          const std::vector<std::string>& frames) {
  if (channels.empty()) throw Error("study: no channels given");
  bool own = false;
  for (const Volume& c : channels) own = own || !on_grid(c, channels[0].grid, kSameGridMm);
  own = own || (mask && !on_grid(*mask, channels[0].grid, kSameGridMm));
  if (!own) return make_study(std::move(channels), std::move(names), std::move(mask));
  if (names.empty())
    for (size_t c = 0; c < channels.size(); ++c)
      names.push_back(channels[c].source.empty() ? "channel" + std::to_string(c)
                                                 : stem_of(channels[c].source));
  if (names.size() != channels.size())
    throw Error("study: " + std::to_string(names.size()) + " names for " +
                std::to_string(channels.size()) + " channels");
  for (size_t c = 0; c < channels.size(); ++c)
    if (channels[c].source.empty()) channels[c].source = names[c];
  if (mask && mask->source.empty()) mask->source = "mask";
  auto frame = [&](size_t i) { return i < frames.size() ? frames[i] : std::string(); };
  auto check = [&](const Volume& v, size_t i) {
    if (on_grid(v, channels[0].grid, kSameGridMm))
      return check_aligned(channels[0], v, kSameGridMm);
    check_same_world(channels[0], frame(0), v, frame(i), options.same_frame);
    const int64_t need = v.voxels() * int64_t(type_size(v.type));
    if (int64_t(v.bytes.size()) != need)
      throw Error(label(v) + ": holds " + std::to_string(v.bytes.size()) +
                  " bytes, its grid needs " + std::to_string(need));
  };
  for (size_t c = 0; c < channels.size(); ++c) check(channels[c], c);
  if (mask) check(*mask, channels.size());
  Study s;
  s.grid = channels[0].grid;
  s.channels = std::move(channels);
  s.names = std::move(names);
  s.mask = std::move(mask);
  return s;
}

// Reads side by side as load_study does; DICOM series through read_dicom for their frame.
Study load_study_on_grids(const std::vector<std::string>& paths, const std::string& mask_path,
                          const StudyOptions& study_options, const GridOptions& options) {
  if (paths.empty()) throw Error("study: no channel files given");
  std::vector<std::string> all = paths;
  if (!mask_path.empty()) all.push_back(mask_path);
  struct Read {
    Volume v;
    std::string frame;
  };
  std::vector<std::future<Read>> reads;
  for (const std::string& p : all)
    reads.push_back(std::async(std::launch::async, [&study_options, p] {
      Read r;
      if (is_dicom_input(p)) {
        r.v = read_dicom(p, &r.frame);
      } else {
        r.v = read_volume(p, study_options.raw_spec);
      }
      return r;
    }));
  std::vector<Volume> channels;
  std::vector<std::string> names, frames;
  std::optional<Volume> mask;
  for (size_t i = 0; i < all.size(); ++i) {
    Read r = reads[i].get();
    frames.push_back(r.frame);
    if (i < paths.size()) {
      channels.push_back(std::move(r.v));
      names.push_back(stem_of(paths[i]));
    } else {
      mask = std::move(r.v);
    }
  }
  apply_transforms(channels, names, mask, options.transforms);
  return make_study_on_grids(std::move(channels), std::move(names), std::move(mask), options,
                             frames);
}

namespace {

// The index `volume` names among channels (file as given, name, or 1-based number), -1 for
// the mask.
int find_named(const std::vector<const Volume*>& channels, const std::vector<std::string>& names,
               bool has_mask, const std::string& volume, const std::string& what) {
  if (volume == "mask") {
    if (!has_mask) throw Error(what + ": \"mask\" named but the study has no mask");
    return -1;
  }
  for (size_t c = 0; c < channels.size(); ++c)
    if (volume == channels[c]->source || (c < names.size() && volume == names[c])) return int(c);
  if (!volume.empty() && volume.size() < 4 &&
      volume.find_first_not_of("0123456789") == std::string::npos) {
    const int k = std::stoi(volume);
    if (k >= 1 && k <= int(channels.size())) return k - 1;
  }
  std::string list;
  for (const std::string& n : names) list += (list.empty() ? "" : ", ") + n;
  throw Error(what + ": no volume \"" + volume + "\" in the study (" + list +
              ", a 1-based number, or mask)");
}

}  // namespace

int find_volume(const Study& s, const std::string& volume, const std::string& what) {
  std::vector<const Volume*> ch;
  for (const Volume& c : s.channels) ch.push_back(&c);
  return find_named(ch, s.names, s.mask.has_value(), volume, what);
}

VolumeTransform parse_volume_transform(const std::string& text) {
  const size_t eq = text.find('=');
  if (eq == std::string::npos || eq == 0 || eq + 1 == text.size())
    throw Error("--transform: \"" + text + "\" is not VOLUME=FILE (or VOLUME=FILE,REFERENCE)");
  VolumeTransform t;
  t.volume = text.substr(0, eq);
  t.file = text.substr(eq + 1);
  const size_t comma = t.file.find(',');
  if (comma != std::string::npos) {
    t.reference = t.file.substr(comma + 1);
    t.file.resize(comma);
    if (t.file.empty() || t.reference.empty())
      throw Error("--transform: \"" + text + "\" is not VOLUME=FILE,REFERENCE");
  }
  return t;
}

void apply_transforms(std::vector<Volume>& channels, const std::vector<std::string>& names,
                      std::optional<Volume>& mask, const std::vector<VolumeTransform>& transforms) {
  std::vector<const Volume*> ch;
  for (const Volume& c : channels) ch.push_back(&c);
  std::vector<int> done;
  for (const VolumeTransform& t : transforms) {
    const int i = find_named(ch, names, mask.has_value(), t.volume, "--transform " + t.volume);
    for (int d : done)
      if (d == i) throw Error("--transform: two transforms for " + t.volume);
    done.push_back(i);
    Volume& v = i < 0 ? *mask : channels[size_t(i)];
    if (const char* fault = affine_fault(v.grid.affine))
      throw Error(label(v) + ": its voxel-to-world affine " + fault);
    std::optional<Grid> ref;
    if (!t.reference.empty()) ref = read_volume(t.reference).grid;
    const Affine w = read_transform(t.file, v.grid, ref ? &*ref : nullptr);
    v.grid.affine = affine_multiply(w, v.grid.affine);
    if (const char* fault = affine_fault(v.grid.affine))
      throw Error(t.file + ": applied to " + label(v) + ", its affine " + fault);
  }
}

}  // namespace voxfuse
