//! Shards and merge, and the output-folder and checkpoint safety rules,
//! through the real binary: 1 to 4 shards merged give the bytes of one
//! `mc`; mixed, missing, duplicate and unfinished shards are refused
//! naming which; two writers never share a checkpoint.

mod common;

use common::{STOPGO, assert_same_results, ok, refused, scenario};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Two arms on a ring (one curve point per step) with 7 runs: 14 units,
/// which 3 and 4 shards split unevenly.
const RING: &str = r#"
road = "ring"
ring_length = 300
vehicles = 12
kinds = ["HV", "MAV"]
mpr = 0.25
horizon = 30
warmup = 0
runs = 7
seed = 41
"#;

/// Three arms on the open road over two MPRs: two curve figures.
const OPEN: &str = r#"
road = "open"
vehicles = 20
kind = "FCAV"
mprs = [0.1, 0.2]
horizon = 45
warmup = 15
runs = 5
seed = 3
"#;

/// A sweep whose arms' curves differ in length (two horizons on the ring),
/// so that the shards' records of the shorter arms are padded.
const SWEEP: &str = r#"
road = "ring"
ring_length = 300
vehicles = 12
kind = "MAV"
mpr = 0.25
horizon = [15, 30]
sigma = [0.25, 0.5]
warmup = 0
runs = 4
seed = 9
"#;

/// A batch long enough to be caught running (debug build: several seconds).
const LONG: &str = r#"
road = "ring"
ring_length = 1000
vehicles = 40
kinds = ["HV", "MAV"]
mpr = 0.05
horizon = 300
warmup = 0
runs = 1500
seed = 5
"#;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn stderr_of(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn metadata(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("metadata.json")).unwrap()).unwrap()
}

/// metadata.json without the fields that describe the process.
fn batch_fields(dir: &Path) -> serde_json::Value {
    let mut m = metadata(dir);
    for key in ["argv", "threads", "started_utc", "timings"] {
        m.as_object_mut().unwrap().remove(key);
    }
    m
}

fn shard_dirs(dir: &Path, file: &str, n: u32, threads: &str) -> Vec<PathBuf> {
    (0..n)
        .map(|i| {
            let out = dir.join(format!("{file}-{n}-shard{i}"));
            ok(
                dir,
                &[
                    "mc",
                    file,
                    "--shard",
                    &format!("{i}/{n}"),
                    "--threads",
                    threads,
                    "--out",
                    s(&out),
                ],
            );
            out
        })
        .collect()
}

/// 1, 2, 3 and 4 shards, merged, write the bytes of one `mc`: every CSV and
/// figure, and metadata.json up to the process fields.
#[test]
fn merged_shards_equal_one_mc_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    for (name, text) in [("ring", RING), ("open", OPEN)] {
        let file = scenario(dir.path(), name, text);
        let f = s(&file);
        let whole = dir.path().join(format!("{name}-whole"));
        ok(dir.path(), &["mc", f, "--threads", "2", "--out", s(&whole)]);
        for n in 1..=4 {
            let shards = shard_dirs(dir.path(), f, n, if n % 2 == 0 { "1" } else { "2" });
            let merged = dir.path().join(format!("{name}-merged-{n}"));
            let mut args = vec!["merge", "--out", s(&merged)];
            // Reversed order: the merge files runs by unit, not by argument.
            args.extend(shards.iter().rev().map(|p| s(p)));
            let said = ok(dir.path(), &args);
            assert!(said.contains(&format!("merged {n} shard(s)")), "{said}");
            assert_same_results(&whole, &merged);
            assert_eq!(
                batch_fields(&whole),
                batch_fields(&merged),
                "{name}, {n} shards"
            );
            let pngs = std::fs::read_dir(&merged)
                .unwrap()
                .filter(|e| {
                    e.as_ref()
                        .unwrap()
                        .path()
                        .extension()
                        .is_some_and(|x| x == "png")
                })
                .count();
            assert!(pngs >= 1, "figures are merged too");
        }
    }
    // A glob pattern names the shards too.
    let merged = dir.path().join("ring-glob");
    let pattern = format!("{}-3-shard*", dir.path().join("ring.toml").display());
    ok(dir.path(), &["merge", "--out", s(&merged), &pattern]);
    assert_same_results(&dir.path().join("ring-whole"), &merged);
}

