#!/usr/bin/env bash
# `pip install .` of the checkout into a fresh venv of Debian's Python (with its system
# packages: NumPy, nibabel), then `import voxfuse; print(voxfuse.devices())` from that venv.
# Exits 77 (skipped) when PyPI cannot be reached (scikit-build-core comes from there) or the
# interpreter has no venv module. The CMake build folder WORK/build is kept between runs, so
# a second run only rebuilds what changed. usage: pip_install.sh SOURCE_DIR WORK_DIR
set -euo pipefail
src=$1 work=$2
python=${VOXFUSE_PIP_PYTHON:-/usr/bin/python3}
mkdir -p "$work"
rm -rf "$work/venv"
if ! "$python" -m venv --system-site-packages "$work/venv" >"$work/venv.log" 2>&1; then
  echo "SKIP: $python cannot make a venv (python3-venv): $(tail -1 "$work/venv.log")"
  exit 77
fi
pip=("$work/venv/bin/python" -m pip --disable-pip-version-check)
if ! "${pip[@]}" download --no-deps -q -d "$work/probe" scikit-build-core >"$work/probe.log" 2>&1; then
  echo "SKIP: PyPI is not reachable (pip download scikit-build-core failed: $(tail -1 "$work/probe.log"))"
  exit 77
fi
args=(--config-settings="build-dir=$work/build")
if command -v ccache >/dev/null; then args+=(--config-settings=cmake.define.CMAKE_CXX_COMPILER_LAUNCHER=ccache); fi
export CMAKE_BUILD_PARALLEL_LEVEL=${CMAKE_BUILD_PARALLEL_LEVEL:-2}
"${pip[@]}" install "${args[@]}" "$src"
cd "$work"
env -u PYTHONPATH "$work/venv/bin/python" - "$work/venv" <<'PY'
import sys
import voxfuse
assert voxfuse.__file__.startswith(sys.argv[1]), f"imported {voxfuse.__file__}, not the venv's"
print(voxfuse.devices())
PY
