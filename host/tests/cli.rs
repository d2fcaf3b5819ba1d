//! Integration tests of every `stopgo` subcommand, through the real binary,
//! on small scenarios.

mod common;

use common::{
    STOPGO, assert_figure, assert_float_column, assert_same_results, csv, ok, scenario, stopgo,
};
use std::path::Path;
use stopgo_host::plan::{HostSim, Plan};
use stopgo_host::scenario::Scenario;

const OPEN: &str = r#"
road = "open"
vehicles = 12
kinds = ["HV", "MAV", "FCAV"]
mpr = 0.25
horizon = 60
warmup = 15
runs = 5
seed = 7
"#;

const RING: &str = r#"
road = "ring"
ring_length = 400
vehicles = 16
kind = "PCAV"
mprs = [0.125, 0.25]
horizon = 45
warmup = 0
runs = 4
seed = 99
"#;

#[test]
fn help_for_every_subcommand() {
    let dir = tempfile::tempdir().unwrap();
    for args in [
        vec!["--help"],
        vec!["run", "--help"],
        vec!["mc", "--help"],
        vec!["paper", "--help"],
        vec!["scenarios", "--help"],
        vec!["scenario", "show", "--help"],
    ] {
        let out = ok(dir.path(), &args);
        assert!(out.contains("Usage: stopgo"), "{args:?}: {out}");
    }
    let version = ok(dir.path(), &["--version"]);
    assert!(version.starts_with("stopgo "), "{version}");
}

#[test]
fn scenarios_lists_every_preset_and_show_round_trips() {
    let dir = tempfile::tempdir().unwrap();
    let list = ok(dir.path(), &["scenarios"]);
    for (name, _) in stopgo_host::presets::PRESETS {
        assert!(list.contains(name), "{name} missing from:\n{list}");
        // `scenario show` prints TOML that validates to the same plan.
        let shown = ok(dir.path(), &["scenario", "show", name]);
        let copied = scenario(dir.path(), "copy", &shown);
        let again = ok(dir.path(), &["scenario", "show", copied.to_str().unwrap()]);
        assert_eq!(shown, again, "{name}: show of the shown file differs");
        let preset = Plan::new(&stopgo_host::presets::load(name).unwrap().unwrap()).unwrap();
        let reparsed = Plan::new(&Scenario::from_toml(&shown, "shown").unwrap()).unwrap();
        assert_eq!(preset, reparsed, "{name}");
    }
    // Overrides are applied and validated before printing.
    let shown = ok(
        dir.path(),
        &[
            "scenario",
            "show",
            "exp6",
            "--set",
            "mprs=[0.05]",
            "--runs",
            "3",
        ],
    );
    assert!(
        shown.contains("mprs = [0.05]") && shown.contains("runs = 3"),
        "{shown}"
    );
}

