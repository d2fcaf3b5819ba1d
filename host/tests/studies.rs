//! STUDIES.md's numbers survive the move from 26 scenario files to a few
//! sweep files: every arm of the ten sweeps `studies/{sigma,placement,depth,
//! pc,guard}-{open,ring}.toml` gives, run by run and bit for bit, the rows
//! of the per-value file it replaced (kept under
//! `host/tests/data/studies-before-sweeps/`). Both batches use the same
//! seed and run indices, so this holds for any run count; the test uses 2
//! runs per arm to stay fast, and STUDIES.md's 200 runs are the same
//! computation repeated. The later studies (guard modes, sigma(v)) have no
//! predecessor; the second test checks that they sweep what STUDIES.md says.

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

/// The guard-mode and sigma(v) studies (STUDIES.md §7 and §6) are the
/// experiments STUDIES.md describes: every kind at 1, 2 and 5 % under the
/// three guard modes, and sigma tables rising and falling with slope 0.01
/// through sigma = 0.25 at the mean speed the noisy vehicles visit, against
/// the constant 0.25.
#[test]
fn the_guard_mode_and_sigma_v_studies_sweep_what_studies_md_says() {
    use stopgo_kernel::GuardMode;
    for road in ["open", "ring"] {
        let p = plan(
            &root().join(format!("studies/guardmodes-{road}.toml")),
            false,
        );
        assert_eq!(p.swept, ["guard"], "{road}");
        let modes: Vec<GuardMode> = p.settings.iter().map(|s| s.params.guard).collect();
        assert_eq!(
            modes,
            [GuardMode::Exact, GuardMode::Conservative, GuardMode::Off]
        );
        // 7 kinds: the all-HV baseline and 6 kinds x 3 MPRs per mode.
        assert_eq!(p.arms.len(), 3 * (1 + 6 * 3), "{road}");
        let mprs: Vec<f64> = p.arms[..4].iter().map(|a| a.mpr).collect();
        assert_eq!(mprs[1..], [0.01, 0.02, 0.05], "{road}: {mprs:?}");

        let p = plan(&root().join(format!("studies/sigmav-{road}.toml")), false);
        assert_eq!(p.swept, ["sigma"], "{road}");
        assert_eq!(p.settings.len(), 3);
        // The mean speed of the noisy vehicles: the leader's V(22 m) on the
        // open road, V(L / N) = 15 m/s on the ring (STUDIES.md §6 measures it).
        let pivot = if road == "open" { 14.5 / 1.5 } else { 15.0 };
        for (setting, slope) in p.settings.iter().zip([0.01, -0.01]) {
            let sigma = setting.params.sigma;
            // Written to 6 decimals in the file.
            assert!((sigma.at(pivot) - 0.25).abs() < 1e-6, "{road}: {sigma:?}");
            let rise = (sigma.at(25.0) - sigma.at(0.0)) / 25.0;
            assert!((rise - slope).abs() < 1e-7, "{road}: {sigma:?}");
            assert_eq!(sigma.points().len(), 2);
        }
        assert_eq!(p.settings[2].params.sigma.constant_value(), Some(0.25));
    }
}
