"""The CLI's result files load in pandas and polars without custom parsing.

Runs small `stopgo run` and `stopgo mc` batches on both roads, then reads
every CSV with each library's default `read_csv` and checks the columns,
their types (float columns stay floats, whatever their first value), the row
counts that the scenario implies, and that the numbers agree between the two
libraries and with Python's own float parsing (the shortest round-trip form
parses back to the same bits). metadata.json must parse and name the run.
"""

import csv
import json
import subprocess

import pandas as pd
import polars as pl
import pytest

TAU = 1.5

SCENARIOS = {
    "open": "road = 'open'\nvehicles = 12\nkinds = ['HV', 'MAV']\nmpr = 0.25\n"
            "horizon = 60.0\nwarmup = 30.0\nruns = 3\n",
    "ring": "road = 'ring'\nvehicles = 20\nring_length = 400.0\nkinds = ['FCAV']\n"
            "mprs = [0.1, 0.2]\nhorizon = 45.0\nwarmup = 0.0\nruns = 3\n",
}

FLOAT_COLUMNS = {
    "trajectories": ["time", "position", "speed"],
    "curves": ["ci95_low", "ci95_high", "mpr"],
}
# The curves' mean column names its metric.
CURVE_METRIC = {"open": "speed_std_mean", "ring": "speed_spread_mean"}
# Arms of each scenario (kind, MPR): every kind at every MPR, HV once.
ARMS = {"open": {("HV", 0.0), ("MAV", 0.25)}, "ring": {("FCAV", 0.1), ("FCAV", 0.2)}}


def stopgo(exe, *args):
    done = subprocess.run([str(exe), *args], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return done


def load_both(path):
    frame = pd.read_csv(path)
    lazy = pl.read_csv(path)
    assert list(frame.columns) == lazy.columns, path
    assert len(frame) == lazy.height, path
    return frame, lazy


def check_floats(path, frame, lazy, columns):
    raw = list(csv.DictReader(path.open()))
    for column in columns:
        assert column in frame.columns, f"{path.name}: no {column}"
        assert pd.api.types.is_float_dtype(frame[column]), f"{path.name}:{column} {frame[column].dtype}"
        assert lazy.schema[column] == pl.Float64, f"{path.name}:{column} {lazy.schema[column]}"
        exact = [float(r[column]) if r[column] != "" else None for r in raw]
        for a, b, c in zip(frame[column].tolist(), lazy[column].to_list(), exact):
            if c is None:
                assert pd.isna(a) and b is None
            else:
                assert a == b == c, f"{path.name}:{column}: {a} {b} {c}"


@pytest.mark.parametrize("road", sorted(SCENARIOS))
def test_run_trajectories_load(road, stopgo_exe, tmp_path):
    scenario = tmp_path / f"{road}.toml"
    scenario.write_text(SCENARIOS[road])
    out = tmp_path / "run"
    stopgo(stopgo_exe, "run", str(scenario), "--out", str(out))
    paths = sorted(out.glob("trajectories*.csv"))
    assert len(paths) == len(ARMS[road]), paths
    vehicles = 12 + 1 if road == "open" else 20  # the open road's leader is vehicle 0
    horizon = 60.0 if road == "open" else 45.0
    for path in paths:
        frame, lazy = load_both(path)
        check_floats(path, frame, lazy, FLOAT_COLUMNS["trajectories"])
        assert pd.api.types.is_integer_dtype(frame["vehicle"])
        assert len(frame) == vehicles * (int(horizon / TAU) + 1)
        assert frame["time"].max() == horizon
        if road == "open":
            assert set(frame.loc[frame["vehicle"] == 0, "kind"]) == {"leader"}
    meta = json.loads((out / "metadata.json").read_text())
    # metadata.json names the run: the command, the scenario (named after its
    # file), the master seed (a string: a u64 exceeds JSON's exact integers)
    # and what the plan ran.
    assert meta["command"] == "run"
    assert meta["scenario_name"] == road
    assert meta["scenario"]["road"] == road
    assert meta["seed"] == "1"  # the default master seed
    assert meta["runs"] == 3
    assert meta["vehicles"] == (12 if road == "open" else 20)
    assert meta["time_gap"] == TAU
    assert meta["steps"] == int(horizon / TAU)
    assert meta["warmup_steps"] == (20 if road == "open" else 0)
    assert {(a["kind"], a["mpr"]) for a in meta["arms"]} == ARMS[road]


@pytest.mark.parametrize("road", sorted(SCENARIOS))
def test_mc_curves_and_runs_load(road, stopgo_exe, tmp_path):
    scenario = tmp_path / f"{road}.toml"
    scenario.write_text(SCENARIOS[road])
    out = tmp_path / "mc"
    stopgo(stopgo_exe, "mc", str(scenario), "--out", str(out), "--threads", "2")
    curves = out / "curves.csv"
    frame, lazy = load_both(curves)
    metric = CURVE_METRIC[road]
    check_floats(curves, frame, lazy, FLOAT_COLUMNS["curves"] + [metric])
    # One curve per arm, over followers (open road) or steps (ring).
    arms = frame.groupby(["kind", "mpr"]).size()
    assert set(arms.index) == ARMS[road], arms
    axis = "vehicle" if road == "open" else "time"
    assert axis in frame.columns
    if road == "ring":
        check_floats(curves, frame, lazy, ["time"])
    points = 12 if road == "open" else int(45.0 / TAU) + 1
    assert set(arms) == {points}
    assert (frame["ci95_low"] <= frame[metric]).all() and (frame[metric] <= frame["ci95_high"]).all()
    runs_frame, runs_lazy = load_both(out / "runs.csv")
    assert len(runs_frame) == 3 * len(ARMS[road])
    meta = json.loads((out / "metadata.json").read_text())
    text = json.dumps(meta)
    assert "seed" in text and "version" in text
