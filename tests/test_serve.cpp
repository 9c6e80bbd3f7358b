// voxfuse serve: the viewer's HTTP API on a small phantom (channels and tissue fractions):
// the token, frames of every mode, bad requests answered 400 with their message, the
// newest-request rule, and the saved scene rendered by `voxfuse render` as the viewer drew it.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <httplib.h>
#include <netinet/in.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>

#include "core/test_hooks.hpp"
#include "serve/server.hpp"
#include "serve/viewer.hpp"
#include "test_util.hpp"
#include "voxfuse/io.hpp"
#include "voxfuse/phantom.hpp"

using namespace voxfuse;
using nlohmann::json;
namespace fs = std::filesystem;

namespace {

// A server on a free port over a small phantom, stopped at the end of the test.
struct Running {
  std::string dir;
  std::unique_ptr<serve::Viewer> viewer;
  std::unique_ptr<serve::Server> server;
  std::thread thread;
  int port = 0;
  explicit Running(const std::string& d) : dir(d) {
    PhantomParams p;
    p.dims = {40, 36, 44};
    p.spacing = {1.5, 1.5, 1.8};
    p.supersample = 1;
    const Phantom ph = make_phantom(p);
    write_phantom(ph, dir + "/ph");
    std::vector<std::string> channels;
    for (const auto& n : ph.study.names) channels.push_back(dir + "/ph/" + n + ".nii.gz");
    viewer = std::make_unique<serve::Viewer>(Device::open(),
                                             serve::channels_scene(channels, dir + "/ph"), "ph");
    serve::ServeOptions o;
    o.port = 0;
    o.token = "t0ken";
    server = std::make_unique<serve::Server>(*viewer, o);
    port = server->bind();
    thread = std::thread([this] { server->run(); });
  }
  ~Running() {
    server->stop();
    thread.join();
  }
  httplib::Client client() const {
    httplib::Client c("127.0.0.1", port);
    c.set_read_timeout(120, 0);
    return c;
  }
};

std::string with_token(const std::string& path, const std::string& query = "") {
  return path + "?token=t0ken" + (query.empty() ? "" : "&" + query);
}

Image decode(const std::string& png, const std::string& path) {
  std::ofstream(path, std::ios::binary) << png;
  return read_image(path);
}

}  // namespace

TEST(Serve, EveryRouteNeedsTheToken) {
  Running r(test::scratch_dir());
  auto c = r.client();
  for (const char* path : {"/", "/api/info"}) {
    auto none = c.Get(path);
    ASSERT_TRUE(none);
    EXPECT_EQ(none->status, 403) << path;
    auto wrong = c.Get(std::string(path) + "?token=t0kem");
    EXPECT_EQ(wrong->status, 403) << path;
    auto longer = c.Get(std::string(path) + "?token=t0ken1");
    EXPECT_EQ(longer->status, 403) << path;
  }
  auto frame = c.Post("/api/frame", "{}", "application/json");
  EXPECT_EQ(frame->status, 403);
  auto page = c.Get(with_token("/"));
  ASSERT_EQ(page->status, 200);
  EXPECT_NE(page->body.find("voxfuse viewer"), std::string::npos);
  EXPECT_NE(r.server->url().find("http://127.0.0.1:" + std::to_string(r.port) + "/?token=t0ken"),
            std::string::npos);
}

// Every mode the scene offers (the nine methods on the channels, the material modes on the
// fractions) gives a PNG of the asked size, not blank.
TEST(Serve, FramesOfEveryMode) {
  Running r(test::scratch_dir());
  auto c = r.client();
  auto info = c.Get(with_token("/api/info"));
  ASSERT_EQ(info->status, 200);
  const json j = json::parse(info->body);
  ASSERT_EQ(j["modes"].size(), 13u) << j.dump();
  EXPECT_EQ(j["objects"].size(), 3u);
  ASSERT_EQ(j["materials"].size(), 5u);  // the phantom's fractions, background included
  for (const auto& m : j["modes"]) {
    json view = {{"fusion", {{"method", m}}}, {"size", {96, 80}}};
    if (m.get<std::string>().find("PP") != std::string::npos)
      view["fusion"]["decision"] = "proportional";
    auto f = c.Post(with_token("/api/frame", "preview=2"), view.dump(), "application/json");
    ASSERT_TRUE(f);
    ASSERT_EQ(f->status, 200) << m << ": " << f->body;
    EXPECT_EQ(f->get_header_value("Content-Type"), "image/jpeg");  // a preview
    EXPECT_GT(std::stod(f->get_header_value("X-Voxfuse-Render-Ms")), 0.0);
    const Image img = decode(f->body, r.dir + "/frame.jpg");
    EXPECT_EQ(img.width, 48) << m;
    EXPECT_EQ(img.height, 40) << m;
    double lit = 0;
    for (size_t i = 0; i < img.rgba.size(); i += 4)
      lit += img.rgba[i] + img.rgba[i + 1] + img.rgba[i + 2];
    EXPECT_GT(lit, 1.0) << m << ": a blank frame";
  }
}

