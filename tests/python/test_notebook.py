"""docs/notebooks/paper.ipynb runs from the installed package and writes its figures."""

import otoc

from conftest import SOURCE_DIR, execute_notebook

NOTEBOOK = SOURCE_DIR / "docs" / "notebooks" / "paper.ipynb"
FIGURES = ["paper-fig2.png", "paper-fig3.png", "paper-regimes.png", "paper-fig4.png",
           "paper-fig5.png", "paper-fig2-global.png", "paper-lbfgsb.png", "paper-sweep.png"]


def test_the_paper_notebook_executes_and_writes_its_figures(tmp_path):
    outputs, _ = execute_notebook(NOTEBOOK, tmp_path, FIGURES)
    # Its tables show otoc's J (pandas prints 6 decimals): those of the installed package.
    tables = "".join(
        "".join(o.get("data", {}).get("text/plain", "")) for o in outputs
    )
    for name in ("fig2a", "fig2b"):
        assert f"{otoc.solve(name).J:.6f}" in tables, name
