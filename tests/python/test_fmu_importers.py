"""stopgo.fmu under two more importers, libcosim (`libcosimpy`) and Ecos
(`ecospy`), compared bit for bit with fmpy on both roads.

Both importers ignore FMI Enumeration variables, which is why every choice
parameter (road, kind, placement, group_aggregation) is an Integer code: the
ring of MAVs placed evenly below is set through them and must run as such.
`scripts/fmu_importers.sh` installs the two packages (and Debian's libtbb12,
which Ecos needs); a missing importer fails these tests, it never skips them.
"""

import numpy as np
import pytest

from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave
from ecospy import EcosSimulation, EcosSimulationStructure
from ecospy.lib import EcosLib

TAU = 1.5
STEPS = 80

# The kernel's kind codes, as the `kind` parameter's description lists them.
HV, MAV, PCV = 0, 2, 3

ROADS = {
    # A ring of MAVs, evenly placed, with a two-point sigma(v) table.
    "ring_mav_even": {"road": 1, "vehicles": 60, "ring_length": 1500.0, "kind": MAV, "mpr": 0.1,
                      "placement": 1, "seed_lo": 5, "run_index": 2, "sigma_points": 2,
                      "sigma_speed[1]": 20.0, "sigma_value[1]": 0.6},
    # An open road of partially connected vehicles, evenly placed, under the
    # conservative guard (code 1).
    "open_pcv_even": {"road": 0, "vehicles": 30, "kind": PCV, "mpr": 0.2, "placement": 1,
                      "seed_lo": 9, "guard": 1},
}


def vehicles_of(params):
    n = params["vehicles"]
    return range(n + 1) if params["road"] == 0 else range(n)


def observed(params):
    ks = vehicles_of(params)
    return ([f"speed[{k}]" for k in ks] + [f"position[{k}]" for k in ks]
            + ["speed_spread", "mean_speed"])


def bits(rows):
    return np.asarray(rows, dtype=np.float64).view(np.uint64)


def run_fmpy(slave, params):
    s = slave()
    s.initialize(**params)
    names = observed(params)
    rows = [s.reals(names)]
    for k in range(STEPS):
        s.fmu.doStep(k * TAU, TAU)
        rows.append(s.reals(names))
    kinds = [s.integer(f"vehicle_kind[{k}]") for k in vehicles_of(params)]
    return np.array(rows), kinds


def run_libcosim(fmu_path, model_description, params):
    log_output_level(CosimLogLevel.WARNING)
    vr = {v.name: v.valueReference for v in model_description.modelVariables}
    execution = CosimExecution.from_step_size(step_size=int(TAU * 1e9))  # nanoseconds
    index = execution.add_local_slave(CosimLocalSlave(fmu_path=fmu_path, instance_name="stopgo"))
    for name, value in params.items():
        if isinstance(value, float):
            assert execution.real_initial_value(index, vr[name], value)
        else:
            assert execution.integer_initial_value(index, vr[name], value)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    refs = [vr[n] for n in observed(params)]
    kind_refs = [vr[f"vehicle_kind[{k}]"] for k in vehicles_of(params)]
    rows = []
    for _ in range(STEPS):
        assert execution.step()
        rows.append(observer.last_real_values(index, refs))
    kinds = observer.last_integer_values(index, kind_refs)
    status = execution.status()
    assert status.current_time == STEPS * int(TAU * 1e9)
    return np.array(rows), list(kinds)


def run_ecos(fmu_path, params):
    EcosLib.set_log_level("warn")
    structure = EcosSimulationStructure()
    structure.add_model("stopgo", fmu_path)
    structure.add_parameter_set("scenario", {f"stopgo::{k}": v for k, v in params.items()})
    sim = EcosSimulation(structure=structure, step_size=TAU)
    assert sim.init(parameter_set="scenario")
    names = observed(params)
    rows = [[sim.get_real(f"stopgo::{n}") for n in names]]
    for k in range(STEPS):
        t = sim.step()
        assert t == pytest.approx((k + 1) * TAU, rel=1e-12)
        rows.append([sim.get_real(f"stopgo::{n}") for n in names])
    kinds = [sim.get_integer(f"stopgo::vehicle_kind[{k}]") for k in vehicles_of(params)]
    sim.terminate()
    return np.array(rows), kinds


