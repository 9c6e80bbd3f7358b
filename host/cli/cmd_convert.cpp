// `voxfuse convert IN -o OUT.nii.gz`: any readable volume (a DICOM series, NIfTI, raw) as
// NIfTI with its voxel-to-world affine, optionally moved by a registration tool's transform.
#include <cstdio>
#include <optional>

#include "cli/commands.hpp"
#include "voxfuse/affine.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/grids.hpp"
#include "voxfuse/io.hpp"
#include "voxfuse/progress.hpp"

namespace voxfuse::cli {

void add_convert(CLI::App& app, Globals& g) {
  auto* cmd = app.add_subcommand(
      "convert", "Write a volume (a DICOM series as PATH or PATH#ID, NIfTI, raw) as NIfTI");
  struct Opts {
    std::string in, out, raw, transform;
  };
  auto p = std::make_shared<Opts>();
  cmd->add_option("input", p->in, "The volume")->required();
  cmd->add_option("-o,--out", p->out, "Output .nii or .nii.gz")->required();
  cmd->add_option("--raw", p->raw,
                  "Layout of a raw input without a sidecar: DIMS:TYPE[:SPACING][:be]");
  cmd->add_option("--transform", p->transform,
                  "FILE or FILE,REFERENCE: compose a registration tool's affine into the "
                  "volume's voxel-to-world (as classify --transform)");
  cmd->callback([p, &g] {
    auto ends = [&](const std::string& e) {
      return p->out.size() > e.size() && p->out.compare(p->out.size() - e.size(), e.size(), e) == 0;
    };
    if (!ends(".nii") && !ends(".nii.gz")) throw Error(p->out + ": convert writes .nii or .nii.gz");
    std::optional<RawSpec> spec;
    if (!p->raw.empty()) spec = parse_raw_spec(p->raw);
    Progress progress("convert", 2, g.quiet);
    progress.step("reading " + p->in);
    std::vector<Volume> v = {read_volume(p->in, spec)};
    if (!p->transform.empty()) {
      std::optional<Volume> none;
      apply_transforms(v, {"input"}, none, {parse_volume_transform("input=" + p->transform)});
    }
    progress.step("writing " + p->out);
    write_nifti(p->out, v[0]);
    progress.done();
    const Grid& gr = v[0].grid;
    std::printf("voxfuse convert: %s -> %s (%lldx%lldx%lld, %s)\n", p->in.c_str(), p->out.c_str(),
                (long long)gr.dims[0], (long long)gr.dims[1], (long long)gr.dims[2],
                type_name(v[0].type));
  });
}

}  // namespace voxfuse::cli
