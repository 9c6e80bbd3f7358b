// The command line itself: a bad command line is one `voxfuse: error:` line and status 1 while
// --help and --version print to stdout with status 0.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "test_util.hpp"

namespace {

struct Outcome {
  int status;  // std::system's wait status
  std::string out, err;
};

std::string slurp(const std::string& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// Runs the CLI with the arguments (a shell word list), stdout and stderr captured apart.
Outcome run_cli(const std::string& dir, const std::string& args) {
  const std::string out = dir + "/out.txt", err = dir + "/err.txt";
  Outcome r{voxfuse::test::run(std::string(VOXFUSE_CLI) + " " + args + " > " + out + " 2> " + err),
            "", ""};
  r.out = slurp(out);
  r.err = slurp(err);
  return r;
}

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
