"""fmpy's simulate_fmu wall time for stopgo.fmu on the 6 km ring with 200
vehicles over 3600 s (2400 steps of tau = 1.5 s), best of three runs, once
recording every output (fmpy's default) and once recording one metric.

    bash fmu/build.sh && .venv/bin/python benches/fmu_simulate.py [FMU]
"""

import sys
import time

import fmpy

fmu = sys.argv[1] if len(sys.argv) > 1 else "target/fmu/stopgo.fmu"
start_values = {"road": 1, "vehicles": 200, "ring_length": 6000.0}
outputs = [v for v in fmpy.read_model_description(fmu).modelVariables if v.causality == "output"]
cases = {
    f"every output recorded ({len(outputs)} variables)": None,
    "speed_spread only": ["speed_spread"],
}
for label, output in cases.items():
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        result = fmpy.simulate_fmu(
            fmu,
            start_values=start_values,
            stop_time=3600.0,
            output_interval=1.5,
            output=output,
        )
        best = min(best, time.perf_counter() - t0)
    assert len(result) == 2401, len(result)
    print(f"fmpy simulate_fmu, 6 km ring, 200 vehicles, 3600 s, {label}: {best:.3f} s "
          f"(best of 3; last speed_spread {result['speed_spread'][-1]:.3f} m/s)")