TEST(Serve, BadRequestsAreAnswered400WithTheirMessage) {
  Running r(test::scratch_dir());
  auto c = r.client();
  auto post = [&](const std::string& body, const std::string& query = "") {
    return c.Post(with_token("/api/frame", query), body, "application/json");
  };
  struct Case {
    std::string body, query, message;
  };
  const std::vector<Case> cases = {
      {"{not json", "", "view: not JSON"},
      {R"({"size": [100000, 10]})", "", "view: size: expected [width, height], each 1 to 2048"},
      {R"({"colour": 1})", "", "view: colour: unknown key"},
      {R"({"fusion": {"method": "PFX"}})", "", "unknown method \"PFX\""},
      {R"({"fusion": {"method": "PF-MPP", "study_tf": "/etc/passwd"}})", "",
       "file names are not accepted"},
      {R"({"preferences": {"output": 1}})", "", "preferences.output: not settable"},
      {R"({"fusion": {"method": "PF-OPP", "decision": {"expression": "p1 > ? 1 : 2"}}})", "",
       "column"},
      {"{}", "preview=abc", "request: preview=abc"},
      {"{}", "preview=0", "request: preview=0"},
      {"{}", "format=gif", "request: format=gif (expected png or jpeg)"},
      {std::string(70000, ' '), "", ""},  // beyond the request bound: refused by the server
  };
  for (const auto& k : cases) {
    auto res = post(k.body, k.query);
    ASSERT_TRUE(res) << k.body.substr(0, 40);
    if (k.message.empty()) {
      EXPECT_GE(res->status, 400) << "oversized body";
      continue;
    }
    EXPECT_EQ(res->status, 400) << k.body << " -> " << res->body;
    const json e = json::parse(res->body);
    EXPECT_NE(e["error"].get<std::string>().find(k.message), std::string::npos)
        << k.body << " -> " << e["error"];
  }
  // Still serving.
  auto ok = post(R"({"size": [32, 32]})");
  EXPECT_EQ(ok->status, 200);
}

// Previews travel as JPEG, full frames as PNG, either on request; the JPEG is the PNG's
// picture over black within JPEG's loss.
TEST(Serve, PreviewsComeAsJpegAndFullFramesAsPng) {
  Running r(test::scratch_dir());
  auto c = r.client();
  const std::string view = R"({"size": [128, 112]})";
  auto get = [&](const std::string& query, const std::string& mime, const std::string& name) {
    auto f = c.Post(with_token("/api/frame", query), view, "application/json");
    EXPECT_TRUE(f && f->status == 200) << query;
    if (!f || f->status != 200) return Image{};
    EXPECT_EQ(f->get_header_value("Content-Type"), mime) << query;
    const bool jpeg = mime == "image/jpeg";
    EXPECT_EQ(uint8_t(f->body[0]), jpeg ? 0xFF : 0x89) << query;  // the formats' magic bytes
    EXPECT_EQ(uint8_t(f->body[1]), jpeg ? 0xD8 : 'P') << query;
    return decode(f->body, r.dir + "/" + name);
  };
  const Image preview_jpeg = get("preview=2", "image/jpeg", "p.jpg");
  const Image preview_png = get("preview=2&format=png", "image/png", "p.png");
  const Image full_png = get("", "image/png", "f.png");
  const Image full_jpeg = get("format=jpeg", "image/jpeg", "f.jpg");
  ASSERT_EQ(preview_jpeg.width, 64);
  ASSERT_EQ(full_png.width, 128);
  ASSERT_EQ(full_jpeg.width, 128);
  auto compare = [](const Image& jpeg, const Image& png) {
    ASSERT_EQ(jpeg.rgba.size(), png.rgba.size());
    double sum = 0, lit = 0;
    size_t n = 0;
    for (size_t i = 0; i < png.rgba.size(); i += 4)
      for (int k = 0; k < 3; ++k, ++n) {
        const double over_black = png.rgba[i + k] * png.rgba[i + 3];
        sum += std::abs(jpeg.rgba[i + k] - over_black);
        lit += over_black;
      }
    EXPECT_GT(lit / n, 0.01) << "a blank frame";
    EXPECT_LT(sum / n, 3.0 / 255) << "mean difference of the JPEG from the PNG over black";
  };
  compare(preview_jpeg, preview_png);
  compare(full_jpeg, full_png);
}

