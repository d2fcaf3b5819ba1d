#!/usr/bin/env python3
"""Summarises the studies of STUDIES.md from the CSVs that `stopgo mc` wrote.

    python3 studies/summarize.py out/studies studies/summary [--revision REV] [--threads N]

Reads out/studies/<name>/{metadata.json,runs.csv,curves.csv} for every study
studies/<study>-<road>.toml, a sweep: each setting of its swept field (one column of
runs.csv and curves.csv) is read as the study variant <study>-<road>-<variant>, e.g.
sigma-ring-s0.10, placement-open-even, depth-ring-k3, pc-open-min, guard-ring-off (the
names of the one-file-per-variant layout the sweeps replaced); guardmodes-open-exact (the
guard modes), sigmav-ring-rising / -falling / -s0.25 (a sigma table is named by its
slope). It writes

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
std at the horizon (ring). The ring's wave speed (runs.csv wave_speed_kmh, empty when a
run has no wave) is averaged over the runs that have one, beside Newell's -18 km/h and
Sugiyama's -20 km/h.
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
def sigma_variant(v):
    """A constant sigma is `s0.25`; a table (`0:0.1;25:0.35`, as runs.csv writes it) is
    `rising` or `falling` by its first and last sigma."""
    if ":" not in v:
        return f"s{float(v):.2f}"
    pts = [tuple(float(x) for x in p.split(":")) for p in v.split(";")]
    return "rising" if pts[-1][1] > pts[0][1] else "falling" if pts[-1][1] < pts[0][1] else "flat"


VARIANT = {
    "sigma": (sigma_variant, lambda v: v if ":" in v else float(v)),
    "placement": (str, str),
    "anticipation_depth": (lambda v: f"k{int(v)}", int),
    "group_aggregation": (str, str),
    "guard": (lambda v: {"true": "exact", "false": "off"}.get(v, v),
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
        "guard_fallbacks_mean": sum(int(r.get("guard_fallbacks") or 0) for r in arm.runs) / len(g),
        "overlaps_mean": ov / len(g),
        "overlaps_runs_with_any": sum(1 for r in arm.runs if int(r["overlaps"]) > 0) / len(g),
    }


NEWELL_KMH = -18.0  # -s_j / tau = -7.5 m / 1.5 s = -5 m/s (docs/model.md §7)
SUGIYAMA_KMH = -20.0  # observed on a real ring, Sugiyama et al. 2008 (docs/model.md §7)


def wave_stats(arm):
    """The per-run wave speed (km/h, runs.csv's wave_speed_kmh, empty when the run has
    no wave to measure): mean with 95 % CI over the runs that have one, and their count."""
    w = [float(r["wave_speed_kmh"]) for r in arm.runs if r.get("wave_speed_kmh")]
    if len(w) >= 2:
        est = mean_ci(w)
    elif w:
        est = (w[0], float("nan"), float("nan"), float("nan"), 1)
    else:
        est = (float("nan"),) * 4 + (0,)
    return est, len(w), len(arm.runs)


def wave_cols(arm):
    est, n, total = wave_stats(arm)
    return {
        "wave_speed_kmh_mean": est[0],
        "wave_speed_kmh_se": est[1],
        "wave_speed_kmh_ci95_low": est[2],
        "wave_speed_kmh_ci95_high": est[3],
        "wave_runs": n,
    }


def wave_text(arm):
    est, n, total = wave_stats(arm)
    if n == 0:
        return f"none (0 of {total})"
    if n == 1:
        return f"{est[0]:.2f} (1 of {total})"
    return f"{fmt(est, 2)} ({n} of {total})"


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
        if study.ring:
            row.update(wave_cols(arm))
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


GUARD_MODES = ("exact", "conservative", "off")


def guardmodes_section(w, studies, road):
    """Every kind at every MPR under the three guard modes (docs/model.md §2.1), paired."""
    files = {m: studies.get(f"guardmodes-{road}-{m}") for m in GUARD_MODES}
    if any(f is None for f in files.values()):
        return
    ring = road == "ring"
    off = files["off"]
    w.h(f"### Guard modes exact, conservative, off: {road_title(ring)}")
    w.p("Headline (last point) per mode and paired differences (same noise and placement per run). "
        "Counters are per run (mean over runs); overlaps are spacings below l_min (counted in every "
        "mode, only `off` has any). Check: where `off` has no overlap in any run, the expectation is "
        "|exact - off| < one standard error (SE) of the off arm's mean; `identical` counts the runs "
        "without an `off` overlap whose exact and off headlines are bit-identical.")
    w.p("")
    rows, rows2 = [], []
    for m, st in files.items():
        for key in st.order:
            w.record_arm(st, f"guard={m}", st.arms[key])
    for key in off.order:
        arms = {m: st.arms[key] for m, st in files.items()}
        label = arms["off"].label
        h = {m: a.headline() for m, a in arms.items()}
        est = {m: mean_ci(v) for m, v in h.items()}
        diffs = []
        for a, b in (("off", "exact"), ("off", "conservative"), ("conservative", "exact")):
            d = paired_diff(h[a], h[b])
            w.record_cmp("guard modes", road, f"{label}: guard {b} - {a}", f"guard={a}",
                         f"guard={b}", "difference", d)
            diffs.append(d)
        rows.append([label] + [fmt(est[m]) for m in GUARD_MODES]
                    + [fmt_signed(d) + f" (SE {d[1]:.4f})" for d in diffs])
        g = {m: guard_cols(a) for m, a in arms.items()}
        ov_runs = [int(r["overlaps"]) for r in arms["off"].runs]
        clean = [k for k, o in enumerate(ov_runs) if o == 0]
        same = sum(1 for k in clean if h["exact"][k] == h["off"][k])
        d_eo = diffs[0]
        se_off = est["off"][1]
        within = abs(d_eo[0]) < se_off if se_off > 0 else d_eo[0] == 0
        sign = "<" if within else ">="
        if sum(ov_runs) == 0:
            check = ("holds" if within else "FAILS") + f": {abs(d_eo[0]):.4f} {sign} SE {se_off:.4f}"
        else:
            check = (f"not expected (off overlaps in {len(ov_runs) - len(clean)} runs): "
                     f"{abs(d_eo[0]):.4f} {sign} SE {se_off:.4f}")
        rows2.append([label,
                      f"{g['off']['overlaps_mean']:.2f} ({len(ov_runs) - len(clean)} of {len(ov_runs)})",
                      f"{g['off']['min_spacing_min']:.2f}",
                      f"{g['exact']['guard_mean']:.1f}", f"{g['exact']['guard_fallbacks_mean']:.2f}",
                      f"{g['conservative']['guard_mean']:.1f}",
                      f"{g['exact']['overlaps_total']} / {g['conservative']['overlaps_total']}",
                      f"{same} of {len(clean)}", check])
    w.table(["arm"] + [f"{m} (last point)" for m in GUARD_MODES]
            + ["exact - off", "conservative - off", "exact - conservative"], rows)
    w.p("")
    w.table(["arm", "overlaps/run, off (runs with any)", "min spacing off, m", "exact act./run",
             "exact fallbacks/run", "conservative act./run", "overlaps exact / cons. (total)",
             "identical exact = off (runs without off overlap)", "exact vs off: abs(diff) < SE(off)?"],
            rows2)
    if ring:
        w.p("")
        w.p(f"Wave speed on the ring (km/h, mean [95 % CI] over the runs with a wave; Newell's "
            f"-s_j/tau = {NEWELL_KMH:g} km/h, Sugiyama et al. 2008 about {SUGIYAMA_KMH:g} km/h):")
        w.p("")
        w.table(["arm"] + [f"wave km/h, {m} (runs with a wave)" for m in GUARD_MODES],
                [[files["off"].arms[key].label] + [wave_text(files[m].arms[key]) for m in GUARD_MODES]
                 for key in off.order])


SIGMAV = ("rising", "falling", "s0.25")


def sigmav_section(w, studies, road):
    """sigma(v) rising and falling with speed vs the constant of the same visited mean."""
    files = {v: studies.get(f"sigmav-{road}-{v}") for v in SIGMAV}
    if any(f is None for f in files.values()):
        return
    ring = road == "ring"
    const = files["s0.25"]
    w.h(f"### Speed-dependent sigma(v): {road_title(ring)}")
    w.p("Tables (speed m/s: sigma m/s): "
        + "; ".join(f"{v} `{files[v].scenario['sigma']}`" for v in SIGMAV[:2])
        + "; constant 0.25. Paired differences of the headline (last point), same noise and "
        "placement per run.")
    w.p("")
    rows = []
    for v, st in files.items():
        for key in st.order:
            w.record_arm(st, f"sigma={v}", st.arms[key])
    for key in const.order:
        arms = {v: st.arms[key] for v, st in files.items()}
        label = arms["s0.25"].label
        h = {v: a.headline() for v, a in arms.items()}
        diffs = []
        for a, b in (("s0.25", "rising"), ("s0.25", "falling"), ("falling", "rising")):
            d = paired_diff(h[a], h[b])
            w.record_cmp("sigma(v)", road, f"{label}: sigma {b} - {a}", f"sigma={a}",
                         f"sigma={b}", "difference", d)
            diffs.append(d)
        ratios = []
        if not arms["s0.25"].baseline:
            for v in SIGMAV:
                hv = files[v].arm("HV")
                r = paired_ratio(hv.headline(), h[v])
                w.record_cmp("sigma(v)", road, f"{label} / all-HV at sigma={v}", "all-HV", label,
                             "ratio", r)
                ratios.append(fmt(r))
        else:
            ratios = ["1"] * 3
        row = ([label] + [fmt(mean_ci(h[v])) for v in SIGMAV] + [fmt_signed(d) for d in diffs]
               + ratios + [f"{guard_cols(arms[v])['stopped_fraction_mean']:.4f}" for v in SIGMAV])
        if ring:
            row += [wave_text(arms[v]) for v in SIGMAV]
        rows.append(row)
    header = (["arm"] + [f"{v} (last point)" for v in ("rising", "falling", "constant")]
              + ["rising - constant", "falling - constant", "rising - falling"]
              + [f"ratio to all-HV, {v}" for v in ("rising", "falling", "constant")]
              + [f"stopped frac., {v}" for v in ("rising", "falling", "constant")])
    if ring:
        header += [f"wave km/h, {v} (runs with a wave)" for v in ("rising", "falling", "constant")]
    w.table(header, rows)


def wave_section(w, studies):
    """The wave speed of the ring arms of the other studies."""
    rows = []
    for name in sorted(studies):
        st = studies[name]
        if not st.ring or name.startswith(("guardmodes-", "sigmav-")):
            continue
        for key in st.order:
            arm = st.arms[key]
            if any(r.get("wave_speed_kmh") is not None for r in arm.runs):
                rows.append([name, arm.label, wave_text(arm)])
    if not rows:
        return
    w.h("### Wave speed on the ring, every other study (km/h)")
    w.p(f"Mean [95 % CI] over the runs with a wave to measure (runs.csv `wave_speed_kmh`, "
        f"docs/model.md §7.1), beside Newell's -s_j/tau = {NEWELL_KMH:g} km/h and Sugiyama et al. "
        f"(2008, 22 cars on 230 m) about {SUGIYAMA_KMH:g} km/h.")
    w.p("")
    w.table(["study variant", "arm", "wave speed, km/h (runs with a wave)"], rows)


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
    for road in ("open", "ring"):
        guardmodes_section(w, studies, road)
    for road in ("open", "ring"):
        sigmav_section(w, studies, road)
    wave_section(w, studies)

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
