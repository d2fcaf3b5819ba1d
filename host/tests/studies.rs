//! STUDIES.md's numbers survive the move from 26 scenario files to a few
//! sweep files: every arm of every `studies/*.toml` sweep gives, run by run
//! and bit for bit, the rows of the per-value file it replaced (kept under
//! `host/tests/data/studies-before-sweeps/`). Both batches use the same
//! seed and run indices, so this holds for any run count; the test uses 2
//! runs per arm to stay fast, and STUDIES.md's 200 runs are the same
//! computation repeated.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use stopgo_host::batch::{BatchOptions, run_batch};
use stopgo_host::output::runs_csv;
use stopgo_host::plan::Plan;
use stopgo_host::scenario::Scenario;

const RUNS: &str = "2";

/// A sweep's plan with the header and rows of its `runs.csv`.
type Batch = (Plan, Vec<String>, Vec<Vec<String>>);

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn plan(path: &Path, old: bool) -> Plan {
    let text = std::fs::read_to_string(path).unwrap();
    let mut overrides = vec![("runs".to_string(), RUNS.to_string())];
    // The old files predate the guard modes: their guard (on unless `guard =
    // false`) is what is now called "conservative".
    if old && !text.contains("guard = false") {
        overrides.push(("guard".into(), "conservative".into()));
    }
    let s = Scenario::from_toml(&text, &path.display().to_string())
        .unwrap()
        .apply_overrides(&overrides)
        .unwrap();
    Plan::new(&s).unwrap()
}

/// `runs.csv` of the plan's batch: header and rows.
fn rows(plan: &Plan) -> (Vec<String>, Vec<Vec<String>>) {
    let outcome = run_batch(
        plan,
        &BatchOptions {
            threads: 2,
            ..BatchOptions::default()
        },
    )
    .unwrap();
    let text = String::from_utf8(runs_csv(plan, &outcome.results, 0)).unwrap();
    let mut lines = text
        .lines()
        .map(|l| l.split(',').map(String::from).collect());
    (lines.next().unwrap(), lines.collect())
}

#[test]
fn every_sweep_arm_is_bit_for_bit_the_file_it_replaced() {
    let old_dir = root().join("host/tests/data/studies-before-sweeps");
    let mut old_files: Vec<PathBuf> = std::fs::read_dir(&old_dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    old_files.sort();
    assert_eq!(old_files.len(), 26, "the 26 files STUDIES.md was run from");

    let mut sweeps: BTreeMap<String, Batch> = BTreeMap::new();
    let mut matched: BTreeMap<String, usize> = BTreeMap::new();
    for old in &old_files {
        let stem = old.file_stem().unwrap().to_str().unwrap().to_string();
        // `sigma-ring-s0.10` was replaced by `studies/sigma-ring.toml`.
        let sweep_name = stem.rsplit_once('-').unwrap().0.to_string();
        let entry = sweeps.entry(sweep_name.clone()).or_insert_with(|| {
            let p = plan(&root().join(format!("studies/{sweep_name}.toml")), false);
            let (h, r) = rows(&p);
            (p, h, r)
        });
        let (sweep, header, sweep_rows) = &*entry;
        assert!(sweep.is_sweep(), "{sweep_name} sweeps a field");
        let old_plan = plan(old, true);
        let (old_header, old_rows) = rows(&old_plan);
        let k = sweep.swept.len();
        assert_eq!(header[k..], old_header[..], "{stem}");
        // The old file's value of each swept field, as the sweep labels it
        // (the old `guard = false` is the sweep's "off").
        let wanted: Vec<String> = sweep
            .swept
            .iter()
            .map(|key| {
                let points = old_plan
                    .scenario
                    .param(key)
                    .unwrap()
                    .points(key, 1)
                    .unwrap()
                    .unwrap();
                match (*key, points[0].1.as_str()) {
                    ("guard", "false") => "off".to_string(),
                    (_, text) => text.to_string(),
                }
            })
            .collect();
        let arm: Vec<Vec<String>> = sweep_rows
            .iter()
            .filter(|r| r[..k] == wanted[..])
            .map(|r| r[k..].to_vec())
            .collect();
        assert!(!old_rows.is_empty());
        assert_eq!(arm, old_rows, "{stem} against {sweep_name} at {wanted:?}");
        *matched.entry(sweep_name).or_default() += arm.len();
    }
    // Every row of every sweep but the guard-on duplicates of
    // placement-*-random belongs to one of the old files.
    for (name, (_, _, sweep_rows)) in &sweeps {
        let n = matched[name];
        if name.starts_with("guard-") {
            assert_eq!(2 * n, sweep_rows.len(), "{name}");
        } else {
            assert_eq!(n, sweep_rows.len(), "{name}");
        }
    }
    assert_eq!(sweeps.len(), 10);
}
