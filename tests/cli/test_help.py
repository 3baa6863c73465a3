"""`semsight-bench <command> --help` answers without loading the numeric stack (start-up in seconds)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from semsight_bench.cli import COMMAND_MODULES

HEAVY = ("torch", "lightning", "numpy", "cv2", "numba", "scipy")
COMMANDS = [m.rsplit(".", 1)[1].removesuffix("_cmd") for m in COMMAND_MODULES]

PROBE = """
import sys
from semsight_bench.cli import main
try:
    main([sys.argv[1], "--help"])
except SystemExit as exc:
    assert exc.code in (0, None), exc.code
print(" ".join(m for m in {heavy!r} if m in sys.modules))
"""


@pytest.mark.parametrize("command", COMMANDS)
def test_help_loads_no_numeric_library(command):
    out = subprocess.run([sys.executable, "-c", PROBE.format(heavy=HEAVY), command], capture_output=True,
                         text=True, check=True).stdout
    assert out.splitlines()[-1].strip() == "", f"{command} --help imported: {out.splitlines()[-1]}"
