#!/usr/bin/env python3
"""The NumPy peer of stopgo's kernel, for the side-by-side throughput comparison.

A straightforward NumPy implementation of the model of docs/model.md §2-§5, vectorised over
Monte Carlo runs (state arrays of shape runs x N): the synchronous Newell step with white-noise
perception error, the speed clamps to [0, u0], the collision guard (on, l_min = 5 m), HV and MAV
kinds, uniform initial conditions, and random placement of the intelligent vehicles. Each step
also computes the ring's metric, the cross-vehicle speed standard deviation of every run, as the
stopgo side does.

It checks itself before timing anything (the comparison is worth something only if this is the
same model):
  * open road, all HV, constant-speed leader: the stationary speed std of follower n is
    sigma * sqrt(2 n) (docs/model.md §2, "sanity law");
  * the all-HV ring develops stop-and-go (the spread grows until speeds saturate in [0, u0]).

It then times the ring workload (default: 200 vehicles on 6 km, 100 runs x 2400 steps) on this
one process and prints vehicle-steps per second. Run with one BLAS thread
(OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1) and pinned to one core
(taskset -c 0); benches/compare.sh does both. The last line is machine-readable:
  numpy vehicle_steps_per_s=<float> spread_end=<float>

Noise comes from NumPy's own generator (PCG64 + ziggurat), not stopgo's xoshiro256++: results
agree with stopgo in distribution, not bit for bit.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

# docs/model.md §2.
FREE_FLOW_SPEED = 25.0  # u0, m/s
JAM_SPACING = 7.5  # s_j, m
TIME_GAP = 1.5  # tau, s; also the step
SIGMA = 0.25  # m/s, noisy kinds
MIN_SPACING = 5.0  # l_min of the guard, m


def equilibrium_speed(spacing: np.ndarray, out: np.ndarray) -> np.ndarray:
    """V(s) = min(u0, (s - s_j) / tau), not clamped below (the step clamps after the noise)."""
    np.subtract(spacing, JAM_SPACING, out=out)
    out /= TIME_GAP
    np.minimum(out, FREE_FLOW_SPEED, out=out)
    return out


class Ring:
    """`runs` independent rings of `vehicles` vehicles on `length` m, stepped together."""

    def __init__(self, runs: int, vehicles: int, length: float, mav_share: float, seed: int):
        self.length = length
        self.rng = np.random.default_rng(seed)
        placement_rng = np.random.default_rng(seed + 1)  # a separate stream, as in the model
        shape = (runs, vehicles)
        spacing0 = length / vehicles
        # Vehicles indexed front to back: x[n] = (N - 1 - n) * L / N, all at V(L / N).
        self.x = np.tile((vehicles - 1 - np.arange(vehicles)) * spacing0, (runs, 1)).astype(float)
        self.v = np.full(shape, min(FREE_FLOW_SPEED, max(0.0, (spacing0 - JAM_SPACING) / TIME_GAP)))
        self.mav = np.zeros(shape, dtype=bool)
        k = math.floor(mav_share * vehicles + 0.5)  # round half away from zero, as the model says
        for r in range(runs):  # uniform without replacement, redrawn per run
            self.mav[r, placement_rng.choice(vehicles, size=k, replace=False)] = True
        self.any_mav = bool(k)
        self.noise_scale = np.where(self.mav, 0.0, SIGMA)  # MAV is automated: no error
        self.guard_activations = 0
        # Work arrays, allocated once.
        self.s = np.empty(shape)
        self.desired = np.empty(shape)
        self.target = np.empty(shape)
        self.bound = np.empty(shape)
        self.xi = np.empty(shape)
        self.capped = np.empty(shape, dtype=bool)

    def spacings(self) -> np.ndarray:
        """s[n] = x[n-1] - x[n]; vehicle 0 follows vehicle N-1 across the seam: + L."""
        s = self.s
        np.subtract(self.x[:, :-1], self.x[:, 1:], out=s[:, 1:])
        np.subtract(self.x[:, -1], self.x[:, 0], out=s[:, 0])
        s[:, 0] += self.length
        return s

    def step(self) -> None:
        """One synchronous step of tau: everything below reads the state at t."""
        s = self.spacings()
        desired = self.desired
        if self.any_mav:
            # MAV: (s[n] + s[n-1]) / 2, s[n-1] of vehicle 0 being s[N-1] on the ring.
            np.add(s, np.roll(s, 1, axis=1), out=desired)
            desired *= 0.5
            np.copyto(desired, s, where=~self.mav)
        else:
            np.copyto(desired, s)
        target = equilibrium_speed(desired, self.target)
        # One standard normal per vehicle per step whether or not it is noisy.
        self.rng.standard_normal(out=self.xi)
        self.xi *= self.noise_scale
        target += self.xi
        np.clip(target, 0.0, FREE_FLOW_SPEED, out=target)
        # Collision guard: v <= max(0, (s - l_min) / tau), activations counted.
        np.subtract(s, MIN_SPACING, out=self.bound)
        self.bound /= TIME_GAP
        np.maximum(self.bound, 0.0, out=self.bound)
        np.greater(target, self.bound, out=self.capped)
        self.guard_activations += int(np.count_nonzero(self.capped))
        np.minimum(target, self.bound, out=self.v)
        # x(t + tau) = x(t) + tau * v(t + tau)
        self.x += TIME_GAP * self.v

    def speed_spread(self) -> np.ndarray:
        """Per run: population std of speed across the vehicles (the ring's metric)."""
        return self.v.std(axis=1)


def open_road_speed_std(runs: int, followers: int, steps: int, warmup: int, seed: int) -> np.ndarray:
    """All-HV platoon behind a constant-speed leader (docs/model.md §5: s0 = 22 m).

    Returns, per follower n = 1..N, the mean over runs of the population std of its speed over
    steps [warmup, steps].
    """
    rng = np.random.default_rng(seed)
    spacing0 = 22.0
    speed0 = (spacing0 - JAM_SPACING) / TIME_GAP
    leader = np.full(runs, followers * spacing0)
    x = np.tile((followers - 1 - np.arange(followers)) * spacing0, (runs, 1)).astype(float)
    v = np.full((runs, followers), speed0)
    s = np.empty_like(x)
    total = np.zeros_like(x)
    total_sq = np.zeros_like(x)
    count = 0
    for k in range(1, steps + 1):
        s[:, 0] = leader - x[:, 0]
        np.subtract(x[:, :-1], x[:, 1:], out=s[:, 1:])
        target = np.minimum(FREE_FLOW_SPEED, (s - JAM_SPACING) / TIME_GAP)
        target += SIGMA * rng.standard_normal(x.shape)
        v = np.minimum(np.clip(target, 0.0, FREE_FLOW_SPEED), np.maximum(0.0, (s - MIN_SPACING) / TIME_GAP))
        x += TIME_GAP * v
        leader += TIME_GAP * speed0
        if k >= warmup:
            total += v
            total_sq += v * v
            count += 1
    mean = total / count
    var = np.maximum(total_sq / count - mean * mean, 0.0)
    return np.sqrt(var).mean(axis=0)


def self_check(seed: int) -> bool:
    """The sanity law and ring stop-and-go; prints each figure and returns whether all hold."""
    ok = True
    followers = 40
    std = open_road_speed_std(runs=200, followers=followers, steps=3000, warmup=200, seed=seed)
    print("self-check: open road, all HV, stationary speed std of follower n vs sigma*sqrt(2n)")
    for n in (1, 2, 5, 10, 20, 40):
        expected = SIGMA * math.sqrt(2 * n)
        ratio = std[n - 1] / expected
        good = abs(ratio - 1.0) < 0.05
        ok &= good
        print(f"  n={n:3d}  measured {std[n - 1]:.4f}  law {expected:.4f}  ratio {ratio:.3f}  {'ok' if good else 'FAIL'}")
    ring = Ring(runs=20, vehicles=200, length=6000.0, mav_share=0.0, seed=seed)
    for _ in range(2400):
        ring.step()
    spread = float(ring.speed_spread().mean())
    stopped = float((ring.v == 0.0).mean())
    good = spread > 3.0 and float(ring.v.min()) >= 0.0 and float(ring.v.max()) <= FREE_FLOW_SPEED
    ok &= good
    print(f"self-check: ring 6 km, 200 HV, after 2400 steps: cross-vehicle speed std {spread:.2f} m/s "
          f"(starts at 0), stopped fraction {stopped:.3f}  {'ok' if good else 'FAIL'}")
    return ok


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument("--vehicles", type=int, default=200)
    parser.add_argument("--length", type=float, default=6000.0, help="ring length, m")
    parser.add_argument("--steps", type=int, default=2400)
    parser.add_argument("--mav", type=float, default=0.0, help="MAV market penetration rate")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--repeat", type=int, default=1, help="time this many batches, keep the best")
    parser.add_argument("--no-check", action="store_true", help="skip the model self-check")
    parser.add_argument("--check-only", action="store_true", help="run the self-check, time nothing")
    args = parser.parse_args()

    if not args.no_check and not self_check(args.seed):
        print("self-check FAILED: not timing a wrong model", file=sys.stderr)
        return 1
    if args.check_only:
        return 0

    best = math.inf
    for _ in range(max(1, args.repeat)):
        ring = Ring(args.runs, args.vehicles, args.length, args.mav, args.seed)
        start = time.perf_counter()
        for _ in range(args.steps):
            ring.step()
            spread = ring.speed_spread()
        best = min(best, time.perf_counter() - start)
    vehicle_steps = args.runs * args.vehicles * args.steps
    rate = vehicle_steps / best
    print(f"numpy {np.__version__}: ring {args.length:g} m, {args.vehicles} vehicles, MAV share {args.mav:g}, "
          f"{args.runs} runs x {args.steps} steps in {best:.3f} s (best of {max(1, args.repeat)}); "
          f"guard activations {ring.guard_activations}")
    print(f"numpy vehicle_steps_per_s={rate:.4e} spread_end={float(spread.mean()):.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