/// `stopgo merge` with the memory limit set through the environment.
fn merge_with_limit(
    dir: &Path,
    limit: &str,
    out: &Path,
    shards: &[PathBuf],
) -> std::process::Output {
    let mut cmd = Command::new(STOPGO);
    cmd.args(["merge", "--out", s(out)])
        .args(shards.iter().map(|p| s(p)))
        .env("STOPGO_MERGE_MEMORY_BYTES", limit)
        .current_dir(dir);
    cmd.output().unwrap()
}

/// Bytes of every run's curve of the batch in `dir` (an `mc` output).
fn curve_bytes(dir: &Path) -> u64 {
    let m = metadata(dir);
    let ring = m["scenario"]["road"] == "ring";
    let points = if ring {
        m["steps"].as_u64().unwrap() + 1
    } else {
        m["vehicles"].as_u64().unwrap()
    };
    let units = m["runs"].as_u64().unwrap() * m["arms"].as_array().unwrap().len() as u64;
    units * points * 8
}

/// Above the merge's memory limit the merge streams: it reads each arm's
/// records back from the shards in run order, twice, instead of holding
/// them, and writes the same bytes as one `mc` (every CSV and figure, and
/// metadata.json up to the process fields). The limit is forced through
/// STOPGO_MERGE_MEMORY_BYTES: 0, and one byte below the batch's curves;
/// at exactly their size the merge holds them. Shards run on 2 threads,
/// so their records are not in run order in the files; a sweep's shorter
/// curves are padded in them.
#[test]
fn a_streamed_merge_writes_the_bytes_of_one_mc() {
    let dir = tempfile::tempdir().unwrap();
    for (name, text) in [("ring", RING), ("open", OPEN), ("sweep", SWEEP)] {
        let file = scenario(dir.path(), name, text);
        let f = s(&file);
        let whole = dir.path().join(format!("{name}-whole"));
        ok(dir.path(), &["mc", f, "--threads", "1", "--out", s(&whole)]);
        let shards = shard_dirs(dir.path(), f, 3, "2");
        let mut limits = vec![("0".to_string(), true)];
        if name != "sweep" {
            let bytes = curve_bytes(&whole);
            limits.push(((bytes - 1).to_string(), true));
            limits.push((bytes.to_string(), false));
        }
        for (limit, streamed) in limits {
            let merged = dir.path().join(format!("{name}-merged-{limit}"));
            let out = merge_with_limit(dir.path(), &limit, &merged, &shards);
            let said = String::from_utf8_lossy(&out.stdout).into_owned();
            assert!(out.status.success(), "{said}{}", stderr_of(&out));
            assert_eq!(
                said.contains("(streamed"),
                streamed,
                "{name}, {limit}: {said}"
            );
            assert_eq!(metadata(&merged)["timings"]["streamed"], streamed);
            assert_same_results(&whole, &merged);
            assert_eq!(
                batch_fields(&whole),
                batch_fields(&merged),
                "{name}, {limit}"
            );
        }
        // The streamed merge still refuses a set with a shard missing.
        let merged = dir.path().join(format!("{name}-missing"));
        let out = merge_with_limit(dir.path(), "0", &merged, &shards[..2]);
        assert_eq!(out.status.code(), Some(2), "{}", stderr_of(&out));
        assert!(stderr_of(&out).contains("2/3"), "{}", stderr_of(&out));
    }
    // A limit that is not a number of bytes is refused, naming it.
    let out = merge_with_limit(
        dir.path(),
        "1 GiB",
        &dir.path().join("bad"),
        &[dir.path().join("ring-whole")],
    );
    assert_eq!(out.status.code(), Some(2));
    let err = stderr_of(&out);
    assert!(
        err.contains("STOPGO_MERGE_MEMORY_BYTES = \"1 GiB\"") && err.contains("whole number"),
        "{err}"
    );
}