def even_slots(n, k):
    """docs/model.md §6, even placement: the j-th of k at floor((2j + 1) n / (2k))."""
    return {(2 * j + 1) * n // (2 * k) for j in range(k)}


@pytest.mark.parametrize("road", sorted(ROADS))
def test_the_guard_and_sigma_codes_matter(road, slave):
    """The comparisons below would be weak if the guard code or the sigma
    table changed nothing: without them the runs differ."""
    params = ROADS[road]
    plain = {k: v for k, v in params.items() if not k.startswith(("sigma", "guard"))}
    assert plain != params
    assert not np.array_equal(bits(run_fmpy(slave, params)[0]), bits(run_fmpy(slave, plain)[0]))


@pytest.mark.parametrize("road", sorted(ROADS))
def test_libcosim_gives_fmpys_bits(road, slave, fmu_path, model_description):
    params = ROADS[road]
    reference, kinds = run_fmpy(slave, params)
    rows, cosim_kinds = run_libcosim(fmu_path, model_description, params)
    # libcosim records after each step; fmpy's first row is the initial state.
    assert np.array_equal(bits(rows), bits(reference[1:]))
    assert cosim_kinds == kinds


@pytest.mark.parametrize("road", sorted(ROADS))
def test_ecos_gives_fmpys_bits(road, slave, fmu_path):
    params = ROADS[road]
    reference, kinds = run_fmpy(slave, params)
    rows, ecos_kinds = run_ecos(fmu_path, params)
    assert np.array_equal(bits(rows), bits(reference))
    assert ecos_kinds == kinds


def check_ring_of_even_mavs(kinds, rows, params):
    n = params["vehicles"]
    mavs = {k for k, code in enumerate(kinds) if code == MAV}
    assert mavs == even_slots(n, round(params["mpr"] * n)), sorted(mavs)
    assert all(code == HV for k, code in enumerate(kinds) if k not in mavs)
    # A ring has no leader: vehicle 0 is a simulated vehicle (kind not -1),
    # and the road is n vehicles long (slot n is unused, NaN).
    assert kinds[0] != -1
    speeds = rows[:, :n]
    assert np.isfinite(speeds).all()
    # Stop-and-go builds up: the spread grows from the uniform start.
    spread = rows[:, -2]
    assert spread[-1] > spread[0]


def test_a_ring_of_even_mavs_set_from_libcosim_runs_as_such(fmu_path, model_description, slave):
    params = ROADS["ring_mav_even"]
    rows, kinds = run_libcosim(fmu_path, model_description, params)
    check_ring_of_even_mavs(kinds, rows, params)
    # Had the codes been ignored, this would be an all-HV open road of 100.
    vr = {v.name: v.valueReference for v in model_description.modelVariables}
    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_step_size(step_size=int(TAU * 1e9))
    index = execution.add_local_slave(CosimLocalSlave(fmu_path=fmu_path, instance_name="check"))
    for name in ["road", "kind", "placement", "vehicles"]:
        assert execution.integer_initial_value(index, vr[name], params[name])
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    assert execution.step()
    road, kind, placement, slot60 = observer.last_integer_values(
        index, [vr["road"], vr["kind"], vr["placement"], vr["vehicle_kind[60]"]])
    assert (road, kind, placement, slot60) == (1, MAV, 1, -1)


def test_a_ring_of_even_mavs_set_from_ecos_runs_as_such(fmu_path):
    params = ROADS["ring_mav_even"]
    rows, kinds = run_ecos(fmu_path, params)
    check_ring_of_even_mavs(kinds, rows, params)
