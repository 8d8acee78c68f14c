"""Runs the pytest suite of the gsc module for meson: exit 77 (a skip)
when pytest or numpy is not installed, else pytest's status."""
import importlib.util
import sys

for mod, pkg in (("pytest", "python3-pytest"), ("numpy", "python3-numpy")):
    if importlib.util.find_spec(mod) is None:
        print(f"python: {mod} is not installed (Debian: {pkg}): skipped")
        sys.exit(77)

import pytest  # noqa: E402

sys.exit(pytest.main(["-q", "-p", "no:cacheprovider", *sys.argv[1:]]))
