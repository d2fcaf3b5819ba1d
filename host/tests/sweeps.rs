//! Sweeps through the real binary: lists, ranges and `--set` lists become
//! arms; every arm is bit for bit the single-setting batch it stands for;
//! bad sweeps exit 2 naming the field or the arm's values.

mod common;

use common::{csv, ok, refused, scenario};
use std::path::Path;

/// A small open road with two kinds, swept over sigma and placement.
const SWEEP: &str = "name = \"sw\"\nvehicles = 10\nkinds = [\"HV\", \"MAV\"]\nmpr = 0.2\n\
                     horizon = 30\nwarmup = 15\nruns = 3\nsigma = [0.1, 0.5]\n\
                     placement = [\"random\", \"even\"]\n";

fn mc(dir: &Path, file: &Path, out: &str, extra: &[&str]) -> (Vec<String>, Vec<Vec<String>>) {
    let out = dir.join(out);
    let mut args = vec![
        "mc",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--threads",
        "2",
    ];
    args.extend_from_slice(extra);
    ok(dir, &args);
    csv(&out.join("runs.csv"))
}

/// Each arm of a sweep is exactly the batch of its setting run alone: the
/// same rows, to the last bit (floats are written in shortest round-trip
/// form, so equal text is equal bits), and all arms share each run
/// index's noise.
#[test]
fn every_arm_is_its_single_setting_batch_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let file = scenario(dir.path(), "sw", SWEEP);
    let (header, rows) = mc(dir.path(), &file, "sweep", &[]);
    assert_eq!(
        &header[..5],
        ["placement", "sigma", "kind", "mpr", "intelligent_vehicles"]
    );
    assert_eq!(rows.len(), 2 * 2 * 2 * 3);
    for placement in ["random", "even"] {
        for sigma in ["0.1", "0.5"] {
            let (single_header, single) = mc(
                dir.path(),
                &file,
                &format!("single-{placement}-{sigma}"),
                &[
                    "--set",
                    &format!("sigma={sigma}"),
                    "--set",
                    &format!("placement={placement}"),
                ],
            );
            assert_eq!(single_header[..], header[2..]);
            let arm: Vec<Vec<String>> = rows
                .iter()
                .filter(|r| r[0] == placement && r[1] == sigma)
                .map(|r| r[2..].to_vec())
                .collect();
            assert_eq!(arm, single, "placement {placement}, sigma {sigma}");
        }
    }
    // Common random numbers: the all-HV runs do not depend on placement.
    let hv = |placement: &str| -> Vec<Vec<String>> {
        rows.iter()
            .filter(|r| r[0] == placement && r[2] == "HV")
            .map(|r| r[1..].to_vec())
            .collect()
    };
    assert_eq!(hv("random"), hv("even"));
    // Curves carry the same columns; figures are named by the setting.
    let (curves_header, curves) = csv(&dir.path().join("sweep/curves.csv"));
    assert_eq!(&curves_header[..2], ["placement", "sigma"]);
    assert_eq!(curves.len(), 8 * 10);
    for stem in [
        "curves_placement-random_sigma-0.1",
        "curves_placement-even_sigma-0.5",
    ] {
        common::assert_figure(&dir.path().join("sweep"), stem);
    }
    let meta: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("sweep/metadata.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(
        meta["swept_fields"],
        serde_json::json!(["placement", "sigma"])
    );
    assert_eq!(
        meta["arms"][3]["label"],
        "placement=random sigma=0.5 MAV 20%"
    );
}

