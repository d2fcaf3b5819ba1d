//! Output folders: what a command may write into, checked before any work.
//!
//! Results are never silently lost. A folder that holds another scenario's
//! outputs (another `metadata.json`) is refused unless `--force`, naming
//! what differs; a default folder name (`out/NAME`) that would escape
//! `out/` is refused; and the temporary files of a killed write
//! (`.NAME.tmp-PID`, see [`crate::output::write_atomic`]) are removed once
//! their process is gone. The checkpoint's own lock
//! ([`crate::checkpoint`]) then keeps two batches from sharing a folder.

use crate::checkpoint::Identity;
use crate::error::InputError;
use anyhow::Result;
use std::path::{Component, Path, PathBuf};

/// The default output folder `out/<stem>`, refusing a stem (a scenario
/// `name` or a file name) that is not one plain folder name inside `out/`.
pub fn default_out(field: &str, stem: &str) -> Result<PathBuf> {
    let path = Path::new(stem);
    let mut components = path.components();
    let plain = matches!(
        (components.next(), components.next()),
        (Some(Component::Normal(_)), None)
    );
    if !plain || stem.chars().all(|c| c == '.') {
        return Err(InputError::field(
            field,
            format_args!("{stem:?}"),
            "a name that stays inside out/ (not \".\", \"..\" or a path); or give --out",
        )
        .into());
    }
    Ok(Path::new("out").join(stem))
}

/// What a folder's outputs are: the command that wrote them and its
/// scenario (as recorded in `metadata.json`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FolderOf {
    /// `run`, `mc`, `shard 1/4`...
    pub command: String,
    /// The normalised scenario, as TOML.
    pub scenario_toml: String,
}

/// Refuses `dir` when its `metadata.json` says it holds the outputs of
/// another command or scenario, unless `force`. A folder without
/// `metadata.json` (new, or a batch that never finished) passes: an
/// unfinished batch's checkpoint is checked by the batch itself.
pub fn check_folder(dir: &Path, now: &FolderOf, force: bool) -> Result<()> {
    check_folder_or(dir, now, force, "another --out, or --force to replace them")
}

/// [`check_folder`] with what the refusal says is allowed instead.
pub fn check_folder_or(dir: &Path, now: &FolderOf, force: bool, allowed: &str) -> Result<()> {
    let Ok(text) = std::fs::read_to_string(dir.join("metadata.json")) else {
        return Ok(());
    };
    let Ok(meta) = serde_json::from_str::<serde_json::Value>(&text) else {
        return Ok(());
    };
    let found = FolderOf {
        command: folder_command(&meta),
        scenario_toml: meta["scenario_toml"].as_str().unwrap_or("").to_string(),
    };
    if force || found == *now {
        return Ok(());
    }
    let what = if found.command != now.command {
        format!("the outputs of `{}`, not `{}`", found.command, now.command)
    } else {
        let a = Identity::new(&found.scenario_toml, "", 0);
        let b = Identity::new(&now.scenario_toml, "", 0);
        format!(
            "another scenario's outputs ({})",
            a.difference(&b, "there", "now")
        )
    };
    Err(InputError::new(format!(
        "--out = {} holds {what}: allowed is {allowed}",
        dir.display()
    ))
    .into())
}

/// The command a `metadata.json` records, with its shard if any.
fn folder_command(meta: &serde_json::Value) -> String {
    let command = meta["command"].as_str().unwrap_or("").to_string();
    match meta["shard"].as_str() {
        Some(shard) => format!("{command} --shard {shard}"),
        None => command,
    }
}

/// Removes `dir`'s temporary files (`.NAME.tmp-PID`) whose process is no
/// longer running; returns how many. Where it cannot tell whether a
/// process runs (no `/proc`), it removes only this process's own.
pub fn clean_temporaries(dir: &Path) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    let proc_fs = Path::new("/proc/self").exists();
    let me = std::process::id();
    let mut removed = 0;
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let Some(pid) = temporary_pid(&name) else {
            continue;
        };
        let gone = pid == me || (proc_fs && !Path::new(&format!("/proc/{pid}")).exists());
        if gone && std::fs::remove_file(entry.path()).is_ok() {
            removed += 1;
        }
    }
    removed
}

/// The process id in a temporary file's name `.NAME.tmp-PID`.
fn temporary_pid(name: &str) -> Option<u32> {
    let (stem, pid) = name.rsplit_once(".tmp-")?;
    if !stem.starts_with('.') || pid.is_empty() || !pid.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    pid.parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_folders_stay_inside_out() {
        assert_eq!(default_out("name", "exp6").unwrap(), Path::new("out/exp6"));
        assert_eq!(default_out("name", "a.b").unwrap(), Path::new("out/a.b"));
        for bad in ["..", ".", "...", "a/b", "/etc", ""] {
            let e = default_out("name", bad).unwrap_err();
            assert_eq!(crate::error::exit_code(&e), 2, "{bad}");
            assert!(e.to_string().starts_with("name = "), "{e}");
        }
    }

    #[test]
    fn dead_processes_temporaries_are_removed() {
        let dir = tempfile::tempdir().unwrap();
        let me = std::process::id();
        let names = [
            format!(".curves.csv.tmp-{me}"),
            ".runs.csv.tmp-4294967295".to_string(),
            "curves.csv".to_string(),
            ".keep.tmp-12x".to_string(),
        ];
        for n in &names {
            std::fs::write(dir.path().join(n), b"x").unwrap();
        }
        assert_eq!(clean_temporaries(dir.path()), 2);
        assert!(dir.path().join("curves.csv").exists());
        assert!(dir.path().join(".keep.tmp-12x").exists());
    }

    #[test]
    fn another_scenarios_folder_needs_force() {
        let dir = tempfile::tempdir().unwrap();
        let meta = serde_json::json!({"command": "mc", "scenario_toml": "runs = 300\n"});
        std::fs::write(dir.path().join("metadata.json"), meta.to_string()).unwrap();
        let same = FolderOf {
            command: "mc".into(),
            scenario_toml: "runs = 300\n".into(),
        };
        check_folder(dir.path(), &same, false).unwrap();
        let other = FolderOf {
            scenario_toml: "runs = 200\n".into(),
            ..same.clone()
        };
        let e = check_folder(dir.path(), &other, false).unwrap_err();
        assert!(e.to_string().contains("runs = 300 there, 200 now"), "{e}");
        assert_eq!(crate::error::exit_code(&e), 2);
        check_folder(dir.path(), &other, true).unwrap();
        let run = FolderOf {
            command: "run".into(),
            ..same
        };
        assert!(check_folder(dir.path(), &run, false).is_err());
    }
}
