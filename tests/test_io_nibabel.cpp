// The NIfTI / ANALYZE reader against an independent one: tests/nibabel_fixtures.py writes
// files with nibabel (Debian's python3-nibabel) in every supported data type, both byte
// orders, NIfTI-1 and -2, single files and .hdr/.img pairs, every sform/qform code
// combination and SPM's ANALYZE origin, and records what nibabel reads back; voxfuse must
// read the same values, affine and xform codes, or refuse the files nibabel's values would
// not survive (beyond float32 or int32, a singular sform) with the message recorded.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>

#include "test_util.hpp"
#include "voxfuse/io.hpp"

using namespace voxfuse;

namespace {

// Runs the fixture script into a scratch folder; "" when Python or nibabel is missing.
std::string make_fixtures(const std::string& dir) {
  const std::string script = std::string(VOXFUSE_SOURCE_DIR) + "/tests/nibabel_fixtures.py";
  if (std::system("/usr/bin/python3 -c 'import nibabel, numpy' > /dev/null 2>&1") != 0) return "";
  const std::string cmd = "/usr/bin/python3 " + script + " " + dir + " > " + dir + "/log 2>&1";
  if (std::system(cmd.c_str()) != 0) {
    std::ifstream log(dir + "/log");
    ADD_FAILURE() << "nibabel_fixtures.py failed:\n" << log.rdbuf();
  }
  return dir + "/manifest.json";
}

}  // namespace

TEST(Nibabel, EveryLayoutReadsAsNibabelReadsIt) {
  const std::string dir = test::scratch_dir();
  const std::string manifest = make_fixtures(dir);
  if (manifest.empty())
    GTEST_SKIP() << "/usr/bin/python3 with nibabel and numpy not found (Debian: python3-nibabel)";
  std::ifstream in(manifest);
  const nlohmann::json m = nlohmann::json::parse(in);
  ASSERT_GE(m["files"].size(), 60u);
  for (const auto& e : m["files"]) {
    const std::string file = e["file"], path = dir + "/" + file;
    SCOPED_TRACE(file + " (nibabel " + m["nibabel"].get<std::string>() + ")");
    if (e.contains("error")) {
      const std::string msg = test::error_of([&] { read_volume(path); });
      EXPECT_NE(msg.find(e["error"].get<std::string>()), std::string::npos) << msg;
      EXPECT_EQ(msg.rfind(path, 0), 0u) << "the message names the file: " << msg;
      continue;
    }
    Volume v;
    ASSERT_NO_THROW(v = read_volume(path));
    for (int a = 0; a < 3; ++a) EXPECT_EQ(v.grid.dims[a], e["dims"][a].get<int64_t>());
    // Values: nibabel's float64 get_fdata() against voxfuse's float, rounded once.
    const auto& want = e["values"];
    ASSERT_EQ(int64_t(want.size()), v.voxels());
    int64_t nonfinite = 0;
    for (int64_t i = 0; i < v.voxels(); ++i) {
      const float got = v.value(i);
      if (want[i].is_null()) {
        EXPECT_FALSE(std::isfinite(got)) << "voxel " << i << " is " << got;
        ++nonfinite;
        continue;
      }
      const double w = want[i].get<double>();
      EXPECT_TRUE((test::Tolerance{1e-30, 1e-6}.ok(got, w)))
          << "voxel " << i << ": " << got << " vs nibabel " << w;
    }
    EXPECT_EQ(v.non_finite(), nonfinite);
    // The affine, in mm: the stored floats make both readers agree to rounding.
    for (int k = 0; k < 16; ++k)
      EXPECT_NEAR(v.grid.affine[k], e["affine"][k].get<double>(), 1e-4) << "affine entry " << k;
    if (e.contains("sform_code")) {
      EXPECT_EQ(v.grid.sform_code, e["sform_code"].get<int>());
      EXPECT_EQ(v.grid.qform_code, e["qform_code"].get<int>());
    }
  }
}

// What voxfuse writes, read by nibabel: the sform exactly, the xform codes kept, and the
// qform the nearest rigid transform, agreeing with a sheared sform at the grid's centre.
TEST(Nibabel, WrittenFilesReadBackInNibabel) {
  if (std::system("/usr/bin/python3 -c 'import nibabel, numpy' > /dev/null 2>&1") != 0)
    GTEST_SKIP() << "/usr/bin/python3 with nibabel and numpy not found (Debian: python3-nibabel)";
  const std::string dir = test::scratch_dir();
  Grid g;
  g.dims = {20, 16, 12};
  g.spacing = {1.5, 2, 2.5};
  // A rotation with shear: no qform can hold it.
  g.affine = {1.3, -0.75 + 0.3, 0.1, -90, 0.75, 1.3, -0.2, 126.5, 0, 0.4, 2.46, -72.25, 0, 0, 0, 1};
  g.sform_code = 4;
  g.qform_code = 2;
  std::vector<float> values(size_t(g.voxels()));
  for (size_t i = 0; i < values.size(); ++i) values[i] = float(i % 97) - 40.5f;
  write_nifti(dir + "/sheared.nii.gz", Volume::from_float(g, values));
  const std::string check = R"(
import sys, nibabel as nib, numpy as np
img = nib.load(sys.argv[1]); h = img.header
want = np.array([float(x) for x in sys.argv[2].split(',')]).reshape(4, 4)
assert int(h['sform_code']) == 4 and int(h['qform_code']) == 2, (h['sform_code'], h['qform_code'])
assert np.allclose(h.get_sform(), want, atol=1e-4), h.get_sform()
q = h.get_qform()
centre = np.array([9.5, 7.5, 5.5, 1.0])
assert np.allclose(q @ centre, want @ centre, atol=1e-3), (q @ centre, want @ centre)
assert np.allclose(q[:3, :3].T @ q[:3, :3], np.diag(np.array([1.5, 2, 2.5]) ** 2), atol=1e-4)
data = np.asarray(img.dataobj)
assert data.shape == (20, 16, 12) and abs(float(data[3, 2, 1]) - (((3 + 20 * (2 + 16)) % 97) - 40.5)) < 1e-6
)";
  std::ofstream(dir + "/check.py") << check;
  std::string affine;
  for (int k = 0; k < 16; ++k) affine += (k ? "," : "") + std::to_string(g.affine[k]);
  const std::string cmd = "/usr/bin/python3 " + dir + "/check.py " + dir + "/sheared.nii.gz " +
                          affine + " > " + dir + "/log 2>&1";
  if (std::system(cmd.c_str()) != 0) {
    std::ifstream log(dir + "/log");
    FAIL() << log.rdbuf();
  }
}
