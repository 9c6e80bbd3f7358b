// `voxfuse phantom`: writes the built-in kidney CT uroscan phantom as NIfTI.
#include <cstdio>

#include "cli/commands.hpp"
#include "cli/phantom_options.hpp"
#include "voxfuse/phantom.hpp"
#include "voxfuse/progress.hpp"

namespace voxfuse::cli {

void add_phantom(CLI::App& app, Globals& g) {
  auto* cmd = app.add_subcommand(
      "phantom", "Write the built-in three-phase kidney CT phantom (channels, labels, fractions)");
  auto o = std::make_shared<PhantomOptions>();
  o->out = "voxfuse-phantom";
  add_phantom_options(cmd, *o);
  cmd->callback([o, &g] {
    Progress progress("phantom", 2, g.quiet);
    progress.step("generating " + std::to_string(o->params.dims[0]) + "x" +
                  std::to_string(o->params.dims[1]) + "x" + std::to_string(o->params.dims[2]));
    const Phantom ph = make_phantom(o->params);
    progress.step("writing NIfTI files");
    const auto files = write_phantom(ph, o->out);
    progress.done();
    std::printf("voxfuse phantom: wrote %zu files to %s\n", files.size(), o->out.c_str());
  });
}

}  // namespace voxfuse::cli
