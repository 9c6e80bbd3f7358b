// The command line around rendering: what `voxfuse demo` ray-casts, how `render --decision
// ranges:TABLE` tells inline JSON from a file, and the options `render` refuses together.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include "render_test_util.hpp"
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

// Three blob channels c0..c2.nii.gz in dir; returns a render command line over them.
std::string channels(const std::string& dir) {
  const test::Blobs b = test::blob_scene(3);
  const int64_t G = b.grid.voxels();
  std::string cmd = std::string(VOXFUSE_CLI) + " -q render";
  for (int k = 0; k < 3; ++k) {
    const std::string f = dir + "/c" + std::to_string(k) + ".nii.gz";
    write_nifti(f, Volume::from_float(b.grid, std::vector<float>(b.planar.begin() + k * G,
                                                                 b.planar.begin() + (k + 1) * G)));
    cmd += " " + f;
  }
  return cmd + " --size 24 20 -o " + dir + "/r.png";
}

const char* kTable = R"({"ranges": [{"when": {"a1": [0.2, null]}, "select": 1}], "default": 2})";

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

// ranges:TABLE is inline JSON when it starts (after blanks) with { or [; an error in it names
// the flag.
TEST(RenderCli, RangesTableInline) {
  const std::string dir = test::scratch_dir(), cmd = channels(dir) + " --mode MF-OPP";
  Outcome r = run_in(dir, cmd + " --decision 'ranges: " + kTable + "'");
  EXPECT_EQ(r.status, 0) << r.output;
  EXPECT_TRUE(std::filesystem::exists(dir + "/r.png"));
  r = run_in(dir, cmd + " --decision 'ranges:{\"ranges\": ['");
  EXPECT_NE(r.status, 0);
  EXPECT_TRUE(has(r.output, "voxfuse: error: render: --decision ranges: invalid JSON")) << r.output;
  r = run_in(dir, cmd + " --decision 'ranges:[1, 2]'");  // JSON, not a file named "[1, 2]"
  EXPECT_NE(r.status, 0);
  EXPECT_TRUE(has(r.output, "render: --decision ranges: expected an object")) << r.output;
}

// Any other text is a file name, whatever it holds; an error in the file names the file.
TEST(RenderCli, RangesTableFromAFile) {
  const std::string dir = test::scratch_dir(), cmd = channels(dir) + " --mode MF-OPP";
  std::ofstream(dir + "/t.json") << kTable;
  Outcome r = run_in(dir, cmd + " --decision ranges:" + dir + "/t.json");
  EXPECT_EQ(r.status, 0) << r.output;
  std::ofstream(dir + "/bad.json") << R"({"ranges": [)";
  r = run_in(dir, cmd + " --decision ranges:" + dir + "/bad.json");
  EXPECT_NE(r.status, 0);
  EXPECT_TRUE(has(r.output, "voxfuse: error: render: " + dir + "/bad.json: invalid JSON"))
      << r.output;
}

TEST(RenderCli, RangesTableFileWhoseNameHoldsABrace) {
  const std::string dir = test::scratch_dir(), cmd = channels(dir) + " --mode MF-OPP";
  std::ofstream(dir + "/t{1}.json") << kTable;
  Outcome r = run_in(dir, cmd + " --decision 'ranges:" + dir + "/t{1}.json'");
  EXPECT_EQ(r.status, 0) << r.output;
  // A name that starts with { is given as ./{...}.
  std::ofstream(dir + "/{t}.json") << kTable;
  r = run_in(dir, "cd " + dir + " && " + cmd + " --decision 'ranges:./{t}.json'");
  EXPECT_EQ(r.status, 0) << r.output;
}

TEST(RenderCli, RangesTableMissingFile) {
  const std::string dir = test::scratch_dir(), cmd = channels(dir) + " --mode MF-OPP";
  Outcome r = run_in(dir, cmd + " --decision ranges:" + dir + "/none.json");
  EXPECT_NE(r.status, 0);
  EXPECT_EQ(r.output, "voxfuse: error: render: --decision ranges: cannot open \"" + dir +
                          "/none.json\": No such file or directory\n");
  r = run_in(dir, cmd + " --decision ranges:" + dir);
  EXPECT_NE(r.status, 0);
  EXPECT_EQ(r.output, "voxfuse: error: render: --decision ranges: \"" + dir +
                          "\" is a folder, not a table file\n");
}

// P&GF decides by the channels' |g|; --gradient-norm would give them all the same one.
TEST(RenderCli, PgfRefusesGradientNorm) {
  const std::string dir = test::scratch_dir(), cmd = channels(dir);
  for (const char* mode : {"P&GF-OPP", "P&GF-MPP"}) {
    const Outcome r = run_in(dir, cmd + " --mode '" + mode + "' --gradient-norm");
    EXPECT_NE(r.status, 0);
    EXPECT_EQ(r.output, std::string("voxfuse: error: render: --mode ") + mode +
                            " decides by per-channel gradient magnitudes; --gradient-norm gives "
                            "every channel the same one\n");
  }
  EXPECT_EQ(run_in(dir, cmd + " --mode 'P&GF-OPP'").status, 0);
  EXPECT_EQ(run_in(dir, cmd + " --mode PF-OPP --gradient-norm").status, 0);
}
