//! The bad-input matrix: every invalid field stops `stopgo` before any work,
//! with exit code 2 and a message naming the field.

mod common;

use common::{scenario, stopgo};

/// `(scenario TOML, extra arguments, text the message must contain)`.
const CASES: &[(&str, &[&str], &str)] = &[
    ("vehicles = 0", &[], "vehicles = 0"),
    (
        "vehicles = 5000",
        &[],
        "vehicles = 5000 is invalid: allowed is 1 to 2048",
    ),
    ("vehicles = -3", &[], "vehicles = -3"),
    ("vehicle = 3", &[], "unknown field `vehicle`"),
    ("road = \"highway\"", &[], "road"),
    ("kind = \"BUS\"", &[], "kind `BUS` is invalid"),
    ("kinds = []", &[], "kinds = []"),
    ("kinds = [\"AV\", \"AV\"]", &[], "kinds contains AV twice"),
    ("kind = \"AV\"\nkinds = [\"MAV\"]", &[], "kind and kinds"),
    ("mpr = 1.5", &[], "mpr = 1.5 is invalid: allowed is 0 to 1"),
    ("mpr = -0.1", &[], "mpr = -0.1"),
    ("mprs = [0.1, 2]", &[], "mprs contains 2"),
    ("mpr = 0.1\nmprs = [0.2]", &[], "mpr and mprs"),
    (
        "kind = \"AV\"\nmprs = [0.014, 0.006]",
        &[],
        "mprs contains 0.014 and 0.006, which both give 1 AV among 100 vehicles",
    ),
    ("placement = \"explicit\"", &[], "positions is missing"),
    (
        "placement = \"explicit\"\npositions = [0]",
        &[],
        "positions contains 0",
    ),
    (
        "placement = \"explicit\"\npositions = [101]",
        &[],
        "positions contains 101",
    ),
    (
        "placement = \"explicit\"\npositions = [3, 3]",
        &[],
        "positions contains 3 twice",
    ),
    (
        "placement = \"explicit\"\npositions = [-1]",
        &[],
        "positions contains -1",
    ),
    (
        "positions = [3]",
        &[],
        "positions is invalid with placement = \"random\"",
    ),
    ("placement = \"sideways\"", &[], "placement"),
    ("anticipation_depth = 0", &[], "anticipation_depth = 0"),
    ("anticipation_depth = 17", &[], "anticipation_depth = 17"),
    ("group_aggregation = \"max\"", &[], "group_aggregation"),
    ("sigma = -0.1", &[], "sigma = -0.1"),
    ("sigma = nan", &[], "sigma = NaN"),
    ("free_flow_speed = 0", &[], "free_flow_speed = 0"),
    ("free_flow_speed = inf", &[], "free_flow_speed = inf"),
    ("jam_spacing = -7.5", &[], "jam_spacing = -7.5"),
    ("time_gap = 0", &[], "time_gap = 0"),
    ("min_spacing = 0", &[], "min_spacing = 0"),
    ("guard = 1", &[], "guard"),
    ("initial_spacing = 2", &[], "initial_spacing = 2"),
    (
        "ring_length = 500",
        &[],
        "ring_length = 500 is invalid on the open road",
    ),
    (
        "road = \"ring\"\ninitial_spacing = 22",
        &[],
        "initial_spacing = 22 is invalid on the ring",
    ),
    (
        "road = \"ring\"\nring_length = 100",
        &[],
        "ring_length = 100 is too short",
    ),
    ("road = \"ring\"\nring_length = -1", &[], "ring_length = -1"),
    (
        "road = \"ring\"\nleader_speed = 3",
        &[],
        "leader_speed = 3 is invalid on the ring",
    ),
    ("leader_speed = -1", &[], "leader_speed = -1"),
    (
        "horizon = 100",
        &[],
        "horizon = 100 is invalid: allowed is a whole multiple of time_gap",
    ),
    ("horizon = 0", &[], "horizon = 0"),
    ("horizon = 60\nwarmup = 90", &[], "warmup = 90"),
    (
        "warmup = 1",
        &[],
        "warmup = 1 is invalid: allowed is a whole multiple",
    ),
    (
        "runs = 0",
        &[],
        "runs = 0 is invalid: allowed is 1 to 1000000",
    ),
    (
        "road = \"ring\"\nring_length = 6000\nvehicles = 200\nhorizon = 36000\nruns = 100000",
        &[],
        "runs = 100000 is invalid: allowed is at most 22368 for this scenario",
    ),
    ("seed = -1", &[], "seed = -1"),
    ("seed = \"abc\"", &[], "seed = \"abc\""),
    ("name = \"a/b\"", &[], "name = \"a/b\""),
    ("", &["--set", "mpr=7"], "mpr = 7"),
    ("", &["--set", "colour=red"], "unknown field `colour`"),
    ("", &["--set", "novalue"], "novalue"),
    ("", &["--runs", "0"], "runs = 0"),
    ("", &["--seed=-4"], "--seed"),
    ("", &["--seed", "abc"], "--seed"),
    (
        "runs = 3",
        &["--run-index", "3"],
        "--run-index = 3 is invalid: allowed is 0 to runs - 1 = 2",
    ),
];

#[test]
fn every_invalid_field_exits_2_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    for (i, (toml, extra, expected)) in CASES.iter().enumerate() {
        let file = scenario(dir.path(), &format!("case{i}"), toml);
        let out_dir = dir.path().join(format!("out{i}"));
        let command = if extra.contains(&"--run-index") {
            "run"
        } else {
            "mc"
        };
        let mut args = vec![
            command,
            file.to_str().unwrap(),
            "--out",
            out_dir.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let out = stopgo(dir.path(), &args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(
            out.status.code(),
            Some(2),
            "case {toml:?} {extra:?}: {stderr}"
        );
        assert!(
            stderr.contains(expected),
            "case {toml:?} {extra:?}: expected {expected:?} in\n{stderr}"
        );
        // Nothing ran: no results were written.
        assert!(
            !out_dir.join("curves.csv").exists(),
            "case {toml:?} wrote results"
        );
    }
}

#[test]
fn unwritable_output_and_missing_scenarios_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let file = scenario(dir.path(), "ok", "vehicles = 3\nhorizon = 3\nwarmup = 0");
    let blocker = dir.path().join("a-file");
    std::fs::write(&blocker, "not a folder").unwrap();
    let inside = blocker.join("out");
    for command in ["run", "mc"] {
        let out = stopgo(
            dir.path(),
            &[
                command,
                file.to_str().unwrap(),
                "--out",
                inside.to_str().unwrap(),
            ],
        );
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{stderr}");
        assert!(stderr.contains("--out = "), "{stderr}");
    }
    let out = stopgo(dir.path(), &["paper", "--out", inside.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let out = stopgo(dir.path(), &["run", "no-such-preset"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr.contains("neither a preset"), "{stderr}");
    // Clap's own usage errors are exit 2 as well.
    for args in [
        &["mc", "exp1", "--threads", "0"][..],
        &["frobnicate"],
        &["run"],
    ] {
        let out = stopgo(dir.path(), args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
    }
}
