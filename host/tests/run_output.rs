//! `stopgo run`'s output: the size estimate and its limit, and the
//! trajectory table streamed to disk as the run goes.

mod common;

use common::{ok, refused, scenario};
use stopgo_host::output::{TrajectoryCsvWriter, trajectories_csv};
use stopgo_host::plan::Plan;
use stopgo_host::scenario::Scenario;
use stopgo_host::simulate::{
    FIGURE_STATES, MAX_RUN_OUTPUT_BYTES, check_run_output_size, figure_stride, record,
    record_streaming, run_output_estimate, trajectories_estimate,
};

fn plan(text: &str) -> Plan {
    Plan::new(&Scenario::from_toml(text, "test").unwrap()).unwrap()
}

/// A ring of 2000 vehicles for 15,000 s: about 1 GB of trajectories.
const BIG: &str = "road = \"ring\"\nring_length = 30000\nvehicles = 2000\nhorizon = 15000\n\
                   warmup = 0\nruns = 1";

#[test]
fn run_over_the_limit_exits_2_naming_the_estimate_and_the_limit() {
    let dir = tempfile::tempdir().unwrap();
    let file = scenario(dir.path(), "big", BIG);
    let out = dir.path().join("out");
    let stderr = refused(
        dir.path(),
        &[
            "run",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        &[],
    );
    let estimate = run_output_estimate(&plan(BIG), 3);
    assert!(estimate > MAX_RUN_OUTPUT_BYTES, "test premise: {estimate}");
    let mb = format!("about {} MB", (estimate as f64 / 1e6).round());
    assert!(stderr.contains(&mb), "names the estimate ({mb}): {stderr}");
    assert!(
        stderr.contains("limit of 500 MB") && stderr.contains("--force"),
        "names the limit and the way out: {stderr}"
    );
    assert!(!out.exists(), "refused before anything is written");
    // --force lifts the refusal (the library check; running it would write a gigabyte).
    assert!(check_run_output_size(&plan(BIG), 3, true).is_ok());
    assert!(check_run_output_size(&plan(BIG), 3, false).is_err());
}

#[test]
fn exp6_as_a_single_run_is_refused_without_force() {
    // The case that used to write 647 MB without a word.
    let dir = tempfile::tempdir().unwrap();
    refused(
        dir.path(),
        &["run", "exp6", "--out", "o"],
        &["25 arm(s) x 200 vehicles x 2401 states"],
    );
}

#[test]
fn the_estimate_is_within_ten_percent_of_what_is_written() {
    // Tolerance: the estimate is exact for everything but the position and
    // speed texts, which it takes as 18 characters each; the shortest
    // round-trip text of these values is 15 to 19 characters, and a
    // stopped vehicle's 0.0 is 3, so 10 % bounds the error on any run with
    // positions above 1000 m (checked on both roads, in free flow and in
    // stop-and-go).
    for text in [
        "road = \"open\"\nvehicles = 40\nhorizon = 300\nwarmup = 0\nruns = 1",
        "road = \"ring\"\nring_length = 2500\nvehicles = 100\nhorizon = 600\nwarmup = 0\n\
         runs = 1\nkinds = [\"HV\", \"MAV\"]\nmpr = 0.05",
    ] {
        let p = plan(text);
        for arm in 0..p.arms.len() {
            let (_, traj) = record(&p, arm, 0).unwrap();
            let actual = trajectories_csv(&traj).len() as f64;
            let estimate = trajectories_estimate(&p, arm) as f64;
            assert!(
                (estimate / actual - 1.0).abs() < 0.10,
                "{text}: estimate {estimate} against {actual} bytes"
            );
        }
    }
}

#[test]
fn streamed_trajectories_are_the_bytes_of_the_in_memory_table() {
    let dir = tempfile::tempdir().unwrap();
    for text in [
        "road = \"open\"\nvehicles = 12\nhorizon = 90\nwarmup = 0\nruns = 3\n\
         kinds = [\"HV\", \"FCAV\"]\nmpr = 0.25",
        "road = \"ring\"\nring_length = 400\nvehicles = 16\nhorizon = 150\nwarmup = 0\n\
         runs = 2\nkinds = [\"HV\", \"MAV\", \"PCV\"]\nmpr = 0.25",
    ] {
        let p = plan(text);
        assert_eq!(figure_stride(&p, 0), 1, "small runs keep every state");
        for arm in 0..p.arms.len() {
            for run in 0..p.runs {
                let path = dir.path().join(format!("t{arm}-{run}.csv"));
                let writer = TrajectoryCsvWriter::create(&path).unwrap();
                let (streamed_result, copy) = record_streaming(&p, arm, run, writer).unwrap();
                let (result, traj) = record(&p, arm, run).unwrap();
                assert_eq!(std::fs::read(&path).unwrap(), trajectories_csv(&traj));
                assert_eq!(streamed_result, result);
                assert_eq!(copy, traj);
            }
        }
        // No temporary file is left behind.
        let leftovers: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().starts_with('.'))
            .collect();
        assert!(leftovers.is_empty(), "{leftovers:?}");
    }
}

