"""Runs the pytest suite of the gsc module for meson: exit 77 (a skip)
when pytest is not installed, else pytest's status."""
import sys

try:
    import pytest
except ImportError:
    print("python: pytest is not installed (Debian: python3-pytest): skipped")
    sys.exit(77)

sys.exit(pytest.main(["-q", "-p", "no:cacheprovider", *sys.argv[1:]]))
