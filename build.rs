//! Build script of the `pipeline` binary: puts the commit it was built from and the enabled
//! features into `--version` (env `PIPELINE_VERSION_SHORT`, `PIPELINE_COMMIT_TEXT`,
//! `PIPELINE_FEATURES_TEXT`, read by `src/main.rs`), and links the binary as `link/mod.rs`
//! explains (`PIPELINE_LINK_TEXT`). The
//! commit comes from `git` when the source is a checkout; a tarball or a copy without `.git`
//! (or without git installed) says `commit unknown`, and `PIPELINE_COMMIT` set by whoever
//! builds wins over both. A commit with uncommitted edits is not marked: the build script only
//! reruns when HEAD moves, so a "dirty" flag would go stale.

use std::process::Command;

#[path = "link/mod.rs"]
mod link;

/// `git ARGS` in the package directory, its trimmed stdout when it succeeds.
fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git")
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .ok()?;
    let text = String::from_utf8(out.stdout).ok()?.trim().to_string();
    (out.status.success() && !text.is_empty()).then_some(text)
}

/// Rebuild when HEAD moves: HEAD itself (a checkout of another branch), the branch ref it
/// names and packed-refs (a commit on the branch, a `git gc`).
fn rerun_when_head_moves() {
    println!("cargo:rerun-if-env-changed=PIPELINE_COMMIT");
    let Some(head) = git(&["rev-parse", "--git-path", "HEAD"]) else {
        return;
    };
    println!("cargo:rerun-if-changed={head}");
    if let Some(branch) = git(&["symbolic-ref", "-q", "HEAD"])
        && let Some(path) = git(&["rev-parse", "--git-path", &branch])
    {
        println!("cargo:rerun-if-changed={path}");
    }
    if let Some(packed) = git(&["rev-parse", "--git-path", "packed-refs"]) {
        println!("cargo:rerun-if-changed={packed}");
    }
}

/// Whether this package's directory is the top of a git work tree (not a tarball unpacked
/// inside some other repository, whose commit would say nothing about this source).
fn is_checkout() -> bool {
    let here = std::fs::canonicalize(env!("CARGO_MANIFEST_DIR")).ok();
    let top = git(&["rev-parse", "--show-toplevel"]).and_then(|t| std::fs::canonicalize(t).ok());
    here.is_some() && here == top
}

fn main() {
    rerun_when_head_moves();
    let link_text = link::configure();
    // (commit, date): the builder's PIPELINE_COMMIT (no date), else this checkout's HEAD.
    let (commit, date) = match std::env::var("PIPELINE_COMMIT") {
        Ok(c) if !c.trim().is_empty() => (Some(c.trim().to_string()), None),
        _ if is_checkout() => (
            git(&["rev-parse", "--short=12", "HEAD"]),
            git(&["log", "-1", "--format=%cs", "HEAD"]),
        ),
        _ => (None, None),
    };
    // Cargo sets CARGO_FEATURE_<NAME> for every enabled feature of this package.
    let mut features: Vec<String> = std::env::vars()
        .filter_map(|(k, _)| k.strip_prefix("CARGO_FEATURE_").map(str::to_string))
        .filter(|f| f != "DEFAULT")
        .map(|f| f.to_lowercase().replace('_', "-"))
        .collect();
    features.sort();
    let version = env!("CARGO_PKG_VERSION");
    let commit_text = match (&commit, &date) {
        (Some(c), Some(d)) => format!("{c} {d}"),
        (Some(c), None) => c.clone(),
        (None, _) => "unknown (not built from a git checkout)".to_string(),
    };
    let features_text = if features.is_empty() {
        "none".to_string()
    } else {
        features.join(", ")
    };
    let short = match &commit {
        Some(c) => format!("{version} ({c})"),
        None => version.to_string(),
    };
    // One line each (a cargo directive is one line); `src/main.rs` joins them with concat!.
    println!("cargo:rustc-env=PIPELINE_VERSION_SHORT={short}");
    println!("cargo:rustc-env=PIPELINE_COMMIT_TEXT={commit_text}");
    println!("cargo:rustc-env=PIPELINE_FEATURES_TEXT={features_text}");
    println!("cargo:rustc-env=PIPELINE_LINK_TEXT={link_text}");
}