#[test]
fn a_dropped_writer_leaves_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("trajectories.csv");
    let mut writer = TrajectoryCsvWriter::create(&path).unwrap();
    writer.write_state(0.0, [(0, "HV", 1.0, 2.0)]).unwrap();
    drop(writer);
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

#[test]
fn the_figures_copy_of_a_long_run_is_bounded() {
    // 2048 vehicles for 10^7 steps, the largest run validation accepts:
    // the copy for the figures keeps at most FIGURE_STATES vehicle-states.
    let p = plan(
        "road = \"ring\"\nring_length = 30000\nvehicles = 2048\nhorizon = 15000000\n\
         warmup = 0\nruns = 1",
    );
    assert_eq!(p.steps, 10_000_000);
    let stride = figure_stride(&p, 0);
    let kept = p.steps / stride + 2; // every stride-th state, and the last
    assert!(kept * 2048 <= FIGURE_STATES + 2 * 2048, "{stride} {kept}");
    assert!(kept >= 1000, "enough states to draw: {kept}");
    // A 200-vehicle ring over 100,000 steps keeps at most 4096 states per vehicle.
    let p = plan(
        "road = \"ring\"\nring_length = 6000\nvehicles = 200\nhorizon = 150000\n\
         warmup = 0\nruns = 1",
    );
    let kept = (p.steps + 1).div_ceil(figure_stride(&p, 0)) + 1;
    assert!((2048..=4097).contains(&kept), "{kept}");
}

#[test]
fn run_writes_the_streamed_table_and_its_figures() {
    let dir = tempfile::tempdir().unwrap();
    let file = scenario(
        dir.path(),
        "ring",
        "road = \"ring\"\nring_length = 600\nvehicles = 20\nhorizon = 120\nwarmup = 0\n\
         runs = 1\nkind = \"MAV\"\nmpr = 0.1",
    );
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
    let p = plan(&std::fs::read_to_string(&file).unwrap());
    let (_, traj) = record(&p, 0, 0).unwrap();
    assert_eq!(
        std::fs::read(out.join("trajectories.csv")).unwrap(),
        trajectories_csv(&traj)
    );
    let mut written = std::fs::metadata(out.join("trajectories.csv"))
        .unwrap()
        .len();
    for stem in ["space_time", "space_time_by_kind", "speed_over_time"] {
        common::assert_figure(&out, stem);
        for ext in ["png", "svg"] {
            written += std::fs::metadata(out.join(format!("{stem}.{ext}")))
                .unwrap()
                .len();
        }
    }
    let estimate = run_output_estimate(&p, 3);
    assert!(
        written <= estimate,
        "{written} bytes written, {estimate} estimated"
    );
}
