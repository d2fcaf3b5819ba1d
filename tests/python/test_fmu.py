"""stopgo.fmu under fmpy: validity, simulation, the leader input, FMU states,
bad calls, logging, and bit-exact agreement with `stopgo run`.

Run with `python -m pytest tests/python` after `bash fmu/build.sh` (the
`fmu_path` fixture runs it itself when needed).
"""

import csv
import os
import pathlib
import re
import subprocess
import sys
import textwrap

import fmpy
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from conftest import ROOT

TAU = 1.5
V0 = (22.0 - 7.5) / 1.5  # V(s0) for the default open road
ERROR = 3


def bits(values):
    return np.asarray(values, dtype=np.float64).view(np.uint64)


def names(prefix, vehicles):
    return [f"{prefix}[{k}]" for k in vehicles]


def column_stack(result, prefix, vehicles):
    return np.stack([result[n] for n in names(prefix, vehicles)], axis=1)


# ---- the archive and its model description ------------------------------


def test_fmpy_validate_finds_no_problem(fmu_path):
    assert validate_fmu(fmu_path) == []


def test_fmutool_check_reports_no_problem(fmu_path):
    fmutool = pathlib.Path(sys.executable).with_name("fmutool")
    done = subprocess.run(
        [str(fmutool), "-input", fmu_path, "-check"], capture_output=True, text=True
    )
    out = done.stdout + done.stderr
    assert done.returncode == 0, out
    assert "This FMU seems to be compliant with FMI-2.0" in out, out
    assert "No semantic error against the FMI-2 standard" in out, out
    assert not re.search(r"^\s*(ERROR|WARNING)", out, re.MULTILINE), out


def test_model_description_declares_the_interface(model_description):
    md = model_description
    cs = md.coSimulation
    assert md.fmiVersion == "2.0"
    assert cs.modelIdentifier == "stopgo"
    assert cs.canHandleVariableCommunicationStepSize
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    assert float(md.defaultExperiment.stepSize) == TAU
    by_name = {v.name: v for v in md.modelVariables}
    for p in [
        "road", "vehicles", "ring_length", "initial_spacing", "kind", "mpr",
        "placement", "positions", "anticipation_depth", "group_aggregation",
        "sigma", "free_flow_speed", "jam_spacing", "time_gap", "guard",
        "min_spacing", "seed_hi", "seed_lo", "run_index", "warmup_steps",
    ]:
        assert by_name[p].causality == "parameter", p
    assert by_name["leader_speed"].causality == "input"
    # Sampled at the kernel's instants, never interpolated: importers hold it.
    assert by_name["leader_speed"].variability == "discrete"
    # Choice parameters are Integer codes (libcosim and Ecos ignore Enumerations).
    for p, hi in [("road", 1), ("kind", 6), ("placement", 3), ("group_aggregation", 1),
                  ("guard", 2)]:
        v = by_name[p]
        assert v.type == "Integer" and int(v.min) == 0 and int(v.max) == hi, p
        assert "codes: 0 = " in v.description, p
    for o in ["mean_speed", "speed_spread", "smallest_spacing", "stopped_fraction",
              "stopped_now", "guard_activations", "overlaps", "steps",
              "guard_fallbacks", "wave_speed", "wave_samples",
              "speed[400]", "position[0]", "spacing[400]", "speed_std[7]"]:
        assert by_name[o].causality == "output", o
    assert [c.name for c in md.logCategories] == [
        "logStatusError", "logCalls"]


# ---- simulation ----------------------------------------------------------


