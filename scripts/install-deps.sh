#!/usr/bin/env bash
# Installs the Debian packages voxfuse needs to build, test and benchmark, skipping
# what is already present. Idempotent: a second run installs nothing.
set -euo pipefail

packages=(
  cmake g++ make pkg-config
  ocl-icd-opencl-dev opencl-clhpp-headers pocl-opencl-icd clinfo
  libopenimageio-dev openimageio-tools libcli11-dev libnifti2-dev nlohmann-json3-dev
  libgtest-dev zlib1g-dev libdeflate-dev fonts-dejavu-core libmeshoptimizer-dev libcpp-httplib-dev
  libgdcm-dev python3-nibabel python3-numpy python3-pydicom dcm2niix libgdcm-tools
  pybind11-dev python3-pybind11 python3-dev python3-venv python3-pytest python3-matplotlib
)
# DICOM input goes through GDCM (libgdcm-dev). The tests read files written by nibabel (an
# independent NIfTI reader), check DICOM geometry against pydicom (under /usr/bin/python3)
# and dcm2niix, and decode compressed copies written by gdcmconv (libgdcm-tools).
# The Python package (python/, pyproject.toml) builds with pybind11 for Debian's python3
# (python3-dev); its tests run under pytest, `pip install .` into a venv (python3-venv), and
# its example saves pictures with matplotlib.
# Optional: Python peers and the benchmark suite's charts (bench/run_suite.sh: scikit-learn,
# VTK under xvfb-run, matplotlib).
if [[ "${VOXFUSE_WITH_PYTHON:-0}" == 1 ]]; then
  packages+=(python3-matplotlib python3-scipy python3-sklearn python3-vtk9 xvfb)
fi
# Optional: the viewer's browser test (tests/browser/test_viewer.py, run by CI): a headless
# Chromium driven through Selenium.
if [[ "${VOXFUSE_WITH_BROWSER:-0}" == 1 ]]; then
  packages+=(chromium chromium-driver python3-selenium)
fi
# Optional: the libFuzzer targets (scripts/fuzz.sh, run by CI): clang 14 with its sanitizer
# and libFuzzer runtimes, and python3 for the seed script.
if [[ "${VOXFUSE_WITH_FUZZ:-0}" == 1 ]]; then
  packages+=(clang-14 libclang-rt-14-dev python3)
fi

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

if ((${#missing[@]} == 0)); then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi

sudo=""
if [[ $(id -u) != 0 ]]; then sudo="sudo"; fi
echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -q
$sudo apt-get install -y -q "${missing[@]}"
