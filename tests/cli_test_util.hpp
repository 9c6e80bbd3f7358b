// Running the voxfuse command line from tests: stdout and stderr captured apart.
#pragma once

#include <sys/wait.h>

#include <cstdlib>
#include <fstream>
#include <iterator>
#include <string>

namespace voxfuse::test {

/// A file's bytes (empty when it cannot be read).
inline std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

struct CliOutcome {
  int status;  ///< std::system's wait status (0: exit status 0)
  int code;    ///< the exit status, -1 when a signal ended the command
  std::string out, err;
};

/// Runs `ENV voxfuse ARGS` (ARGS a shell word list, ENV assignments or empty) through the
/// shell, with stdout and stderr in files under dir.
inline CliOutcome run_cli(const std::string& dir, const std::string& args,
                          const std::string& env = "") {
  const std::string out = dir + "/cli_out.txt", err = dir + "/cli_err.txt";
  const int status = std::system(
      (env + (env.empty() ? "" : " ") + VOXFUSE_CLI + " " + args + " > " + out + " 2> " + err)
          .c_str());
  return {status, WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp(out), slurp(err)};
}

}  // namespace voxfuse::test
