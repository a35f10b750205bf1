"""otoc.sweep against `otoc sweep --format csv`: the same table, cell for cell."""

import csv
import io
import json
import math
import sys

import numpy as np
import pandas as pd
import pytest

import otoc
from conftest import run_cli

# Both model kinds (switches empty in one, o_T in the other), integer and
# fractional axis values, linspace and logspace, a payoff axis across a regime
# boundary (V2 to OTOC).
SWEEPS = {
    "opinion": {
        "base": {"preset": "fig4a", "overrides": {"solver": {"iterations": 4}}},
        "axes": [
            {"path": "/objective/C2", "logspace": [0.01, 1, 3]},
            {"path": "/game/A0/0", "values": [4, 4.5, 7]},
        ],
    },
    "incentive": {
        "base": {"preset": "fig2a", "overrides": {"horizon": 20, "solver": {"iterations": 5}}},
        "axes": [
            {"path": "/game/theta", "linspace": [0.3, 0.9, 4]},
            {"path": "/initial/x", "values": [0.3, 0.7]},
        ],
        "mode": "grid",
    },
}


def cli_table(doc, *args):
    out = run_cli("sweep", "-", "--format", "csv", *args, input=json.dumps(doc)).stdout
    rows = list(csv.reader(io.StringIO(out, newline="")))
    return rows[0], rows[1:]


def same_cell(cell: str, value) -> bool:
    """Whether the CLI's CSV cell (codec::csv_cell) holds the DataFrame's value."""
    if value is None or value is pd.NA or (isinstance(value, float) and math.isnan(value)):
        return cell == ""
    if isinstance(value, (list, dict)):
        return json.loads(cell) == value
    if isinstance(value, str):
        return cell == value
    if isinstance(value, (bool, np.bool_)):
        return cell == ("true" if value else "false")
    if isinstance(value, (int, np.integer)):
        return int(cell) == int(value) and "." not in cell and "e" not in cell
    return float(cell).hex() == float(value).hex()


@pytest.mark.parametrize("name", list(SWEEPS))
def test_sweep_is_the_CLI_s_cell_for_cell(name):
    doc = SWEEPS[name]
    header, rows = cli_table(doc)
    df = otoc.sweep(doc, threads=2, progress=False)
    assert list(df.columns) == header
    assert len(df) == len(rows) == (8 if name == "incentive" else 9)
    compared = 0
    for i, row in enumerate(rows):
        for column, cell in zip(header, row):
            if column == "solve_ms":  # a wall time: the one cell two runs do not share
                assert float(cell) > 0 and df[column][i] > 0
                continue
            value = df[column][i]
            assert same_cell(cell, value), f"row {i} column {column}: CLI {cell!r}, Python {value!r}"
            compared += 1
    assert compared == len(rows) * (len(header) - 1)
    assert (df["status"] == "succeeded").all()


def test_column_types():
    df = otoc.sweep(SWEEPS["incentive"], progress=False)
    assert df["index"].dtype == np.int64 and df["J"].dtype == np.float64
    assert str(df["switches"].dtype) == "int64"
    assert df["o_T"].isna().all()
    opinion = otoc.sweep(SWEEPS["opinion"], progress=False)
    assert str(opinion["switches"].dtype) == "object" and opinion["switches"].isna().all()
    assert opinion["/game/A0/0"].dtype == np.float64  # 4, 4.5, 7


def test_shards_and_threads_give_the_same_rows():
    doc = SWEEPS["opinion"]
    whole = otoc.sweep(doc, threads=1, progress=False)
    parts = [otoc.sweep(doc, threads=2, shard=f"{i}/3", progress=False) for i in range(3)]
    assert [list(p["index"]) for p in parts] == [[0, 3, 6], [1, 4, 7], [2, 5, 8]]
    joined = pd.concat(parts).sort_values("index").reset_index(drop=True)
    for column in whole.columns:
        if column != "solve_ms":
            assert whole[column].equals(joined[column]), column
    header, rows = cli_table(doc, "--shard", "1/3")
    assert [int(r[0]) for r in rows] == list(parts[1]["index"])
    assert otoc.sweep(doc, shard=(1, 3), progress=False)["J"].equals(parts[1]["J"])


def test_keep_full_gives_each_point_s_result():
    doc = dict(SWEEPS["opinion"], keep="full")
    df = otoc.sweep(doc, progress=False)
    r = df["result"][4]
    assert isinstance(r, otoc.Result) and r.J == df["J"][4]
    point = otoc.solve(r.spec)
    assert point.J.hex() == r.J.hex() and np.array_equal(point.u, r.u)
    assert r.spec["game"]["A0"][0] == df["/game/A0/0"][4]


def test_progress_of_a_sweep(capsys):
    calls = []
    otoc.sweep(SWEEPS["opinion"], progress=lambda done, total: calls.append((done, total)))
    assert calls == [(k, 9) for k in range(1, 10)]
    otoc.sweep(SWEEPS["opinion"])  # progress=True: a bar on standard error
    assert "otoc sweep" in capsys.readouterr().err


def test_a_dict_of_columns_without_pandas(monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)
    table = otoc.sweep(SWEEPS["incentive"], progress=False)
    assert isinstance(table, dict) and list(table)[:3] == ["index", "/game/theta", "/initial/x"]
    assert isinstance(table["J"], np.ndarray) and table["J"].dtype == np.float64
    assert table["o_T"] == [None] * 8


@pytest.mark.parametrize("bad", [0, 1025, 2.0, True])
def test_threads_are_checked(bad):
    with pytest.raises(ValueError, match="threads"):
        otoc.sweep(SWEEPS["opinion"], threads=bad, progress=False)


@pytest.mark.parametrize("bad", ["3/3", "a/2", (2, 1), "1"])
def test_shards_are_checked(bad):
    with pytest.raises(ValueError, match="shard"):
        otoc.sweep(SWEEPS["opinion"], shard=bad, progress=False)
