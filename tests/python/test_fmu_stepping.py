"""stopgo.fmu as a sampled system under any master's stepping (docs/model.md
§2.3): any stop time, output interval and input signal under fmpy's
`simulate_fmu`, the CLI's bits at the shared instants, bounded work, start
values that are the values used, status getters and short messages.
"""

import csv
import ctypes
import subprocess

import fmpy
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import fmi2Integer, fmi2Real

TAU = 1.5
V0 = (22.0 - 7.5) / 1.5  # V(s0) for the default open road
ERROR, DISCARD = 3, 2

# An open road of 20 followers with two evenly placed MAVs, noisy HVs.
FOLLOWERS = 20
CLI_SCENARIO = dict(road="open", vehicles=FOLLOWERS, kind="MAV", mpr=0.1, placement="even",
                    horizon=3600.0, warmup=0.0, runs=5)
FMU_PARAMS = dict(road=0, vehicles=FOLLOWERS, kind=2, mpr=0.1, placement=1, seed_lo=17,
                  run_index=4)
VEHICLES = range(FOLLOWERS + 1)
OUTPUTS = [f"position[{k}]" for k in VEHICLES] + [f"speed[{k}]" for k in VEHICLES]


def bits(values):
    return np.asarray(values, dtype=np.float64).view(np.uint64)


def instants(times):
    """The last kernel instant reached at each time (docs/model.md §2.3: an
    instant counts as reached within a billionth of a step)."""
    return np.floor(times / TAU + 1e-9).astype(int)


