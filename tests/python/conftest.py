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


class Server:
    """An otoc-server of this build (OTOC_SERVER) on a free loopback port, with a
    temporary SQLite store: started by start(), stopped (SIGTERM) by stop()."""

    def __init__(self, data_dir: Path, *flags: str) -> None:
        path = os.environ.get("OTOC_SERVER")
        if not path:
            pytest.fail("OTOC_SERVER must name the otoc-server executable (CTest sets it)")
        self.log = open(data_dir / "server.log", "w+")
        self.proc = subprocess.Popen(
            [path, "--host", "127.0.0.1", "--port", "0", "--data-dir", str(data_dir),
             "--static-dir", str(SOURCE_DIR / "static"), "--shutdown-grace", "1", *flags],
            stdout=subprocess.PIPE, stderr=self.log, text=True,
        )
        # Its one line on stdout names the port; a loaded machine may take a while.
        line = read_line_within(self.proc.stdout, 120)
        if not line.startswith("otoc-server listening on http://"):
            self.stop()
            self.log.seek(0)
            pytest.fail(f"otoc-server did not say where it listens (got {line!r}); "
                        f"its log:\n{self.log.read()[-3000:]}")
        self.url = line.split(" on ", 1)[1].strip()
        self.port = int(self.url.rsplit(":", 1)[1])

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.log.close()


def read_line_within(stream, seconds: float) -> str:
    """One line of a child's output, or "" if none came within `seconds`."""
    import select

    ready, _, _ = select.select([stream], [], [], seconds)
    return stream.readline() if ready else ""


def execute_notebook(notebook: Path, out_dir: Path, figures, env=None):
    """Runs `notebook` with nbconvert, its figures written into `out_dir`; checks that
    it raised nowhere and wrote each of `figures` as a PNG it announced. Returns its
    code cells' outputs and their printed text."""
    env = dict(os.environ if env is None else env, OTOC_FIGURES_DIR=str(out_dir))
    # The venv's interpreter runs nbconvert, whose "python3" kernel is the venv's
    # (install_wheel.sh installs it there), so the notebook imports the installed otoc.
    proc = subprocess.run(
        [sys.executable, "-m", "nbconvert", "--to", "notebook", "--execute",
         "--ExecutePreprocessor.timeout=600", "--output-dir", str(out_dir),
         "--output", "executed.ipynb", str(notebook)],
        capture_output=True, text=True, env=env, timeout=900,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    executed = json.loads((out_dir / "executed.ipynb").read_text())
    outputs = [o for c in executed["cells"] if c["cell_type"] == "code" for o in c["outputs"]]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    text = "".join("".join(o.get("text", "")) for o in outputs)
    for name in figures:
        png = out_dir / name
        assert png.is_file(), f"{name} not written"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
        assert f"wrote {png}" in text
    return outputs, text