#[test]
fn mixed_missing_duplicate_and_unfinished_shards_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let file = scenario(dir.path(), "ring", RING);
    let f = s(&file);
    let shards = shard_dirs(dir.path(), f, 3, "1");
    let out = dir.path().join("merged");
    let o = s(&out);
    // Missing.
    refused(
        dir.path(),
        &["merge", "--out", o, s(&shards[0]), s(&shards[2])],
        &["1/3", "missing"],
    );
    // Duplicate.
    refused(
        dir.path(),
        &[
            "merge",
            "--out",
            o,
            s(&shards[0]),
            s(&shards[1]),
            s(&shards[1]),
            s(&shards[2]),
        ],
        &["1/3", "given twice", s(&shards[1])],
    );
    // Mixed: shard 1 of another seed's batch.
    let other = dir.path().join("other-seed");
    ok(
        dir.path(),
        &[
            "mc",
            f,
            "--seed",
            "42",
            "--shard",
            "1/3",
            "--out",
            s(&other),
        ],
    );
    refused(
        dir.path(),
        &["merge", "--out", o, s(&shards[0]), s(&other), s(&shards[2])],
        &[
            "different batches",
            "seed = 41 in the first, 42 in the second",
        ],
    );
    // Mixed splits.
    let half = dir.path().join("half");
    ok(dir.path(), &["mc", f, "--shard", "1/2", "--out", s(&half)]);
    refused(
        dir.path(),
        &["merge", "--out", o, s(&shards[0]), s(&half)],
        &["split the batch differently", "1/2"],
    );
    // Not a shard folder.
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    refused(
        dir.path(),
        &["merge", "--out", o, s(&empty)],
        &["no shard.stopgo", s(&empty)],
    );
    assert!(
        !out.join("curves.csv").exists(),
        "nothing merged on bad input"
    );
    // Out of range.
    for bad in ["3/3", "0/0", "2/-1", "1", "a/b"] {
        refused(dir.path(), &["mc", f, "--shard", bad], &[bad]);
    }
    refused(
        dir.path(),
        &["mc", f, "--shard", "0/15"],
        &["--shard = 0/15", "1 to 14"],
    );
}

/// A shard stopped part-way is refused by the merge, and resumes into the
/// same bytes.
#[test]
fn an_interrupted_shard_resumes_and_merges() {
    let dir = tempfile::tempdir().unwrap();
    let file = scenario(dir.path(), "long", LONG);
    let f = s(&file);
    let shard0 = dir.path().join("s0");
    let mut child = spawn(
        dir.path(),
        &[
            "mc",
            f,
            "--shard",
            "0/2",
            "--threads",
            "1",
            "--out",
            s(&shard0),
        ],
    );
    wait_for_records(&mut child, &shard0, 5);
    let _ = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130));
    let shard1 = dir.path().join("s1");
    ok(
        dir.path(),
        &["mc", f, "--shard", "1/2", "--out", s(&shard1)],
    );
    let out = dir.path().join("merged");
    refused(
        dir.path(),
        &["merge", "--out", s(&out), s(&shard0), s(&shard1)],
        &["unfinished", "0/2", "--resume"],
    );
    ok(
        dir.path(),
        &["mc", f, "--shard", "0/2", "--out", s(&shard0), "--resume"],
    );
    // Resuming a finished shard does nothing and succeeds.
    let again = ok(
        dir.path(),
        &["mc", f, "--shard", "0/2", "--out", s(&shard0), "--resume"],
    );
    assert!(again.contains("already complete"), "{again}");
    ok(
        dir.path(),
        &["merge", "--out", s(&out), s(&shard0), s(&shard1)],
    );
    let whole = dir.path().join("whole");
    ok(dir.path(), &["mc", f, "--out", s(&whole)]);
    assert_same_results(&whole, &out);
    // Streamed, the resumed shard merges into the same bytes too.
    let streamed = dir.path().join("streamed");
    let said = merge_with_limit(dir.path(), "0", &streamed, &[shard0, shard1]);
    assert!(said.status.success(), "{}", stderr_of(&said));
    assert_same_results(&whole, &streamed);
}

