#!/usr/bin/env python3
"""The constant sigma with the same mean over the speeds actually visited (STUDIES.md §6).

    stopgo run studies/sigmav-ring.toml --run-index 0 --out out/sigmav-ring-run0
    python3 studies/visited_sigma.py out/sigmav-ring-run0/trajectories_sigma-*.csv

For each trajectories file of a sigma(v) table arm (the table is read from the file name,
`trajectories_sigma-0-0.1-25-0.35_MAV-5pct.csv` = points (0, 0.1) and (25, 0.35)) it
averages, over the vehicle-steps where the noise is drawn with a nonzero intensity (the
noisy kind HV, at every step t < horizon, at the speed v(t) the table is evaluated at,
docs/model.md §2.2): the speed, its standard deviation, sigma(v) (the matching constant)
and the root mean square of sigma(v). Constant-sigma files are skipped. Standard library
only.
"""

import csv
import re
import sys


def interp(points, v):
    """docs/model.md §2.2: linear between the points, held constant outside."""
    if v <= points[0][0]:
        return points[0][1]
    if v >= points[-1][0]:
        return points[-1][1]
    for (a, sa), (b, sb) in zip(points, points[1:]):
        if v <= b:
            return sa + (sb - sa) * (v - a) / (b - a)
    return points[-1][1]


def main():
    print("file\tnoisy_vehicle_steps\tmean_speed\tspeed_sd\tmean_sigma\trms_sigma")
    for path in sys.argv[1:]:
        m = re.search(r"sigma-([0-9.-]+)_", path)
        if m is None:
            sys.exit(f"{path}: no sigma table in the file name")
        nums = [float(x) for x in m.group(1).split("-")]
        if len(nums) < 4:
            continue  # a constant sigma
        points = list(zip(nums[0::2], nums[1::2]))
        rows = []
        with open(path, newline="") as f:
            for r in csv.DictReader(f):
                rows.append((float(r["time"]), r["kind"], float(r["speed"])))
        horizon = max(r[0] for r in rows)
        vs = [v for t, k, v in rows if k == "HV" and t < horizon - 1e-9]
        n = len(vs)
        mv = sum(vs) / n
        sd = (sum((v - mv) ** 2 for v in vs) / n) ** 0.5
        sig = [interp(points, v) for v in vs]
        ms = sum(sig) / n
        rms = (sum(s * s for s in sig) / n) ** 0.5
        print(f"{path}\t{n}\t{mv:.4f}\t{sd:.3f}\t{ms:.5f}\t{rms:.5f}")


if __name__ == "__main__":
    main()
