//! The repository points nowhere outside itself.
//!
//! The model stopgo simulates is specified in `docs/model.md`, which every
//! file cites as `docs/model.md §N`. This test fails if any tracked file (as
//! `git ls-files` lists them; outside a git checkout, every file under the
//! root but build and environment folders) still cites a specification or a
//! path outside the repository: the working notes it was written from, an
//! upper-case model file name, a parent-directory `shared` folder, or an
//! absolute path of the machine it was developed on. No allow-list: the
//! patterns are assembled at run time, so this file does not match itself.

use std::path::{Path, PathBuf};
use std::process::Command;

/// What must not appear, with the reason printed beside a match.
fn forbidden() -> Vec<(String, &'static str)> {
    vec![
        (
            ["..", "/shared"].concat(),
            "a folder outside the repository",
        ),
        (
            ["shared/", "MODEL"].concat(),
            "the working notes, not the project's docs/model.md",
        ),
        (["MODEL", ".md"].concat(), "cite docs/model.md §N instead"),
        (
            ["/wo", "rk/"].concat(),
            "an absolute path of the development machine",
        ),
    ]
}

/// The repository's files: `git ls-files`, or a walk of the tree when git
/// or the checkout is missing.
fn tracked_files(root: &Path) -> Vec<PathBuf> {
    let listed = Command::new("git")
        .args(["ls-files", "-z"])
        .current_dir(root)
        .output();
    if let Ok(out) = listed
        && out.status.success()
    {
        return out
            .stdout
            .split(|&b| b == 0)
            .filter(|p| !p.is_empty())
            .map(|p| root.join(String::from_utf8_lossy(p).as_ref()))
            .collect();
    }
    let mut files = Vec::new();
    let mut dirs = vec![root.to_path_buf()];
    while let Some(dir) = dirs.pop() {
        for entry in std::fs::read_dir(&dir).expect("readable directory") {
            let path = entry.expect("readable entry").path();
            let name = path.file_name().map(|n| n.to_string_lossy().into_owned());
            let skip = matches!(
                name.as_deref(),
                Some("target" | ".git" | ".venv" | "out" | "corpus" | "artifacts" | "__pycache__")
            );
            if skip {
                continue;
            }
            if path.is_dir() {
                dirs.push(path);
            } else {
                files.push(path);
            }
        }
    }
    files
}

#[test]
fn no_tracked_file_points_outside_the_repository() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let files = tracked_files(root);
    assert!(
        files.iter().any(|f| f.ends_with("docs/model.md")),
        "docs/model.md, the file everything cites, is not in the repository"
    );
    let patterns = forbidden();
    let mut found = Vec::new();
    for file in &files {
        // A file listed by git but deleted in the working tree has nothing to check.
        let Ok(bytes) = std::fs::read(file) else {
            continue;
        };
        if bytes.contains(&0) {
            continue; // binary (images, fonts): no citations in there
        }
        let text = String::from_utf8_lossy(&bytes);
        for (number, line) in text.lines().enumerate() {
            for (pattern, why) in &patterns {
                if line.contains(pattern.as_str()) {
                    let shown: String = line.trim().chars().take(160).collect();
                    found.push(format!(
                        "{}:{}: `{pattern}` ({why}): {shown}",
                        file.strip_prefix(root).unwrap_or(file).display(),
                        number + 1
                    ));
                }
            }
        }
    }
    assert!(
        found.is_empty(),
        "{} line(s) point outside the repository:\n{}",
        found.len(),
        found.join("\n")
    );
}

#[test]
fn the_checker_sees_each_pattern() {
    // The patterns must match what they are meant to catch, or the test
    // above passes vacuously.
    let samples = [
        ["see `..", "/shared/notes`"].concat(),
        ["shared/", "MODEL", ".md section 2"].concat(),
        ["MODEL", ".md section 8"].concat(),
        ["cd /wo", "rk/main"].concat(),
    ];
    for (sample, (pattern, _)) in samples.iter().zip(forbidden()) {
        assert!(
            sample.contains(pattern.as_str()),
            "{pattern} misses {sample}"
        );
    }
    assert!(!"docs/model.md §2".contains(forbidden()[2].0.as_str()));
}
