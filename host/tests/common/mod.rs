//! Helpers shared by the CLI integration tests: run the real `stopgo`
//! binary in a temporary folder and read what it wrote.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The binary under test.
pub const STOPGO: &str = env!("CARGO_BIN_EXE_stopgo");

/// Runs `stopgo args...` in `dir`.
pub fn stopgo(dir: &Path, args: &[&str]) -> Output {
    Command::new(STOPGO)
        .args(args)
        .current_dir(dir)
        .output()
        .expect("the stopgo binary runs")
}

/// Runs `stopgo` and asserts success, returning stdout.
pub fn ok(dir: &Path, args: &[&str]) -> String {
    let out = stopgo(dir, args);
    assert!(
        out.status.success(),
        "stopgo {args:?} failed with {:?}\nstdout:\n{}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("stdout is UTF-8")
}

/// Runs `stopgo` and asserts exit code 2 (bad input) with every `needle`
/// in the message, returning stderr.
pub fn refused(dir: &Path, args: &[&str], needles: &[&str]) -> String {
    let out = stopgo(dir, args);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: `{n}` not in: {err}");
    }
    err
}

/// Writes a scenario file and returns its path.
pub fn scenario(dir: &Path, name: &str, toml: &str) -> PathBuf {
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, toml).expect("scenario written");
    path
}

/// Every regular file in `dir` except `metadata.json` (which holds timings)
/// with its bytes, sorted by name.
pub fn result_files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .expect("output folder exists")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.is_file())
        .map(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            let bytes = std::fs::read(&p).unwrap();
            (name, bytes)
        })
        .filter(|(name, _)| name != "metadata.json")
        .collect();
    files.sort();
    files
}

/// Asserts that two output folders hold the same files with the same bytes.
pub fn assert_same_results(a: &Path, b: &Path) {
    let fa = result_files(a);
    let fb = result_files(b);
    let names_a: Vec<&String> = fa.iter().map(|(n, _)| n).collect();
    let names_b: Vec<&String> = fb.iter().map(|(n, _)| n).collect();
    assert_eq!(names_a, names_b, "different file sets");
    assert!(!fa.is_empty());
    for ((name, x), (_, y)) in fa.iter().zip(&fb) {
        assert!(
            x == y,
            "{name} differs between {} and {}",
            a.display(),
            b.display()
        );
    }
}

/// Parses a CSV (no quoting) into a header and rows of fields.
pub fn csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).expect("csv readable");
    let mut lines = text.lines();
    let header = lines
        .next()
        .expect("header")
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    (header, rows)
}

/// `(width, height)` of a PNG, after checking its signature and IHDR chunk.
pub fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert!(bytes.len() > 33, "PNG too short");
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "PNG signature");
    assert_eq!(&bytes[12..16], b"IHDR", "first chunk is IHDR");
    let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
    assert!(
        bytes.ends_with(&[0xAE, 0x42, 0x60, 0x82]),
        "PNG ends with IEND"
    );
    (w, h)
}

/// Checks a PNG/SVG pair of the figure size.
pub fn assert_figure(dir: &Path, stem: &str) {
    let png = std::fs::read(dir.join(format!("{stem}.png")))
        .unwrap_or_else(|e| panic!("{stem}.png: {e}"));
    assert_eq!(
        png_size(&png),
        (stopgo_host::plot::WIDTH, stopgo_host::plot::HEIGHT),
        "{stem}.png size"
    );
    let svg = std::fs::read_to_string(dir.join(format!("{stem}.svg")))
        .unwrap_or_else(|e| panic!("{stem}.svg: {e}"));
    let doc = roxmltree::Document::parse(&svg).unwrap_or_else(|e| panic!("{stem}.svg: {e}"));
    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "svg");
    assert_eq!(
        root.attribute("width"),
        Some(stopgo_host::plot::WIDTH.to_string().as_str())
    );
    assert_eq!(
        root.attribute("height"),
        Some(stopgo_host::plot::HEIGHT.to_string().as_str())
    );
}

/// Asserts that every non-empty field of `column` is written as a float
/// (with a decimal point or an exponent), so that pandas and polars infer
/// the whole column as floats however many leading values are whole.
pub fn assert_float_column(rows: &[Vec<String>], column: usize) {
    for row in rows {
        let field = &row[column];
        if field.is_empty() {
            continue;
        }
        assert!(
            field.parse::<f64>().is_ok() && field.contains(['.', 'e', 'i', 'N']),
            "column {column}: `{field}` is not written as a float in {row:?}"
        );
    }
}
