#!/usr/bin/env python3
"""Summarises the studies of STUDIES.md from the CSVs that `stopgo mc` wrote.

    python3 studies/summarize.py out/studies studies/summary [--revision REV] [--threads N]

Reads out/studies/<name>/{metadata.json,runs.csv,curves.csv} for every study
studies/<study>-<road>.toml, a sweep: each setting of its swept field (one column of
runs.csv and curves.csv) is read as the study variant <study>-<road>-<variant>, e.g.
sigma-ring-s0.10, placement-open-even, depth-ring-k3, pc-open-min, guard-ring-off (the
names of the one-file-per-variant layout the sweeps replaced). It writes

    studies/summary/arms_open.csv    one row per (study file, arm): estimates with 95 % CI
    studies/summary/arms_ring.csv    (open road and ring have different curve points)
    studies/summary/comparisons.csv  paired differences and ratios with 95 % CI
    studies/summary/summary.md       the Markdown tables of STUDIES.md

and prints the Markdown. Standard library only.

Statistics. Per-arm estimates (mean, 95 % CI) are the CLI's own, read from curves.csv
(Student's t over runs). Comparisons are paired: run k of every arm and of every study
file sees the same noise (same seed, same N: docs/model.md §4) and, with random
placement, the same placement draw, so for a difference b - a we take the per-run
differences d_k = b_k - a_k and give mean(d) +- t(0.975, n-1) sd(d)/sqrt(n). A ratio
mean(b)/mean(a) gets the delta-method interval of a ratio estimator,
se = sd(b_k - R a_k) / (sqrt(n) mean(a)). The per-run quantity is the CLI's headline:
the last follower's speed std over the window (open road) or the cross-vehicle speed
std at the horizon (ring), the only per-run metric runs.csv carries.
"""

import argparse
import csv
import json
import math
import os
import sys

# ---------------------------------------------------------------- statistics