/// `--set sigma=[...]` and `--set field={ from, to, steps }` sweep too.
#[test]
fn set_lists_and_ranges_sweep() {
    let dir = tempfile::tempdir().unwrap();
    let file = scenario(
        dir.path(),
        "ring",
        "road = \"ring\"\nring_length = 300\nvehicles = 10\nhorizon = 15\nwarmup = 0\nruns = 2\n",
    );
    let (header, rows) = mc(dir.path(), &file, "a", &["--set", "sigma=[0.1,0.5]"]);
    assert_eq!(header[0], "sigma");
    let sigmas: Vec<&str> = rows.iter().map(|r| r[0].as_str()).collect();
    assert_eq!(sigmas, ["0.1", "0.1", "0.5", "0.5"]);
    let (header, rows) = mc(
        dir.path(),
        &file,
        "b",
        &[
            "--set",
            "ring_length={ from = 300.0, to = 600.0, steps = 3 }",
            "--set",
            "vehicles={ follow = \"ring_length\", per = 30.0 }",
        ],
    );
    assert_eq!(&header[..2], ["ring_length", "vehicles"]);
    let arms: Vec<(&str, &str)> = rows
        .iter()
        .step_by(2)
        .map(|r| (r[0].as_str(), r[1].as_str()))
        .collect();
    assert_eq!(arms, [("300", "10"), ("450", "15"), ("600", "20")]);
    // The first arm is the unswept file's batch.
    let (_, plain) = mc(dir.path(), &file, "c", &[]);
    let first: Vec<Vec<String>> = rows[..2].iter().map(|r| r[2..].to_vec()).collect();
    assert_eq!(first, plain);
}

/// `scenario show` prints the arm count and the total vehicle-steps, and
/// its output reads back as the same sweep.
#[test]
fn show_prints_the_arms_and_vehicle_steps() {
    let dir = tempfile::tempdir().unwrap();
    let file = scenario(dir.path(), "sw", SWEEP);
    let shown = ok(dir.path(), &["scenario", "show", file.to_str().unwrap()]);
    // 4 settings x (all-HV, MAV 20%) = 8 arms, x 3 runs x 20 steps x 10.
    assert!(
        shown.starts_with("# 8 arm(s) x 3 run(s) = 24 runs, 4800 vehicle-steps in all"),
        "{shown}"
    );
    assert!(
        shown.contains("# swept: placement, sigma (4 setting(s)"),
        "{shown}"
    );
    assert!(
        shown.contains("#   arm 7: placement=even sigma=0.5 MAV 20%"),
        "{shown}"
    );
    assert!(shown.contains("sigma = [0.1, 0.5]"), "{shown}");
    let again = scenario(dir.path(), "again", &shown);
    let twice = ok(dir.path(), &["scenario", "show", again.to_str().unwrap()]);
    assert_eq!(
        shown.replace("name = \"sw\"", ""),
        twice.replace("name = \"sw\"", "")
    );
}

