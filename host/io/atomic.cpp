// write_atomically: every output file is written under a temporary name beside its target and
// renamed into place only once complete, so a failure never leaves a half-written file. A
// SIGINT, SIGTERM or SIGHUP while a temporary exists removes it before the process dies.
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <string>

#include "io_util.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/io.hpp"

namespace voxfuse {

namespace fs = std::filesystem;

namespace {

// The extension to keep: ".nii.gz" style double suffixes for compressed files (the writers
// pick their format from it), else the last suffix, else none.
std::string kept_extension(const std::string& name) {
  size_t dot = name.rfind('.');
  if (dot == std::string::npos || dot == 0) return "";
  if (io_detail::ends_with(name, ".gz") && dot > 0) {
    size_t prev = name.rfind('.', dot - 1);
    if (prev != std::string::npos && prev > 0) return name.substr(prev);
  }
  return name.substr(dot);
}

// Test hook: $VOXFUSE_FAULT_WRITE=N makes the N-th atomic write of the process (from 1) fail
// after its writer has produced the temporary file, as a full disk or a dying process would.
bool injected_write_failure() {
  static const long nth = [] {
    const char* env = std::getenv("VOXFUSE_FAULT_WRITE");
    return env ? std::strtol(env, nullptr, 10) : 0L;
  }();
  static std::atomic<long> calls{0};
  return nth > 0 && ++calls == nth;
}

// ---- temporaries removed on a fatal signal ----
// The signal handler may run at any instruction of any thread, so it reads only this table:
// fixed slots whose paths live in preallocated buffers, each owned through a lock-free state.
// Free -> Filling (a writer claimed it and copies its path) -> Live (the handler may remove
// it) -> Free again when the write ends; the handler takes a Live slot to Taken before it
// unlinks, so a writer never reuses a buffer the handler is reading.
enum SlotState : int { kFree = 0, kFilling = 1, kLive = 2, kTaken = 3 };

constexpr int kSlots = 64;
constexpr size_t kPathBytes = 4096;

struct TemporarySlot {
  std::atomic<int> state{kFree};
  char path[kPathBytes];
};
static_assert(std::atomic<int>::is_always_lock_free, "the signal handler needs lock-free slots");

TemporarySlot g_temporaries[kSlots];

constexpr int kFatalSignals[] = {SIGINT, SIGTERM, SIGHUP};

extern "C" void remove_temporaries_and_die(int sig) {
  const int saved_errno = errno;
  for (auto& slot : g_temporaries) {
    int live = kLive;
    if (slot.state.compare_exchange_strong(live, kTaken)) ::unlink(slot.path);
  }
  // Die of the same signal, so the parent still sees "killed by SIGINT" (or TERM, HUP): the
  // re-raised signal is delivered with the default action once this handler returns.
  ::signal(sig, SIG_DFL);
  ::raise(sig);
  errno = saved_errno;
}

// Installs the handler once per process, and only for a signal whose disposition is still
// the default: a program that handles (or ignores, as nohup and background shells do) these
// signals itself keeps its own behaviour.
void install_signal_cleanup() {
  static std::once_flag once;
  std::call_once(once, [] {
    for (int sig : kFatalSignals) {
      struct sigaction previous;
      if (::sigaction(sig, nullptr, &previous) != 0) continue;
      const bool is_default = !(previous.sa_flags & SA_SIGINFO) && previous.sa_handler == SIG_DFL;
      if (!is_default) continue;
      struct sigaction action;
      std::memset(&action, 0, sizeof action);
      action.sa_handler = remove_temporaries_and_die;
      sigemptyset(&action.sa_mask);
      for (int other : kFatalSignals) sigaddset(&action.sa_mask, other);
      ::sigaction(sig, &action, nullptr);
    }
  });
}

// Registers path for removal on a fatal signal; returns its slot, or -1 when the table is
// full or the path too long (the write then goes on unprotected, as before).
int register_temporary(const std::string& path) {
  if (path.size() + 1 > kPathBytes) return -1;
  for (int k = 0; k < kSlots; ++k) {
    int expected = kFree;
    if (!g_temporaries[k].state.compare_exchange_strong(expected, kFilling)) continue;
    std::memcpy(g_temporaries[k].path, path.c_str(), path.size() + 1);
    g_temporaries[k].state.store(kLive);
    return k;
  }
  return -1;
}

// Frees the slot once its temporary is renamed or removed. A slot the handler has taken
// stays taken: the process is about to die.
void release_temporary(int slot) {
  if (slot < 0) return;
  int live = kLive;
  g_temporaries[slot].state.compare_exchange_strong(live, kFree);
}

}  // namespace

void write_atomically(const std::string& path,
                      const std::function<void(const std::string&)>& write) {
  static std::atomic<unsigned> counter{0};
  // Fail early, with the target's name, on a folder that is missing or a target that is one.
  const fs::path target(path);
  fs::path dir = target.parent_path();
  if (dir.empty()) dir = ".";
  std::error_code ec;
  if (!fs::is_directory(dir, ec))
    throw Error(path + ": folder " + dir.string() + " does not exist");
  if (fs::is_directory(target, ec)) throw Error(path + ": is a folder, not a file");

  // A hidden name in the same folder (so rename stays on one file system), unique per
  // process and call, ending in the target's extension.
  const std::string name = target.filename().string();
  const std::string ext = kept_extension(name);
  const std::string stem = name.substr(0, name.size() - ext.size());
  const fs::path tmp = dir / ("." + stem + ".tmp" + std::to_string(::getpid()) + "_" +
                              std::to_string(counter++) + ext);

  // Registered by its absolute path (the handler cannot know the folder it was relative to)
  // before the writer creates it; released only after it is renamed or removed.
  install_signal_cleanup();
  const fs::path absolute_tmp = fs::absolute(tmp, ec);
  const int slot = register_temporary(ec ? tmp.string() : absolute_tmp.string());
  struct Release {
    int slot;
    ~Release() { release_temporary(slot); }
  } release{slot};

  // Run the writer; any exception removes the partial temporary and propagates unchanged.
  try {
    write(tmp.string());
    if (injected_write_failure())
      throw Error(path + ": write failed (injected by VOXFUSE_FAULT_WRITE)");
  } catch (...) {
    fs::remove(tmp, ec);
    throw;
  }
  if (!fs::exists(tmp, ec)) throw Error(path + ": the writer produced no file");
  // rename() within one folder replaces the target in one step (POSIX), never half of it.
  fs::rename(tmp, target, ec);
  if (ec) {
    std::error_code ignored;
    fs::remove(tmp, ignored);
    throw Error(path + ": cannot move the finished file into place: " + ec.message());
  }
}

}  // namespace voxfuse
