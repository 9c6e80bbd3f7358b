// CLI11 validators from voxfuse's range table (core/limits.hpp): a numeric option that is not
// a finite number in its range fails while parsing, with one line naming the option, the
// value and the range ("--step: 1e-09 is outside [0.01, 100] voxels").
#pragma once

#include <CLI/CLI.hpp>
#include <cstdlib>
#include <string>

#include "core/limits.hpp"

namespace voxfuse::cli {

/// Each value of the option must lie in r (a value that is not a number at all is left to
/// CLI11's conversion, which refuses it).
inline CLI::Validator in(const limits::Range& r) {
  return CLI::Validator(
      [r](std::string& text) -> std::string {
        const char* s = text.c_str();
        char* end = nullptr;
        const double v = std::strtod(s, &end);
        if (end == s || *end != '\0') return "";
        return limits::problem(v, r);
      },
      limits::describe(r));
}

}  // namespace voxfuse::cli
