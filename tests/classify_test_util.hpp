// Helpers shared by the classification tests.
#pragma once

#include <string>
#include <vector>

#include "voxfuse/io.hpp"
#include "voxfuse/study.hpp"

namespace voxfuse::test {

/// SRI24 T1+PD+T2 from data_root/sri24 with its mask (tissues > 0); *truth: the tissues map.
inline Study sri24_with_mask(const std::string& data_root, Volume* truth) {
  const std::string base = data_root + "/sri24/";
  Study st = load_study({base + "spgr.nii.gz", base + "erly.nii.gz", base + "late.nii.gz"});
  *truth = read_nifti(base + "tissues.nii.gz");
  std::vector<float> mask(st.grid.voxels());
  for (int64_t i = 0; i < st.grid.voxels(); ++i) mask[i] = truth->value(i) > 0;
  st.mask = Volume::from_float_as(st.grid, mask, DataType::U8);
  return st;
}

}  // namespace voxfuse::test
