#!/usr/bin/env bash
# Makes build/peers-venv, a virtual environment over Debian's /usr/bin/python3 (its numpy,
# scipy and nibabel) with antspyx from PyPI, for bench/peers/devset_peers.py --peer atropos. Needs PyPI; when it
# cannot be reached the peer is skipped with this script's message. Idempotent.
set -euo pipefail
cd "$(dirname "$0")/../.."
venv=${VOXFUSE_PEERS_VENV:-build/peers-venv}
if [[ -x "$venv/bin/python" ]] && "$venv/bin/python" -c "import ants" 2>/dev/null; then
  echo "setup_atropos: $venv has antspyx $("$venv/bin/python" -c 'import ants; print(ants.__version__)')"
  exit 0
fi
/usr/bin/python3 -m venv --system-site-packages "$venv"
if ! "$venv/bin/pip" install -q antspyx==0.6.3; then
  echo "setup_atropos: cannot install antspyx from PyPI (offline?); the Atropos peer is skipped" >&2
  exit 1
fi
echo "setup_atropos: $venv has antspyx 0.6.3"
