#!/usr/bin/python3
"""Runs pytest on the files given (CTest's entry to tests/python); exits 77 (skipped) with a
message when pytest or NumPy is not installed for this interpreter."""
import sys

try:
    import numpy  # noqa: F401
    import pytest
except ImportError as e:
    print(f"SKIP: {e.name} is not installed for {sys.executable} "
          "(scripts/install-deps.sh installs python3-pytest and python3-numpy)")
    sys.exit(77)

sys.exit(pytest.main(["-q", "-p", "no:cacheprovider", "-rs", *sys.argv[1:]]))
