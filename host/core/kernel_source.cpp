// Kernel sources: the embedded table or $VOXFUSE_KERNEL_DIR, with #include "..." expanded so
// that programs build from one self-contained string on every driver.
#include <cstdlib>
#include <fstream>
#include <set>
#include <sstream>

#include "core/kernel_table.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/program_cache.hpp"

namespace voxfuse {
namespace {

std::string raw_text(const std::string& path) {
  if (const char* dir = std::getenv("VOXFUSE_KERNEL_DIR"); dir && *dir) {
    const std::string full = std::string(dir) + "/" + path;
    std::ifstream in(full, std::ios::binary);
    if (!in) throw Error(full + ": kernel file not found (VOXFUSE_KERNEL_DIR is set)");
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
  }
  for (int k = 0; k < detail::kEmbeddedKernelCount; ++k)
    if (path == detail::kEmbeddedKernels[k].path) return detail::kEmbeddedKernels[k].text;
  throw Error("kernels/" + path + ": no such kernel embedded in this build");
}

std::string dir_of(const std::string& path) {
  const auto slash = path.rfind('/');
  return slash == std::string::npos ? "" : path.substr(0, slash + 1);
}

// A file that starts with this comment is expanded at every #include of it (a header
// instantiated once per lane width, common/lane_ops.h); any other file once.
constexpr const char* kEveryInclusion = "/* voxfuse: expanded at every inclusion */";

// Expands #include "x" relative to the including file, then to kernels/; each file once.
void expand(const std::string& path, std::set<std::string>& seen, std::ostringstream& out) {
  const std::string text = raw_text(path);
  if (!seen.insert(path).second && text.rfind(kEveryInclusion, 0) != 0) return;
  std::istringstream in(text);
  std::string line;
  int number = 0;
  out << "#line 1 \"" << path << "\"\n";
  while (std::getline(in, line)) {
    ++number;
    const auto hash = line.find_first_not_of(" \t");
    if (hash != std::string::npos && line.compare(hash, 8, "#include") == 0) {
      const auto q1 = line.find('"');
      const auto q2 = q1 == std::string::npos ? q1 : line.find('"', q1 + 1);
      if (q2 != std::string::npos) {
        std::string inc = line.substr(q1 + 1, q2 - q1 - 1);
        const std::string local = dir_of(path) + inc;
        bool local_exists = true;
        try {
          raw_text(local);
        } catch (const Error&) {
          local_exists = false;
        }
        expand(local_exists ? local : inc, seen, out);
        out << "#line " << number + 1 << " \"" << path << "\"\n";
        continue;
      }
    }
    out << line << "\n";
  }
}

}  // namespace

std::string kernel_source(const std::string& kernel_file) {
  std::set<std::string> seen;
  std::ostringstream out;
  expand(kernel_file, seen, out);
  return out.str();
}

}  // namespace voxfuse
