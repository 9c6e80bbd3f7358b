// `voxfuse serve`: the interactive viewer in the browser. Serves a scene file, channels (with
// their probabilities), or with no input the kidney phantom and its classification, and
// prints the URL to open (with its access token).
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "cli/commands.hpp"
#include "cli/phantom_classes.hpp"
#include "serve/server.hpp"
#include "serve/viewer.hpp"
#include "voxfuse/classify.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/phantom.hpp"
#include "voxfuse/progress.hpp"
#include "voxfuse/render.hpp"

namespace voxfuse::cli {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

serve::Server* running = nullptr;
void on_signal(int) {
  if (running) running->stop();
}

// The phantom and its classification written under `work`, as one cluster: the three phases
// and the class probabilities, coloured by the tissue each class matched.
json phantom_scene(Device& device, const std::string& work, Progress& progress) {
  progress.step("generating the kidney phantom");
  const Phantom ph = make_phantom(PhantomParams{});
  write_phantom(ph, work + "/phantom");
  progress.step("classifying it on " + device.info().name);
  const Classification cls = classify(device, ph.study, phantom_classify_options(ph));
  const std::vector<int> tissue = match_tissues(cls, ph);
  std::vector<std::string> names;
  for (int k = 0; k < cls.classes; ++k) names.push_back(phantom_tissue_name(tissue[k]));
  write_classification(device, cls, work + "/classes", names);
  std::vector<std::string> channels;
  for (const auto& n : ph.study.names) channels.push_back(work + "/phantom/" + n + ".nii.gz");
  json doc = serve::channels_scene(channels, work + "/classes");
  const std::vector<Material> colours = phantom_materials();
  for (int k = 0; k < cls.classes; ++k) {
    const Material& m = colours[tissue[k]];
    doc["clusters"][0]["materials"][std::to_string(k + 1)] = {{"colour", m.colour},
                                                              {"opacity", m.opacity}};
  }
  doc["camera"] = {{"azimuth", 35}, {"elevation", 20}};
  doc["preferences"] = {{"background", {0.08, 0.08, 0.08, 1}}};
  return doc;
}

}  // namespace

void add_serve(CLI::App& app, Globals& g) {
  auto* cmd = app.add_subcommand(
      "serve",
      "Interactive viewer in the browser: serves a scene file, channels (with --probs), or "
      "the kidney phantom and its classification, and prints the URL to open");
  struct Opts {
    std::vector<std::string> inputs;
    std::string probs, work = "voxfuse-serve";
    serve::ServeOptions server;
  };
  auto o = std::make_shared<Opts>();
  cmd->add_option("inputs", o->inputs, "A scene file (.json), or aligned channels");
  cmd->add_option("--probs", o->probs, "Folder of probability maps (voxfuse classify's)");
  cmd->add_option("--host", o->server.host, "Address to listen on")->capture_default_str();
  cmd->add_option("--port", o->server.port, "Port (0: any free one)")
      ->check(CLI::Range(0, 65535))
      ->capture_default_str();
  cmd->add_option("--token", o->server.token,
                  "Access token (default: a random one, printed in the URL)");
  cmd->add_option("--work", o->work, "Folder for the built-in phantom (without inputs)")
      ->capture_default_str();
  cmd->callback([o, &g] {
    Progress progress("serve", o->inputs.empty() ? 4 : 2, g.quiet);
    progress.step("opening the OpenCL device");
    auto device = Device::open(g.device);
    json doc;
    std::string name;
    const bool scene_file = o->inputs.size() == 1 && fs::path(o->inputs[0]).extension() == ".json";
    if (o->inputs.empty()) {
      doc = phantom_scene(*device, o->work, progress);
      name = "kidney phantom";
    } else if (scene_file) {
      std::ifstream in(o->inputs[0]);
      if (!in) throw Error(o->inputs[0] + ": cannot open the scene file");
      try {
        doc = json::parse(in);
      } catch (const json::parse_error& e) {
        throw Error(o->inputs[0] + ": not JSON: " + e.what());
      }
      doc = serve::absolute_paths(doc, fs::absolute(o->inputs[0]).parent_path().string());
      name = fs::path(o->inputs[0]).filename().string();
    } else {
      doc = serve::channels_scene(o->inputs, o->probs);
      name = fs::path(o->inputs[0]).filename().string();
    }
    progress.step("loading the scene");
    serve::Viewer viewer(device, doc, name);
    serve::Server server(viewer, o->server);
    server.bind();
    progress.done();
    std::printf("voxfuse serve: %s on %s\nvoxfuse serve: open %s\n", name.c_str(),
                device->describe().c_str(), server.url().c_str());
    std::fflush(stdout);
    running = &server;
    std::signal(SIGINT, on_signal);
    std::signal(SIGTERM, on_signal);
    server.run();
    running = nullptr;
  });
}

}  // namespace voxfuse::cli
