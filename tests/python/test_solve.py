"""otoc.solve, simulate, regime, presets against the CLI: the same bits, the same JSON."""

import ast
import json
import math
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import otoc
from otoc import _otoc
from conftest import (
    SOLVE_PRESETS,
    SOURCE_DIR,
    bits,
    cli_solve,
    run_cli,
    same_bits,
    without_solve_ms,
)


def test_the_installed_package_is_tested():
    here = Path(otoc.__file__).resolve()
    assert Path(sys.prefix).resolve() in here.parents, f"otoc from {here}, not the venv"
    assert SOURCE_DIR.resolve() / "python" not in here.parents


# Every array of the CLI's JSON and where Result keeps it.
ARRAYS = {
    "t": ("trajectory", "t"),
    "x": ("trajectory", "x"),
    "n": ("trajectory", "n"),
    "o": ("trajectory", "o"),
    "u": ("trajectory", "u"),
    "lambda_x": ("trajectory", "lambda", "x"),
    "lambda_n": ("trajectory", "lambda", "n"),
    "lambda_o": ("trajectory", "lambda", "o"),
    "switching_function": ("trajectory", "switching_function"),
    "switching_times": ("switching_times",),
}


def dig(doc, path):
    for key in path:
        if key not in doc:
            return None
        doc = doc[key]
    return doc


@pytest.fixture(scope="module", params=SOLVE_PRESETS)
def solved(request):
    name = request.param
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", otoc.SolveWarning)
        result = otoc.solve(name)
    return name, result, cli_solve(otoc.preset(name))


def test_J_is_the_CLI_s_bit_for_bit(solved):
    name, r, text = solved
    cli = json.loads(text)
    assert r.J.hex() == cli["J"].hex(), name
    assert r.theta.hex() == cli["theta"].hex()
    assert r.gradient_norm.hex() == cli["gradient_norm"].hex()


def test_arrays_are_the_CLI_s_trajectory(solved):
    name, r, text = solved
    cli = json.loads(text)
    for attr, path in ARRAYS.items():
        expected = dig(cli, path)
        got = getattr(r, attr)
        if expected is None:
            assert got is None, f"{name}: {attr} is not in the CLI's JSON"
        else:
            assert same_bits(got, expected), f"{name}: {attr}"
    for key in ("t", "x", "n", "o"):
        expected = cli["after"].get(key)
        got = getattr(r.after, key)
        assert (got is None) if expected is None else same_bits(got, expected), f"{name}: after.{key}"
    assert len(r.t) == len(r.u) + 1


def test_to_json_is_what_the_CLI_prints(solved):
    name, r, text = solved
    assert without_solve_ms(r.to_json()) == without_solve_ms(text)
    pretty = run_cli("solve", "--pretty", "-", input=json.dumps(otoc.preset(name))).stdout
    assert without_solve_ms(r.to_json(indent=2)) == without_solve_ms(pretty[:-1])


def test_the_scalars_are_the_CLI_s(solved):
    name, r, text = solved
    cli = json.loads(text)
    assert r.status == cli["status"] and isinstance(r.status, otoc.Status)
    assert r.convergence == cli["convergence"] and isinstance(r.convergence, otoc.Convergence)
    assert r.convergence_reason == cli["convergence_reason"]
    assert r.iterations_done == cli["iterations_done"]
    assert r.coordinates == cli["coordinates"]
    assert list(r.warnings) == cli["warnings"]
    assert r.spec == cli["spec"]
    assert (r.stats.forward_passes, r.stats.backward_passes, r.stats.gradient_passes) == (
        cli["stats"]["forward_passes"],
        cli["stats"]["backward_passes"],
        cli["stats"]["gradient_passes"],
    )
    h = r.history
    assert list(h["k"]) == [e["k"] for e in cli["history"]]
    assert same_bits(h["J"], [e["J"] for e in cli["history"]])
    assert same_bits(h["theta"], [e["theta"] for e in cli["history"]])
    steps = [math.nan if e["step"] is None else e["step"] for e in cli["history"]]
    assert same_bits(h["step"], steps)
    backtracks = [None if pd.isna(v) else int(v) for v in h["backtracks"]]
    assert backtracks == [e["backtracks"] for e in cli["history"]]
    assert [s.J for s in r.starts] == [s["J"] for s in cli.get("starts", [])]
    assert [s.guess for s in r.starts] == [s["guess"] for s in cli.get("starts", [])]


