// `voxfuse info FILE...`: grid, type, value range of each file and whether they form a study;
// for a DICOM folder, DICOMDIR or file (without #SERIES) the series found there.
#include <cstdio>
#include <filesystem>
#include <optional>

#include "cli/commands.hpp"
#include "cli/grid_options.hpp"
#include "cli/option_checks.hpp"
#include "voxfuse/dicom.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/grids.hpp"
#include "voxfuse/io.hpp"
#include "voxfuse/study.hpp"

namespace voxfuse::cli {

namespace {

// One block per series: the id to pick it by, what it is, its grid and its world frame.
// Returns the series that cannot be read, for the exit status.
std::vector<const DicomSeries*> list_series(const std::string& path,
                                            const std::vector<DicomSeries>& all) {
  std::vector<const DicomSeries*> refused;
  std::error_code ec;
  std::printf("%s: %zu DICOM series", path.c_str(), all.size());
  if (std::filesystem::exists(path, ec)) std::printf(" (pick one as %s#ID)", path.c_str());
  std::printf("\n");
  for (const auto& s : all) {
    const auto& g = s.grid;
    std::printf("  #%-8s %s, %s", s.id.c_str(), s.modality.empty() ? "?" : s.modality.c_str(),
                s.description.empty() ? "(no description)" : s.description.c_str());
    if (s.echo_time >= 0) std::printf(", TE %g ms", s.echo_time);
    if (!s.image_type.empty()) std::printf(", %s", s.image_type.c_str());
    std::printf("\n");
    if (!s.problem.empty()) {
      std::printf("      refused  %s\n", s.problem.c_str());
      refused.push_back(&s);
      continue;
    }
    std::printf("      grid     %lld x %lld x %lld, %g x %g x %g mm, %s\n", (long long)g.dims[0],
                (long long)g.dims[1], (long long)g.dims[2], g.spacing[0], g.spacing[1],
                g.spacing[2], s.orientation.c_str());
    std::printf("      frame    %s\n", s.frame_of_reference.empty() ? "(no frame of reference)"
                                                                    : s.frame_of_reference.c_str());
    std::printf("      uid      %s\n", s.uid.c_str());
  }
  return refused;
}

}  // namespace

void add_info(CLI::App& app, Globals&) {
  auto* cmd = app.add_subcommand("info", "Describe volumes and check they form an aligned study");
  struct Opts {
    std::vector<std::string> files;
    std::string raw;
    double tolerance = 1e-3;
    bool same_frame = false;
  };
  auto o = std::make_shared<Opts>();
  cmd->add_option("files", o->files,
                  "NIfTI (.nii, .nii.gz) or raw (.raw, .rawb[.gz]) volumes, or DICOM: a folder, "
                  "DICOMDIR or .dcm file lists its series; PATH#ID reads one (ID as listed, a "
                  "SeriesNumber or a SeriesInstanceUID)")
      ->required();
  cmd->add_option("--raw", o->raw,
                  "Layout of raw files without a sidecar: DIMS:TYPE[:SPACING][:be]"
                  ", e.g. 91x109x91:u8:2x2x2");
  cmd->add_option("--tolerance", o->tolerance, "Alignment tolerance in mm")
      ->check(in(limits::kAlignTolerance))
      ->capture_default_str();
  add_same_frame_flag(cmd, o->same_frame);
  cmd->callback([o] {
    std::optional<RawSpec> spec;
    if (!o->raw.empty()) spec = parse_raw_spec(o->raw);
    std::vector<Volume> vols;
    std::vector<std::string> frames;  // a DICOM series' FrameOfReferenceUID, else ""
    std::vector<std::string> refused;
    // DICOM files named one by one form one list (its series, as for a folder).
    std::vector<std::vector<std::string>> inputs;
    int dicom_list = -1;
    for (const auto& f : o->files) {
      const bool listed = !spec && f.find('#') == std::string::npos && is_dicom_input(f);
      std::error_code ec;
      if (listed && std::filesystem::is_regular_file(f, ec)) {
        if (dicom_list < 0) dicom_list = int(inputs.size()), inputs.emplace_back();
        inputs[dicom_list].push_back(f);
      } else {
        inputs.push_back({f});
      }
    }
    for (const auto& input : inputs) {
      const std::string f =
          input.size() == 1 ? input[0] : std::to_string(input.size()) + " DICOM files";
      // A DICOM input without #SERIES: its series, and the volume itself when only one.
      std::optional<Volume> dicom;
      std::string frame;
      if (!spec && is_dicom_input(input[0]) && input[0].find('#') == std::string::npos) {
        const auto all = scan_dicom(input);
        for (const auto* s : list_series(f, all))
          refused.push_back(dicom_series_name(*s) + ": " + s->problem);
        if (all.size() > 1 || !all[0].problem.empty()) continue;
        dicom = read_dicom_series(all[0]);
        dicom->source = f;
        frame = all[0].frame_of_reference;
      } else if (!spec && input.size() == 1 && is_dicom_input(f)) {  // PATH#SERIES
        dicom = read_dicom(f, &frame);
        dicom->source = f;
      }
      Volume v = dicom ? std::move(*dicom) : read_volume(f, spec);
      const auto& g = v.grid;
      const auto r = v.range();
      const auto origin = g.world(0, 0, 0);
      std::printf("%s\n", f.c_str());
      std::printf("    dims     %lld x %lld x %lld (%lld voxels)\n", (long long)g.dims[0],
                  (long long)g.dims[1], (long long)g.dims[2], (long long)g.voxels());
      std::printf("    spacing  %g x %g x %g mm\n", g.spacing[0], g.spacing[1], g.spacing[2]);
      std::printf("    origin   %.3f %.3f %.3f mm\n", origin[0], origin[1], origin[2]);
      std::printf("    type     %s", type_name(v.type));
      if (!v.stored_type.empty()) std::printf(" (converted from %s)", v.stored_type.c_str());
      if (v.scl_slope != 1.0 || v.scl_inter != 0.0)
        std::printf(" (scaled: value = stored * %g + %g)", v.scl_slope, v.scl_inter);
      std::printf("\n    xform    sform_code %d, qform_code %d\n", g.sform_code, g.qform_code);
      const int64_t bad = v.non_finite();
      if (bad == v.voxels()) {
        std::printf("    range    none: every voxel is NaN or inf\n");
      } else {
        std::printf("    range    %g .. %g", r[0], r[1]);
        if (bad > 0) std::printf(" (%lld voxels NaN or inf, left out)", (long long)bad);
        std::printf("\n");
      }
      vols.push_back(std::move(v));
      frames.push_back(frame);
    }
    if (!refused.empty()) {
      throw Error(refused[0] + (refused.size() > 1
                                    ? " (and " + std::to_string(refused.size() - 1) + " more)"
                                    : ""));
    }
    if (vols.size() < 2) return;
    try {
      for (size_t k = 1; k < vols.size(); ++k) check_aligned(vols[0], vols[k], o->tolerance);
      std::printf("aligned study: yes, %zu channels on one grid\n", vols.size());
    } catch (const Error& e) {
      std::printf("aligned study: no: %s\n", e.what());
      // Not one grid: a study on their own grids needs one world frame and overlap.
      try {
        for (size_t k = 1; k < vols.size(); ++k)
          check_same_world(vols[0], frames[0], vols[k], frames[k], o->same_frame);
        const std::string w = o->same_frame ? "" : world_frame(vols[0], frames[0]);
        std::printf(
            "own grids: yes, %zu volumes in one world frame%s whose boxes overlap: `voxfuse "
            "classify` takes them (resampled onto one reference grid, --grid); `voxfuse "
            "render`, scenes and the viewer sample each on its own grid\n",
            vols.size(), w.empty() ? " (--same-frame)" : (" (" + w + ")").c_str());
      } catch (const Error& e2) {
        std::printf("own grids: no: %s\n", e2.what());
      }
    }
  });
}

}  // namespace voxfuse::cli
