// bench/serve: the viewer's frames over HTTP on SRI24's three channels (PF-OPP, the page's
// first mode, and MF-MPP proportional)
// and the kidney phantom's fractions (composed): per frame of an orbit, the request's round
// trip (client to image received, on 127.0.0.1), the server's render and encoding times and
// the bytes sent, for previews (1/4 and 1/2 size, doubled step, JPEG) and full 512^2 frames
// (PNG); beside them, in the same run,
// the same scene rendered by SceneRenderer directly (what `voxfuse render` does), so the
// full frame's overhead reads as a ratio. The page adds its decode and paint (not measured
// here; shown on the page as "request to paint").
// Usage: bench_serve [--frames N]. Prints one JSON object. Data: $VOXFUSE_DATA or ../shared/data.
#include <httplib.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <thread>

#include "bench_util.hpp"
#include "serve/server.hpp"
#include "serve/viewer.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/phantom.hpp"
#include "voxfuse/scene.hpp"

using namespace voxfuse;
using nlohmann::json;
namespace fs = std::filesystem;

namespace {

std::string data_dir() {
  const char* e = std::getenv("VOXFUSE_DATA");
  return e && *e ? e : std::string(VOXFUSE_SOURCE_DIR) + "/../shared/data";
}

json stats_json(const std::vector<double>& v) {
  const auto s = bench::stats(v);
  return {{"min", s.min}, {"median", s.median}, {"n", s.n}};
}

// What the server sends by default: JPEG previews, PNG full frames.
std::string r_format(int preview) {
  return preview > 1 ? "jpeg" : "png";
}

json run_case(std::shared_ptr<Device> dev, const std::string& name, const json& scene,
              const json& fusion, int frames) {
  serve::Viewer viewer(dev, scene, name);
  serve::ServeOptions o;
  o.port = 0;
  serve::Server server(viewer, o);
  const int port = server.bind();
  std::thread t([&] { server.run(); });
  httplib::Client c("127.0.0.1", port);
  c.set_read_timeout(120, 0);
  json out = {{"case", name}};
  for (int preview : {4, 2, 1}) {
    std::vector<double> trip, render, encode, kib;
    std::string kernel;
    for (int f = -2; f < frames; ++f) {  // two warm-up frames (programs, first upload)
      const json view = {{"camera", {{"azimuth", 10.0 * f}, {"elevation", 15}}},
                         {"fusion", fusion},
                         {"size", {512, 512}}};
      const double t0 = bench::now_s();
      auto r = c.Post("/api/frame?token=" + server.token() + "&preview=" + std::to_string(preview),
                      view.dump(), "application/json");
      const double dt = bench::now_s() - t0;
      if (!r || r->status != 200)
        throw Error(name + ": frame request failed: " + (r ? r->body : std::string("no answer")));
      if (f < 0) continue;
      trip.push_back(dt * 1e3);
      render.push_back(std::stod(r->get_header_value("X-Voxfuse-Render-Ms")));
      encode.push_back(std::stod(r->get_header_value("X-Voxfuse-Encode-Ms")));
      kib.push_back(r->body.size() / 1024.0);
      kernel = r->get_header_value("X-Voxfuse-Kernel");
    }
    const std::string key = preview == 1 ? "full_512" : "preview_" + std::to_string(512 / preview);
    out[key] = {{"format", r_format(preview)},       {"kernel", kernel},
                {"round_trip_ms", stats_json(trip)}, {"render_ms", stats_json(render)},
                {"encode_ms", stats_json(encode)},   {"kib", stats_json(kib)}};
  }
  server.stop();
  t.join();
  // The same frames without the server: the scene renderer alone.
  json doc = viewer.apply({{"fusion", fusion}, {"size", {512, 512}}});
  std::vector<double> direct;
  const Scene base = parse_scene(doc.dump(), name, "/");
  SceneRenderer renderer(dev, base);
  for (int f = -2; f < frames; ++f) {
    doc["camera"] = {{"azimuth", 10.0 * f}, {"elevation", 15}};
    renderer.update(parse_scene(doc.dump(), name, "/"));
    const double t0 = bench::now_s();
    renderer.render();
    if (f >= 0) direct.push_back((bench::now_s() - t0) * 1e3);
  }
  out["scene_renderer_512_ms"] = stats_json(direct);
  const double full = out["full_512"]["round_trip_ms"]["median"].get<double>();
  out["full_over_direct"] = full / bench::stats(direct).median;
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  int frames = 12;
  CLI::App app{"The viewer's frames over HTTP against the renderer alone; prints JSON.",
               "bench_serve"};
  bench::add_count(app, "--frames", frames, "timed frames per case and size", 1000);
  if (auto status = bench::parse_command_line(app, argc, argv)) return *status;
  try {
    auto dev = Device::open();
    json out = {{"bench", "serve"}, {"device", dev->info().name}};
    const std::string sri = data_dir() + "/sri24/";
    if (fs::exists(sri + "late.nii.gz")) {
      const json sri_scene = serve::channels_scene(
          {sri + "spgr.nii.gz", sri + "erly.nii.gz", sri + "late.nii.gz"}, "");
      // The page's first mode (PF-OPP, ray packets on CPUs), and MF-MPP (one ray per item).
      out["cases"].push_back(
          run_case(dev, "sri24_PF-OPP", sri_scene, {{"method", "PF-OPP"}}, frames));
      out["cases"].push_back(run_case(dev, "sri24_MF-MPP", sri_scene,
                                      {{"method", "MF-MPP"}, {"decision", "proportional"}},
                                      frames));
    }
    const std::string ph = (fs::temp_directory_path() / "voxfuse_bench_serve").string();
    const Phantom p = make_phantom(PhantomParams{});
    write_phantom(p, ph);
    std::vector<std::string> channels;
    for (const auto& n : p.study.names) channels.push_back(ph + "/" + n + ".nii.gz");
    out["cases"].push_back(run_case(dev, "phantom_composed", serve::channels_scene(channels, ph),
                                    {{"method", "composed"}}, frames));
    fs::remove_all(ph);
    std::printf("%s\n", out.dump(1).c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_serve: %s\n", e.what());
    return 1;
  }
  return 0;
}
