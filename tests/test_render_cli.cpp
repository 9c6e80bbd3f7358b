// The command line around rendering: what `voxfuse demo` ray-casts.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include "test_util.hpp"
#include "voxfuse/io.hpp"

using namespace voxfuse;

namespace {

struct Outcome {
  int status;
  std::string output;  // stdout and stderr
};

// Runs a shell command line with its output captured in dir/out.txt.
Outcome run_in(const std::string& dir, const std::string& command) {
  const std::string log = dir + "/out.txt";
  Outcome r{test::run(command + " > " + log + " 2>&1"), ""};
  std::ifstream in(log);
  r.output.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  return r;
}

bool has(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

}  // namespace

// The demo ray-casts only the visible tissues (background and fat are transparent in its
// materials), as `render --probs` does; its report names the ones it uploaded.
TEST(RenderCli, DemoRendersOnlyTheVisibleTissues) {
  const std::string dir = test::scratch_dir();
  const Outcome r = run_in(dir, std::string(VOXFUSE_CLI) + " -q demo --dims 40 36 48 -o " + dir);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_TRUE(has(r.output,
                  "(the classification ray-cast, composed: cortex, medulla, "
                  "collecting; 448x448"))
      << r.output;
  EXPECT_EQ(read_image(dir + "/demo_render.png").width, 448);
  EXPECT_TRUE(std::filesystem::exists(dir + "/demo.png"));
}
