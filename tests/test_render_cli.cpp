// The command line around rendering: what `voxfuse demo` ray-casts, how `render --decision
// ranges:TABLE` tells inline JSON from a file, per-volume --surface coefficients, and the
// options `render` refuses together.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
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
  // A path inside the file follows its name after a colon.
  std::ofstream(dir + "/q.json")
      << R"({"ranges": [{"when": {"q1": 1}, "select": 1}], "default": 1})";
  r = run_in(dir, cmd + " --decision ranges:" + dir + "/q.json");
  EXPECT_NE(r.status, 0);
  EXPECT_TRUE(has(r.output, "voxfuse: error: render: " + dir + "/q.json: ranges[0].when.q1: "))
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

// Without --mode, channel volumes render with PF-OPP (probabilities with composed), so
// `voxfuse render t1.nii.gz -o out.png` works as it reads.
TEST(RenderCli, ModeDefaultsByTheInputs) {
  const std::string dir = test::scratch_dir(), cmd = channels(dir);
  const Outcome one = run_in(dir, std::string(VOXFUSE_CLI) + " -q render " + dir +
                                      "/c0.nii.gz --size 24 20 -o " + dir + "/one.png");
  EXPECT_EQ(one.status, 0) << one.output;
  EXPECT_NE(one.output.find("PF-OPP"), std::string::npos) << one.output;
  EXPECT_TRUE(std::filesystem::exists(dir + "/one.png"));
  const Outcome three = run_in(dir, cmd);
  EXPECT_EQ(three.status, 0) << three.output;
  EXPECT_NE(three.output.find("PF-OPP"), std::string::npos) << three.output;
}

// P&GF's max and proportional decisions compare the channels' |g|; --gradient-norm would give
// them all the same one. A fixed choice or an expression may read the norm's |g|.
TEST(RenderCli, PgfRefusesGradientNormWhereItsDecisionComparesGradients) {
  const std::string dir = test::scratch_dir(), cmd = channels(dir);
  for (const char* mode : {"P&GF-OPP", "P&GF-MPP"})
    for (const char* decision : {"max", "proportional"}) {
      const Outcome r =
          run_in(dir, cmd + " --mode '" + mode + "' --decision " + decision + " --gradient-norm");
      EXPECT_NE(r.status, 0);
      EXPECT_EQ(r.output, std::string("voxfuse: error: render: --mode ") + mode +
                              " with --decision " + decision +
                              " compares per-channel gradient magnitudes; --gradient-norm gives "
                              "every channel the same one\n");
    }
  EXPECT_EQ(run_in(dir, cmd + " --mode 'P&GF-OPP'").status, 0);
  EXPECT_EQ(run_in(dir, cmd + " --mode PF-OPP --gradient-norm").status, 0);
  EXPECT_EQ(run_in(dir, cmd + " --mode 'P&GF-OPP' --decision 'expr:g1 > 40 ? 2 : 1' "
                              "--gradient-norm")
                .status,
            0);
  EXPECT_EQ(run_in(dir, cmd + " --mode 'P&GF-MPP' --decision fixed --gradient-norm").status, 0);
}

// --surface NAME=ka,kd,ks,shininess gives one channel (named by its file) its own highlight:
// the cluster's own values change nothing, others change the picture, and a name that is no
// channel, or text that is no coefficient list, is a one-line error.
TEST(RenderCli, SurfaceGivesOneChannelItsOwnCoefficients) {
  const std::string dir = test::scratch_dir(), cmd = channels(dir) + " --mode SF-MPP";
  ASSERT_EQ(run_in(dir, cmd).status, 0);
  const Image plain = read_image(dir + "/r.png");
  auto largest_change = [&](const Image& a) {
    double most = 0;
    for (size_t i = 0; i < a.rgba.size(); ++i)
      most = std::max(most, double(std::fabs(a.rgba[i] - plain.rgba[i])));
    return most;
  };
  Outcome r = run_in(dir, cmd + " --surface c1=0.25,0.75,0.25,24");  // the cluster's own
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(largest_change(read_image(dir + "/r.png")), 0);
  r = run_in(dir, cmd + " --surface c1=0.6,0.2,1,4 --surface c2=0,1,0,8");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_GT(largest_change(read_image(dir + "/r.png")), 0.05);
  r = run_in(dir, cmd + " --surface c7=0.6,0.2,1,4");
  EXPECT_NE(r.status, 0);
  EXPECT_TRUE(has(r.output, "--surface c7: no volume of that name (c0, c1, c2)")) << r.output;
  r = run_in(dir, cmd + " --surface c1=shiny");
  EXPECT_NE(r.status, 0);
  EXPECT_TRUE(has(r.output, "--surface \"c1=shiny\": expected NAME=ka,kd,ks,shininess"))
      << r.output;
  r = run_in(dir, cmd + " --surface c1=0.2,0.5,-1,8");
  EXPECT_NE(r.status, 0);
  EXPECT_TRUE(has(r.output, "--surface c1 ks: -1 is outside [0, 1000]")) << r.output;
}