// A request older than the newest of its client is dropped (204), another client's is not.
TEST(Serve, OnlyTheNewestRequestOfAClientIsRendered) {
  Running r(test::scratch_dir());
  auto c = r.client();
  const std::string view = R"({"size": [32, 32]})";
  EXPECT_EQ(c.Post(with_token("/api/frame", "client=a&seq=5"), view, "application/json")->status,
            200);
  EXPECT_EQ(c.Post(with_token("/api/frame", "client=a&seq=3"), view, "application/json")->status,
            204);
  EXPECT_EQ(c.Post(with_token("/api/frame", "client=b&seq=3"), view, "application/json")->status,
            200);
}

// The saved scene, rendered by the CLI at the same size, matches the viewer's full frame
// within 1/255 on 99 % of the pixels.
TEST(Serve, SavedSceneRendersAsTheViewerDrewIt) {
  Running r(test::scratch_dir());
  auto c = r.client();
  const json view = {{"camera", {{"azimuth", 40}, {"elevation", 25}, {"zoom", 1.3}}},
                     {"fusion", {{"method", "composed"}}},
                     {"materials", {{"cortex", {{"opacity", 0.3}}}}},
                     {"size", {120, 100}}};
  auto f = c.Post(with_token("/api/frame"), view.dump(), "application/json");
  ASSERT_EQ(f->status, 200) << f->body;
  auto s = c.Post(with_token("/api/scene"), view.dump(), "application/json");
  ASSERT_EQ(s->status, 200) << s->body;
  const json scene = json::parse(s->body);
  EXPECT_FALSE(scene.contains("output") && scene["output"].contains("file"));
  // The camera frames the opening frame's occupied region, pinned: another material's
  // opacity changes the picture, not the box the saved scene carries.
  ASSERT_TRUE(scene["camera"].contains("fit")) << scene["camera"].dump();
  ASSERT_TRUE(scene["camera"]["fit"].is_object());
  EXPECT_GT(scene["camera"]["fit"].value("radius", 0.0), 0.0);
  json other = view;
  other["materials"] = {{"cortex", {{"opacity", 0.0}}}};
  auto s2 = c.Post(with_token("/api/scene"), other.dump(), "application/json");
  ASSERT_EQ(s2->status, 200) << s2->body;
  EXPECT_EQ(json::parse(s2->body)["camera"]["fit"], scene["camera"]["fit"]);
  std::ofstream(r.dir + "/saved.json") << s->body;
  const std::string cmd = std::string(VOXFUSE_CLI) + " -q render " + r.dir + "/saved.json -o " +
                          r.dir + "/cli.png > " + r.dir + "/render.log 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  const Image a = decode(f->body, r.dir + "/viewer.png"), b = read_image(r.dir + "/cli.png");
  ASSERT_EQ(a.width, b.width);
  ASSERT_EQ(a.height, b.height);
  size_t off = 0, lit = 0;
  for (size_t p = 0; p < a.rgba.size() / 4; ++p) {
    bool same = true;
    for (int k = 0; k < 4; ++k)
      same = same && std::fabs(a.rgba[4 * p + k] - b.rgba[4 * p + k]) <= 1.0f / 255 + 1e-6f;
    off += !same;
    lit += a.rgba[4 * p] + a.rgba[4 * p + 1] + a.rgba[4 * p + 2] > 0.05f;
  }
  EXPECT_LE(off, a.rgba.size() / 4 / 100) << off << " pixels differ";
  EXPECT_GT(lit, a.rgba.size() / 4 / 20) << "the frame is nearly blank";
}

// Two pages (tabs) at once: both are served, each its own frames.
TEST(Serve, TwoClientsAtOnceAreBothServed) {
  Running r(test::scratch_dir());
  std::vector<int> status[2];
  std::vector<std::thread> tabs;
  for (int t = 0; t < 2; ++t)
    tabs.emplace_back([&, t] {
      auto c = r.client();
      for (int f = 1; f <= 3; ++f) {
        const json view = {{"camera", {{"azimuth", 30 * f + 90 * t}}}, {"size", {48, 48}}};
        auto res = c.Post(with_token("/api/frame", "client=tab" + std::to_string(t) +
                                                       "&seq=" + std::to_string(f)),
                          view.dump(), "application/json");
        status[t].push_back(res ? res->status : -1);
      }
    });
  for (auto& t : tabs) t.join();
  for (int t = 0; t < 2; ++t)
    EXPECT_EQ(status[t], std::vector<int>({200, 200, 200})) << "tab " << t;
}