def test_a_result_read_from_json_is_the_same_result(solved):
    """The type a service's result will be wrapped in: Result.from_json of the CLI's text."""
    name, r, text = solved
    back = otoc.Result.from_json(text)
    for attr in ARRAYS:
        a, b = getattr(r, attr), getattr(back, attr)
        assert (a is None and b is None) or same_bits(a, b), attr
    for attr in ("J", "theta", "gradient_norm", "status", "convergence", "convergence_reason",
                 "iterations_done", "coordinates", "warnings", "breakdown", "starts", "spec"):
        assert getattr(back, attr) == getattr(r, attr), attr
    assert back.stats.forward_passes == r.stats.forward_passes
    assert back.history.equals(r.history)
    assert without_solve_ms(back.to_json()) == without_solve_ms(r.to_json())


def test_arrays_view_the_result_without_copies():
    r = otoc.solve("fig4a")
    for a in (r.t, r.x, r.n, r.o, r.u, r.lambda_x, r.lambda_o, r.after.x):
        assert isinstance(a.base, _otoc.Solved), "a copy, not a view of the native result"
        assert not a.flags.owndata and not a.flags.writeable
        assert a.dtype == np.float64
    with pytest.raises(ValueError):
        r.x[0] = 1.0
    x = r.x
    del r  # the arrays keep the native result alive
    assert x[0] == 0.5 and len(x) == 5001


def test_progress_callback_sees_every_iterate():
    events = []
    r = otoc.solve("fig5b", progress=events.append)
    assert [e.k for e in events] == list(range(r.iterations_done + 1))
    assert all(isinstance(e, otoc.Iteration) for e in events)
    assert same_bits([e.J for e in events], r.history["J"])
    assert events[-1].step is None and events[0].step is not None


def test_progress_of_a_multistart_solve_is_per_start():
    events = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", otoc.SolveWarning)
        r = otoc.solve("fig2-global", progress=events.append)
    assert sorted(e.index for e in events) == [0, 1, 2]
    assert all(isinstance(e, otoc.Start) for e in events)
    by_index = {e.index: e for e in events}
    assert [by_index[i].J for i in range(3)] == [s.J for s in r.starts]


def test_progress_bar(capsys):
    pytest.importorskip("tqdm")  # scripts/setup.sh --test installs python3-tqdm
    r = otoc.solve("fig5b", progress=True)
    err = capsys.readouterr().err
    # tqdm's bar: of 21 iterates at most (20 iterations), full at the last one.
    assert "/21 [" in err and "otoc solve: 100%" in err
    assert f"{r.iterations_done + 1}/{r.iterations_done + 1} [" in err


def test_progress_bar_without_tqdm(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "tqdm", None)
    monkeypatch.setitem(sys.modules, "tqdm.auto", None)
    r = otoc.solve("fig5b", progress=True)
    err = capsys.readouterr().err
    assert "otoc solve: 1/21" in err
    assert f"otoc solve: {r.iterations_done + 1}/{r.iterations_done + 1}" in err


def test_a_raising_callback_stops_the_solve():
    seen = []

    def stop(event):
        seen.append(event.k)
        if event.k == 2:
            raise RuntimeError("enough")

    with pytest.raises(RuntimeError, match="enough"):
        otoc.solve("fig5a", progress=stop)  # 80 iterations, stopped after the third iterate
    assert seen[-1] <= 3


def test_warnings_are_python_warnings_too():
    spec = otoc.preset("fig4a")
    spec["game"]["A1"] = [6, 1, 3, 2]  # R1 > T1: defection is not dominant in A1
    spec["solver"]["iterations"] = 2
    with pytest.warns(otoc.SolveWarning) as caught:
        r = otoc.solve(spec)
    assert r.warnings and [str(w.message) for w in caught] == list(r.warnings)
    assert r.warnings == tuple(json.loads(cli_solve(spec))["warnings"])


def test_overrides_of_a_preset():
    r = otoc.solve("fig4a", overrides={"solver": {"iterations": 3}})
    assert r.iterations_done == 3 and r.spec["solver"]["iterations"] == 3
    same = otoc.solve({"preset": "fig4a", "overrides": {"solver": {"iterations": 3}}})
    assert r.J.hex() == same.J.hex()
    with pytest.raises(TypeError):
        otoc.solve(otoc.preset("fig4a"), overrides={"horizon": 10})


