// Helpers shared by the tests: data folder lookup with a skip, scratch folders, tolerances.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "voxfuse/errors.hpp"

namespace voxfuse::test {

/// ../shared/data, or "" when absent.
inline std::string data_dir() {
  std::filesystem::path p(VOXFUSE_DATA_DIR);
  return std::filesystem::is_directory(p) ? p.string() : std::string();
}

/// A fresh, empty scratch folder in the build tree named after the running test.
inline std::string scratch_dir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::filesystem::path p = std::filesystem::path(VOXFUSE_TEST_TMP) /
                            (std::string(info->test_suite_name()) + "." + info->name());
  std::filesystem::remove_all(p);
  std::filesystem::create_directories(p);
  return p.string();
}

/// Declared comparison tolerance: |a - b| <= abs + rel * |b| (CLBlast style).
struct Tolerance {
  double abs;
  double rel;
  bool ok(double a, double b) const { return std::fabs(a - b) <= abs + rel * std::fabs(b); }
};

/// Runs f and returns the message of the voxfuse::Error it throws ("" when none; another
/// exception type is reported as such, so a test expecting a message fails).
template <class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const ::voxfuse::Error& e) {
    return e.what();
  } catch (const std::exception& e) {
    return std::string("wrong exception type: ") + e.what();
  }
  return "";
}

/// Files under dir (recursively) that look like an unfinished write: write_atomically's
/// hidden ".NAME.tmpPID_N.ext" temporaries, or any name holding ".tmp".
inline std::vector<std::string> leftover_temporaries(const std::string& dir) {
  std::vector<std::string> out;
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) return out;
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir, ec)) {
    const std::string n = e.path().filename().string();
    if (n.find(".tmp") != std::string::npos) out.push_back(e.path().string());
  }
  return out;
}

/// Runs a shell command line and returns its exit status (as std::system's wait status, 0 ok).
inline int run(const std::string& command) {
  return std::system(command.c_str());
}

}  // namespace voxfuse::test

/// Skips the current test with a clear message when the shared data folder is missing.
#define VOXFUSE_REQUIRE_DATA(sub)                                                 \
  std::string data_root = ::voxfuse::test::data_dir();                            \
  if (data_root.empty() || !std::filesystem::exists(data_root + "/" + (sub)))     \
    GTEST_SKIP() << "shared data not found: " << VOXFUSE_DATA_DIR << "/" << (sub) \
                 << " (tests that read real data skip without it)";