// Clients that stall, vanish or never read do not stop another client's frames: one that
// asked for a 1536^2 PNG with a 4 KiB receive buffer and reads nothing (its answer is being
// written), three sockets that sent half a request, and one that sent a request and closed;
// while they are all open, a second client's frames and info come back, and afterwards the
// server still serves.
TEST(Serve, SlowAndVanishedClientsDoNotBlockTheOthers) {
  Running r(test::scratch_dir());
  auto connect_raw = [&](int rcvbuf) {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    if (fd < 0) return -1;
    if (rcvbuf > 0) setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof(rcvbuf));
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(uint16_t(r.port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)) != 0) {
      ::close(fd);
      return -1;
    }
    return fd;
  };
  auto send_all = [](int fd, const std::string& s) {
    return ::send(fd, s.data(), s.size(), MSG_NOSIGNAL) == ssize_t(s.size());
  };
  auto frame_request = [](const std::string& body) {
    return "POST " + with_token("/api/frame", "format=png") +
           " HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\nContent-Length: " +
           std::to_string(body.size()) + "\r\n\r\n" + body;
  };
  // The reader that never reads: wait until its answer starts arriving (rendered, written).
  const int reads_nothing = connect_raw(4096);
  ASSERT_GE(reads_nothing, 0);
  ASSERT_TRUE(send_all(reads_nothing, frame_request(R"({"size": [1536, 1536]})")));
  int queued = 0;
  for (int t = 0; t < 1200 && queued == 0; ++t) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    ioctl(reads_nothing, FIONREAD, &queued);
  }
  ASSERT_GT(queued, 0) << "the large frame never came";
  std::vector<int> stalled;
  for (int k = 0; k < 3; ++k) {
    const int fd = connect_raw(0);
    ASSERT_GE(fd, 0);
    ASSERT_TRUE(send_all(fd, "POST " + with_token("/api/frame") + " HTTP/1.1\r\nHost: x\r\n"));
    stalled.push_back(fd);
  }
  const int vanished = connect_raw(0);
  ASSERT_GE(vanished, 0);
  ASSERT_TRUE(send_all(vanished, frame_request(R"({"size": [256, 256]})")));
  ::close(vanished);

  auto c = r.client();
  for (int f = 0; f < 3; ++f) {
    const json view = {{"camera", {{"azimuth", 40 * f}}}, {"size", {64, 64}}};
    auto res = c.Post(with_token("/api/frame"), view.dump(), "application/json");
    ASSERT_TRUE(res) << "frame " << f;
    EXPECT_EQ(res->status, 200) << "frame " << f;
  }
  auto info = c.Get(with_token("/api/info"));
  ASSERT_TRUE(info);
  EXPECT_EQ(info->status, 200);
  // The stalled clients are still connected: the other one was answered meanwhile, not after
  // the server's read timeout closed them.
  for (int fd : stalled) {
    char b;
    const ssize_t got = ::recv(fd, &b, 1, MSG_DONTWAIT);
    EXPECT_TRUE(got < 0 && (errno == EAGAIN || errno == EWOULDBLOCK))
        << "a stalled client was answered or closed (recv " << got << ")";
  }
  for (int fd : stalled) ::close(fd);
  ::close(reads_nothing);
  auto after = c.Post(with_token("/api/frame"), R"({"size": [32, 32]})", "application/json");
  ASSERT_TRUE(after);
  EXPECT_EQ(after->status, 200);
}

// A device error while rendering (here an allocation failure the device reports on every
// launch) is answered 500 with the device's message, which the page shows; the server
// keeps serving and the next frame, once the device works again, is drawn.
TEST(Serve, ADeviceErrorIsAnsweredAndTheServerKeepsServing) {
  Running r(test::scratch_dir());
  auto c = r.client();
  const std::string view = R"({"size": [48, 40]})";
  ASSERT_EQ(c.Post(with_token("/api/frame"), view, "application/json")->status, 200);
  struct Off {
    ~Off() { inject_launch_faults(0, 0, 0); }
  } off;
  inject_launch_faults(1000000, 0, CL_MEM_OBJECT_ALLOCATION_FAILURE);
  auto bad = c.Post(with_token("/api/frame", "preview=2"),
                    R"({"size": [48, 40], "camera": {"azimuth": 33}})", "application/json");
  ASSERT_TRUE(bad);
  EXPECT_EQ(bad->status, 500) << bad->body;
  const json err = json::parse(bad->body, nullptr, false);
  ASSERT_TRUE(err.is_object() && err.contains("error")) << bad->body;
  EXPECT_NE(err["error"].get<std::string>().find("CL_MEM_OBJECT_ALLOCATION_FAILURE"),
            std::string::npos)
      << err["error"];
  EXPECT_GT(injected_launch_faults(), 0);
  inject_launch_faults(0, 0, 0);
  auto info = c.Get(with_token("/api/info"));
  ASSERT_TRUE(info);
  EXPECT_EQ(info->status, 200);
  auto good = c.Post(with_token("/api/frame"), R"({"size": [48, 40], "camera": {"azimuth": 66}})",
                     "application/json");
  ASSERT_TRUE(good);
  EXPECT_EQ(good->status, 200) << good->body;
  const Image img = decode(good->body, r.dir + "/after.png");
  EXPECT_EQ(img.width, 48);
}

