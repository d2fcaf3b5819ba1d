"""stopgo-fmi3.fmu, the FMI 3.0 co-simulation FMU, under fmpy: validity, the
description generated from the same variable table as stopgo.fmu (arrays
sized by the structural parameter `vehicles`), simulation on both roads with
output intervals on and off the kernel's step, the leader input, FMU states
(also in a new process, and the same bytes as FMI 2's), bad calls, and bit
identity with stopgo.fmu and with `stopgo run`.

Both FMUs are built by `bash fmu/build.sh` (the `fmu_path` fixture runs
it); STOPGO_FMU3 names an already built FMI 3 FMU instead.
"""

import csv
import ctypes
import os
import pathlib
import re
import subprocess
import sys
import textwrap

import fmpy
import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Slave, fmi3Float64, fmi3ValueReference
from fmpy.validation import validate_fmu
from conftest import instances

TAU = 1.5
V0 = (22.0 - 7.5) / 1.5  # V(s0) for the default open road
ERROR = 3
ARRAYS = ["position", "speed", "spacing", "speed_std", "vehicle_kind"]


def bits(values):
    return np.asarray(values, dtype=np.float64).view(np.uint64)


@pytest.fixture(scope="session")
def fmu3_path(fmu_path):
    given = os.environ.get("STOPGO_FMU3")
    path = pathlib.Path(given) if given else pathlib.Path(fmu_path).with_name("stopgo-fmi3.fmu")
    assert path.is_file(), f"no FMI 3 FMU at {path} (fmu/build.sh builds it)"
    return str(path)


@pytest.fixture(scope="session")
def md3(fmu3_path):
    return read_model_description(fmu3_path)


@pytest.fixture(scope="session")
def unzipped3(fmu3_path, tmp_path_factory):
    return extract(fmu3_path, unzipdir=str(tmp_path_factory.mktemp("stopgo_fmi3")))


def sized(fmu3_path, vehicles):
    """The FMI 3 description with `vehicles` as the structural parameter's
    start: fmpy sizes the arrays it records from that start value, so a
    simulate_fmu call that sets `vehicles` passes this description too."""
    md = read_model_description(fmu3_path)
    for v in md.modelVariables:
        if v.name == "vehicles":
            v.start = str(vehicles)
        if v.dimensions:
            v.shape = (vehicles,)
    return md


class Slave3:
    """One instance through fmpy's FMU3Slave, with a capturing logger and
    helpers addressed by variable name."""

    def __init__(self, md, unzipdir, name="stopgo3", logging_on=False):
        self.vars = {v.name: v for v in md.modelVariables}
        self.messages = []

        def log(env, status, category, message):
            self.messages.append((status, category.decode(), message.decode()))

        self.fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzipdir,
                             modelIdentifier=md.coSimulation.modelIdentifier,
                             instanceName=name)
        self.fmu.instantiate(loggingOn=logging_on, logMessage=log)
        self.freed = False

    def vr(self, name):
        return self.vars[name].valueReference

    def set(self, **values):
        for name, value in values.items():
            v = self.vars[name]
            setter = getattr(self.fmu, "set" + v.type)
            setter([v.valueReference], [value])

    def initialize(self, start_time=0.0, **params):
        self.set(**params)
        self.fmu.enterInitializationMode(startTime=start_time)
        self.fmu.exitInitializationMode()

    def get(self, name, n=None):
        v = self.vars[name]
        return getattr(self.fmu, "get" + v.type)([v.valueReference], nValues=n)

    def errors(self):
        return [t for (_, c, t) in self.messages if c == "logStatusError"]

    def free(self):
        self.freed = True
        self.fmu.freeInstance()


@pytest.fixture
def slave3(md3, unzipped3):
    yield from instances(Slave3, md3, unzipped3)


# ---- the archive and its description -----------------------------------------


def test_fmpy_validate_finds_no_problem(fmu3_path):
    assert validate_fmu(fmu3_path) == []


def test_fmutool_check_reports_no_problem(fmu3_path):
    fmutool = pathlib.Path(sys.executable).with_name("fmutool")
    done = subprocess.run([str(fmutool), "-input", fmu3_path, "-check"], capture_output=True,
                          text=True)
    out = done.stdout + done.stderr
    assert done.returncode == 0, out
    assert "This FMU seems to be compliant with FMI-3.0" in out, out
    assert "No semantic error against the FMI-3 standard" in out, out
    assert not re.search(r"^\s*(ERROR|WARNING)", out, re.MULTILINE), out


