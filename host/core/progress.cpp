// Progress reporting on stderr.
#include "voxfuse/progress.hpp"

#include <unistd.h>

#include <algorithm>
#include <cstdio>

namespace voxfuse {

Progress::Progress(std::string task, int total_steps, bool quiet)
    : task_(std::move(task)),
      total_(std::max(1, total_steps)),
      quiet_(quiet),
      tty_(::isatty(STDERR_FILENO) == 1),
      start_(std::chrono::steady_clock::now()) {}

Progress::~Progress() {
  if (tty_ && !quiet_ && !finished_ && current_ > 0) std::fputs("\n", stderr);
}

void Progress::step(const std::string& label) {
  current_ = std::min(current_ + 1, total_);
  draw(label);
}

void Progress::draw(const std::string& label) {
  if (quiet_) return;
  if (!tty_) {
    std::fprintf(stderr, "%s: [%d/%d] %s\n", task_.c_str(), current_, total_, label.c_str());
    return;
  }
  constexpr int kWidth = 24;
  const int filled = (current_ - 1) * kWidth / total_;
  std::string bar(filled, '#');
  bar.resize(kWidth, '.');
  std::fprintf(stderr, "\r\033[K%s [%s] %d/%d %s", task_.c_str(), bar.c_str(), current_, total_,
               label.c_str());
  std::fflush(stderr);
}

void Progress::done() {
  if (finished_) return;
  finished_ = true;
  if (quiet_) return;
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  if (tty_)
    std::fprintf(stderr, "\r\033[K%s done in %.1f s\n", task_.c_str(), s);
  else
    std::fprintf(stderr, "%s: done in %.1f s\n", task_.c_str(), s);
}

}  // namespace voxfuse