// The command's refusals: one line, status 1, before serving anything.
TEST(ServeCli, BadInvocationsAreOneLineErrors) {
  Running r(test::scratch_dir());  // holds a port, for the "in use" case
  const std::string dir = r.dir;
  std::ofstream(dir + "/bad.json") << "{\"clusters\": [";
  std::ofstream(dir + "/empty.json") << "{\"clusters\": [{\"fusion\": {\"method\": \"PFX\"}}]}";
  struct Case {
    std::string args, message;
  };
  const std::vector<Case> cases = {
      {"--port 70000", "--port"},
      {"--port nan", "--port"},
      {dir + "/missing.nii.gz", "missing.nii.gz"},
      {dir + "/bad.json", "bad.json: not JSON"},
      {dir + "/empty.json", "unknown method \"PFX\""},
      {dir + "/ph/unenhanced.nii.gz --port " + std::to_string(r.port), "cannot listen on"},
  };
  for (const auto& k : cases) {
    const std::string err = dir + "/err.txt";
    const int w = std::system(("timeout -k 5 120 " + std::string(VOXFUSE_CLI) + " -q serve " +
                               k.args + " > /dev/null 2> " + err)
                                  .c_str());
    std::ifstream in(err);
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    EXPECT_TRUE(WIFEXITED(w) && WEXITSTATUS(w) == 1) << k.args << ": " << text;
    EXPECT_NE(text.find(k.message), std::string::npos) << k.args << ": " << text;
    EXPECT_EQ(std::count(text.begin(), text.end(), '\n'), 1) << k.args << ": " << text;
  }
}

// The linked slices are the volumes' voxels: sizes per axis, grey = the channel through its
// 1st..99th percentile window (recomputed here), rows from the top at the largest index; the
// label overlay tints exactly the voxels not labelled background.
TEST(ServeSlices, SlicesAreTheVolumesVoxels) {
  Running r(test::scratch_dir());
  auto c = r.client();
  auto info = c.Get(with_token("/api/slices"));
  ASSERT_EQ(info->status, 200) << info->body;
  const json j = json::parse(info->body);
  EXPECT_EQ(j["dims"], json({40, 36, 44}));
  ASSERT_EQ(j["channels"].size(), 3u);
  ASSERT_EQ(j["materials"].size(), 5u);

  const Volume ch = read_volume(r.dir + "/ph/unenhanced.nii.gz");
  std::vector<float> v = ch.to_float(), sorted = v;
  std::sort(sorted.begin(), sorted.end());
  const float lo = sorted[size_t(0.01 * (sorted.size() - 1))];
  const float hi = sorted[size_t(0.99 * (sorted.size() - 1))];
  ASSERT_GT(hi, lo);
  const int64_t nx = 40, ny = 36, nz = 44, z = 21;
  const std::array<std::array<int64_t, 2>, 3> size = {{{ny, nz}, {nx, nz}, {nx, ny}}};
  for (int axis = 0; axis < 3; ++axis) {
    auto s =
        c.Get(with_token("/api/slice", "axis=" + std::to_string(axis) + "&index=10&channel=0"));
    ASSERT_EQ(s->status, 200) << s->body;
    const Image img = decode(s->body, r.dir + "/slice.png");
    EXPECT_EQ(img.width, size[axis][0]) << axis;
    EXPECT_EQ(img.height, size[axis][1]) << axis;
  }
  auto plain = c.Get(with_token("/api/slice", "axis=2&index=21&channel=0"));
  auto tinted = c.Get(with_token("/api/slice", "axis=2&index=21&channel=0&overlay=labels"));
  ASSERT_EQ(plain->status, 200);
  ASSERT_EQ(tinted->status, 200);
  const Image a = decode(plain->body, r.dir + "/a.png"), b = decode(tinted->body, r.dir + "/b.png");
  const Volume labels = read_volume(r.dir + "/ph/labels.nii.gz");
  const std::vector<float> lab = labels.to_float();
  int tinted_px = 0, tissue_px = 0;
  for (int64_t row = 0; row < ny; ++row)
    for (int64_t x = 0; x < nx; ++x) {
      const int64_t y = ny - 1 - row, i = x + nx * (y + ny * z);
      const float want = std::clamp((v[i] - lo) / (hi - lo), 0.0f, 1.0f);
      const size_t p = size_t(row * nx + x) * 4;
      ASSERT_NEAR(a.rgba[p], want, 1.0 / 255 + 1e-6) << x << "," << y;
      const bool differs = std::abs(a.rgba[p] - b.rgba[p]) +
                               std::abs(a.rgba[p + 1] - b.rgba[p + 1]) +
                               std::abs(a.rgba[p + 2] - b.rgba[p + 2]) >
                           1.5 / 255;
      tinted_px += differs;
      tissue_px += lab[i] > 0;
    }
  // The overlay follows the fractions' argmax, which may differ from the phantom's own
  // labels at partial-volume voxels: most tissue voxels are tinted, and some are.
  EXPECT_GT(tissue_px, 50);
  EXPECT_GT(tinted_px, tissue_px / 2);
  EXPECT_LT(tinted_px, nx * ny);
}

