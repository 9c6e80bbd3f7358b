// voxfuse: the command-line tool. Parses with CLI11 and turns every failure into one line on
// stderr and a non-zero exit.
#include <cctype>
#include <iostream>
#include <string>

#include "cli/commands.hpp"
#include "voxfuse/errors.hpp"

namespace {

// The message on one line: line breaks become "; ", trailing blanks go.
std::string one_line(std::string m) {
  while (!m.empty() && std::isspace(static_cast<unsigned char>(m.back()))) m.pop_back();
  std::string out;
  for (char c : m) {
    if (c == '\n')
      out += "; ";
    else if (c != '\r')
      out += c;
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "voxfuse: classify aligned multichannel volumes into tissue probabilities and render "
      "them with every fusion mode, on any OpenCL device."};
  app.set_version_flag("--version", "voxfuse 0.1.0");
  app.require_subcommand(1);
  app.fallthrough();  // global options (--device, --quiet) may follow the subcommand too
  voxfuse::cli::Globals g;
  app.add_option("--device", g.device,
                 "OpenCL device: an index, cpu, gpu, or a substring of its name "
                 "(default: $VOXFUSE_DEVICE, else the first GPU, else PoCL on the CPU)");
  app.add_flag("-q,--quiet", g.quiet, "No progress output on stderr");
  voxfuse::cli::add_devices(app, g);
  voxfuse::cli::add_info(app, g);
  voxfuse::cli::add_phantom(app, g);
  voxfuse::cli::add_classify(app, g);
  voxfuse::cli::add_demo(app, g);
  voxfuse::cli::add_surfaces(app, g);
  voxfuse::cli::add_render(app, g);
  voxfuse::cli::add_serve(app, g);
  voxfuse::cli::add_convert(app, g);
  try {
    app.parse(argc, argv);
  } catch (const CLI::Success& e) {
    return app.exit(e);  // --help, --help-all, --version: their text on stdout, status 0
  } catch (const CLI::RuntimeError& e) {
    return e.get_exit_code();  // a deliberate silent exit with its own status
  } catch (const CLI::ParseError& e) {
    // A bad command line is an error like any other: one line, status 1 (not CLI11's codes).
    std::cerr << "voxfuse: error: " << one_line(e.what()) << "\n";
    return 1;
  } catch (const voxfuse::BuildError& e) {
    std::cerr << "voxfuse: error: " << e.what() << "\n";  // the build log follows its line
    return 1;
  } catch (const std::exception& e) {
    std::string m = e.what();
    if (auto nl = m.find('\n'); nl != std::string::npos) m.resize(nl);
    std::cerr << "voxfuse: error: " << m << "\n";
    return 1;
  }
  return 0;
}