def test_ring_goes_stop_and_go(fmu_path):
    n = 100
    out = (["speed_spread", "mean_speed", "stopped_now", "smallest_spacing", "speed[100]"]
           + names("speed", range(n)) + names("position", range(n)))
    r = fmpy.simulate_fmu(
        fmu_path,
        start_values={"road": 1, "vehicles": n, "ring_length": 2500.0},
        stop_time=1800.0,
        output_interval=TAU,
        output=out,
    )
    steps = 1200
    assert np.array_equal(r["time"], np.arange(steps + 1) * TAU)
    speeds = column_stack(r, "speed", range(n))
    positions = column_stack(r, "position", range(n))
    assert speeds.min() >= 0.0 and speeds.max() <= 25.0
    assert np.all(np.diff(positions, axis=0) >= 0.0), "positions are never wrapped"
    assert np.isnan(r["speed[100]"]).all(), "slot 100 is unused on a 100-vehicle ring"
    # The outputs are the kernel's metrics of the state the arrays show.
    np.testing.assert_allclose(r["mean_speed"], speeds.mean(axis=1), rtol=1e-12)
    np.testing.assert_allclose(r["speed_spread"], speeds.std(axis=1), rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(r["stopped_now"], (speeds == 0.0).mean(axis=1))
    # docs/model.md §2: on a ring of HVs the spread grows until speeds saturate: stop-and-go.
    spread = r["speed_spread"]
    assert spread[0] < 1e-12, "uniform start"
    # One step of noise from equilibrium: the spread is sigma = 0.25 (100 draws).
    assert abs(spread[1] / 0.25 - 1.0) < 0.25, spread[1]
    assert spread[-100:].mean() > 16 * 0.25, spread[-100:].mean()
    assert r["stopped_now"].max() > 0.0, "no vehicle ever stopped"
    assert r["smallest_spacing"][-1] >= 5.0 - 1e-9, "the guard keeps l_min"


def test_open_road_noise_grows_down_the_platoon(fmu_path):
    n = 100
    warmup = 200
    out = (names("speed", range(n + 1)) + names("position", [0])
           + names("speed_std", [0, 1, 4, 16]) + ["spacing[0]"])
    r = fmpy.simulate_fmu(
        fmu_path, start_values={"warmup_steps": warmup}, stop_time=3000.0,
        output_interval=TAU, output=out,
    )
    # The leader drives at V(s0) = 9.667 m/s from 100 * 22 m ahead.
    assert np.all(r["speed[0]"] == V0)
    np.testing.assert_allclose(r["position[0]"], 2200.0 + V0 * r["time"], rtol=1e-12)
    assert np.isnan(r["spacing[0]"]).all() and np.isnan(r["speed_std[0]"]).all()
    # speed_std[k] is the population std of speed[k] over steps >= warmup_steps.
    for k in [1, 4, 16]:
        window = r[f"speed[{k}]"][warmup:]
        np.testing.assert_allclose(r[f"speed_std[{k}]"][-1], window.std(), rtol=1e-9)
        assert np.isnan(r[f"speed_std[{k}]"][: warmup]).all()
    # docs/model.md §2 sanity law: the stationary std of follower n is sigma sqrt(2 n).
    # Follower 1's speed is V plus sigma (xi_t - xi_{t-1}), an MA(1) process:
    # variance 2 sigma^2, lag-1 correlation -1/2, none beyond. Its sample
    # variance over T states then has relative standard error sqrt(3 / T), so
    # the sample std has sqrt(3 / T) / 2 = 2.0 % for T = 1800; 10 % is 4.9 SE.
    std1 = r["speed[1]"][warmup:].std()
    assert abs(std1 / (0.25 * np.sqrt(2.0)) - 1.0) < 0.1, std1
    std = [r[f"speed[{k}]"][warmup:].std() for k in (1, 4, 16, 64)]
    assert std[0] < std[1] < std[2] < std[3], std


def test_leader_braking_propagates_as_newell_says(fmu_path):
    n = 20
    brake_at = 30.0  # step 20
    signal = np.array(
        [(0.0, V0), (brake_at, V0), (brake_at, 5.0), (300.0, 5.0)],
        dtype=[("time", np.float64), ("leader_speed", np.float64)],
    )
    r = fmpy.simulate_fmu(
        fmu_path,
        start_values={"vehicles": n, "sigma": 0.0},
        input=signal,
        stop_time=300.0,
        output_interval=TAU,
        output=names("speed", range(n + 1)) + names("spacing", range(1, n + 1))
        + names("position", [0]),
    )
    i0 = int(brake_at / TAU)
    speed = column_stack(r, "speed", range(n + 1))
    spacing = column_stack(r, "spacing", range(1, n + 1))
    # The leader follows the input (discrete, so fmpy holds it): V0 until
    # 30 s, then 5 m/s from the instant at 30 s on.
    assert np.all(speed[: i0 + 1, 0] == V0)
    assert np.all(speed[i0 + 1:, 0] == 5.0)
    np.testing.assert_allclose(np.diff(r["position[0]"]), TAU * speed[1:, 0], rtol=1e-12)
    # Newell without noise: every follower's speed is V of its spacing one
    # step earlier, to the bit (V(s) = min(u0, (s - s_j) / tau), clamped at 0).
    newell = np.maximum(0.0, np.minimum(25.0, (spacing[:-1] - 7.5) / TAU))
    assert np.array_equal(bits(speed[1:, 1:]), bits(newell))
    # The braking reaches follower k exactly k + 1 steps after the leader's.
    for k in range(1, n + 1):
        changed = np.flatnonzero(np.abs(speed[:, k] - V0) > 1e-6)
        assert changed[0] == i0 + k + 1, (k, changed[:3])
    # And every follower settles at the leader's new speed.
    np.testing.assert_allclose(speed[-1, 1:], 5.0, rtol=1e-12)


# ---- FMU states -----------------------------------------------------------


RING = dict(road=1, vehicles=60, ring_length=1500.0, kind=2, mpr=0.1, seed_lo=99)
OBSERVED = names("speed", range(60)) + names("position", range(60)) + ["speed_spread"]


def run_steps(s, t0, count, h=3.0):
    rows = []
    t = t0
    for _ in range(count):
        s.fmu.doStep(t, h)
        t += h
        rows.append(s.reals(OBSERVED))
    return np.array(rows)


def test_get_set_and_serialized_state_continue_bit_identically(slave, fmu_path, tmp_path):
    s = slave()
    s.initialize(**RING)
    for i in range(20):
        s.fmu.doStep(i * TAU, TAU)
    state = s.fmu.getFMUstate()
    first = run_steps(s, 30.0, 30)
    s.fmu.setFMUstate(state)
    again = run_steps(s, 30.0, 30)
    assert np.array_equal(bits(first), bits(again))

    serialized = s.fmu.serializeFMUstate(state)
    assert serialized[:8] == b"STOPGOfm"
    s.fmu.freeFMUstate(state)

    # Another instance with other parameters takes the whole state over.
    other = slave(name="other")
    other.initialize(vehicles=5)
    restored = other.fmu.deSerializeFMUstate(serialized)
    other.fmu.setFMUstate(restored)
    assert other.integer("vehicles") == 60
    assert np.array_equal(bits(run_steps(other, 30.0, 30)), bits(first))

    # Another process restores it too.
    (tmp_path / "state.bin").write_bytes(serialized)
    script = textwrap.dedent(f"""
        import sys, numpy as np
        sys.path.insert(0, {str(pathlib.Path(__file__).parent)!r})
        from fmpy import read_model_description, extract
        from conftest import Slave
        from test_fmu import run_steps
        md = read_model_description({fmu_path!r})
        s = Slave(md, extract({fmu_path!r}))
        s.initialize()
        st = s.fmu.deSerializeFMUstate(open({str(tmp_path / 'state.bin')!r}, 'rb').read())
        s.fmu.setFMUstate(st)
        np.save({str(tmp_path / 'rows.npy')!r}, run_steps(s, 30.0, 30))
        s.free()
    """)
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert np.array_equal(bits(np.load(tmp_path / "rows.npy")), bits(first))


def test_corrupt_serialized_state_is_refused(slave):
    s = slave()
    s.initialize(**RING)
    state = s.fmu.getFMUstate()
    good = s.fmu.serializeFMUstate(state)
    for bad in [good[:-1], b"NOTSTOPGO" + good[9:], good[:8] + b"\x07" + good[9:]]:
        with pytest.raises(FMICallException) as e:
            s.fmu.deSerializeFMUstate(bad)
        assert e.value.status == ERROR
        s.fmu.reset()
    assert any("not a valid stopgo FMU state" in t for t in s.messages.texts())


def test_two_instances_are_independent(slave):
    a, b = slave(name="a"), slave(name="b")
    a.initialize(**RING)
    b.initialize(**RING)
    start = b.reals(OBSERVED)
    ra = run_steps(a, 0.0, 40)
    assert np.array_equal(bits(b.reals(OBSERVED)), bits(start))
    rb = run_steps(b, 0.0, 40)
    assert np.array_equal(bits(ra), bits(rb))


# ---- bad calls: errors, never a crash ------------------------------------


def expect_error(s, call, text):
    with pytest.raises(FMICallException) as e:
        call()
    assert e.value.status == ERROR
    assert any(text in t for t in s.messages.texts("logStatusError")), (
        text, s.messages.texts())


def test_bad_calls_return_errors_and_the_process_survives(slave, model_description, unzipped):
    s = slave()
    f = s.fmu
    expect_error(s, lambda: f.doStep(0.0, TAU), "illegal call sequence: fmi2DoStep")
    f.reset()
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.exitInitializationMode()
    speed_vr = s.vr("speed[1]")
    expect_error(s, lambda: f.getReal([99999]), "value reference 99999")
    f.reset()
    s.initialize()
    expect_error(s, lambda: f.getInteger([speed_vr]), "speed[1] is a Real variable")
    f.reset()
    s.initialize()
    expect_error(s, lambda: f.fmi2GetReal(f.component, None, 1, None), "argument vr is NULL")
    f.reset()
    s.initialize()
    expect_error(s, lambda: f.doStep(0.0, 0.0), "communicationStepSize = 0 is invalid")
    # After an error the instance is in the error state until reset.
    expect_error(s, lambda: f.doStep(0.0, TAU), "not allowed in state error")
    f.reset()
    s.initialize()
    expect_error(s, lambda: f.doStep(3.0, TAU), "currentCommunicationPoint = 3")
    f.reset()
    s.initialize()
    expect_error(s, lambda: s.set(vehicles=10), "vehicles cannot be set")
    f.reset()
    s.initialize()
    expect_error(s, lambda: s.set(mean_speed=1.0), "mean_speed cannot be set")
    f.reset()
    s.initialize()
    expect_error(s, lambda: s.set(leader_speed=-1.0), "leader_speed = -1 is invalid")
    f.reset()
    s.initialize()
    expect_error(s, lambda: f.getDirectionalDerivative([speed_vr], [s.vr("leader_speed")], [1.0]),
                 "fmi2GetDirectionalDerivative is not supported")
    # NULL component: an error status, no crash.
    with pytest.raises(FMICallException):
        f.fmi2DoStep(None, 0.0, TAU, 0)
    # Invalid parameters are refused at fmi2ExitInitializationMode, naming the variable.
    for params, text in [
        ({"vehicles": 401}, "vehicles = 401 is invalid: allowed is 1 to 400"),
        ({"sigma": -0.5}, "sigma = -0.5 is invalid"),
        ({"road": 1, "vehicles": 100, "ring_length": 400.0}, "ring_length = 400 is too short"),
        ({"placement": 3, "positions": "1, 1"}, "positions contains 1 twice"),
        ({"placement": 3, "positions": "1, x"}, "positions = '1, x' is invalid"),
        ({"run_index": -3}, "run_index = -3 is invalid"),
    ]:
        f.reset()
        f.setupExperiment(startTime=0.0)
        s.set(**params)
        f.enterInitializationMode()
        expect_error(s, f.exitInitializationMode, text)
    # A wrong GUID gets no instance.
    bad = FMU2Slave(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=unzipped,
                    modelIdentifier="stopgo", instanceName="bad")
    with pytest.raises(Exception, match="Failed to instantiate"):
        bad.instantiate(callbacks=s.callbacks)
    assert any("fmuGUID" in t for t in s.messages.texts())
    bad.freeLibrary()
    # The process is alive and a fresh instance works.
    t = slave(name="after")
    t.initialize()
    t.fmu.doStep(0.0, 15.0)
    assert t.integer("steps") == 10


def test_set_debug_logging_is_honoured(slave):
    s = slave(logging_on=False)
    s.initialize()
    s.fmu.doStep(0.0, TAU)
    assert s.messages.texts("logCalls") == []
    s.fmu.setDebugLogging(True, ["logCalls"])
    s.fmu.doStep(TAU, TAU)
    assert "fmi2DoStep: ok" in s.messages.texts("logCalls")
    s.fmu.setDebugLogging(False, ["logCalls"])
    before = len(s.messages.entries)
    s.fmu.doStep(2 * TAU, TAU)
    assert len(s.messages.entries) == before
    expect_error(s, lambda: s.fmu.setDebugLogging(True, ["logNoSuchThing"]),
                 "log category 'logNoSuchThing' is not declared")


def test_instants_are_start_plus_k_tau(slave):
    s = slave()
    s.initialize(start_time=1000.0)
    t = 1000.0
    for k in range(1, 2001):
        s.fmu.doStep(t, TAU)
        t = 1000.0 + k * TAU
    assert s.integer("steps") == 2000
    assert s.fmu.getRealStatus(2) == 1000.0 + 2000 * TAU  # fmi2LastSuccessfulTime
    # Steps of 1 s from 4000 s: the instants 4001.5, 4003, ... are taken as passed.
    for k in range(9):
        s.fmu.doStep(4000.0 + k, 1.0)
    assert s.integer("steps") == 2006
    assert s.fmu.getRealStatus(2) == 4009.0


# ---- bit-exact agreement with the CLI ------------------------------------


SCENARIOS = {
    "ring_mav": (
        dict(road="ring", vehicles=50, ring_length=1000.0, kind="MAV", mpr=0.1,
             placement="random", horizon=150.0, warmup=0.0, runs=4),
        dict(road=1, vehicles=50, ring_length=1000.0, kind=2, mpr=0.1, placement=0),
    ),
    "open_pcv_even": (
        dict(road="open", vehicles=30, initial_spacing=20.0, kind="PCV", mpr=0.2,
             placement="even", horizon=150.0, warmup=0.0, runs=4),
        # The leader drives at leader_speed's start value until it is set:
        # V(20 m) here, as the CLI's default leader speed for this spacing.
        dict(road=0, vehicles=30, initial_spacing=20.0, kind=3, mpr=0.2, placement=1,
             leader_speed=(20.0 - 7.5) / 1.5),
    ),
}


def toml_value(v):
    return f'"{v}"' if isinstance(v, str) else repr(v)


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_fmu_and_stopgo_run_give_the_same_bits(name, slave, stopgo_exe, tmp_path):
    cli, fmu_params = SCENARIOS[name]
    seed = 0x1234_5678_9ABC_DEF0  # above 2^32: both halves matter
    run_index = 3
    exe = stopgo_exe
    scenario = tmp_path / f"{name}.toml"
    scenario.write_text("".join(f"{k} = {toml_value(v)}\n" for k, v in cli.items()))
    out = tmp_path / "out"
    done = subprocess.run(
        [str(exe), "run", str(scenario), "--seed", str(seed), "--run-index", str(run_index),
         "--out", str(out)],
        capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    (csv_path,) = sorted(out.glob("*trajectories*.csv"))
    rows = list(csv.DictReader(csv_path.open()))

    hi, lo = seed >> 32, seed & 0xFFFF_FFFF
    to_i32 = lambda u: u - (1 << 32) if u >= 1 << 31 else u
    s = slave()
    s.initialize(seed_hi=to_i32(hi), seed_lo=to_i32(lo), run_index=run_index, **fmu_params)
    n = fmu_params["vehicles"]
    vehicles = range(n + 1) if fmu_params["road"] == 0 else range(n)
    observed = names("position", vehicles) + names("speed", vehicles)
    steps = int(cli["horizon"] / TAU)
    fmu_rows = [s.reals(observed)]
    for k in range(steps):
        s.fmu.doStep(k * TAU, TAU)
        fmu_rows.append(s.reals(observed))
    fmu_rows = np.array(fmu_rows)

    cli_pos = np.full((steps + 1, len(vehicles)), np.nan)
    cli_speed = np.full_like(cli_pos, np.nan)
    for row in rows:
        t = int(round(float(row["time"]) / TAU))
        assert float(row["time"]) == t * TAU
        v = int(row["vehicle"])
        cli_pos[t, v] = float(row["position"])
        cli_speed[t, v] = float(row["speed"])
    assert not np.isnan(cli_pos).any(), "the CLI wrote every vehicle at every step"
    m = len(vehicles)
    assert np.array_equal(bits(fmu_rows[:, :m]), bits(cli_pos))
    assert np.array_equal(bits(fmu_rows[:, m:]), bits(cli_speed))
    # The kinds agree too (the FMU's vehicle_kind codes vs the CLI's names).
    kinds = {int(r["vehicle"]): r["kind"] for r in rows if float(r["time"]) == 0.0}
    codes = ["HV", "AV", "MAV", "PCV", "PCAV", "FCV", "FCAV"]
    for v in vehicles:
        code = s.integer(f"vehicle_kind[{v}]")
        assert (code == -1 and kinds[v] == "leader") or codes[code] == kinds[v], (v, code)
    # At least one intelligent vehicle, or the comparison says little.
    assert any(k not in ("HV", "leader") for k in kinds.values())
