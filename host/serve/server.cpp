// The viewer's HTTP server: routes, the token, bounded requests, newest-frame-only.
#include "serve/server.hpp"

#include <httplib.h>

#include <cstdio>
#include <random>

#include "serve/web_page.hpp"
#include "voxfuse/errors.hpp"

namespace voxfuse::serve {
namespace {

using nlohmann::json;

void json_error(httplib::Response& res, int status, const std::string& message) {
  res.status = status;
  res.set_content(json{{"error", message}}.dump(), "application/json");
}

// The body as a view: JSON, within the request bound (throws Error).
json view_of(const httplib::Request& req) {
  if (req.body.size() > kMaxRequestBytes)
    throw Error("view: the request holds " + std::to_string(req.body.size()) + " bytes (at most " +
                std::to_string(kMaxRequestBytes) + ")");
  if (req.body.empty()) return json::object();
  try {
    return json::parse(req.body);
  } catch (const json::parse_error& e) {
    throw Error(std::string("view: not JSON: ") + e.what());
  }
}

int int_param(const httplib::Request& req, const char* key, int fallback, int lo, int hi) {
  if (!req.has_param(key)) return fallback;
  const std::string s = req.get_param_value(key);
  size_t used = 0;
  int v = 0;
  try {
    v = std::stoi(s, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != s.size() || v < lo || v > hi)
    throw Error(std::string("request: ") + key + "=" + s.substr(0, 40) + " (expected " +
                std::to_string(lo) + " to " + std::to_string(hi) + ")");
  return v;
}

// ?format=png|jpeg; by default previews travel as JPEG and full frames as PNG.
FrameFormat frame_format(const httplib::Request& req, int preview) {
  if (!req.has_param("format")) return preview > 1 ? FrameFormat::Jpeg : FrameFormat::Png;
  const std::string f = req.get_param_value("format");
  if (f == "png") return FrameFormat::Png;
  if (f == "jpeg" || f == "jpg") return FrameFormat::Jpeg;
  throw Error("request: format=" + f.substr(0, 40) + " (expected png or jpeg)");
}

}  // namespace

std::string random_token() {
  std::random_device rd;
  std::string t;
  static const char* hex = "0123456789abcdef";
  for (int i = 0; i < 32; ++i) t += hex[rd() % 16];
  return t;
}

Server::Server(Viewer& viewer, ServeOptions options)
    : viewer_(viewer), options_(std::move(options)), http_(std::make_unique<httplib::Server>()) {
  if (options_.token.empty()) options_.token = random_token();
  auto& s = *http_;
  // SO_REUSEADDR only: httplib's default also sets SO_REUSEPORT, with which a second server
  // on the same port would start and share the first one's connections instead of failing.
  s.set_socket_options([](socket_t sock) {
    int yes = 1;
    setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, reinterpret_cast<void*>(&yes), sizeof(yes));
  });
  // No Nagle: httplib writes a response's headers and body apart, and the body would wait
  // for the browser's delayed ACK of the headers (40 ms a frame on Linux).
  s.set_tcp_nodelay(true);
  s.set_payload_max_length(kMaxRequestBytes);
  s.set_read_timeout(5, 0);
  s.set_write_timeout(5, 0);  // a vanished client cannot hold a worker for long
  // The token first, on every route.
  s.set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
    if (authorised(req.get_param_value("token")))
      return httplib::Server::HandlerResponse::Unhandled;
    res.status = 403;
    res.set_content("voxfuse serve: wrong or missing token (open the URL the server printed)\n",
                    "text/plain");
    return httplib::Server::HandlerResponse::Handled;
  });
  s.Get("/", [](const httplib::Request&, httplib::Response& res) {
    res.set_content(kViewerPage, "text/html; charset=utf-8");
  });
  s.Get("/api/info", [this](const httplib::Request&, httplib::Response& res) {
    try {
      res.set_content(viewer_.info().dump(), "application/json");
    } catch (const std::exception& e) {
      json_error(res, 500, e.what());
    }
  });
  s.Post("/api/frame", [this](const httplib::Request& req, httplib::Response& res) {
    Scene scene;
    int preview = 1;
    FrameFormat format = FrameFormat::Png;
    long long seq = 0;
    std::string client;
    try {
      const json view = view_of(req);
      preview = int_param(req, "preview", 1, 1, 8);
      format = frame_format(req, preview);
      seq = int_param(req, "seq", 0, 0, 2147483647);
      client = req.get_param_value("client").substr(0, 64);
      viewer_.apply(view, &scene);  // a bad view is the page's error (400), not the device's
    } catch (const std::exception& e) {
      return json_error(res, 400, e.what());
    }
    {
      std::lock_guard<std::mutex> lock(newest_mutex_);
      long long& n = newest_[client];
      n = std::max(n, seq);
    }
    try {
      // Only the newest request of a client is rendered: one that waited for the renderer
      // while a newer one came in is dropped.
      {
        std::lock_guard<std::mutex> lock(newest_mutex_);
        if (newest_[client] > seq) return void(res.status = 204);
      }
      const Frame f = viewer_.frame(scene, preview, format);
      res.set_header("X-Voxfuse-Render-Ms", std::to_string(f.render_ms));
      res.set_header("X-Voxfuse-Encode-Ms", std::to_string(f.encode_ms));
      res.set_header("X-Voxfuse-Samples", std::to_string(f.samples));
      res.set_header("X-Voxfuse-Kernel", f.packet ? "raycast_packet" : "raycast_render");
      res.set_header("Cache-Control", "no-store");
      res.set_content(std::string(f.bytes.begin(), f.bytes.end()), f.mime);
    } catch (const std::exception& e) {
      json_error(res, 500, e.what());
    }
  });
  // The linked slices: their grid, a slice as PNG, a pick in the 3D view, a voxel's values.
  s.Get("/api/slices", [this](const httplib::Request&, httplib::Response& res) {
    try {
      res.set_content(viewer_.slices_info().dump(), "application/json");
    } catch (const std::exception& e) {
      json_error(res, 500, e.what());
    }
  });
  s.Get("/api/histogram", [this](const httplib::Request& req, httplib::Response& res) {
    try {
      const int object = int_param(req, "object", 0, 0, 1 << 10);
      const int bins = int_param(req, "bins", 128, 8, 4096);
      res.set_content(viewer_.histogram(object, bins).dump(), "application/json");
    } catch (const Error& e) {
      json_error(res, 400, e.what());
    } catch (const std::exception& e) {
      json_error(res, 500, e.what());
    }
  });
  s.Get("/api/slice", [this](const httplib::Request& req, httplib::Response& res) {
    try {
      const int axis = int_param(req, "axis", 2, 0, 2);
      const int index = int_param(req, "index", 0, 0, 1 << 30);
      const int channel = int_param(req, "channel", 0, 0, 1 << 10);
      SliceOverlay o;
      const std::string kind = req.has_param("overlay") ? req.get_param_value("overlay") : "none";
      if (kind == "labels") {
        o.kind = SliceOverlay::Labels;
      } else if (kind == "probability") {
        o.kind = SliceOverlay::Probability;
        o.material = int_param(req, "material", 0, 0, 1 << 10);
      } else if (kind != "none") {
        throw Error("request: overlay=" + kind.substr(0, 40) +
                    " (expected none, labels or probability)");
      }
      o.opacity = int_param(req, "opacity", 45, 0, 100) / 100.0f;
      const std::vector<unsigned char> png = viewer_.slice_png(axis, index, channel, o);
      res.set_header("Cache-Control", "no-store");
      res.set_content(std::string(png.begin(), png.end()), "image/png");
    } catch (const Error& e) {
      json_error(res, 400, e.what());
    } catch (const std::exception& e) {
      json_error(res, 500, e.what());
    }
  });
  s.Post("/api/pick", [this](const httplib::Request& req, httplib::Response& res) {
    Scene scene;
    int x = 0, y = 0;
    try {
      viewer_.apply(view_of(req), &scene);
      x = int_param(req, "x", 0, 0, kMaxSide - 1);
      y = int_param(req, "y", 0, 0, kMaxSide - 1);
    } catch (const std::exception& e) {
      return json_error(res, 400, e.what());
    }
    try {
      res.set_content(viewer_.pick(scene, x, y).dump(), "application/json");
    } catch (const Error& e) {
      json_error(res, 400, e.what());
    } catch (const std::exception& e) {
      json_error(res, 500, e.what());
    }
  });
  s.Post("/api/probe", [this](const httplib::Request& req, httplib::Response& res) {
    Scene scene;
    std::array<int64_t, 3> v{};
    try {
      viewer_.apply(view_of(req), &scene);
      v = {int_param(req, "i", 0, 0, 1 << 30), int_param(req, "j", 0, 0, 1 << 30),
           int_param(req, "k", 0, 0, 1 << 30)};
    } catch (const std::exception& e) {
      return json_error(res, 400, e.what());
    }
    try {
      res.set_content(viewer_.probe(scene, v).dump(), "application/json");
    } catch (const Error& e) {
      json_error(res, 400, e.what());
    } catch (const std::exception& e) {
      json_error(res, 500, e.what());
    }
  });
  s.Post("/api/scene", [this](const httplib::Request& req, httplib::Response& res) {
    try {
      res.set_content(viewer_.apply(view_of(req)).dump(2) + "\n", "application/json");
    } catch (const std::exception& e) {
      json_error(res, 400, e.what());
    }
  });
}

Server::~Server() = default;

bool Server::authorised(const std::string& token) const {
  // Constant time in the token's content: every character is compared.
  const std::string& t = options_.token;
  unsigned diff = token.size() == t.size() ? 0u : 1u;
  for (size_t i = 0; i < t.size(); ++i)
    diff |= unsigned(uint8_t(t[i]) ^ uint8_t(i < token.size() ? token[i] : 0));
  return diff == 0;
}

int Server::bind() {
  int port = options_.port;
  if (port == 0) {
    port = http_->bind_to_any_port(options_.host);
    if (port < 0) port = 0;
  } else if (!http_->bind_to_port(options_.host, port)) {
    port = 0;
  }
  if (port <= 0)
    throw Error("serve: cannot listen on " + options_.host + ":" + std::to_string(options_.port) +
                " (in use, or not an address of this machine)");
  options_.port = port;
  return port;
}

void Server::run() {
  http_->listen_after_bind();
}

void Server::stop() {
  http_->stop();
}

std::string Server::url() const {
  return "http://" + options_.host + ":" + std::to_string(options_.port) +
         "/?token=" + options_.token;
}

}  // namespace voxfuse::serve
