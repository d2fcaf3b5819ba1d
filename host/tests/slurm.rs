//! `stopgo slurm --submit` on a real Slurm cluster: a 4-task array of a
//! real scenario and its merge job give the bytes of one local `mc`.
//!
//! Needs running munged, slurmctld and slurmd: `scripts/slurm.sh` starts a
//! single-node cluster, runs this test with `STOPGO_SLURM=1` and stops the
//! daemons. Run any other way, the test is ignored; run with `--ignored`
//! but without the variable, it fails rather than pass without a cluster.

mod common;

use common::{assert_same_results, ok, scenario};
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

const RING: &str = r#"
road = "ring"
ring_length = 600
vehicles = 24
kinds = ["HV", "MAV", "FCAV"]
mpr = 0.125
horizon = 90
warmup = 30
runs = 9
seed = 2024
"#;

fn job_id(stdout: &str, what: &str) -> String {
    stdout
        .lines()
        .find_map(|l| l.strip_prefix(what))
        .map(|id| id.trim().to_string())
        .unwrap_or_else(|| panic!("no `{what}` line in:\n{stdout}"))
}

/// The job's state from `scontrol show job` (jobs stay listed for
/// MinJobAge = 300 s after they end).
fn job_state(id: &str) -> String {
    let out = Command::new("scontrol")
        .args(["show", "job", id])
        .output()
        .expect("scontrol runs");
    let text = String::from_utf8_lossy(&out.stdout);
    text.split_whitespace()
        .find_map(|w| w.strip_prefix("JobState="))
        .unwrap_or("UNKNOWN")
        .to_string()
}

/// Waits until job `id` has left the pending and running states; returns
/// its final state.
fn wait_for(id: &str, deadline: Instant) -> String {
    loop {
        let state = job_state(id);
        if !["PENDING", "CONFIGURING", "RUNNING", "COMPLETING"].contains(&state.as_str())
            || Instant::now() > deadline
        {
            return state;
        }
        std::thread::sleep(Duration::from_millis(250));
    }
}

/// Every Slurm log under `out/slurm`, for a failure message.
fn logs(out: &Path) -> String {
    let mut text = String::new();
    for entry in std::fs::read_dir(out.join("slurm")).unwrap().flatten() {
        if entry.path().extension().is_some_and(|e| e == "log") {
            text += &format!(
                "--- {}\n{}",
                entry.path().display(),
                std::fs::read_to_string(entry.path()).unwrap_or_default()
            );
        }
    }
    text
}

fn metadata(dir: &Path) -> serde_json::Value {
    let mut m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("metadata.json")).unwrap()).unwrap();
    for key in ["argv", "threads", "started_utc", "timings"] {
        m.as_object_mut().unwrap().remove(key);
    }
    m
}

#[test]
#[ignore = "needs a running Slurm cluster: scripts/slurm.sh starts one and runs this test"]
fn a_four_task_array_merges_into_the_bytes_of_one_mc() {
    assert_eq!(
        std::env::var("STOPGO_SLURM").as_deref(),
        Ok("1"),
        "STOPGO_SLURM=1 says a Slurm cluster is up: run this test through scripts/slurm.sh"
    );
    let started = Instant::now();
    let dir = tempfile::tempdir().unwrap();
    let file = scenario(dir.path(), "cluster", RING);
    let f = file.to_str().unwrap();
    let out = dir.path().join("cluster-out");
    let said = ok(
        dir.path(),
        &[
            "slurm",
            f,
            "--shards",
            "4",
            "--out",
            out.to_str().unwrap(),
            "--cpus-per-task",
            "1",
            "--time",
            "10:00",
            "--submit",
        ],
    );
    let array = job_id(&said, "array job ");
    let merge = job_id(&said, "merge job ");
    println!("array job {array}, merge job {merge}");
    let deadline = started + Duration::from_secs(600);
    let state = wait_for(&merge, deadline);
    assert_eq!(state, "COMPLETED", "merge job {merge}\n{}", logs(&out));
    println!(
        "4-task array and merge done in {:.1} s (wall, from submission)",
        started.elapsed().as_secs_f64()
    );
    for i in 0..4 {
        assert!(
            out.join("shards")
                .join(i.to_string())
                .join("shard.stopgo")
                .exists()
        );
    }
    let local = dir.path().join("local");
    ok(dir.path(), &["mc", f, "--out", local.to_str().unwrap()]);
    assert_same_results(&local, &out);
    assert_eq!(metadata(&local), metadata(&out));
}

/// A task that fails cancels the merge and prints the resubmit command in
/// its log; resubmitted, it completes the batch with the bytes of one `mc`.
#[test]
#[ignore = "needs a running Slurm cluster: scripts/slurm.sh starts one and runs this test"]
fn a_failed_task_is_resubmitted_and_the_batch_completes() {
    assert_eq!(
        std::env::var("STOPGO_SLURM").as_deref(),
        Ok("1"),
        "STOPGO_SLURM=1 says a Slurm cluster is up: run this test through scripts/slurm.sh"
    );
    let deadline = Instant::now() + Duration::from_secs(600);
    let dir = tempfile::tempdir().unwrap();
    let file = scenario(dir.path(), "cluster", RING);
    let f = file.to_str().unwrap();
    let out = dir.path().join("failing");
    // Task 2 cannot create its shard folder: a file is in the way.
    std::fs::create_dir_all(out.join("shards")).unwrap();
    std::fs::write(out.join("shards").join("2"), b"in the way").unwrap();
    let said = ok(
        dir.path(),
        &[
            "slurm",
            f,
            "--shards",
            "4",
            "--out",
            out.to_str().unwrap(),
            "--submit",
        ],
    );
    let merge = job_id(&said, "merge job ");
    let state = wait_for(&merge, deadline);
    assert_ne!(
        state, "COMPLETED",
        "the merge must not run after a failed task"
    );
    let log = std::fs::read_to_string(out.join("slurm").join("shard-2.log")).unwrap();
    assert!(
        log.contains("shard 2/4 failed") && log.contains("resubmit.sh 2"),
        "task 2's log:\n{log}"
    );
    for i in [0, 1, 3] {
        assert!(
            out.join("shards")
                .join(i.to_string())
                .join("shard.stopgo")
                .exists()
        );
    }
    std::fs::remove_file(out.join("shards").join("2")).unwrap();
    let resubmit = out.join("slurm").join("resubmit.sh");
    let again = Command::new("bash")
        .arg(&resubmit)
        .arg("2")
        .output()
        .expect("resubmit.sh runs");
    let again_said = String::from_utf8_lossy(&again.stdout).into_owned();
    assert!(
        again.status.success(),
        "{again_said}{}",
        String::from_utf8_lossy(&again.stderr)
    );
    let merge = again_said
        .split("merge job ")
        .nth(1)
        .map(|id| id.trim().to_string())
        .unwrap_or_else(|| panic!("no merge job in: {again_said}"));
    let state = wait_for(&merge, deadline);
    assert_eq!(state, "COMPLETED", "merge job {merge}\n{}", logs(&out));
    let local = dir.path().join("local");
    ok(dir.path(), &["mc", f, "--out", local.to_str().unwrap()]);
    assert_same_results(&local, &out);
}
