"""Shared helpers of the Python package's tests.

CTest runs them (tests/python/CMakeLists.txt) with the interpreter of a fresh
venv into which install_wheel.sh installed the built wheel, so `import otoc`
is the installed package, never the source tree. OTOC_CLI names the `otoc`
executable of the same build, the reference every front end must agree with.
"""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

SOURCE_DIR = Path(os.environ.get("OTOC_SOURCE_DIR", Path(__file__).resolve().parents[2]))
# The seven solve presets: the paper's six and fig2-global (multi-start).
SOLVE_PRESETS = ["fig2a", "fig2b", "fig4a", "fig4b", "fig5a", "fig5b", "fig2-global"]


def cli_path() -> str:
    path = os.environ.get("OTOC_CLI")
    if not path:
        pytest.fail("OTOC_CLI must name the otoc executable (CTest sets it)")
    return path


def run_cli(*args: str, input: str = None, check: bool = True) -> subprocess.CompletedProcess:
    """`otoc ARGS` with `input` on standard input."""
    proc = subprocess.run(
        [cli_path(), *args], input=input, capture_output=True, text=True, timeout=600
    )
    if check and proc.returncode != 0:
        raise AssertionError(f"otoc {' '.join(args)} exited {proc.returncode}: {proc.stderr}")
    return proc


def cli_solve(spec) -> str:
    """What `otoc solve -` prints for `spec`, without the final newline."""
    out = run_cli("solve", "-", input=json.dumps(spec)).stdout
    assert out.endswith("\n")
    return out[:-1]


def without_solve_ms(text: str) -> str:
    """The one field that differs between two runs of the same solve: its wall time."""
    return re.sub(r'"solve_ms": ?[-+0-9.eE]+', '"solve_ms":0', text)


def bits(a) -> np.ndarray:
    """The IEEE bits of a float64 array, so that -0.0 and 0.0 (and NaNs) compare as bits."""
    return np.ascontiguousarray(np.asarray(a, dtype=np.float64)).view(np.uint64)


def same_bits(a, b) -> bool:
    return a is not None and b is not None and np.array_equal(bits(a), bits(b))


@pytest.fixture
def python_exe() -> str:
    return sys.executable
