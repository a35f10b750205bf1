"""docs/notebooks/paper.ipynb runs from the installed package and writes its figures."""

import json
import os
import subprocess
import sys

import otoc

from conftest import SOURCE_DIR

NOTEBOOK = SOURCE_DIR / "docs" / "notebooks" / "paper.ipynb"
FIGURES = ["paper-fig2.png", "paper-fig3.png", "paper-regimes.png", "paper-fig4.png",
           "paper-fig5.png", "paper-fig2-global.png", "paper-lbfgsb.png", "paper-sweep.png"]


def test_the_paper_notebook_executes_and_writes_its_figures(tmp_path):
    env = dict(os.environ, OTOC_FIGURES_DIR=str(tmp_path))
    # The venv's interpreter runs nbconvert, whose "python3" kernel is the venv's
    # (install_wheel.sh installs it there), so the notebook imports the installed otoc.
    proc = subprocess.run(
        [sys.executable, "-m", "nbconvert", "--to", "notebook", "--execute",
         "--ExecutePreprocessor.timeout=600", "--output-dir", str(tmp_path),
         "--output", "executed.ipynb", str(NOTEBOOK)],
        capture_output=True, text=True, env=env, timeout=900,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    executed = json.loads((tmp_path / "executed.ipynb").read_text())
    outputs = [o for c in executed["cells"] if c["cell_type"] == "code" for o in c["outputs"]]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    text = "".join("".join(o.get("text", "")) for o in outputs)
    for name in FIGURES:
        png = tmp_path / name
        assert png.is_file(), f"{name} not written"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
        assert f"wrote {png}" in text
    # Its tables show otoc's J (pandas prints 6 decimals): those of the installed package.
    tables = "".join(
        "".join(o.get("data", {}).get("text/plain", "")) for o in outputs
    )
    for name in ("fig2a", "fig2b"):
        assert f"{otoc.solve(name).J:.6f}" in tables, name
