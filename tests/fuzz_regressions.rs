//! The fuzz targets' properties, replayed in the normal test suite.
//!
//! `fuzz/src/lib.rs` holds one property function per fuzz target; this test
//! compiles that same file and runs, for every target, each input tracked
//! under `fuzz/seeds/TARGET/` (hand-made starting points) and
//! `fuzz/regressions/TARGET/` (every input a fuzzer ever crashed on, kept
//! after the fix). A property that fails panics with the input's name.
//! Exploring new inputs is the fuzzers' job, not this test's: they run under
//! `bash scripts/fuzz.sh SECONDS` (nightly, cargo-fuzz).

#[allow(dead_code)]
#[path = "../fuzz/src/lib.rs"]
mod properties;

use std::path::Path;

type Property = fn(&[u8]);

const TARGETS: [(&str, Property); 4] = [
    ("state_decode", properties::state_decode),
    ("config_sim", properties::config_sim),
    ("scenario_show", properties::scenario_show),
    ("fmu_deserialize", properties::fmu_deserialize),
];

/// The tracked inputs of `target`, as (file name, bytes), sorted by name.
fn tracked_inputs(target: &str) -> Vec<(String, Vec<u8>)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz");
    let mut inputs = Vec::new();
    for kind in ["seeds", "regressions"] {
        let dir = root.join(kind).join(target);
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for entry in entries {
            let path = entry.expect("readable directory entry").path();
            if path.is_file()
                && path
                    .file_name()
                    .is_some_and(|n| n != ".gitkeep" && n != "README.md")
            {
                let bytes = std::fs::read(&path).expect("readable input");
                let file = path.file_name().map(|n| n.to_string_lossy().into_owned());
                inputs.push((
                    format!("{kind}/{target}/{}", file.unwrap_or_default()),
                    bytes,
                ));
            }
        }
    }
    inputs.sort();
    inputs
}

/// Runs `property` on `input`, naming the input if it panics.
fn check(name: &str, property: Property, input: &[u8]) {
    if let Err(panic) = std::panic::catch_unwind(|| property(input)) {
        let message = panic
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| panic.downcast_ref::<&str>().copied())
            .unwrap_or("(no message)");
        panic!("fuzz property failed on {name}: {message}");
    }
}

#[test]
fn every_tracked_fuzz_input_satisfies_its_property() {
    for (target, property) in TARGETS {
        for (name, bytes) in tracked_inputs(target) {
            check(&name, property, &bytes);
        }
    }
}

#[test]
fn the_seed_inputs_reach_past_validation() {
    // The seeds exist to start the fuzzers on inputs that get through the
    // parsers: each scenario seed must validate, or its property checks
    // nothing beyond the parser.
    for (name, bytes) in tracked_inputs("scenario_show") {
        if !name.starts_with("seeds/") {
            continue;
        }
        let text = bytes
            .split(|&b| b == 0xff)
            .next()
            .expect("split yields one part");
        let text = std::str::from_utf8(text).expect("seed TOML is UTF-8");
        let scenario = stopgo_host::scenario::Scenario::from_toml(text, &name)
            .unwrap_or_else(|e| panic!("{name}: {e:#}"));
        stopgo_host::plan::Plan::new(&scenario).unwrap_or_else(|e| panic!("{name}: {e:#}"));
    }
}