fn spawn(dir: &Path, args: &[&str]) -> Child {
    Command::new(STOPGO)
        .args(args)
        .current_dir(dir)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn wait_for_records(child: &mut Child, out: &Path, n: usize) {
    let start = Instant::now();
    while stopgo_host::checkpoint::count_records(&out.join(".checkpoint.stopgo")) < n {
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the batch ended ({status}) before it could be caught running");
        }
        assert!(start.elapsed() < Duration::from_secs(120), "no progress");
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// A second writer, and a --resume, while a batch runs are refused naming
/// its process; the batch itself is unharmed and finishes.
#[test]
fn a_running_batch_owns_its_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let file = scenario(dir.path(), "long", LONG);
    let f = s(&file);
    let out = dir.path().join("out");
    let mut first = spawn(
        dir.path(),
        &[
            "mc",
            f,
            "--runs",
            "30000",
            "--threads",
            "1",
            "--out",
            s(&out),
        ],
    );
    wait_for_records(&mut first, &out, 3);
    let pid = format!("process {}", first.id());
    refused(
        dir.path(),
        &["mc", f, "--out", s(&out)],
        &[&pid, "still running"],
    );
    refused(
        dir.path(),
        &["mc", f, "--out", s(&out), "--resume"],
        &[&pid],
    );
    refused(dir.path(), &["mc", f, "--out", s(&out), "--force"], &[&pid]);
    refused(
        dir.path(),
        &["mc", f, "--seed", "9", "--out", s(&out), "--resume"],
        &[&pid],
    );
    // Stop it, then a resume with other arguments names the difference.
    let _ = Command::new("kill")
        .args(["-INT", &first.id().to_string()])
        .status();
    assert_eq!(first.wait().unwrap().code(), Some(130));
    refused(
        dir.path(),
        &["mc", f, "--runs", "29999", "--out", s(&out), "--resume"],
        &[
            "other arguments",
            "runs = 30000 in the checkpoint, 29999 now",
        ],
    );
    refused(
        dir.path(),
        &["mc", f, "--out", s(&out)],
        &["--resume", "--force"],
    );
}

#[test]
fn empty_checkpoints_count_as_none_and_leftover_temporaries_go() {
    let dir = tempfile::tempdir().unwrap();
    let file = scenario(dir.path(), "ring", RING);
    let f = s(&file);
    let whole = dir.path().join("whole");
    ok(dir.path(), &["mc", f, "--out", s(&whole)]);
    for resume in [false, true] {
        let out = dir.path().join(format!("empty-{resume}"));
        std::fs::create_dir_all(&out).unwrap();
        std::fs::write(out.join(".checkpoint.stopgo"), b"").unwrap();
        // A temporary file of a killed write (pid far beyond any real one).
        std::fs::write(out.join(".curves.csv.tmp-4194999"), b"half").unwrap();
        let mut args = vec!["mc", f, "--out", s(&out)];
        if resume {
            args.push("--resume");
        }
        ok(dir.path(), &args);
        assert_same_results(&whole, &out);
    }
}

#[test]
fn other_scenarios_folders_need_force_and_names_stay_in_out() {
    let dir = tempfile::tempdir().unwrap();
    let file = scenario(dir.path(), "ring", RING);
    let f = s(&file);
    let out = dir.path().join("out");
    ok(dir.path(), &["mc", f, "--out", s(&out)]);
    let before = std::fs::read(out.join("runs.csv")).unwrap();
    // The same scenario again is fine; another needs --force.
    ok(dir.path(), &["mc", f, "--out", s(&out)]);
    refused(
        dir.path(),
        &["mc", f, "--runs", "3", "--out", s(&out)],
        &["another scenario", "runs = 7 there, 3 now", "--force"],
    );
    refused(
        dir.path(),
        &["mc", f, "--runs", "3", "--out", s(&out), "--resume"],
        &["runs = 7 there, 3 now"],
    );
    refused(
        dir.path(),
        &["run", f, "--out", s(&out)],
        &["outputs of `mc`", "--force"],
    );
    refused(
        dir.path(),
        &["paper", "--max-runs", "1", "--out", s(&out)],
        &["outputs of `mc`, not `paper`", "--force"],
    );
    assert_eq!(
        std::fs::read(out.join("runs.csv")).unwrap(),
        before,
        "nothing lost"
    );
    ok(
        dir.path(),
        &["mc", f, "--runs", "3", "--out", s(&out), "--force"],
    );
    assert_ne!(std::fs::read(out.join("runs.csv")).unwrap(), before);
    // Names that would escape out/.
    let dots = scenario(dir.path(), "dots", &format!("{RING}name = \"..\"\n"));
    refused(dir.path(), &["mc", s(&dots)], &["name = \"..\"", "out/"]);
    assert!(
        !dir.path()
            .join("out")
            .join("..")
            .join("curves.csv")
            .exists()
    );
}

/// The first SIGINT or SIGTERM ends the command in any phase, here while
/// it waits for its scenario on a FIFO.
#[test]
#[cfg(unix)]
fn signals_outside_the_simulation_stop_at_once() {
    let dir = tempfile::tempdir().unwrap();
    for sig in ["-INT", "-TERM"] {
        let fifo = dir.path().join(format!("fifo{sig}.toml"));
        let made = Command::new("mkfifo").arg(&fifo).status().unwrap();
        assert!(made.success());
        let mut child = spawn(
            dir.path(),
            &["mc", s(&fifo), "--out", s(&dir.path().join("o"))],
        );
        std::thread::sleep(Duration::from_millis(300));
        assert!(child.try_wait().unwrap().is_none(), "blocked on the FIFO");
        let _ = Command::new("kill")
            .args([sig, &child.id().to_string()])
            .status();
        let start = Instant::now();
        let status = loop {
            if let Some(status) = child.try_wait().unwrap() {
                break status;
            }
            assert!(
                start.elapsed() < Duration::from_secs(10),
                "{sig}: the first signal was swallowed"
            );
            std::thread::sleep(Duration::from_millis(10));
        };
        assert_eq!(status.code(), Some(130), "{sig}");
    }
}

/// Without --submit, `stopgo slurm` writes the array and merge scripts and
/// prints the sbatch commands; bad shard counts and options exit 2.
#[test]
fn slurm_writes_an_array_script_and_a_dependent_merge() {
    let dir = tempfile::tempdir().unwrap();
    let file = scenario(dir.path(), "ring", RING);
    let f = s(&file);
    let out = dir.path().join("cluster");
    let said = ok(
        dir.path(),
        &[
            "slurm",
            f,
            "--shards",
            "4",
            "--out",
            s(&out),
            "--partition",
            "short",
            "--time",
            "1:00:00",
            "--cpus-per-task",
            "3",
        ],
    );
    assert!(said.contains("sbatch --parsable"), "{said}");
    assert!(said.contains("--dependency=afterok:"), "{said}");
    let array = std::fs::read_to_string(out.join("slurm/array.sh")).unwrap();
    for want in [
        "#SBATCH --array=0-3\n",
        "#SBATCH --cpus-per-task=3\n",
        "#SBATCH --partition=short\n",
        "#SBATCH --time=1:00:00\n",
        "--shard \"$i/4\" --threads 3",
        "--resume",
        "resubmit.sh",
    ] {
        assert!(array.contains(want), "`{want}` not in array.sh:\n{array}");
    }
    let merge = std::fs::read_to_string(out.join("slurm/merge.sh")).unwrap();
    assert!(merge.contains(" merge --out "), "{merge}");
    // The scenario the tasks read is the same batch: a task run by hand
    // (as the array would) merges into the bytes of one mc.
    let scenario_file = out.join("slurm/scenario.toml");
    for i in 0..4 {
        ok(
            dir.path(),
            &[
                "mc",
                s(&scenario_file),
                "--shard",
                &format!("{i}/4"),
                "--out",
                s(&out.join("shards").join(i.to_string())),
                "--resume",
            ],
        );
    }
    let pattern = format!("{}/*", out.join("shards").display());
    ok(dir.path(), &["merge", "--out", s(&out), &pattern]);
    let whole = dir.path().join("whole");
    ok(dir.path(), &["mc", f, "--out", s(&whole)]);
    assert_same_results(&whole, &out);
    refused(
        dir.path(),
        &["slurm", f, "--shards", "15", "--out", s(&out)],
        &["--shards = 15", "1 to 14"],
    );
    refused(
        dir.path(),
        &[
            "slurm",
            f,
            "--shards",
            "2",
            "--out",
            s(&out),
            "--partition",
            "a b",
        ],
        &["--partition"],
    );
    // Another batch into the same folder is refused before any task runs.
    refused(
        dir.path(),
        &["slurm", f, "--shards", "4", "--seed", "8", "--out", s(&out)],
        &[
            "another scenario",
            "seed = 41 there, 8 now",
            "another --out",
        ],
    );
}