def test_the_archive_holds_the_three_platforms(fmu3_path):
    import zipfile

    names = set(zipfile.ZipFile(fmu3_path).namelist())
    for binary in ["binaries/x86_64-linux/stopgo.so", "binaries/aarch64-linux/stopgo.so",
                   "binaries/x86_64-windows/stopgo.dll"]:
        assert binary in names, binary


def test_one_table_two_descriptions(md3, model_description):
    """Every FMI 2 scalar is in FMI 3 with its value reference, start and
    causality; each per-vehicle block of 401 FMI 2 scalars is one FMI 3 array
    at the block's first value reference, sized by `vehicles`."""
    assert md3.fmiVersion == "3.0" and model_description.fmiVersion == "2.0"
    v3 = {v.name: v for v in md3.modelVariables}
    types = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}
    blocks = {}
    for v in model_description.modelVariables:
        m = re.fullmatch(r"(\w+)\[(\d+)\]", v.name)
        if m and m.group(1) in ARRAYS:
            blocks.setdefault(m.group(1), []).append(v)
            continue
        w = v3[v.name]
        assert w.valueReference == v.valueReference, v.name
        if v.name == "vehicles":
            assert (w.type, w.causality) == ("UInt64", "structuralParameter")
        else:
            assert w.type == types[v.type], v.name
            assert w.causality == v.causality, v.name
        assert w.variability == v.variability, v.name
        assert (w.start is None) == (v.start is None), v.name
        if v.start is not None:
            assert str(w.start) == str(v.start), v.name
    assert sorted(blocks) == sorted(ARRAYS)
    for name, elements in blocks.items():
        a = v3[name]
        assert len(elements) == 401
        assert a.valueReference == elements[0].valueReference
        assert [d.valueReference for d in a.dimensions] == [v3["vehicles"].valueReference]
        assert a.shape == (int(v3["vehicles"].start),)
        assert a.causality == elements[0].causality
    assert v3["time"].causality == "independent"
    extra = set(v3) - {v.name for v in model_description.modelVariables} - set(ARRAYS)
    assert extra == {"time"}


# ---- simulation: FMI 3 = FMI 2 = CLI -----------------------------------------

FOLLOWERS = 20
OPEN = dict(road=0, vehicles=FOLLOWERS, kind=2, mpr=0.1, placement=1, seed_lo=17, run_index=4)
RING = dict(road=1, vehicles=FOLLOWERS, ring_length=300.0, kind=4, mpr=0.2, placement=0,
            seed_lo=5)


@pytest.mark.parametrize("params", [OPEN, RING], ids=["open", "ring"])
@pytest.mark.parametrize("interval", [0.5, 1.0, 1.5, 7.5])
def test_simulate_fmu_gives_fmi2s_bits(fmu_path, fmu3_path, params, interval):
    n = params["vehicles"]
    # FMI 2 element k is vehicle k: the open road's leader is element 0 there.
    first = 1 if params["road"] == 0 else 0
    stop = 601.0
    r3 = fmpy.simulate_fmu(fmu3_path, model_description=sized(fmu3_path, n), start_values=params,
                           stop_time=stop, output_interval=interval, output=ARRAYS + ["steps"])
    out2 = [f"{a}[{k}]" for a in ARRAYS for k in range(first, first + n)] + ["steps"]
    r2 = fmpy.simulate_fmu(fmu_path, start_values=params, stop_time=stop,
                           output_interval=interval, output=out2)
    assert r3["time"][-1] == stop and np.array_equal(r3["time"], r2["time"])
    for a in ARRAYS[:4]:
        got = r3[a]
        assert got.shape == (len(r3), n)
        want = np.stack([r2[f"{a}[{k}]"] for k in range(first, first + n)], axis=1)
        assert np.array_equal(bits(got), bits(want)), a
    kinds = np.stack([r2[f"vehicle_kind[{k}]"] for k in range(first, first + n)], axis=1)
    assert np.array_equal(r3["vehicle_kind"], kinds)
    assert (kinds != 0).any(), "an intelligent vehicle, or the kind check says little"
    assert np.array_equal(r3["steps"], r2["steps"])
    assert r3["steps"][-1] == int(stop / TAU + 1e-9)


