"""Fixtures of the floorplan tests."""

from pathlib import Path

import pytest

from tests.helpers import real_r2v_dir


@pytest.fixture
def r2v_real_dir() -> Path:
    """Folder of the 1,279 real R2V plan files; the test is skipped when they are absent."""
    folder = real_r2v_dir()
    if folder is None:
        pytest.skip("R2V annotations not available (set SEMSIGHT_R2V_DIR)")
    return folder