// Slices follow the anatomy, not the storage order: on an LPS grid (as BraTS stores it) and
// on an LAS one (as FSL and SRI24 do), with three markers at known world positions — one
// right (+x), one anterior (+y), one superior (+z) of the centre — the sagittal slice has
// anterior to the right and superior up, the coronal and axial ones the subject's right to
// the right and superior or anterior up, exactly where a RAS grid shows them.
TEST(ServeSlices, SlicesAreOrientedByTheAffine) {
  const std::string dir = test::scratch_dir();
  const int64_t n = 21;
  for (const std::string code : {"RAS", "LPS", "LAS", "ASR"}) {
    Grid g;
    g.dims = {n, n, n};
    g.spacing = {1, 1, 1};
    // Voxel axis v points along world axis world_of[v] with sign sign_of[v].
    int world_of[3] = {0, 1, 2};
    double sign_of[3] = {1, 1, 1};
    for (int v = 0; v < 3; ++v) {
      const char ch = code[v];
      world_of[v] = (ch == 'R' || ch == 'L') ? 0 : (ch == 'A' || ch == 'P') ? 1 : 2;
      sign_of[v] = (ch == 'L' || ch == 'P' || ch == 'I') ? -1 : 1;
    }
    g.affine = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1};
    for (int v = 0; v < 3; ++v) {
      g.affine[4 * world_of[v] + v] = sign_of[v];
      g.affine[4 * world_of[v] + 3] = -sign_of[v] * (n - 1) / 2.0;  // centre voxel at 0
    }
    // A dim volume with markers 6 mm right, 6 mm anterior and 6 mm superior of the centre.
    std::vector<float> val(size_t(n * n * n), 0.1f);
    const double marks[3][3] = {{6, 0, 0}, {0, 6, 0}, {0, 0, 6}};
    for (int m = 0; m < 3; ++m) {
      int64_t at[3];
      for (int v = 0; v < 3; ++v)
        at[v] = int64_t(std::llround(marks[m][world_of[v]] * sign_of[v] + (n - 1) / 2.0));
      val[size_t(g.index(at[0], at[1], at[2]))] = 2.0f;
    }
    const std::string file = dir + "/" + code + ".nii.gz";
    write_nifti(file, Volume::from_float(g, val));
    serve::Viewer viewer(Device::open(), serve::channels_scene({file}, ""), code);
    const json planes = viewer.slices_info()["planes"];
    ASSERT_EQ(planes.size(), 3u) << code;
    // In each plane through the centre, the markers it contains sit where a RAS grid puts
    // them: (columns to the right, rows up) in mm from the centre pixel.
    struct Expect {
      int plane, mark, right, up;
    };
    const Expect expect[] = {{0, 1, 6, 0}, {0, 2, 0, 6}, {1, 0, 6, 0},
                             {1, 2, 0, 6}, {2, 0, 6, 0}, {2, 1, 0, 6}};
    for (const Expect& e : expect) {
      SCOPED_TRACE(code + " plane " + std::to_string(e.plane) + " mark " + std::to_string(e.mark));
      const int axis = planes[e.plane]["axis"];
      EXPECT_EQ(world_of[axis], e.plane) << "the plane's voxel axis";
      const std::vector<unsigned char> png = viewer.slice_png(e.plane, (n - 1) / 2, 0, {});
      const Image img =
          decode(std::string(png.begin(), png.end()), dir + "/" + code + "_slice.png");
      ASSERT_EQ(img.width, n);
      ASSERT_EQ(img.height, n);
      const int c = int((n - 1) / 2 + e.right), r = int((n - 1) / 2 - e.up);
      // The window is 0.1..1.1 (a flat 1st..99th percentile): markers white, the rest black.
      EXPECT_GT(img.rgba[(size_t(r) * n + c) * 4], 0.9f)
          << "no marker at column " << c << ", row " << r;
      const int c2 = int((n - 1) / 2 - e.right), r2 = int((n - 1) / 2 + e.up);
      EXPECT_LT(img.rgba[(size_t(r2) * n + c2) * 4], 0.1f) << "a marker mirrored";
    }
  }
}

