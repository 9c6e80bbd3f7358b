// The subcommands of the voxfuse tool; each file registers one on the CLI11 app.
#pragma once

#include <CLI/CLI.hpp>
#include <string>

namespace voxfuse::cli {

/// Options every subcommand sees.
struct Globals {
  std::string device;  ///< --device (else $VOXFUSE_DEVICE, else the default choice)
  bool quiet = false;  ///< --quiet: no progress on stderr
};

void add_devices(CLI::App& app, Globals& g);
void add_info(CLI::App& app, Globals& g);
void add_phantom(CLI::App& app, Globals& g);
void add_demo(CLI::App& app, Globals& g);
void add_classify(CLI::App& app, Globals& g);
void add_surfaces(CLI::App& app, Globals& g);
void add_render(CLI::App& app, Globals& g);
void add_serve(CLI::App& app, Globals& g);
void add_convert(CLI::App& app, Globals& g);

}  // namespace voxfuse::cli
