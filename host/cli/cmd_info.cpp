// `voxfuse info FILE...`: grid, type, value range of each file and whether they form a study.
#include <cstdio>
#include <optional>

#include "cli/commands.hpp"
#include "cli/option_checks.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/io.hpp"
#include "voxfuse/study.hpp"

namespace voxfuse::cli {

void add_info(CLI::App& app, Globals&) {
  auto* cmd = app.add_subcommand("info", "Describe volumes and check they form an aligned study");
  struct Opts {
    std::vector<std::string> files;
    std::string raw;
    double tolerance = 1e-3;
  };
  auto o = std::make_shared<Opts>();
  cmd->add_option("files", o->files, "NIfTI (.nii, .nii.gz) or raw (.raw, .rawb[.gz]) volumes")
      ->required();
  cmd->add_option("--raw", o->raw,
                  "Layout of raw files without a sidecar: DIMS:TYPE[:SPACING][:be]"
                  ", e.g. 91x109x91:u8:2x2x2");
  cmd->add_option("--tolerance", o->tolerance, "Alignment tolerance in mm")
      ->check(in(limits::kAlignTolerance))
      ->capture_default_str();
  cmd->callback([o] {
    std::optional<RawSpec> spec;
    if (!o->raw.empty()) spec = parse_raw_spec(o->raw);
    std::vector<Volume> vols;
    for (const auto& f : o->files) {
      Volume v = read_volume(f, spec);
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
    }
    if (vols.size() < 2) return;
    try {
      for (size_t k = 1; k < vols.size(); ++k) check_aligned(vols[0], vols[k], o->tolerance);
      std::printf("aligned study: yes, %zu channels on one grid\n", vols.size());
    } catch (const Error& e) {
      std::printf("aligned study: no: %s\n", e.what());
    }
  });
}

}  // namespace voxfuse::cli
