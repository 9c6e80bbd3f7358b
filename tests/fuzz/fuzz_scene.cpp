// Fuzzes the scene parser (voxfuse::parse_scene) on JSON text. Relative file names resolve
// against a scratch folder holding the names the seeds use (a.nii, b.nii, c.nii, t1.json and
// a probs/ folder of prob_*.nii), so parsing goes past the existence checks. Every failure
// must be a voxfuse::Error; nothing may crash or throw anything else.
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>

#include "fuzz_util.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/scene.hpp"

namespace {

const std::string& base_dir() {
  static const std::string dir = [] {
    const std::string d = voxfuse::fuzz::scratch_dir() + "/scene";
    std::filesystem::create_directories(d + "/probs");
    for (const char* f : {"a.nii", "b.nii", "c.nii", "probs/prob_csf.nii", "probs/prob_gm.nii",
                          "probs/prob_wm.nii"})
      std::ofstream(d + "/" + f) << "x";
    std::ofstream(d + "/t1.json") << R"({"points": [[0, 0, 0, 0, 0], [100, 1, 1, 1, 0.5]]})";
    return d;
  }();
  return dir;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    voxfuse::Scene s = voxfuse::parse_scene(text, "fuzz.json", base_dir());
    if (s.clusters.empty()) __builtin_trap();
  } catch (const voxfuse::Error&) {
  }
  return 0;
}
