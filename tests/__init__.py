"""The test suite: one folder per package or module under test; shared helpers in tests/helpers.py,
shared fixtures in conftest.py files."""