@pytest.fixture(scope="module")
def cli_states(stopgo_exe, tmp_path_factory):
    """The CLI's positions and speeds at every step of a 3600 s run: rows are
    steps, columns the vehicles."""
    tmp = tmp_path_factory.mktemp("cli")
    scenario = tmp / "s.toml"
    scenario.write_text("".join(
        f"{k} = {v!r}\n" if not isinstance(v, str) else f'{k} = "{v}"\n'
        for k, v in CLI_SCENARIO.items()))
    done = subprocess.run(
        [str(stopgo_exe), "run", str(scenario), "--seed", "17", "--run-index", "4",
         "--out", str(tmp / "out")], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    (path,) = sorted((tmp / "out").glob("*trajectories*.csv"))
    steps = int(CLI_SCENARIO["horizon"] / TAU)
    pos = np.full((steps + 1, len(VEHICLES)), np.nan)
    speed = np.full_like(pos, np.nan)
    with path.open() as f:
        for row in csv.DictReader(f):
            k = int(round(float(row["time"]) / TAU))
            v = int(row["vehicle"])
            pos[k, v] = float(row["position"])
            speed[k, v] = float(row["speed"])
    assert not np.isnan(pos).any() and not np.isnan(speed).any()
    return np.hstack([pos, speed])


@pytest.mark.parametrize("stop_time", [100.0, 601.0, 3600.0])
@pytest.mark.parametrize("interval", [0.5, 1.0, 1.5, 7.5])
def test_simulate_fmu_gives_the_clis_bits_at_every_instant(fmu_path, cli_states, stop_time,
                                                           interval):
    r = fmpy.simulate_fmu(fmu_path, start_values=FMU_PARAMS, stop_time=stop_time,
                          output_interval=interval, output=OUTPUTS)
    assert r["time"][-1] == stop_time, "every result up to the stop time"
    got = np.stack([r[n] for n in OUTPUTS], axis=1)
    k = instants(r["time"])
    # At the instants the FMU's outputs are the CLI's, bit for bit; between
    # instants they hold the last instant's values.
    assert np.array_equal(bits(got), bits(cli_states[k]))
    # The shared instants are every lcm(interval, tau) seconds: all compared.
    shared = {0.5: 1.5, 1.0: 3.0, 1.5: 1.5, 7.5: 7.5}[interval]
    on_grid = np.abs(r["time"] - k * TAU) < 1e-9
    assert on_grid.sum() >= int(stop_time // shared) + 1


def braking_signal(at):
    return np.array([(0.0, V0), (at, 5.0), (200.0, 5.0)],
                    dtype=[("time", np.float64), ("leader_speed", np.float64)])


def test_a_braking_input_off_the_grid_is_sampled_at_the_next_instant(fmu_path, slave):
    n = 12
    params = dict(vehicles=n, sigma=0.0)
    outputs = [f"speed[{k}]" for k in range(n + 1)] + [f"position[{k}]" for k in range(n + 1)]
    # The reference: stepped at tau, each instant given the signal's value
    # there as soon as it is reached (V0 before 31 s, 5 m/s from 31 s on).
    s = slave()
    s.initialize(**params)
    ref = [s.reals(outputs)]
    for k in range(66):
        s.fmu.doStep(k * TAU, TAU)
        s.set(leader_speed=V0 if (k + 1) * TAU < 31.0 else 5.0)
        ref.append(s.reals(outputs))
    ref = np.array(ref)
    assert ref[20, 0] == V0 and ref[21, 0] == 5.0, "the instant at 31.5 s is the first at 5"
    # The leader moved at V0 up to 31.5 s, and at 5 m/s from there on.
    assert ref[22, n + 1] - ref[21, n + 1] == TAU * 5.0
    for interval in [0.5, 1.0, 1.5, 7.5]:
        r = fmpy.simulate_fmu(fmu_path, start_values=params, input=braking_signal(31.0),
                              stop_time=99.0, output_interval=interval, output=outputs)
        got = np.stack([r[o] for o in outputs], axis=1)
        assert np.array_equal(bits(got), bits(ref[instants(r["time"])])), interval
        # fmpy steps to the input event, wherever the interval puts its points.
        assert 31.0 in r["time"], interval


def test_another_time_gap_works_under_fmpys_defaults(fmu_path):
    # DefaultExperiment: stepSize 1.5 (the default time_gap), stopTime 600.
    r = fmpy.simulate_fmu(fmu_path, start_values={"time_gap": 1.0, "vehicles": 5},
                          output=["steps", "speed[5]"])
    assert r["time"][-1] == 600.0
    assert r["steps"][-1] == 600
    # Instants at every second: after the step to 1.5 s one has passed, after 3 s three.
    assert list(r["steps"][:3]) == [0, 1, 3]


def test_the_default_experiment_matches_the_default_time_gap(model_description):
    by_name = {v.name: v for v in model_description.modelVariables}
    assert float(model_description.defaultExperiment.stepSize) == float(by_name["time_gap"].start)


# ---- bounded work, steps that do not advance ------------------------------


def expect_error(s, call, text):
    with pytest.raises(FMICallException) as e:
        call()
    assert e.value.status == ERROR
    texts = s.messages.texts("logStatusError")
    assert any(text in t for t in texts), (text, texts)
    return next(t for t in texts if text in t)


def test_work_is_bounded_and_time_always_advances(slave):
    s = slave()
    s.initialize()
    expect_error(s, lambda: s.fmu.doStep(0.0, 1.5e19),
                 "kernel steps: allowed is at most max_kernel_steps = 10000000")
    s.fmu.reset()
    s.initialize(max_kernel_steps=100)
    s.fmu.doStep(0.0, 150.0)
    expect_error(s, lambda: s.fmu.doStep(150.0, 151.5), "needs 101 kernel steps")
    for h, text in [(0.0, "communicationStepSize = 0 is invalid"),
                    (-1.5, "communicationStepSize = -1.5 is invalid")]:
        s.fmu.reset()
        s.initialize()
        expect_error(s, lambda: s.fmu.doStep(0.0, h), text)
    s.fmu.reset()
    s.initialize(start_time=1e6)
    expect_error(s, lambda: s.fmu.doStep(1e6, 1e-11), "time + step == time")
    s.fmu.reset()
    s.initialize(start_time=1e9)
    expect_error(s, lambda: s.fmu.doStep(1e9 + 1e3, 1.5), "currentCommunicationPoint = ")
    s.fmu.reset()
    s.fmu.setupExperiment(startTime=1e20)
    s.fmu.enterInitializationMode()
    expect_error(s, s.fmu.exitInitializationMode, "startTime = 1e20 is too large")
    s.fmu.reset()
    s.set(time_gap=1e-9)
    s.fmu.enterInitializationMode()
    expect_error(s, s.fmu.exitInitializationMode, "time_gap = 1e-9 is invalid: allowed is 0.001 to 10")
    # Sixteen tiny steps then a normal one: the master's time and the FMU's agree.
    s.fmu.reset()
    s.initialize()
    t = 0.0
    for _ in range(16):
        s.fmu.doStep(t, 1e-10)
        t += 1e-10
    s.fmu.doStep(t, 1.5)
    assert s.integer("steps") == 1


# ---- start values are the values used -------------------------------------


@pytest.mark.parametrize("params", [{}, {"initial_spacing": 30.0}, {"road": 1},
                                    {"vehicles": 3, "time_gap": 1.0}])
def test_setting_every_input_to_its_start_changes_nothing(slave, model_description, params):
    inputs = [v for v in model_description.modelVariables if v.causality == "input"]
    assert [v.name for v in inputs] == ["leader_speed"]
    runs = []
    for set_starts in [False, True]:
        s = slave()
        s.fmu.setupExperiment(startTime=0.0)
        s.set(**params)
        if set_starts:
            s.set(**{v.name: float(v.start) for v in inputs})
        s.fmu.enterInitializationMode()
        s.fmu.exitInitializationMode()
        rows = []
        for k in range(40):
            if set_starts:
                s.set(**{v.name: float(v.start) for v in inputs})
            s.fmu.doStep(k * TAU, TAU)
            rows.append(s.reals(["speed[0]", "position[0]", "speed[1]", "position[1]"]))
        runs.append(s.fmu.serializeFMUstate(s.fmu.getFMUstate()))
        runs.append(np.array(rows))
    assert runs[0] == runs[2], "the same state, byte for byte"
    assert np.array_equal(bits(runs[1]), bits(runs[3]))


# ---- status getters (FMI 2.0 section 4.2.3) -------------------------------


def test_an_unavailable_status_kind_is_discard_and_leaves_the_state(slave):
    s = slave()
    s.initialize()
    s.fmu.doStep(0.0, TAU)
    f = s.fmu
    value = fmi2Integer()
    real = fmi2Real()
    for call in [lambda: f.fmi2GetIntegerStatus(f.component, 2, ctypes.byref(value)),
                 lambda: f.fmi2GetRealStatus(f.component, 0, ctypes.byref(real))]:
        with pytest.raises(FMICallException) as e:
            call()
        assert e.value.status == DISCARD
    assert f.fmi2GetRealStatus(f.component, 2, ctypes.byref(real)) == 0  # fmi2LastSuccessfulTime
    assert real.value == TAU
    # No error state: stepping goes on.
    f.doStep(TAU, TAU)
    assert s.integer("steps") == 2


# ---- messages ---------------------------------------------------------------


def test_messages_are_short(slave):
    s = slave()
    s.fmu.setupExperiment(startTime=0.0)
    s.set(placement=3, positions="1, x" * 250_000)
    s.fmu.enterInitializationMode()
    text = expect_error(s, s.fmu.exitInitializationMode, "positions = '1, x1, x")
    assert len(text) < 400, len(text)
    assert "(1000000 characters in all)" in text
    s.fmu.reset()
    s.set(time_gap=5e-324)
    s.fmu.enterInitializationMode()
    text = expect_error(s, s.fmu.exitInitializationMode, "time_gap = 5e-324 is invalid")
    assert len(text) < 200, text
    s.fmu.reset()
    s.initialize()
    text = expect_error(s, lambda: s.set(leader_speed=-5e-324), "leader_speed = -5e-324")
    s.fmu.reset()
    with pytest.raises(FMICallException):
        s.fmu.setupExperiment(startTime=0.0, stopTime=-1.0)
    assert any("stopTime = -1 is before startTime = 0" in t
               for t in s.messages.texts("logStatusError"))
