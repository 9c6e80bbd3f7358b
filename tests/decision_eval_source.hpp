// The test-only kernel tests/kernels/decision_eval.cl as one self-contained source: each of
// its #include "common/..." lines replaced by that header of the embedded kernels, expanded.
#pragma once

#include <fstream>
#include <string>

#include "voxfuse/errors.hpp"
#include "voxfuse/program_cache.hpp"

namespace voxfuse::test {

inline std::string decision_eval_source() {
  const std::string path = std::string(VOXFUSE_SOURCE_DIR) + "/tests/kernels/decision_eval.cl";
  std::ifstream in(path);
  if (!in) throw Error(path + ": cannot open the test kernel");
  const std::string include = "#include \"";
  std::string out, line;
  for (int number = 1; std::getline(in, line); ++number) {
    if (line.rfind(include, 0) == 0) {
      const size_t end = line.find('"', include.size());
      out += kernel_source(line.substr(include.size(), end - include.size()));
      out += "#line " + std::to_string(number + 1) + " \"tests/kernels/decision_eval.cl\"\n";
    } else {
      out += line + "\n";
    }
  }
  return out;
}

}  // namespace voxfuse::test
