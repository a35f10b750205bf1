"""Bad input raises otoc.InvalidSpec with the codec's pointers and words: the CLI's exactly."""

import copy
import json
import math

import numpy as np
import pytest

import otoc
from conftest import run_cli


def fig2a():
    return otoc.preset("fig2a")


def fig4a():
    return otoc.preset("fig4a")


def with_(spec, path, value):
    spec = copy.deepcopy(spec)
    *parents, last = path
    d = spec
    for key in parents:
        d = d[key]
    d[last] = value
    return spec


def without(spec, path):
    spec = copy.deepcopy(spec)
    *parents, last = path
    d = spec
    for key in parents:
        d = d[key]
    del d[last]
    return spec


# (what is wrong, the spec, the pointer the codec names)
BAD_SPECS = [
    ("unknown problem", with_(fig2a(), ["problem"], "incentiv"), "/problem"),
    ("A0 missing", without(fig2a(), ["game", "A0"]), "/game/A0"),
    ("A0 of three", with_(fig2a(), ["game", "A0"], [4.5, 4, 3]), "/game/A0"),
    ("x outside (0, 1)", with_(fig2a(), ["initial", "x"], 1.5), "/initial/x"),
    ("o in the game model", with_(fig2a(), ["initial", "o"], 0.3), "/initial/o"),
    ("unknown field", with_(fig2a(), ["solvr"], {}), "/solvr"),
    ("u_max of propaganda", with_(fig4a(), ["control"], {"u_max": 2}), "/control/u_max"),
    ("fractional iterations", with_(fig2a(), ["solver", "iterations"], 2.5), "/solver/iterations"),
    ("a number as text", with_(fig4a(), ["game", "theta"], "0.5"), "/game/theta"),
    ("dt not dividing the horizon", with_(fig2a(), ["solver", "dt"], 0.03), None),
    ("C2 = 0 in propaganda", with_(fig4a(), ["objective", "C2"], 0), "/objective/C2"),
    ("values of the wrong length",
     with_(fig2a(), ["solver", "initial_guess"], {"type": "values", "values": [0.0] * 7}),
     "/solver/initial_guess/values"),
    ("a bad start of several",
     with_(fig2a(), ["solver", "starts"], [{"type": "zero"}, {"type": "sign"}]),
     None),
    ("theta NaN", with_(fig4a(), ["game", "theta"], math.nan), "/game/theta"),
    ("three bad fields, the type error first",
     with_(with_(with_(fig2a(), ["initial", "x"], 2), ["solver", "dt"], -1), ["game", "theta"], "a"),
     "/game/theta"),
    ("spec not an object", [1, 2], ""),
]


@pytest.mark.parametrize("what,spec,pointer", BAD_SPECS, ids=[b[0] for b in BAD_SPECS])
def test_the_pointer_and_message_are_the_CLI_s(what, spec, pointer):
    # The text the package gives the codec (NaN included, which is not JSON),
    # so that a reader's message quoting a column is the same too.
    text = json.dumps(spec, allow_nan=True, separators=(",", ":"))
    cli = run_cli("solve", "-", input=text, check=False)
    assert cli.returncode == 2, cli.stderr
    with pytest.raises(otoc.InvalidSpec) as caught:
        otoc.solve(spec)
    e = caught.value
    if pointer is not None:
        assert e.pointer == pointer
    # The CLI: "otoc: invalid input: POINTER: MESSAGE; ..." or "otoc: invalid JSON at ...".
    line = cli.stderr.strip()
    if line.startswith("otoc: invalid input: "):
        assert line == "otoc: invalid input: " + str(e)
        # Every field the CLI names, in its order, the first as .pointer and .message.
        assert line == "otoc: invalid input: " + "; ".join(
            f"{f.pointer}: {f.message}" for f in e.errors)
    else:
        where = e.pointer or "the top level"
        assert line == f"otoc: invalid JSON at {where}: {e.message}"
    assert e.errors[0].pointer == e.pointer and e.errors[0].message == e.message
    assert isinstance(e, ValueError)


def test_every_bad_field_is_listed():
    spec = with_(with_(fig2a(), ["initial", "x"], 2), ["solver", "dt"], -1)
    with pytest.raises(otoc.InvalidSpec) as caught:
        otoc.solve(spec)
    assert {"/initial/x", "/solver/dt"} <= {f.pointer for f in caught.value.errors}


def test_a_bad_preset_body():
    with pytest.raises(otoc.InvalidSpec) as caught:
        otoc.solve("fig9")
    assert caught.value.pointer == "/preset" and "fig9" in caught.value.message
    with pytest.raises(otoc.InvalidSpec) as caught:
        otoc.solve("fig3-v2")  # a simulation preset
    assert caught.value.pointer == "/preset"
    with pytest.raises(otoc.InvalidSpec) as caught:
        otoc.solve("fig4a", overrides={"objective": {"C2": -1}})
    assert caught.value.pointer == "/objective/C2"


def test_values_json_cannot_hold_are_named_by_pointer():
    with pytest.raises(otoc.InvalidSpec) as caught:
        otoc.solve(with_(fig2a(), ["game", "A0"], {4.5, 4, 3}))
    assert caught.value.pointer == "/game/A0" and "set" in caught.value.message
    loop = fig2a()
    loop["solver"]["initial_guess"]["me"] = loop["solver"]
    with pytest.raises(otoc.InvalidSpec) as caught:
        otoc.solve(loop)
    assert caught.value.pointer == "/solver/initial_guess/me"


def test_numpy_values_are_json_values():
    spec = with_(fig2a(), ["game", "A0"], np.array([4.5, 4, 3, 3]))
    spec["game"]["theta"] = np.float64(0.7)
    spec["solver"]["iterations"] = np.int64(2)
    plain = with_(fig2a(), ["solver", "iterations"], 2)
    assert otoc.solve(spec).J.hex() == otoc.solve(plain).J.hex()


def test_simulation_and_regime_errors():
    with pytest.raises(otoc.InvalidSpec) as caught:
        otoc.simulate(with_(otoc.preset("fig3-v2"), ["dt"], 0))
    assert caught.value.pointer == "/dt"
    with pytest.raises(otoc.InvalidSpec) as caught:
        otoc.regime(A0=[1, 2, 3])
    assert caught.value.pointer == "/game/A0"


def test_a_bad_sweep_names_the_axis_value_as_the_CLI_does():
    doc = {"base": {"preset": "fig4a"},
           "axes": [{"path": "/objective/C2", "values": [1, 0.5, -1]}]}
    cli = run_cli("sweep", "-", input=json.dumps(doc), check=False)
    with pytest.raises(otoc.InvalidSpec) as caught:
        otoc.sweep(doc, progress=False)
    assert caught.value.pointer == "/axes/0/values/2"
    assert cli.stderr.strip() == "otoc: invalid input: " + str(caught.value)


def test_invalid_spec_pickles():
    import pickle

    with pytest.raises(otoc.InvalidSpec) as caught:
        otoc.solve(with_(fig2a(), ["initial", "x"], 2))
    back = pickle.loads(pickle.dumps(caught.value))
    assert (back.pointer, back.message, str(back)) == (
        caught.value.pointer, caught.value.message, str(caught.value))
