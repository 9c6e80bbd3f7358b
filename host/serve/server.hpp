// The viewer's HTTP server (cpp-httplib): the page, the scene's description, frames and the
// scene file, every request behind a random token.
#pragma once

#include <atomic>
#include <map>
#include <memory>
#include <mutex>
#include <string>

#include "serve/viewer.hpp"

namespace httplib {
class Server;
}

namespace voxfuse::serve {

struct ServeOptions {
  std::string host = "127.0.0.1";
  int port = 8080;    ///< 0: any free port
  std::string token;  ///< empty: a random one
};

/// A random token of 32 hex digits (std::random_device).
std::string random_token();

/// Routes (every one needs ?token=TOKEN, else 403):
///   GET  /                 the page
///   GET  /api/info         Viewer::info() as JSON
///   POST /api/frame        body: the view (JSON); ?preview=1..8&format=png|jpeg&client=ID&seq=N
///                          -> the image (by default JPEG for a preview, PNG for a full
///                          frame), or 204 when a newer request of the client came
///                          in meanwhile; 400 {"error": ...} on a bad view, 500 on a
///                          device error (the server keeps serving)
///   POST /api/scene        body: the view -> the scene file voxfuse render reads
class Server {
 public:
  Server(Viewer& viewer, ServeOptions options);
  ~Server();
  /// Binds (throws Error naming the address when it cannot); returns the port.
  int bind();
  /// Serves until stop() (blocking).
  void run();
  void stop();
  /// http://HOST:PORT/?token=TOKEN
  std::string url() const;
  const std::string& token() const { return options_.token; }

 private:
  bool authorised(const std::string& token) const;
  Viewer& viewer_;
  ServeOptions options_;
  std::unique_ptr<httplib::Server> http_;
  std::mutex newest_mutex_;
  std::map<std::string, long long> newest_;  ///< per client, its newest frame request
};

}  // namespace voxfuse::serve