def _betacf(x, a, b):
    tiny = 1e-300
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c, d = 1.0, 1.0 - qab * x / qap
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, 301):
        m2 = 2 * m
        aa = m * (b - m) * x / ((qam + m2) * (a + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + aa / c
        c = c if abs(c) > tiny else tiny
        h *= d * c
        aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + aa / c
        c = c if abs(c) > tiny else tiny
        delta = d * c
        h *= delta
        if abs(delta - 1.0) < 3e-16:
            break
    return h


def _ibeta(x, a, b):
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    front = math.exp(math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b)
                     + a * math.log(x) + b * math.log(1.0 - x))
    if x < (a + 1.0) / (a + b + 2.0):
        return front * _betacf(x, a, b) / a
    return 1.0 - front * _betacf(1.0 - x, b, a) / b


def t975(df):
    """0.975 quantile of Student's t (bisection on the CDF, as host/src/stats.rs)."""
    lo, hi = 0.0, 1e3
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if 0.5 * _ibeta(df / (df + mid * mid), 0.5 * df, 0.5) > 0.025:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def mean_ci(values):
    n = len(values)
    m = sum(values) / n
    sd = math.sqrt(sum((v - m) ** 2 for v in values) / (n - 1))
    se = sd / math.sqrt(n)
    t = t975(n - 1)
    return m, se, m - t * se, m + t * se, n


def paired_diff(a, b):
    assert len(a) == len(b)
    return mean_ci([y - x for x, y in zip(a, b)])


def paired_ratio(a, b):
    n = len(a)
    ma, mb = sum(a) / n, sum(b) / n
    r = mb / ma
    resid = [y - r * x for x, y in zip(a, b)]
    mr = sum(resid) / n
    sd = math.sqrt(sum((v - mr) ** 2 for v in resid) / (n - 1))
    se = sd / math.sqrt(n) / ma
    t = t975(n - 1)
    return r, se, r - t * se, r + t * se, n


# ---------------------------------------------------------------- loading


def percent(frac):
    s = f"{frac * 100:.3f}".rstrip("0").rstrip(".")
    return s


class Arm:
    def __init__(self, kind, mpr, intelligent, vehicles):
        self.kind, self.mpr, self.intelligent = kind, float(mpr), int(intelligent)
        self.baseline = kind == "HV" or self.intelligent == 0
        self.label = "all-HV" if self.baseline else f"{kind} {percent(self.intelligent / vehicles)}%"
        self.key = ("HV", 0.0) if self.baseline else (kind, self.mpr)
        self.runs = []  # dict rows of runs.csv, by run index
        self.curve = {}  # point -> (mean, se, lo, hi, n)

    def headline(self):
        col = "final_speed_spread" if "final_speed_spread" in self.runs[0] else "last_vehicle_speed_std"
        return [float(r[col]) for r in self.runs]


# How a swept field's value names the study variant, and its type in the scenario.
VARIANT = {
    "sigma": (lambda v: f"s{float(v):.2f}", float),
    "placement": (str, str),
    "anticipation_depth": (lambda v: f"k{int(v)}", int),
    "group_aggregation": (str, str),
    "guard": (lambda v: "on" if v in ("true", "exact", "conservative") else "off",
              lambda v: v == "true" if v in ("true", "false") else v),
}


def column(row, *names):
    """The first of `names` that the row has (columns renamed across versions)."""
    for n in names:
        if n in row:
            return row[n]
    raise KeyError(names)


class Study:
    def __init__(self, folder, select=None):
        """One study: a whole output folder, or with `select` = {field: value} the
        rows of one setting of a sweep."""
        self.folder = folder
        with open(os.path.join(folder, "metadata.json")) as f:
            self.meta = json.load(f)
        self.name = self.meta["scenario_name"]
        self.scenario = dict(self.meta["scenario"])
        select = select or {}
        for field, value in select.items():
            name, typed = VARIANT[field]
            self.name += "-" + name(value)
            self.scenario[field] = typed(value)
        self.ring = self.scenario["road"] == "ring"
        self.vehicles = self.meta["vehicles"]
        self.arms = {}
        order = []

        def mine(row):
            return all(row[k] == v for k, v in select.items())

        with open(os.path.join(folder, "runs.csv"), newline="") as f:
            for row in csv.DictReader(f):
                if not mine(row):
                    continue
                arm = Arm(row["kind"], row["mpr"], column(row, "intelligent_vehicles", "intelligent"),
                          self.vehicles)
                if arm.key not in self.arms:
                    self.arms[arm.key] = arm
                    order.append(arm.key)
                self.arms[arm.key].runs.append(row)
        self.order = order
        for arm in self.arms.values():
            idx = [int(r["run"]) for r in arm.runs]
            assert idx == list(range(len(idx))), f"{folder}: runs out of order"
        with open(os.path.join(folder, "curves.csv"), newline="") as f:
            for row in csv.DictReader(f):
                if not mine(row):
                    continue
                key = Arm(row["kind"], row["mpr"], column(row, "intelligent_vehicles", "intelligent"),
                          self.vehicles).key
                p = float(row["time"]) if self.ring else int(row["vehicle"])
                mean = column(row, "speed_spread_mean", "speed_std_mean", "mean")
                self.arms[key].curve[p] = (float(mean),) + tuple(
                    float(row[c]) for c in ("std_error", "ci95_low", "ci95_high")
                ) + (int(row["runs"]),)

    def arm(self, kind, mpr=None):
        if kind == "HV":
            return self.arms[("HV", 0.0)]
        return self.arms[(kind, float(mpr))]


def settings(folder):
    """The swept fields' value combinations of a sweep's output, in file order."""
    with open(os.path.join(folder, "metadata.json")) as f:
        swept = json.load(f).get("swept_fields") or []
    seen = []
    with open(os.path.join(folder, "runs.csv"), newline="") as f:
        for row in csv.DictReader(f):
            combo = {k: row[k] for k in swept}
            if combo not in seen:
                seen.append(combo)
    return seen


def load_all(root):
    studies = {}
    for entry in sorted(os.listdir(root)):
        folder = os.path.join(root, entry)
        if os.path.isfile(os.path.join(folder, "metadata.json")):
            for select in settings(folder):
                s = Study(folder, select)
                studies[s.name] = s
    return studies


# ---------------------------------------------------------------- tables

RING_TIMES = (900.0, 1800.0, 3600.0)
OPEN_FOLLOWERS = (50, 100, 200)
AVG_FROM = 1800.0


def fmt(est, digits=3):
    m, _, lo, hi, _ = est
    return f"{m:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def fmt_signed(est, digits=3):
    m, _, lo, hi, _ = est
    star = " *" if lo > 0 or hi < 0 else ""
    return f"{m:+.{digits}f} [{lo:+.{digits}f}, {hi:+.{digits}f}]{star}"


def guard_cols(arm):
    g = [int(r["guard_activations"]) for r in arm.runs]
    ms = [float(r["min_spacing"]) for r in arm.runs]
    ov = sum(int(r["overlaps"]) for r in arm.runs)
    st = [float(r["stopped_fraction"]) for r in arm.runs]
    return {
        "guard_mean": sum(g) / len(g),
        "guard_runs_with_any": sum(1 for x in g if x > 0) / len(g),
        "guard_max": max(g),
        "min_spacing_min": min(ms),
        "overlaps_total": ov,
        "stopped_fraction_mean": sum(st) / len(st),
    }


def curve_average(study, arm):
    """Platoon average over followers 1..N (open road) or time average over
    [AVG_FROM, horizon] (ring) of the mean curve. The CLI writes no per-run curves,
    so the exact CI is unavailable; the half-width given is the average of the
    pointwise half-widths, an upper bound (sd of a sum <= sum of sds): conservative."""
    if study.ring:
        pts = [e for t, e in arm.curve.items() if t >= AVG_FROM]
    else:
        pts = list(arm.curve.values())
    m = sum(e[0] for e in pts) / len(pts)
    half = sum(e[3] - e[0] for e in pts) / len(pts)
    return (m, float("nan"), m - half, m + half, pts[0][4])


def curve_points(study, arm):
    pts = RING_TIMES if study.ring else OPEN_FOLLOWERS
    return [(p, arm.curve[p]) for p in pts]


def point_name(study, p):
    return f"t={p:g}s" if study.ring else f"n={p}"


class Writer:
    def __init__(self):
        self.md = []
        self.arm_rows = []
        self.cmp_rows = []

    def h(self, text):
        self.md.append("")
        self.md.append(text)
        self.md.append("")

    def p(self, text):
        self.md.append(text)

    def table(self, header, rows):
        self.md.append("| " + " | ".join(header) + " |")
        self.md.append("|" + "|".join("---" for _ in header) + "|")
        for r in rows:
            self.md.append("| " + " | ".join(str(c) for c in r) + " |")

    def record_arm(self, study, variant, arm):
        est = mean_ci(arm.headline())
        row = {
            "study": study.name,
            "road": "ring" if study.ring else "open",
            "variant": variant,
            "arm": arm.label,
            "kind": arm.kind if not arm.baseline else "HV",
            "mpr": arm.mpr if not arm.baseline else 0.0,
            "intelligent": arm.intelligent,
            "runs": est[4],
            "sigma": study.scenario["sigma"],
            "placement": study.scenario["placement"],
            "anticipation_depth": study.scenario["anticipation_depth"],
            "group_aggregation": study.scenario["group_aggregation"],
            "headline": "final_speed_spread" if study.ring else "last_vehicle_speed_std",
            "headline_mean": est[0],
            "headline_se": est[1],
            "headline_ci95_low": est[2],
            "headline_ci95_high": est[3],
        }
        for p, e in curve_points(study, arm):
            n = point_name(study, p)
            row[f"curve_{n}_mean"] = e[0]
            row[f"curve_{n}_ci95_low"] = e[2]
            row[f"curve_{n}_ci95_high"] = e[3]
        avg = curve_average(study, arm)
        name = "curve_time_avg_from_1800s" if study.ring else "curve_platoon_avg"
        row[f"{name}_mean"] = avg[0]
        row[f"{name}_conservative_ci95_low"] = avg[2]
        row[f"{name}_conservative_ci95_high"] = avg[3]
        row.update(guard_cols(arm))
        self.arm_rows.append(row)
        return est

    def record_cmp(self, question, road, what, a_name, b_name, kind, est):
        self.cmp_rows.append({
            "question": question, "road": road, "comparison": what,
            "reference": a_name, "arm": b_name, "statistic": kind,
            "estimate": est[0], "se": est[1], "ci95_low": est[2], "ci95_high": est[3],
            "runs": est[4],
            "significant_95": est[2] > (1.0 if kind == "ratio" else 0.0)
            or est[3] < (1.0 if kind == "ratio" else 0.0),
        })


def road_title(ring):
    return ("Ring 6 km, 200 vehicles (exp. 6): cross-vehicle speed std, m/s"
            if ring else "Open road, 200 followers (exp. 4): per-follower speed std over [450 s, 1800 s], m/s")


def point_header(ring):
    if ring:
        return [f"spread t={t:g} s" for t in RING_TIMES] + [f"time avg {AVG_FROM:g}-3600 s (cons. CI)"]
    return [f"std n={n}" for n in OPEN_FOLLOWERS] + ["avg n=1..200 (cons. CI)"]


def point_cells(study, arm):
    return [fmt(e) for _, e in curve_points(study, arm)] + [fmt(curve_average(study, arm))]


def guard_text(arm):
    g = guard_cols(arm)
    return (f"{g['guard_mean']:.1f} ({100 * g['guard_runs_with_any']:.0f} %)",
            f"{g['min_spacing_min']:.2f}", f"{g['stopped_fraction_mean']:.4f}")


GUARD_HEADER = ["guard act./run (runs with any)", "min spacing, m", "stopped frac."]


def sigma_section(w, studies, road):
    names = sorted(n for n in studies if n.startswith(f"sigma-{road}-"))
    if not names:
        return
    ring = road == "ring"
    w.h(f"### Sigma sensitivity: {road_title(ring)}")
    rows = []
    for n in names:
        s = studies[n]
        sigma = s.scenario["sigma"]
        hv = s.arm("HV")
        w.record_arm(s, f"sigma={sigma}", hv)
        for key in s.order:
            arm = s.arms[key]
            if arm is not hv:
                w.record_arm(s, f"sigma={sigma}", arm)
            pts = point_cells(s, arm)
            if arm is hv:
                ratio = "1"
            else:
                r = paired_ratio(hv.headline(), arm.headline())
                w.record_cmp("sigma", road, f"{arm.label} / all-HV at sigma={sigma}",
                             "all-HV", arm.label, "ratio", r)
                ratio = fmt(r)
            rows.append([f"{sigma:g}", arm.label] + pts + [ratio] + list(guard_text(arm)))
    w.table(["sigma", "arm"] + point_header(ring) + ["ratio to all-HV (last point)"] + GUARD_HEADER,
            rows)


def variant_section(w, studies, prefix, road, variants, ref, kinds_mprs, question, vlabel, title):
    """Rows: kind x mpr x variant; paired difference to the `ref` variant."""
    files = {v: studies.get(f"{prefix}-{road}-{v}") for v in variants}
    if any(f is None for f in files.values()):
        return
    ring = road == "ring"
    w.h(f"### {title}: {road_title(ring)}")
    base = files[ref]
    hv = base.arm("HV")
    rows = []
    for v, s in files.items():
        for key in s.order:
            w.record_arm(s, f"{vlabel}={v}", s.arms[key])
    rows.append(["all-HV", "-"] + point_cells(base, hv)
                + ["-", "1"] + list(guard_text(hv)))
    for kind, mpr in kinds_mprs:
        ref_arm = base.arm(kind, mpr)
        for v, s in files.items():
            arm = s.arm(kind, mpr)
            pts = point_cells(s, arm)
            if v == ref:
                diff = "(reference)"
            else:
                d = paired_diff(ref_arm.headline(), arm.headline())
                w.record_cmp(question, road, f"{arm.label}: {vlabel} {v} - {ref}",
                             f"{vlabel}={ref}", f"{vlabel}={v}", "difference", d)
                diff = fmt_signed(d)
            r = paired_ratio(hv.headline(), arm.headline())
            w.record_cmp(question, road, f"{arm.label} ({vlabel} {v}) / all-HV",
                         "all-HV", f"{arm.label} {vlabel}={v}", "ratio", r)
            rows.append([arm.label, v] + pts + [diff, fmt(r)] + list(guard_text(arm)))
    w.table(["arm", vlabel] + point_header(ring)
            + [f"paired diff. vs {ref} (last point)", "ratio to all-HV (last point)"] + GUARD_HEADER,
            rows)


def depth_extra(w, studies, road):
    """AV (k = 1) reference rows for the depth table."""
    s = studies.get(f"depth-{road}-k2")
    if s is None:
        return
    rows = []
    for mpr in (0.01, 0.02):
        av = s.arm("AV", mpr)
        mav = s.arm("MAV", mpr)
        d = paired_diff(av.headline(), mav.headline())
        w.record_cmp("depth", road, f"{mav.label}: k 2 - AV (k 1)", "AV", "MAV k=2", "difference", d)
        rows.append([av.label, fmt(mean_ci(av.headline())), fmt_signed(d)] + list(guard_text(av)))
    w.p("")
    w.p("AV (k = 1) for reference, and MAV k = 2 minus AV (paired):")
    w.p("")
    w.table(["arm", "last point", "MAV k=2 - AV"] + GUARD_HEADER, rows)


def guard_section(w, studies, road):
    off, on = studies.get(f"guard-{road}-off"), studies.get(f"placement-{road}-random")
    if off is None or on is None:
        return
    ring = road == "ring"
    w.h(f"### Collision guard off (literal formulas) vs on: {road_title(ring)}")
    rows = []
    for key in off.order:
        a_off = off.arms[key]
        w.record_arm(off, "guard=off", a_off)
        a_on = on.arm(*key) if key[0] != "HV" else on.arm("HV")
        d = paired_diff(a_on.headline(), a_off.headline())
        w.record_cmp("guard", road, f"{a_off.label}: guard off - on", "guard=on", "guard=off",
                     "difference", d)
        g_off, g_on = guard_cols(a_off), guard_cols(a_on)
        ov = [int(r["overlaps"]) for r in a_off.runs]
        rows.append([a_off.label, fmt(mean_ci(a_on.headline())), fmt(mean_ci(a_off.headline())),
                     fmt_signed(d), f"{g_on['guard_mean']:.1f}",
                     f"{sum(ov)} ({sum(1 for x in ov if x)} of {len(ov)})",
                     f"{g_off['min_spacing_min']:.2f}"])
    w.table(["arm", "guard on (last point)", "guard off (last point)", "paired diff. off - on",
             "guard act./run (on)", "overlaps total, off (runs with any)", "min spacing off, m"],
            rows)


def write_csv(path, rows):
    if not rows:
        return
    keys = []
    for r in rows:
        for k in r:
            if k not in keys:
                keys.append(k)
    tmp = path + ".tmp"
    with open(tmp, "w", newline="") as f:
        wr = csv.DictWriter(f, fieldnames=keys)
        wr.writeheader()
        for r in rows:
            wr.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})
    os.replace(tmp, path)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", help="folder holding one folder per study (out/studies)")
    ap.add_argument("summary", help="where to write the tables (studies/summary)")
    ap.add_argument("--revision", default="unknown")
    ap.add_argument("--threads", default="?")
    args = ap.parse_args()
    studies = load_all(args.results)
    if not studies:
        sys.exit(f"no study results under {args.results}")
    revs = sorted({s.meta.get("git_revision") or "unknown" for s in studies.values()})
    runs = sorted({s.meta["runs"] for s in studies.values()})

    w = Writer()
    w.p("## Study results")
    w.p("")
    w.p(f"stopgo revision(s) in metadata.json: {', '.join(revs)}; run.sh saw HEAD {args.revision}; "
        f"{args.threads} thread(s); {', '.join(map(str, runs))} runs per arm; seed 1.")
    w.p("")
    w.p("Cells: Monte Carlo mean [95 % CI]. Open road: speed std of follower n over the window "
        "(n = 200 is the last follower, the per-run headline). Ring: cross-vehicle speed std at "
        "time t (t = 3600 s, the horizon, is the per-run headline). Paired differences and ratios "
        "use the headline (last point) per run with common random numbers; `*` marks a 95 % CI "
        "that excludes 0. Guard: mean collision-guard activations per run, and the share of runs "
        "with at least one.")
    for road in ("open", "ring"):
        sigma_section(w, studies, road)
    km = [(k, m) for k in ("MAV", "FCAV", "PCAV") for m in (0.02, 0.05)]
    for road in ("open", "ring"):
        variant_section(w, studies, "placement", road, ("random", "even", "block"), "random", km,
                        "placement", "placement", "Placement")
    for road in ("open", "ring"):
        variant_section(w, studies, "depth", road, ("k2", "k3", "k4"), "k2",
                        [("MAV", 0.01), ("MAV", 0.02)], "depth", "depth", "Anticipation depth")
        depth_extra(w, studies, road)
    km = [(k, m) for k in ("PCV", "PCAV") for m in (0.02, 0.05)]
    for road in ("open", "ring"):
        variant_section(w, studies, "pc", road, ("mean", "min"), "mean", km,
                        "aggregation", "aggregation", "Partial connectivity, cautious (min) vs mean")

    for road in ("open", "ring"):
        guard_section(w, studies, road)

    timings = os.path.join(args.results, "timings.tsv")
    if os.path.isfile(timings):
        with open(timings, newline="") as f:
            rows = [[r["study"], r["arms_x_runs"], r["wall_seconds"]]
                    for r in csv.DictReader(f, delimiter="\t")]
        w.h("### Wall time per study (stopgo mc, including writing CSVs and plots)")
        w.table(["study", "runs (arms x runs)", "wall, s"], rows)

    os.makedirs(args.summary, exist_ok=True)
    for road in ("open", "ring"):
        write_csv(os.path.join(args.summary, f"arms_{road}.csv"),
                  [r for r in w.arm_rows if r["road"] == road])
    write_csv(os.path.join(args.summary, "comparisons.csv"), w.cmp_rows)
    text = "\n".join(w.md) + "\n"
    tmp = os.path.join(args.summary, "summary.md.tmp")
    with open(tmp, "w") as f:
        f.write(text)
    os.replace(tmp, os.path.join(args.summary, "summary.md"))
    sys.stdout.write(text)


if __name__ == "__main__":
    main()
