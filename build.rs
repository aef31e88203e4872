//! Embeds the commit the binary is built from, for the manifest's provenance (`git_commit` and
//! each session's): `SWEEP_GIT_COMMIT` is `git rev-parse HEAD`, with `-dirty` when tracked files
//! differ from it, read here at build time — the binary never runs `git`. Outside a git checkout
//! (a crate tarball, `cargo install` from a registry) or without `git`, it is `unknown`, and the
//! manifest says `null`. `SWEEP_GIT_COMMIT` set in the build's environment wins (for packagers).

use std::path::Path;
use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    println!("cargo:rerun-if-env-changed=SWEEP_GIT_COMMIT");
    // Rebuild when HEAD moves, the index changes or a tracked source changes (the dirty flag).
    for p in ["src", "shaders", "Cargo.toml", "Cargo.lock", "build.rs"] {
        if Path::new(p).exists() {
            println!("cargo:rerun-if-changed={p}");
        }
    }
    if let Some(dir) = git(&["rev-parse", "--git-dir"]) {
        for f in ["HEAD", "index"] {
            println!("cargo:rerun-if-changed={dir}/{f}");
        }
    }
    if let Some(common) = git(&["rev-parse", "--git-common-dir"]) {
        println!("cargo:rerun-if-changed={common}/packed-refs");
        println!("cargo:rerun-if-changed={common}/refs/heads");
    }
    let commit = std::env::var("SWEEP_GIT_COMMIT").ok().or_else(|| {
        let head = git(&["rev-parse", "HEAD"]).filter(|h| !h.is_empty())?;
        let dirty =
            git(&["status", "--porcelain", "--untracked-files=no"]).is_some_and(|s| !s.is_empty());
        Some(if dirty { format!("{head}-dirty") } else { head })
    });
    println!(
        "cargo:rustc-env=SWEEP_GIT_COMMIT={}",
        commit.unwrap_or_else(|| "unknown".into())
    );
}
