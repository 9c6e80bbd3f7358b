// The command line itself: a bad command line is one `voxfuse: error:` line and status 1 while
// --help and --version print to stdout with status 0; an interrupt while writing leaves no
// temporary file behind and still kills the process with its signal.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <thread>
#include <vector>

#include "cli_test_util.hpp"
#include "test_util.hpp"

namespace {

using Outcome = voxfuse::test::CliOutcome;
using voxfuse::test::run_cli;
using voxfuse::test::slurp;

int exit_code(int status) {
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::vector<std::string> lines(const std::string& text) {
  std::vector<std::string> out;
  size_t start = 0;
  while (start < text.size()) {
    size_t end = text.find('\n', start);
    if (end == std::string::npos) end = text.size();
    out.push_back(text.substr(start, end - start));
    start = end + 1;
  }
  return out;
}

// A child running argv with the fatal signals at their default (as a terminal starts it,
// even when this test runs in the background with SIGINT ignored), output to log.
pid_t spawn(const std::vector<std::string>& args, const std::string& log, bool ignore_sigint) {
  std::vector<char*> argv;
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  const pid_t pid = ::fork();
  if (pid == 0) {
    for (int sig : {SIGINT, SIGTERM, SIGHUP}) ::signal(sig, SIG_DFL);
    if (ignore_sigint) ::signal(SIGINT, SIG_IGN);
    if (FILE* f = std::freopen(log.c_str(), "w", stdout)) ::dup2(::fileno(f), 2);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  return pid;
}

// Waits up to `seconds` for pid; kills it (and returns false) when it outlives that.
bool wait_for(pid_t pid, int* status, double seconds) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < end) {
    if (::waitpid(pid, status, WNOHANG) == pid) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ::kill(pid, SIGKILL);
  ::waitpid(pid, status, 0);
  return false;
}

// Polls dir until a write_atomically temporary appears; false when the child exits first or
// none appears within `seconds` (then *status holds the child's status if it exited).
bool wait_for_temporary(pid_t pid, const std::string& dir, int* status, double seconds,
                        bool* exited) {
  *exited = false;
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < end) {
    if (!voxfuse::test::leftover_temporaries(dir).empty()) return true;
    if (::waitpid(pid, status, WNOHANG) == pid) {
      *exited = true;
      return false;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return false;
}

}  // namespace

// Every kind of parse error: status 1 (not CLI11's 104-114), nothing on stdout, and exactly
// one stderr line that starts with the tool's prefix.
TEST(Cli, ParseErrorsAreOneLineAndStatusOne) {
  const std::string dir = voxfuse::test::scratch_dir();
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"unknown option", "devices --no-such-option"},
      {"missing required argument", "classify"},
      {"option without its values", "phantom --dims 20"},
      {"non-numeric value", "classify x.nii --max-iter abc"},
      {"unknown subcommand", "frobnicate"},
      {"no subcommand", ""},
  };
  for (const auto& [what, args] : cases) {
    const Outcome r = run_cli(dir, args);
    EXPECT_EQ(exit_code(r.status), 1) << what << " (" << args << "): " << r.err;
    EXPECT_EQ(r.out, "") << what << " (" << args << ")";
    const auto err = lines(r.err);
    ASSERT_EQ(err.size(), 1u) << what << " (" << args << "): " << r.err;
    EXPECT_EQ(err[0].rfind("voxfuse: error: ", 0), 0u) << what << " (" << args << "): " << r.err;
    EXPECT_GT(err[0].size(), std::string("voxfuse: error: ").size()) << what;
  }
  // The message is CLI11's own, naming what was wrong.
  EXPECT_NE(run_cli(dir, "classify x.nii --max-iter abc").err.find("abc"), std::string::npos);
  EXPECT_NE(run_cli(dir, "devices --no-such-option").err.find("--no-such-option"),
            std::string::npos);
}

// --help (of the tool and of a subcommand) and --version stay successes on stdout.
TEST(Cli, HelpAndVersionPrintToStdoutWithStatusZero) {
  const std::string dir = voxfuse::test::scratch_dir();
  for (const std::string args : {"--help", "-h", "classify --help", "phantom -h"}) {
    const Outcome r = run_cli(dir, args);
    EXPECT_EQ(exit_code(r.status), 0) << args << ": " << r.err;
    EXPECT_EQ(r.err, "") << args;
    EXPECT_NE(r.out.find("Usage:"), std::string::npos) << args << ": " << r.out;
  }
  EXPECT_NE(run_cli(dir, "classify --help").out.find("--max-iter"), std::string::npos);
  const Outcome v = run_cli(dir, "--version");
  EXPECT_EQ(exit_code(v.status), 0) << v.err;
  EXPECT_EQ(v.out, "voxfuse 0.1.0\n");
  EXPECT_EQ(v.err, "");
}

// SIGINT while an output's temporary exists: the temporary is removed and the process still
// dies of SIGINT (so a shell or make sees the interrupt, not an ordinary failure).
TEST(Cli, InterruptWhileWritingLeavesNoTemporary) {
  const std::string dir = voxfuse::test::scratch_dir(), out = dir + "/ph";
  std::filesystem::create_directories(out);
  const pid_t pid = spawn({VOXFUSE_CLI, "-q", "phantom", "--dims", "200", "200", "200", "-o", out},
                          dir + "/log.txt", false);
  ASSERT_GT(pid, 0);
  int status = 0;
  bool exited = false;
  if (!wait_for_temporary(pid, out, &status, 30, &exited)) {
    if (!exited) wait_for(pid, &status, 0);
    GTEST_SKIP() << "no temporary seen while the phantom was written: " << slurp(dir + "/log.txt");
  }
  ::kill(pid, SIGINT);
  ASSERT_TRUE(wait_for(pid, &status, 30)) << "still running 30 s after SIGINT";
  EXPECT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGINT)
      << "wait status " << status << ": " << slurp(dir + "/log.txt");
  EXPECT_EQ(voxfuse::test::leftover_temporaries(out), std::vector<std::string>{});
}

// A process started with SIGINT ignored (nohup, a background job of a script) keeps ignoring
// it: the write goes on and every file is complete.
TEST(Cli, IgnoredInterruptStaysIgnored) {
  const std::string dir = voxfuse::test::scratch_dir(), out = dir + "/ph";
  std::filesystem::create_directories(out);
  const pid_t pid = spawn({VOXFUSE_CLI, "-q", "phantom", "--dims", "64", "64", "64", "-o", out},
                          dir + "/log.txt", true);
  ASSERT_GT(pid, 0);
  int status = 0;
  bool exited = false;
  const bool seen = wait_for_temporary(pid, out, &status, 30, &exited);
  if (seen) ::kill(pid, SIGINT);
  if (!exited) {
    ASSERT_TRUE(wait_for(pid, &status, 60)) << "phantom did not finish";
  }
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0)
      << "wait status " << status << ": " << slurp(dir + "/log.txt");
  EXPECT_EQ(voxfuse::test::leftover_temporaries(out), std::vector<std::string>{});
  if (!seen) GTEST_SKIP() << "no temporary seen, so no SIGINT was sent";
}