// Channels on their own grids in one world frame are sliced on the reference grid the
// renderer uses (the finest): a ball sampled on a turned, coarser grid shows where the same
// ball sampled on the reference grid does.
TEST(ServeSlices, ChannelsOnTheirOwnGridsAreSlicedOnTheReferenceGrid) {
  const std::string dir = test::scratch_dir();
  auto grid = [](int64_t n, double mm, double deg) {
    Grid g;
    g.dims = {n, n, n};
    g.spacing = {mm, mm, mm};
    const double a = deg * M_PI / 180, c = std::cos(a), s = std::sin(a), h = mm * (n - 1) / 2.0;
    g.affine = {c * mm, -s * mm, 0,  -h * (c - s), s * mm, c * mm, 0, -h * (s + c),
                0,      0,       mm, -h,           0,      0,      0, 1};
    return g;
  };
  auto ball = [](const Grid& g) {  // radius 6 mm about (3, -2, 1) mm, soft edge
    std::vector<float> v(size_t(g.voxels()));
    for (int64_t z = 0; z < g.dims[2]; ++z)
      for (int64_t y = 0; y < g.dims[1]; ++y)
        for (int64_t x = 0; x < g.dims[0]; ++x) {
          const auto w = g.world(double(x), double(y), double(z));
          const double r = std::sqrt((w[0] - 3) * (w[0] - 3) + (w[1] + 2) * (w[1] + 2) +
                                     (w[2] - 1) * (w[2] - 1));
          v[size_t(g.index(x, y, z))] = float(0.1 + 1 / (1 + std::exp((r - 6) / 0.8)));
        }
    return Volume::from_float(g, v);
  };
  const Grid ref = grid(25, 1.0, 0), turned = grid(24, 1.5, 20);
  write_nifti(dir + "/a.nii", ball(ref));
  write_nifti(dir + "/b_same.nii", ball(ref));
  write_nifti(dir + "/b_own.nii", ball(turned));
  serve::Viewer same(Device::open(),
                     serve::channels_scene({dir + "/a.nii", dir + "/b_same.nii"}, ""), "same");
  serve::Viewer own(Device::open(), serve::channels_scene({dir + "/a.nii", dir + "/b_own.nii"}, ""),
                    "own");
  EXPECT_EQ(own.slices_info()["dims"], same.slices_info()["dims"]) << "the reference grid";
  for (int plane = 0; plane < 3; ++plane) {
    SCOPED_TRACE("plane " + std::to_string(plane));
    const auto a = same.slice_png(plane, 12, 1, {}), b = own.slice_png(plane, 12, 1, {});
    const Image ia = decode(std::string(a.begin(), a.end()), dir + "/a.png"),
                ib = decode(std::string(b.begin(), b.end()), dir + "/b.png");
    ASSERT_EQ(ia.rgba.size(), ib.rgba.size());
    double diff = 0, lit = 0;
    for (size_t i = 0; i < ia.rgba.size(); i += 4) {
      diff += std::fabs(ia.rgba[i] - ib.rgba[i]);
      lit += ia.rgba[i] > 0.5f;
    }
    EXPECT_GT(lit, 40) << "the ball shows in the slice";
    EXPECT_LT(diff / double(ia.rgba.size() / 4), 0.05) << "mean difference of the grey levels";
  }
}

// A click picks the first opaque voxel along its ray (the renderer's depth), a click off the
// volume picks nothing, and the picked voxel projects back onto the clicked pixel.
TEST(ServeSlices, PickFindsTheFirstOpaquePointAndProjectsBack) {
  Running r(test::scratch_dir());
  auto c = r.client();
  const json view = {{"fusion", {{"method", "composed"}}},
                     {"size", {96, 80}},
                     {"camera", {{"azimuth", 30}, {"elevation", 20}, {"zoom", 1.0}}}};
  auto p = c.Post(with_token("/api/pick", "x=48&y=40"), view.dump(), "application/json");
  ASSERT_EQ(p->status, 200) << p->body;
  const json hit = json::parse(p->body);
  ASSERT_TRUE(hit["hit"].get<bool>()) << hit.dump();
  EXPECT_GT(hit["depth_mm"].get<double>(), 0.0);
  ASSERT_FALSE(hit["label"].is_null());
  EXPECT_NE(hit["label"].get<std::string>(), "background") << hit.dump();
  ASSERT_EQ(hit["values"].size(), 3u);
  const auto vox = hit["voxel"].get<std::array<int64_t, 3>>();
  // The voxel's probe with the same view: its centre projects within a voxel of the click
  // (a voxel is 1.5-1.8 mm; about 2 px at this zoom).
  auto q = c.Post(
      with_token("/api/probe", "i=" + std::to_string(vox[0]) + "&j=" + std::to_string(vox[1]) +
                                   "&k=" + std::to_string(vox[2])),
      view.dump(), "application/json");
  ASSERT_EQ(q->status, 200) << q->body;
  const json pr = json::parse(q->body);
  ASSERT_TRUE(pr["pixel"].is_array()) << pr.dump();
  EXPECT_NEAR(pr["pixel"][0].get<double>(), 48.0, 3.0);
  EXPECT_NEAR(pr["pixel"][1].get<double>(), 40.0, 3.0);
  EXPECT_EQ(pr["values"], hit["values"]);

  auto miss = c.Post(with_token("/api/pick", "x=0&y=0"), view.dump(), "application/json");
  ASSERT_EQ(miss->status, 200) << miss->body;
  EXPECT_FALSE(json::parse(miss->body)["hit"].get<bool>());
}

