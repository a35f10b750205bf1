"""docs/notebooks/service.ipynb drives an otoc-server it starts (OTOC_SERVER) with
the installed package's client, and writes its figures."""

import json
import os
import re
import subprocess
import sys

import otoc

from conftest import SOURCE_DIR

NOTEBOOK = SOURCE_DIR / "docs" / "notebooks" / "service.ipynb"
FIGURES = ["service-job.png", "service-sweep.png"]


def test_the_service_notebook_executes_and_writes_its_figures(tmp_path):
    assert os.environ.get("OTOC_SERVER"), "OTOC_SERVER must name otoc-server (CTest sets it)"
    env = dict(os.environ, OTOC_FIGURES_DIR=str(tmp_path))
    env.pop("OTOC_URL", None)  # the notebook starts a server of its own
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
    # The job's J as the service reported it, beside the local solve's: the same digits.
    J = otoc.solve("fig4a", overrides={"solver": {"iterations": 40}}).J
    assert f"J = {J!r} (service), {J!r} (local)" in text
    # The service's refusal of a bad spec names the field a local solve names.
    try:
        otoc.validate({"preset": "fig4a", "overrides": {"game": {"theta": "0.7"}}})
    except otoc.InvalidSpec as e:
        local = f"{e.pointer}: {e.message}"
    assert re.search(rf"\n4\d\d urn:otoc:problem:[a-z-]+: {re.escape(local)}\n", "\n" + text), text
    assert f"locally: {local}\n" in text
    assert "otoc-server exited with 0" in text