def test_a_braking_input_gives_fmi2s_bits(fmu_path, fmu3_path):
    n = 12
    params = dict(vehicles=n, sigma=0.0)
    signal = np.array([(0.0, V0), (31.0, 5.0), (200.0, 5.0)],
                      dtype=[("time", np.float64), ("leader_speed", np.float64)])
    for interval in [0.5, 1.5, 7.5]:
        r3 = fmpy.simulate_fmu(fmu3_path, model_description=sized(fmu3_path, n),
                               start_values=params, input=signal, stop_time=99.0,
                               output_interval=interval, output=["speed", "position"])
        r2 = fmpy.simulate_fmu(fmu_path, start_values=params, input=signal, stop_time=99.0,
                               output_interval=interval,
                               output=[f"speed[{k}]" for k in range(1, n + 1)]
                               + [f"position[{k}]" for k in range(1, n + 1)])
        assert 31.0 in r3["time"], interval
        for a in ["speed", "position"]:
            want = np.stack([r2[f"{a}[{k}]"] for k in range(1, n + 1)], axis=1)
            assert np.array_equal(bits(r3[a]), bits(want)), (a, interval)
        # The braking reached the platoon's head.
        assert r3["speed"][-1][0] == 5.0


# The scenarios of test_fmu.py's FMI 2 comparison with the CLI, through FMI 3.
from test_fmu import SCENARIOS, toml_value  # noqa: E402


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_fmi3_and_stopgo_run_give_the_same_bits(name, slave3, stopgo_exe, tmp_path):
    cli, params = SCENARIOS[name]
    seed = 0x1234_5678_9ABC_DEF0  # above 2^32: both halves matter
    scenario = tmp_path / f"{name}.toml"
    scenario.write_text("".join(f"{k} = {toml_value(v)}\n" for k, v in cli.items()))
    done = subprocess.run(
        [str(stopgo_exe), "run", str(scenario), "--seed", str(seed), "--run-index", "3",
         "--out", str(tmp_path / "out")], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    (csv_path,) = sorted((tmp_path / "out").glob("*trajectories*.csv"))
    rows = list(csv.DictReader(csv_path.open()))

    to_i32 = lambda u: u - (1 << 32) if u >= 1 << 31 else u
    s = slave3()
    n = params["vehicles"]
    s.initialize(seed_hi=to_i32(seed >> 32), seed_lo=to_i32(seed & 0xFFFF_FFFF), run_index=3,
                 **{k: v for k, v in params.items()})
    steps = int(cli["horizon"] / TAU)
    got = [s.get("position", n) + s.get("speed", n)]
    for k in range(steps):
        s.fmu.doStep(k * TAU, TAU)
        got.append(s.get("position", n) + s.get("speed", n))
    got = np.array(got)

    # CLI vehicle numbers: array element j is vehicle j on the ring, j + 1 on the open road.
    first = 1 if params["road"] == 0 else 0
    want = np.full((steps + 1, 2 * n), np.nan)
    for row in rows:
        v = int(row["vehicle"]) - first
        if 0 <= v < n:
            t = int(round(float(row["time"]) / TAU))
            want[t, v] = float(row["position"])
            want[t, n + v] = float(row["speed"])
    assert not np.isnan(want).any()
    assert np.array_equal(bits(got), bits(want))
    kinds = {int(r["vehicle"]): r["kind"] for r in rows if float(r["time"]) == 0.0}
    codes = ["HV", "AV", "MAV", "PCV", "PCAV", "FCV", "FCAV"]
    assert [codes[c] for c in s.get("vehicle_kind", n)] == [kinds[j + first] for j in range(n)]


# ---- FMU states -----------------------------------------------------------------


def steps3(s, t, count, n):
    rows = []
    for _ in range(count):
        s.fmu.doStep(t, TAU)
        t += TAU
        rows.append(s.get("speed", n) + s.get("position", n) + s.get("mean_speed"))
    return np.array(rows)


def test_state_round_trip_and_a_new_process(slave3, slave, fmu3_path, tmp_path):
    ring = dict(road=1, vehicles=60, ring_length=900.0)
    s = slave3()
    s.initialize(**ring)
    for i in range(20):
        s.fmu.doStep(i * TAU, TAU)
    state = s.fmu.getFMUState()
    first = steps3(s, 30.0, 30, 60)
    s.fmu.setFMUState(state)
    assert np.array_equal(bits(steps3(s, 30.0, 30, 60)), bits(first))
    serialized = s.fmu.serializeFMUState(state)
    assert serialized[:8] == b"STOPGOfm"
    s.fmu.freeFMUState(state)

    # The FMI 2 FMU in the same state serializes the same bytes: one format.
    s2 = slave()
    s2.initialize(**ring)
    for i in range(20):
        s2.fmu.doStep(i * TAU, TAU)
    assert bytes(s2.fmu.serializeFMUstate(s2.fmu.getFMUstate())) == bytes(serialized)

    # Another instance with another vehicle count takes the whole state over,
    # arrays resized.
    other = slave3(name="other")
    other.initialize(vehicles=5)
    other.fmu.setFMUState(other.fmu.deserializeFMUState(serialized))
    assert other.get("vehicles") == [60]
    assert np.array_equal(bits(steps3(other, 30.0, 30, 60)), bits(first))

    # A new process restores it too.
    (tmp_path / "state.bin").write_bytes(bytes(serialized))
    script = textwrap.dedent(f"""
        import sys, numpy as np
        sys.path.insert(0, {str(pathlib.Path(__file__).parent)!r})
        from fmpy import read_model_description, extract
        from test_fmu3 import Slave3, steps3
        md = read_model_description({fmu3_path!r})
        s = Slave3(md, extract({fmu3_path!r}))
        s.initialize()
        st = s.fmu.deserializeFMUState(open({str(tmp_path / 'state.bin')!r}, 'rb').read())
        s.fmu.setFMUState(st)
        np.save({str(tmp_path / 'rows.npy')!r}, steps3(s, 30.0, 30, 60))
        s.free()
    """)
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert np.array_equal(bits(np.load(tmp_path / "rows.npy")), bits(first))


def test_a_corrupt_state_is_refused(slave3):
    s = slave3()
    s.initialize()
    good = bytearray(s.fmu.serializeFMUState(s.fmu.getFMUState()))
    good[40] ^= 1
    with pytest.raises(FMICallException) as e:
        s.fmu.deserializeFMUState(bytes(good))
    assert e.value.status == ERROR
    assert any("CRC" in t or "checksum" in t for t in s.errors()), s.errors()


# ---- bounds, errors and the FMI 3 specifics ---------------------------------


def expect_error(s, call, text):
    with pytest.raises(FMICallException) as e:
        call()
    assert e.value.status == ERROR
    assert any(text in t for t in s.errors()), (text, s.errors())


def test_array_counts_types_and_bounds_are_checked(slave3):
    s = slave3()
    s.initialize(vehicles=7, road=1)
    assert len(s.get("speed", 7)) == 7
    expect_error(s, lambda: s.get("speed", 8),
                 "fmi3GetFloat64: nValues = 8 is invalid: the value references have 7 values")
    s.fmu.reset()
    s.initialize(vehicles=7)
    # Scalars and arrays in one call: 1 + 7 + 1 values.
    vr = [s.vr("mean_speed"), s.vr("speed"), s.vr("speed_spread")]
    assert len(s.fmu.getFloat64(vr, nValues=9)) == 9
    expect_error(s, lambda: s.fmu.getInt32([s.vr("vehicles")]),
                 "vehicles is a UInt64 variable: it cannot be accessed as Int32")
    expect_error(s, lambda: s.fmu.getFloat32([s.vr("sigma")]),
                 "sigma is a Float64 variable: it cannot be accessed as Float32")
    s.fmu.reset()
    expect_error(s, lambda: s.fmu.setFloat64([s.vr("speed")], [1.0]),
                 "speed cannot be set: it is computed by the FMU")
    s.fmu.reset()
    s.set(vehicles=401)
    s.fmu.enterInitializationMode()
    expect_error(s, s.fmu.exitInitializationMode, "vehicles = 401 is invalid")
    s.fmu.reset()
    expect_error(s, lambda: s.fmu.setUInt64([s.vr("vehicles")], [1 << 40]),
                 "vehicles = 1099511627776 is invalid: allowed is 1 to 400")


def test_configuration_mode_sets_structural_parameters_only(slave3):
    s = slave3()
    expect_error(s, s.fmu.exitConfigurationMode,
                 "fmi3ExitConfigurationMode is not allowed in state instantiated")
    s.fmu.reset()
    s.fmu.enterConfigurationMode()
    s.set(vehicles=9)
    expect_error(s, lambda: s.set(sigma=0.1),
                 "sigma cannot be set: only structural parameters can be set in configuration mode")
    s.fmu.reset()
    s.fmu.enterConfigurationMode()
    s.set(vehicles=9)
    expect_error(s, lambda: s.fmu.enterInitializationMode(),
                 "fmi3EnterInitializationMode is not allowed in state configurationMode")
    s.fmu.reset()
    s.fmu.enterConfigurationMode()
    s.set(vehicles=9)
    # Configuration mode reads parameters back, not what the FMU computes.
    assert s.fmu.getUInt64([s.vr("vehicles")]) == [9]
    assert s.get("sigma") == [0.25]
    expect_error(s, lambda: s.get("speed", 9),
                 "speed cannot be read: only parameters can be read in configuration mode")
    s.fmu.reset()
    s.fmu.enterConfigurationMode()
    s.set(vehicles=9)
    s.fmu.exitConfigurationMode()
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()
    assert len(s.get("position", 9)) == 9


def test_do_step_reports_and_unsupported_functions_refuse(slave3):
    s = slave3()
    s.initialize()
    event, terminate, early, last = s.fmu.doStep(0.0, 2.0)
    assert (event, terminate, early, last) == (False, False, False, 2.0)
    assert s.get("steps") == [1] and s.get("time") == [2.0]
    f = s.fmu
    vr = (fmi3ValueReference * 1)(s.vr("mean_speed"))
    out = (fmi3Float64 * 1)()
    seed = (fmi3Float64 * 1)(1.0)
    with pytest.raises(FMICallException) as e:
        f.fmi3GetDirectionalDerivative(f.component, vr, 1, vr, 1, seed, 1, out, 1)
    assert e.value.status == ERROR
    assert any("fmi3GetDirectionalDerivative is not supported" in t for t in s.errors())
    # Out of the error state through reset, and on again.
    s.fmu.reset()
    s.initialize()
    s.fmu.doStep(0.0, TAU)
    assert s.get("steps") == [1]
    expect_error(s, lambda: s.fmu.doStep(0.0, TAU), "currentCommunicationPoint = 0")


def test_a_wrong_token_is_refused(md3, unzipped3):
    messages = []
    fmu = FMU3Slave(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=unzipped3,
                    modelIdentifier="stopgo", instanceName="wrong")
    with pytest.raises(Exception, match="Failed to instantiate"):
        fmu.instantiate(logMessage=lambda env, st, cat, msg: messages.append(msg.decode()))
    assert any("instantiationToken" in m for m in messages), messages
    assert md3.guid != "{00000000-0000-0000-0000-000000000000}"


def test_the_old_boolean_guard_works_in_fmi3_too(slave3):
    s = slave3()
    s.fmu.setBoolean([s.vr("guard")], [False])
    s.fmu.enterInitializationMode()
    assert s.fmu.getBoolean([s.vr("guard")]) == [False]
    assert s.get("guard") == [2], "false is off"


# ---- the README's examples ----------------------------------------------------


def test_the_readmes_fmpy_examples_run_and_agree(fmu_path, tmp_path):
    readme = (pathlib.Path(__file__).resolve().parents[2] / "README.md").read_text()
    section = readme[readme.index("## FMU"):readme.index("### FMU parameters")]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    assert len(blocks) == 2, "one fmpy example per FMI version"
    fmus = str(pathlib.Path(fmu_path).parent) + "/"
    printed = []
    for i, code in enumerate(blocks):
        assert ("stopgo-fmi3.fmu" in code) == (i == 1)
        script = tmp_path / f"example{i}.py"
        script.write_text(code.replace("target/fmu/", fmus))
        done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
        printed.append(done.stdout.split())
    assert len(printed[0]) == 2 and printed[0] == printed[1], printed