/// Bad sweeps exit 2 before any work, naming the field or the arm.
#[test]
fn bad_sweeps_exit_2_naming_the_field_or_the_arm() {
    let dir = tempfile::tempdir().unwrap();
    let cases: &[(&str, &str)] = &[
        (
            "sigma = { from = 0.1, to = 1.0, steps = 0 }",
            "sigma = { from, to, steps }: steps = 0 is invalid: allowed is at least 1",
        ),
        (
            "sigma = { from = 1.0, to = 0.1, steps = 4 }",
            "from = 1 and to = 0.1 are invalid: allowed is from < to",
        ),
        (
            "horizon = { from = 15, to = 15.1, steps = 1 }",
            "steps = 1 with from = 15 and to = 15.1 is invalid",
        ),
        (
            "sigma = []",
            "sigma = [] is invalid: allowed is a non-empty list",
        ),
        ("sigma = [0.25, -1.0]", "in the arm sigma = -1: sigma = -1"),
        (
            "horizon = [30, 31]",
            "in the arm horizon = 31: horizon = 31 is invalid: allowed is a whole multiple",
        ),
        (
            "vehicles = [100, 10]\nkind = \"AV\"\nmpr = 0.02",
            "in the arm vehicles = 10: mpr = 0.02 gives round(0.02 * 10) = 0 AV",
        ),
        ("road = [\"open\", \"ring\"]", "road"),
        ("seed = [1, 2]", "seed"),
        (
            "sigma = { from = 0.1, to = 1, steps = 70 }\njam_spacing = { from = 7, to = 8, steps = 70 }",
            "allowed is at most 4096 arms",
        ),
        (
            "placement = { from = 1, to = 3, steps = 3 }",
            "a range or follow is allowed only for numeric fields",
        ),
        (
            "vehicles = { follow = \"nothing\", per = 3.0 }",
            "vehicles = { follow = \"nothing\" } is invalid",
        ),
    ];
    for (i, (text, needle)) in cases.iter().enumerate() {
        let prefix = match (text.contains("horizon"), text.contains("warmup")) {
            (false, false) => "horizon = 30\nwarmup = 0\n",
            (false, true) => "horizon = 30\n",
            (true, false) => "warmup = 0\n",
            (true, true) => "",
        };
        let file = scenario(dir.path(), &format!("bad{i}"), &format!("{prefix}{text}\n"));
        refused(
            dir.path(),
            &["mc", file.to_str().unwrap(), "--out", "o"],
            &[needle],
        );
    }
    assert!(!dir.path().join("o").join("runs.csv").exists());
    // --set lists are checked the same way.
    let file = scenario(dir.path(), "good", "horizon = 30\nwarmup = 0\n");
    refused(
        dir.path(),
        &[
            "mc",
            file.to_str().unwrap(),
            "--set",
            "time_gap=[1.5,-1]",
            "--out",
            "o",
        ],
        &["in the arm time_gap = -1: time_gap = -1"],
    );
}

/// A sweep whose arms have curves of different lengths (the open road's
/// curve has one point per follower) shards and merges into the bytes of
/// one `mc`: the checkpoint pads the shorter curves and the merge cuts them
/// back.
#[test]
fn a_sweep_with_curves_of_different_lengths_shards_and_merges_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let file = scenario(
        dir.path(),
        "lengths",
        "vehicles = [5, 12]\nkinds = [\"HV\", \"AV\"]\nmpr = 0.2\nhorizon = 30\nwarmup = 15\nruns = 3\n",
    );
    let f = file.to_str().unwrap();
    let whole = dir.path().join("whole");
    ok(dir.path(), &["mc", f, "--out", whole.to_str().unwrap()]);
    let (_, rows) = csv(&whole.join("curves.csv"));
    let points = |n: &str| rows.iter().filter(|r| r[0] == n).count();
    assert_eq!((points("5"), points("12")), (2 * 5, 2 * 12));
    let mut shards = Vec::new();
    for i in 0..3 {
        let out = dir.path().join(format!("shard{i}"));
        ok(
            dir.path(),
            &[
                "mc",
                f,
                "--shard",
                &format!("{i}/3"),
                "--out",
                out.to_str().unwrap(),
            ],
        );
        shards.push(out);
    }
    let merged = dir.path().join("merged");
    let mut args = vec!["merge", "--out", merged.to_str().unwrap()];
    args.extend(shards.iter().map(|p| p.to_str().unwrap()));
    ok(dir.path(), &args);
    common::assert_same_results(&whole, &merged);
}