def test_validate_fills_in_the_defaults():
    spec = otoc.validate({"problem": "incentive", "game": {"A0": [4.5, 4, 3, 3]},
                          "initial": {"x": 0.7, "n": 0.3}})
    assert spec == json.loads(cli_solve(spec))["spec"]
    assert spec["solver"]["dt"] == 0.01 and spec["horizon"] == 100


def test_simulate_is_the_CLI_s():
    sim = otoc.simulate("fig3-v2")
    text = run_cli("simulate", "-", input=json.dumps(otoc.preset("fig3-v2"))).stdout
    cli = json.loads(text)
    for key in ("t", "x", "n", "o"):
        assert same_bits(getattr(sim, key), cli["trajectory"][key]), key
    assert sim.u is None
    assert sim.regime.label == cli["regime"]["label"] == "V2"
    assert sim.to_json() == text[:-1]
    assert isinstance(sim.x.base, _otoc.Simulated)


def test_regime_is_the_CLI_s():
    for A0, label in (([5, 2, 3, 3], "TOC1"), ([4.5, 4, 3, 3], "V2"), ([7, 4, 3, 3], "OTOC")):
        reg = otoc.regime(A0=A0, theta=0.5)
        cli = json.loads(run_cli("regime", "--A0", ",".join(map(str, A0)), "--theta", "0.5").stdout)
        assert reg.label == cli["label"] == label
        assert reg.outcome == cli["outcome"]
        assert reg.Delta == cli["Delta"] and reg.rho == cli.get("rho")
        assert [(p.x, p.n, p.kind) for p in reg.fixed_points] == [
            (p["x"], p["n"], p["kind"]) for p in cli["fixed_points"]
        ]
        assert [p.eigenvalues for p in reg.fixed_points] == [
            tuple(complex(e["re"], e["im"]) for e in p["eigenvalues"]) for p in cli["fixed_points"]
        ]
        assert list(reg.warnings) == cli["warnings"]
    assert otoc.regime(otoc.preset("fig5b")).label == "OTOC" == otoc.regime("fig3-otoc").label


def test_presets_and_defaults_are_the_codec_s():
    cli = json.loads(run_cli("presets", "--json").stdout)
    assert [(p.name, p.kind, p.description) for p in otoc.presets()] == [
        (p["name"], p["kind"], p["description"]) for p in cli
    ]
    for p in otoc.presets():
        assert p.spec == json.loads(run_cli("preset", p.name).stdout) == otoc.preset(p.name)
    fig2a = next(p for p in otoc.presets() if p.name == "fig2a")
    assert (fig2a.published_J, fig2a.published_theta, fig2a.paper_seconds) == (25.6359, -0.0033, 485)
    with pytest.raises(KeyError, match="fig9"):
        otoc.preset("fig9")
    d = otoc.defaults("propaganda")
    assert d["horizon"] == 50 and d["objective"]["C2"] == 1
    assert otoc.defaults("game")["model"] == "game"
    with pytest.raises(ValueError, match="incentive"):
        otoc.defaults("nope")


def test_status_and_convergence_name_the_core_s_values():
    assert [s.value for s in otoc.Status] == [
        "iterations", "tolerance", "line_search_stalled", "cancelled", "breakdown", "time_limit"]
    assert [c.value for c in otoc.Convergence] == ["converged", "not_converged", "undetermined"]
    assert otoc.Status("tolerance") == "tolerance" and str(otoc.Status.breakdown) == "breakdown"


def test_history_without_pandas(monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)
    r = otoc.solve("fig5b")
    h = r.history
    assert isinstance(h, dict) and list(h) == ["k", "J", "theta", "step", "backtracks"]
    assert isinstance(h["J"], np.ndarray) and len(h["J"]) == r.iterations_done + 1
    assert h["backtracks"].mask[-1] and not h["backtracks"].mask[0]


def test_the_stubs_name_what_the_extension_has():
    stub = ast.parse((Path(otoc.__file__).parent / "_otoc.pyi").read_text())
    stubbed = set()
    for node in stub.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            stubbed.add(node.name)
        elif isinstance(node, ast.AnnAssign):
            stubbed.add(node.target.id)
    public = {n for n in dir(_otoc) if not n.startswith("_")}
    assert stubbed == public
