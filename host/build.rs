//! Records the build for checkpoints and `metadata.json`: the git revision
//! (`STOPGO_GIT_REVISION`, empty when unknown) and, when the tree differs
//! from it, a hash of the difference (`STOPGO_GIT_DIRTY`, empty when clean),
//! so that shards of a batch built from different modified trees are told
//! apart. Rebuilds when HEAD, the index or the sources move.
use std::path::Path;
use std::process::Command;

fn git(root: &Path, args: &[&str]) -> Option<Vec<u8>> {
    Command::new("git")
        .arg("-C")
        .arg(root)
        .args(args)
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| o.stdout)
}

fn text(bytes: Option<Vec<u8>>) -> String {
    bytes
        .map(|b| String::from_utf8_lossy(&b).trim().to_string())
        .unwrap_or_default()
}

/// FNV-1a 64 (the same as the host's checkpoint checksum).
fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    // In a worktree `.git` is a file: ask git where HEAD and the index are.
    for what in ["HEAD", "index", "packed-refs"] {
        let path = text(git(&root, &["rev-parse", "--git-path", what]));
        if !path.is_empty() {
            let path = root.join(path);
            if path.exists() {
                println!("cargo:rerun-if-changed={}", path.display());
            }
        }
    }
    let reference = text(git(&root, &["symbolic-ref", "-q", "HEAD"]));
    if !reference.is_empty() {
        let path = root.join(text(git(&root, &["rev-parse", "--git-path", &reference])));
        if path.exists() {
            println!("cargo:rerun-if-changed={}", path.display());
        }
    }
    for dir in ["kernel/src", "host/src", "Cargo.toml", "Cargo.lock"] {
        let path = root.join(dir);
        if path.exists() {
            println!("cargo:rerun-if-changed={}", path.display());
        }
    }
    let revision = text(git(&root, &["rev-parse", "HEAD"]));
    println!("cargo:rustc-env=STOPGO_GIT_REVISION={revision}");
    let dirty = match git(
        &root,
        &[
            "diff",
            "HEAD",
            "--",
            "kernel",
            "host",
            "Cargo.toml",
            "Cargo.lock",
        ],
    ) {
        Some(diff) if !diff.is_empty() => format!("{:08x}", fnv1a(&diff) >> 32),
        _ => String::new(),
    };
    println!("cargo:rustc-env=STOPGO_GIT_DIRTY={dirty}");
}