/// The guard modes and sigma tables of docs/model.md §2.1-2.2 are scenario
/// values like any other, so they sweep; runs.csv carries each run's guard
/// fallbacks and wave speed, and `mc` prints the wave speed beside Newell's
/// and Sugiyama's.
#[test]
fn guard_modes_and_sigma_tables_sweep_with_waves_reported() {
    let dir = tempfile::tempdir().unwrap();
    let file = scenario(
        dir.path(),
        "modes",
        "road = \"ring\"\nring_length = 2500\nvehicles = 100\nkinds = [\"HV\", \"MAV\"]\n\
         mpr = 0.1\nhorizon = 1200\nwarmup = 0\nruns = 2\n\
         guard = [\"exact\", \"conservative\", false]\n\
         sigma = [0.25, [[0.0, 0.1], [10.0, 0.4]]]\n",
    );
    let out = dir.path().join("modes-out");
    let stdout = ok(
        dir.path(),
        &["mc", file.to_str().unwrap(), "--out", out.to_str().unwrap()],
    );
    let (header, rows) = csv(&out.join("runs.csv"));
    assert_eq!(&header[..3], ["sigma", "guard", "kind"]);
    assert_eq!(header[8], "guard_fallbacks");
    assert_eq!(header.last().unwrap(), "wave_speed_kmh");
    assert_eq!(rows.len(), 2 * 3 * 2 * 2);
    let settings: Vec<(&str, &str)> = rows
        .iter()
        .step_by(4)
        .map(|r| (r[0].as_str(), r[1].as_str()))
        .collect();
    assert_eq!(
        settings,
        [
            ("0.25", "exact"),
            ("0.25", "conservative"),
            ("0.25", "false"),
            ("0:0.1;10:0.4", "exact"),
            ("0:0.1;10:0.4", "conservative"),
            ("0:0.1;10:0.4", "false")
        ]
    );
    let wave = header.len() - 1;
    let mut waves = 0;
    for r in &rows {
        r[8].parse::<u64>().unwrap();
        if !r[wave].is_empty() {
            let kmh: f64 = r[wave].parse().unwrap();
            assert!(kmh.is_finite() && kmh < 0.0, "{r:?}");
            waves += 1;
        }
    }
    // An all-HV ring of 100 at 25 m spacing goes into stop-and-go within
    // the 20 minutes, so its runs have waves to measure.
    assert!(waves > 0, "{rows:?}");
    assert!(
        stdout
            .contains("Newell -s_j/tau = -18.0 km/h, Sugiyama et al. 2008 observed about -20 km/h"),
        "{stdout}"
    );
    // A bad table is refused before any work, naming sigma and the arm.
    let bad = scenario(
        dir.path(),
        "bad-table",
        "horizon = 30\nwarmup = 0\nsigma = [0.25, [[10.0, 0.1], [0.0, 0.2]]]\n",
    );
    refused(
        dir.path(),
        &["mc", bad.to_str().unwrap(), "--out", "o"],
        &["in the arm sigma = 10:0.1;0:0.2: sigma"],
    );
}

/// `stopgo run` of a sweep writes one set of files per arm, named by the
/// arm's values; a scenario file over the size limit is refused unread.
#[test]
fn run_names_files_by_the_swept_values_and_big_files_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let file = scenario(
        dir.path(),
        "run-sweep",
        "vehicles = 5\nhorizon = 15\nwarmup = 0\nsigma = [0.1, 0.5]\n",
    );
    let out = dir.path().join("r");
    ok(
        dir.path(),
        &[
            "run",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
    );
    for name in [
        "trajectories_sigma-0.1_all-HV.csv",
        "trajectories_sigma-0.5_all-HV.csv",
    ] {
        assert!(out.join(name).is_file(), "{name}");
    }
    common::assert_figure(&out, "space_time_sigma-0.5_all-HV");
    let (header, rows) = csv(&out.join("runs.csv"));
    assert_eq!(header[0], "sigma");
    assert_eq!(rows.len(), 2);
    // 100 MB of positions: refused before it is read into memory.
    let big = dir.path().join("big.toml");
    let mut text = String::from("placement = \"explicit\"\npositions = [");
    text.push_str(&"1, ".repeat(40 << 20));
    text.push_str("1]\n");
    std::fs::write(&big, text).unwrap();
    let stderr = refused(
        dir.path(),
        &["mc", big.to_str().unwrap(), "--out", "o"],
        &["has more than 1048576 bytes"],
    );
    assert!(stderr.len() < 400, "{stderr}");
}
