"""otoc.plot: each function draws on the Axes it is given and returns it, labelled, in
the dashboard's colours."""

import re

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import otoc  # noqa: E402
import otoc.plot  # noqa: E402
from conftest import SOURCE_DIR  # noqa: E402


@pytest.fixture(scope="module")
def fig4a():
    return otoc.solve("fig4a")


@pytest.fixture(scope="module")
def fig2a():
    return otoc.solve("fig2a", overrides={"solver": {"iterations": 5}})


def test_each_plot_draws_on_the_given_axes(fig4a, fig2a):
    sweep = otoc.sweep(
        {"base": {"preset": "fig4a", "overrides": {"solver": {"iterations": 2}}},
         "axes": [{"path": "/game/A0/0", "values": [4.5, 6, 7]},
                  {"path": "/objective/C2", "values": [0.1, 1]}]},
        progress=False,
    )
    calls = [
        (otoc.plot.states, (fig4a,), {}),
        (otoc.plot.control, (fig4a,), {"after": True}),
        (otoc.plot.history, (fig4a,), {}),
        (otoc.plot.history, (fig4a,), {"value": "theta"}),
        (otoc.plot.phase, (fig4a,), {}),
        (otoc.plot.phase, (otoc.simulate("fig3-otoc"),), {}),
        (otoc.plot.switching, (fig2a,), {}),
        (otoc.plot.regime_map, (fig4a,), {"resolution": 60}),
        (otoc.plot.sweep_map, (sweep,), {}),
        (otoc.plot.runs, ([fig4a, fig4a], ["a", "b"]), {}),
    ]
    fig, axes = plt.subplots(2, 5, figsize=(20, 7))
    for ax, (fn, args, kwargs) in zip(axes.ravel(), calls):
        got = fn(*args, ax=ax, **kwargs)
        assert got is ax, fn.__name__
        assert ax.get_xlabel() and ax.get_ylabel(), fn.__name__
        assert ax.has_data() or ax.images, fn.__name__
    assert otoc.plot.states(fig4a).figure is not fig  # without ax=: a new figure
    plt.close("all")


def test_states_and_control_are_the_result_s_arrays(fig4a):
    ax = otoc.plot.states(fig4a)
    lines = {l.get_label(): l for l in ax.get_lines()}
    x = lines["x cooperators"].get_ydata()
    assert np.array_equal(x[: len(fig4a.x)], fig4a.x)
    assert np.array_equal(x[len(fig4a.x):], fig4a.after.x[1:])
    assert lines["x cooperators"].get_color().lower() == otoc.plot.COLORS["x"].lower()
    ax = otoc.plot.control(fig4a)
    assert np.array_equal(ax.get_lines()[0].get_ydata()[:-1], fig4a.u)
    plt.close("all")


def test_the_regime_map_asks_the_core(fig4a):
    ax = otoc.plot.regime_map({"A0": [7, 4, 3, 3], "A1": [3, 1, 6, 2], "theta": 0.5}, resolution=40)
    shown = {t.get_text() for t in ax.texts}
    assert {"OTOC", "V2", "TOC1", "TOC3"} <= shown and "A0" in shown
    # A cell's colour is the colour of the core's label for the cell's centre.
    image = ax.images[0]
    rgba = image.cmap(image.norm(image.get_array()))
    L = ax.get_xlim()[1]
    centre = (np.arange(40) + 0.5) / 40 * 2 * L - L
    i, j = 5, 30  # row i counts from the top: a0 = centre[39 - i], b0 = centre[j]
    label = otoc.regime(A0=[centre[39 - i], centre[j], 0, 0], theta=0.5).label
    assert matplotlib.colors.to_hex(rgba[i, j]) == otoc.plot.REGIME_COLORS[label]
    plt.close("all")


def test_colours_are_the_dashboard_s():
    theme = (SOURCE_DIR / "static" / "js" / "theme.js").read_text()
    okabe = dict(re.findall(r"(\w+): '(#[0-9A-Fa-f]{6})'", theme.split("const LIGHT")[0]))
    light = theme.split("const LIGHT")[1].split("const DARK")[0]
    for key in ("x", "n", "o", "u", "phi"):
        name = re.search(rf"\n  {key}: OKABE\.(\w+)", light).group(1)
        assert otoc.plot.COLORS[key].lower() == okabe[name].lower(), key
    for key in ("after", "fixed", "ink", "muted"):
        assert otoc.plot.COLORS[key] == re.search(rf"\n  {key}: '([^']+)'", light).group(1), key
    regime = (SOURCE_DIR / "static" / "js" / "regime.js").read_text()
    assert otoc.plot.REGIME_COLORS == dict(re.findall(r"\n  (\w+): '(#[0-9a-f]{6})'", regime))
    charts = (SOURCE_DIR / "static" / "js" / "charts.js").read_text()
    names = re.search(r"const NAMES = \{([^}]*)\}", charts).group(1)
    assert otoc.plot.NAMES == dict(re.findall(r"(\w+): '([^']+)'", names))
    for label in otoc.plot.LABELS.values():  # the axis titles the dashboard's charts write
        assert f"'{label}'" in charts, label


def test_switching_needs_the_incentive_problem(fig4a):
    with pytest.raises(ValueError, match="incentive"):
        otoc.plot.switching(fig4a)
