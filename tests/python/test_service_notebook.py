"""docs/notebooks/service.ipynb drives an otoc-server it starts (OTOC_SERVER) with
the installed package's client, and writes its figures."""

import os
import re

import pytest

import otoc

from conftest import SOURCE_DIR, execute_notebook

NOTEBOOK = SOURCE_DIR / "docs" / "notebooks" / "service.ipynb"
FIGURES = ["service-job.png", "service-sweep.png"]


def test_the_service_notebook_executes_and_writes_its_figures(tmp_path):
    assert os.environ.get("OTOC_SERVER"), "OTOC_SERVER must name otoc-server (CTest sets it)"
    env = dict(os.environ)
    env.pop("OTOC_URL", None)  # the notebook starts a server of its own
    _, text = execute_notebook(NOTEBOOK, tmp_path, FIGURES, env)
    # The job's J as the service reported it, beside the local solve's: the same digits.
    J = otoc.solve("fig4a", overrides={"solver": {"iterations": 40}}).J
    assert f"J = {J!r} (service), {J!r} (local)" in text
    # The service's refusal of a bad spec names the field a local solve names.
    with pytest.raises(otoc.InvalidSpec) as e:
        otoc.validate({"preset": "fig4a", "overrides": {"game": {"theta": "0.7"}}})
    local = f"{e.value.pointer}: {e.value.message}"
    assert re.search(rf"\n4\d\d urn:otoc:problem:[a-z-]+: {re.escape(local)}\n", "\n" + text), text
    assert f"locally: {local}\n" in text
    assert "otoc-server exited with 0" in text
