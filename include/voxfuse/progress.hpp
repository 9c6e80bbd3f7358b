// Progress on stderr for long work: a bar on a terminal, plain lines otherwise, nothing
// when quiet.
#pragma once

#include <chrono>
#include <string>

namespace voxfuse {

class Progress {
 public:
  Progress(std::string task, int total_steps, bool quiet);
  ~Progress();
  /// Starts step `label` (the previous one is done).
  void step(const std::string& label);
  /// Ends the bar; prints the elapsed time.
  void done();

 private:
  void draw(const std::string& label);
  std::string task_;
  int total_, current_ = 0;
  bool quiet_, tty_, finished_ = false;
  std::chrono::steady_clock::time_point start_;
};

}  // namespace voxfuse