TEST(ServeSlices, BadSliceRequestsAreAnswered400) {
  Running r(test::scratch_dir());
  auto c = r.client();
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"axis=3", "axis=3"},
      {"axis=2&index=44", "index 44 outside 0..43"},
      {"channel=3", "channel 3"},
      {"overlay=glow", "overlay=glow"},
      {"overlay=probability&material=5", "probability 5"}};
  for (const auto& [query, message] : cases) {
    auto s = c.Get(with_token("/api/slice", query));
    ASSERT_TRUE(s);
    EXPECT_EQ(s->status, 400) << query;
    EXPECT_NE(s->body.find(message), std::string::npos) << query << ": " << s->body;
  }
  auto far =
      c.Post(with_token("/api/pick", "x=200&y=10"), R"({"size": [96, 80]})", "application/json");
  EXPECT_EQ(far->status, 400);
  EXPECT_NE(far->body.find("outside the 96x80 frame"), std::string::npos) << far->body;
  auto out = c.Post(with_token("/api/probe", "i=40&j=0&k=0"), "{}", "application/json");
  EXPECT_EQ(out->status, 400);
  EXPECT_NE(out->body.find("outside the grid"), std::string::npos) << out->body;
}

// A channel's histogram counts every voxel over its range, with the transfer function it
// renders with now; a view's inline transfer function (a ParaView preset) changes the frame,
// and one naming a file is refused.
TEST(ServeTransferFunctions, HistogramAndInlineTransferFunction) {
  Running r(test::scratch_dir());
  auto c = r.client();
  auto h = c.Get(with_token("/api/histogram", "object=1&bins=64"));
  ASSERT_EQ(h->status, 200) << h->body;
  const json j = json::parse(h->body);
  ASSERT_EQ(j["counts"].size(), 64u);
  int64_t total = 0;
  for (const auto& n : j["counts"]) total += n.get<int64_t>();
  EXPECT_EQ(total, 40 * 36 * 44);
  const std::vector<float> v = read_volume(r.dir + "/ph/nephrographic.nii.gz").to_float();
  EXPECT_FLOAT_EQ(j["min"].get<float>(), *std::min_element(v.begin(), v.end()));
  EXPECT_FLOAT_EQ(j["max"].get<float>(), *std::max_element(v.begin(), v.end()));
  ASSERT_EQ(j["points"].size(), 2u);  // the default ramp: median to p99, opacity 0 to 0.2
  EXPECT_FLOAT_EQ(j["points"][1][4].get<float>(), 0.2f);
  EXPECT_EQ(c.Get(with_token("/api/histogram", "object=3"))->status, 400);

  json view = {{"fusion", {{"method", "MF-MPP"}, {"decision", "proportional"}}},
               {"size", {64, 64}}};
  auto plain = c.Post(with_token("/api/frame"), view.dump(), "application/json");
  const float lo = j["min"].get<float>(), hi = j["max"].get<float>();
  view["objects"] = json::array({nullptr,
                                 {{"tf",
                                   {{"RGBPoints", {lo, 1, 0, 0, hi, 1, 1, 0}},
                                    {"Points", {lo, 0.0, 0.5, 0, hi, 0.9, 0.5, 0}}}}}});
  auto tinted = c.Post(with_token("/api/frame"), view.dump(), "application/json");
  ASSERT_EQ(plain->status, 200) << plain->body;
  ASSERT_EQ(tinted->status, 200) << tinted->body;
  EXPECT_NE(plain->body, tinted->body);
  const Image a = decode(plain->body, r.dir + "/p.png"), b = decode(tinted->body, r.dir + "/t.png");
  double red_a = 0, red_b = 0;
  for (size_t i = 0; i < a.rgba.size(); i += 4) red_a += a.rgba[i], red_b += b.rgba[i];
  EXPECT_GT(red_b, red_a * 1.2) << "an opaque red-to-yellow channel did not redden the frame";
  // The saved scene carries it.
  auto s = c.Post(with_token("/api/scene"), view.dump(), "application/json");
  ASSERT_EQ(s->status, 200) << s->body;
  EXPECT_TRUE(json::parse(s->body)["clusters"][0]["objects"][1]["tf"].contains("RGBPoints"));

  for (const auto& [bad, message] : std::vector<std::pair<json, std::string>>{
           {{{"objects", {{{"tf", "/etc/passwd"}}}}}, "file names are not accepted"},
           {{{"objects", {nullptr, nullptr, nullptr, nullptr}}}, "at most 3 entries"},
           {{{"objects", {{{"file", "x.nii"}}}}}, "objects[0].file: not settable"}}) {
    auto f = c.Post(with_token("/api/frame"), bad.dump(), "application/json");
    EXPECT_EQ(f->status, 400) << bad.dump();
    EXPECT_NE(f->body.find(message), std::string::npos) << f->body;
  }
}