/// The trajectories CSV holds exactly the kernel's bits, in docs/model.md §1 numbering.
#[test]
fn run_writes_kernel_trajectories_bit_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let file = scenario(dir.path(), "open", OPEN);
    let out = dir.path().join("out");
    ok(
        dir.path(),
        &[
            "run",
            file.to_str().unwrap(),
            "--run-index",
            "3",
            "--set",
            "kinds=[MAV]",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    let plan = Plan::new(
        &Scenario::from_toml(OPEN, "t")
            .unwrap()
            .apply_overrides(&[("kinds".into(), "[MAV]".into())])
            .unwrap(),
    )
    .unwrap();
    let (header, rows) = csv(&out.join("trajectories.csv"));
    assert_eq!(header, ["time", "vehicle", "kind", "position", "speed"]);
    let n = plan.vehicles;
    assert_eq!(rows.len(), (plan.steps as usize + 1) * (n + 1));
    let mut sim = Box::new(HostSim::new(&plan.config(0), plan.seed, 3).unwrap());
    let mut saw_mav = false;
    for (step, block) in rows.chunks(n + 1).enumerate() {
        if step > 0 {
            sim.step();
        }
        let time: f64 = block[0][0].parse().unwrap();
        assert_eq!(time.to_bits(), sim.time().to_bits());
        assert_eq!(block[0][1], "0");
        assert_eq!(block[0][2], "leader");
        assert_eq!(
            block[0][3].parse::<f64>().unwrap().to_bits(),
            sim.leader_position().to_bits()
        );
        for (slot, row) in block[1..].iter().enumerate() {
            assert_eq!(row[1], (slot + 1).to_string(), "followers are 1..=N");
            assert_eq!(row[2], sim.kinds()[slot].name());
            saw_mav |= row[2] == "MAV";
            let x: f64 = row[3].parse().unwrap();
            let v: f64 = row[4].parse().unwrap();
            assert_eq!(
                x.to_bits(),
                sim.positions()[slot].to_bits(),
                "step {step} slot {slot}"
            );
            assert_eq!(
                v.to_bits(),
                sim.speeds()[slot].to_bits(),
                "step {step} slot {slot}"
            );
        }
    }
    assert!(saw_mav);
    for column in [0, 3, 4] {
        assert_float_column(&rows, column);
    }
    assert_figure(&out, "space_time");
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metadata.json")).unwrap()).unwrap();
    assert_eq!(meta["command"], "run");
    assert_eq!(meta["run_index"], 3);
    assert_eq!(meta["seed"], "7");
    assert_eq!(meta["stopgo_version"], env!("CARGO_PKG_VERSION"));
    assert!(meta["timings"]["wall_seconds"].as_f64().unwrap() >= 0.0);
    assert_eq!(meta["scenario"]["kinds"][0], "MAV");
}

#[test]
fn ring_run_numbers_vehicles_from_zero_and_draws_ring_figures() {
    let dir = tempfile::tempdir().unwrap();
    let file = scenario(dir.path(), "ring", RING);
    let out = dir.path().join("out");
    ok(
        dir.path(),
        &[
            "run",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
    );
    for label in ["PCAV-12.5pct", "PCAV-25pct"] {
        let (_, rows) = csv(&out.join(format!("trajectories_{label}.csv")));
        assert_eq!(rows.len(), 31 * 16);
        let first: Vec<&str> = rows[..16].iter().map(|r| r[1].as_str()).collect();
        let want: Vec<String> = (0..16).map(|i| i.to_string()).collect();
        assert_eq!(first, want);
        assert!(rows.iter().all(|r| r[2] == "HV" || r[2] == "PCAV"));
        for stem in ["space_time", "space_time_by_kind", "speed_over_time"] {
            assert_figure(&out, &format!("{stem}_{label}"));
        }
    }
    let (header, rows) = csv(&out.join("curves.csv"));
    assert_eq!(header[3..5], ["step", "time"]);
    assert_eq!(rows.len(), 2 * 31);
    // A single run has no standard error: empty fields, not text.
    assert_eq!(rows[0][6], "");
}

/// `stopgo run --run-index K` is exactly run K of `stopgo mc`.
#[test]
fn run_index_k_is_run_k_of_the_batch() {
    let dir = tempfile::tempdir().unwrap();
    for (name, text) in [("open", OPEN), ("ring", RING)] {
        let file = scenario(dir.path(), name, text);
        let f = file.to_str().unwrap();
        let mc = dir.path().join(format!("mc-{name}"));
        ok(
            dir.path(),
            &["mc", f, "--out", mc.to_str().unwrap(), "--threads", "2"],
        );
        let (header, batch_rows) = csv(&mc.join("runs.csv"));
        assert_eq!(&header[..4], ["kind", "mpr", "intelligent_vehicles", "run"]);
        for k in [0, 2] {
            let one = dir.path().join(format!("run-{name}-{k}"));
            ok(
                dir.path(),
                &[
                    "run",
                    f,
                    "--run-index",
                    &k.to_string(),
                    "--out",
                    one.to_str().unwrap(),
                ],
            );
            let (h, rows) = csv(&one.join("runs.csv"));
            assert_eq!(h, header);
            let want: Vec<&Vec<String>> = batch_rows
                .iter()
                .filter(|r| r[3] == k.to_string())
                .collect();
            assert_eq!(rows.len(), want.len());
            for (a, b) in rows.iter().zip(want) {
                assert_eq!(a, b, "{name} run {k}");
            }
        }
    }
}

#[test]
fn mc_writes_curves_runs_plots_and_metadata() {
    let dir = tempfile::tempdir().unwrap();
    let file = scenario(dir.path(), "open", OPEN);
    let out = dir.path().join("mc");
    let stdout = ok(
        dir.path(),
        &[
            "mc",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--runs",
            "6",
            "--seed",
            "0xff",
        ],
    );
    assert!(
        stdout.contains("all-HV") && stdout.contains("MAV 25%"),
        "{stdout}"
    );
    let (header, rows) = csv(&out.join("curves.csv"));
    assert_eq!(
        header,
        [
            "kind",
            "mpr",
            "intelligent_vehicles",
            "vehicle",
            "speed_std_mean",
            "std_error",
            "ci95_low",
            "ci95_high",
            "runs"
        ]
    );
    assert_eq!(rows.len(), 3 * 12);
    for r in &rows {
        let mean: f64 = r[4].parse().unwrap();
        let se: f64 = r[5].parse().unwrap();
        let (lo, hi): (f64, f64) = (r[6].parse().unwrap(), r[7].parse().unwrap());
        assert!(se >= 0.0 && lo <= mean && mean <= hi, "{r:?}");
        assert_eq!(r[8], "6");
    }
    let (runs_header, runs) = csv(&out.join("runs.csv"));
    assert_eq!(
        runs_header,
        [
            "kind",
            "mpr",
            "intelligent_vehicles",
            "run",
            "min_spacing",
            "guard_activations",
            "guard_fallbacks",
            "overlaps",
            "stopped_fraction",
            "last_vehicle_speed_std",
            "mean_vehicle_speed_std",
            "wave_speed_kmh"
        ]
    );
    assert_eq!(runs.len(), 3 * 6);
    for column in [1, 4, 8, 9, 10] {
        assert_float_column(&runs, column);
    }
    // The per-run platoon average agrees with the curves: the mean over runs
    // of the mean over followers is the mean over followers of the mean
    // over runs (up to rounding).
    for arm in ["HV", "MAV"] {
        let mean = |values: Vec<f64>| values.iter().sum::<f64>() / values.len() as f64;
        let from_runs = mean(
            runs.iter()
                .filter(|r| r[0] == arm)
                .map(|r| r[10].parse().unwrap())
                .collect(),
        );
        let from_curves = mean(
            rows.iter()
                .filter(|r| r[0] == arm)
                .map(|r| r[4].parse().unwrap())
                .collect(),
        );
        assert!(
            (from_runs - from_curves).abs() <= 1e-12 * from_curves,
            "{arm}: {from_runs} vs {from_curves}"
        );
    }
    for column in [1, 4, 5, 6, 7] {
        assert_float_column(&rows, column);
    }
    assert_figure(&out, "curves");
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metadata.json")).unwrap()).unwrap();
    assert_eq!(meta["seed"], "255");
    assert_eq!(meta["runs"], 6);
    assert_eq!(meta["resumed_runs"], 0);
    assert!(
        meta["timings"]["vehicle_steps_per_second"]
            .as_f64()
            .unwrap()
            > 0.0
    );
    // The key must be there: a revision (hex, perhaps with a suffix such as a
    // dirty flag) when the build knew it, null when it did not.
    match meta.get("git_revision") {
        Some(serde_json::Value::String(rev)) => assert!(
            rev.len() >= 7 && rev.chars().take(7).all(|c| c.is_ascii_hexdigit()),
            "git_revision {rev:?} is not a revision"
        ),
        Some(serde_json::Value::Null) => {}
        other => panic!("git_revision must be a revision or null, got {other:?}"),
    }
    // No checkpoint or temporary file is left behind.
    let leftovers: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

/// The same batch on 1 and 2 threads writes the same bytes.
#[test]
fn thread_count_does_not_change_any_output() {
    let dir = tempfile::tempdir().unwrap();
    for (name, text) in [("open", OPEN), ("ring", RING)] {
        let file = scenario(dir.path(), name, text);
        let mut outs = Vec::new();
        for threads in ["1", "2"] {
            let out = dir.path().join(format!("{name}-{threads}"));
            ok(
                dir.path(),
                &[
                    "mc",
                    file.to_str().unwrap(),
                    "--threads",
                    threads,
                    "--runs",
                    "9",
                    "--out",
                    out.to_str().unwrap(),
                ],
            );
            outs.push(out);
        }
        assert_same_results(&outs[0], &outs[1]);
    }
}

/// A long-enough batch for an interruption to land in the middle of it:
/// about 2 s in a debug build, 0.6 s in release (more runs there, so that a
/// test thread starved for a while by parallel tests still kills it mid-way).
const LONG: &str = r#"
road = "ring"
ring_length = 1000
vehicles = 40
kinds = ["HV", "MAV"]
mpr = 0.05
horizon = 300
warmup = 0
seed = 5
"#;

/// Runs per arm of [`LONG`].
const LONG_RUNS: usize = if cfg!(debug_assertions) { 1500 } else { 5000 };

fn checkpoint_records(out: &Path) -> usize {
    stopgo_host::checkpoint::count_records(&out.join(".checkpoint.stopgo"))
}

fn interrupt_mid_batch(
    dir: &Path,
    file: &str,
    out: &Path,
    signal: Option<&str>,
) -> std::process::ExitStatus {
    let mut child = std::process::Command::new(STOPGO)
        .args(["mc", file, "--threads", "2", "--out", out.to_str().unwrap()])
        .current_dir(dir)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let start = std::time::Instant::now();
    while checkpoint_records(out) < 20 {
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the batch ended ({status}) before it could be interrupted: make it longer");
        }
        assert!(start.elapsed().as_secs() < 60, "no progress");
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
    match signal {
        None => child.kill().unwrap(), // SIGKILL: no chance to clean up
        Some(sig) => {
            let status = std::process::Command::new("kill")
                .args([sig, &child.id().to_string()])
                .status()
                .unwrap();
            assert!(status.success());
        }
    }
    child.wait().unwrap()
}

/// Kill a batch mid-way, resume it, and get the bytes of an uninterrupted batch.
#[test]
fn resume_after_a_real_kill_is_bit_identical() {
    let dir = tempfile::tempdir().unwrap();
    let file = scenario(dir.path(), "long", &format!("{LONG}runs = {LONG_RUNS}\n"));
    let f = file.to_str().unwrap();
    let whole = dir.path().join("whole");
    ok(
        dir.path(),
        &["mc", f, "--threads", "1", "--out", whole.to_str().unwrap()],
    );

    for (case, signal) in [("kill", None), ("sigint", Some("-INT"))] {
        let out = dir.path().join(case);
        let status = interrupt_mid_batch(dir.path(), f, &out, signal);
        assert!(!status.success(), "{case}: {status}");
        if signal.is_some() {
            assert_eq!(status.code(), Some(130), "Ctrl-C exits with 130");
        }
        let saved = checkpoint_records(&out);
        assert!(
            (20..2 * LONG_RUNS).contains(&saved),
            "{case}: {saved} runs checkpointed"
        );
        assert!(
            !out.join("curves.csv").exists(),
            "{case}: no result before the batch ends"
        );
        // Without --resume the checkpoint is protected.
        let refused = stopgo(dir.path(), &["mc", f, "--out", out.to_str().unwrap()]);
        assert_eq!(refused.status.code(), Some(2));
        assert!(String::from_utf8_lossy(&refused.stderr).contains("--resume"));
        ok(
            dir.path(),
            &[
                "mc",
                f,
                "--threads",
                "2",
                "--out",
                out.to_str().unwrap(),
                "--resume",
            ],
        );
        assert_same_results(&whole, &out);
        let meta: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("metadata.json")).unwrap())
                .unwrap();
        assert!(meta["resumed_runs"].as_u64().unwrap() >= 20, "{case}");
    }
}

#[test]
fn paper_writes_every_figure_and_the_summary() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("paper");
    ok(
        dir.path(),
        &["paper", "--out", out.to_str().unwrap(), "--max-runs", "2"],
    );
    for stem in [
        "fig1_space_time",
        "fig2_curves",
        "fig3_curves",
        "fig4_curves_mpr1pct",
        "fig4_curves_mpr2pct",
        "fig5_space_time_all-HV",
        "fig5_space_time_by_kind_all-HV",
        "fig5_space_time_by_kind_MAV-2pct",
        "fig5_speed_over_time_FCAV-2pct",
        "fig6_curves_mpr1pct",
        "fig6_curves_mpr10pct",
    ] {
        assert_figure(&out, stem);
    }
    for table in [
        "fig1_trajectories",
        "fig2_curves",
        "fig3_runs",
        "fig4_curves",
        "fig5_trajectories_AV-2pct",
        "fig6_curves",
        "summary",
    ] {
        assert!(out.join(format!("{table}.csv")).is_file(), "{table}.csv");
    }
    let (header, rows) = csv(&out.join("summary.csv"));
    assert_eq!(header[0], "experiment");
    assert_eq!(*header.last().unwrap(), "reduction_vs_all_hv_pct");
    // 1 + 7 + 7 + 9 + 4 + 25 arms.
    assert_eq!(rows.len(), 53);
    let baseline: Vec<&Vec<String>> = rows.iter().filter(|r| r[3] == "HV").collect();
    assert_eq!(baseline.len(), 6);
    assert!(
        baseline.iter().all(|r| r[13] == "0.0"),
        "all-HV reduces nothing against itself"
    );
    for column in [4, 8, 9, 10, 11, 13] {
        assert_float_column(&rows, column);
    }
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(
        md.contains("## Experiment 6") && md.contains("capped at 2"),
        "{md}"
    );
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metadata.json")).unwrap()).unwrap();
    assert_eq!(meta["experiments"].as_array().unwrap().len(), 6);
    // A paper of other runs does not replace this one without --force.
    let again = stopgo(
        dir.path(),
        &["paper", "--out", out.to_str().unwrap(), "--max-runs", "3"],
    );
    let err = String::from_utf8_lossy(&again.stderr);
    assert_eq!(again.status.code(), Some(2), "{err}");
    assert!(
        err.contains("max_runs = 2 there, 3 now") && err.contains("--force"),
        "{err}"
    );
}
