//! The `.gitignore` that `pipeline init` leaves in a workspace: what the pipeline writes for
//! itself (the content-addressed store with its run records and scratch, experiments, the
//! checkout's own `.pipeline/` config, interrupted atomic writes) never belongs in a commit,
//! so a first `git add .` takes the pipeline, its lock and its results, and nothing else. An
//! existing `.gitignore` is kept: only the lines it lacks are appended, once.

use std::path::Path;

/// The lines, each with the reason a reader of the file sees above it.
pub const LINES: &[(&str, &str)] = &[
    (
        "/artifacts/",
        "the store: every artifact by content, run records, scratch (`pipeline gc` prunes it)",
    ),
    (
        "/experiments/",
        "experiments' locks and results (`pipeline exp promote` makes one the baseline)",
    ),
    ("/*.experiments/", "the experiments of other pipeline files"),
    (
        "/.pipeline/",
        "this checkout's own settings (remote caches' credentials may live there)",
    ),
    ("*.tmp", "a write interrupted before its rename"),
];

/// The text to append to `existing` (empty when every line is there already).
pub fn missing_lines(existing: &str) -> String {
    let have: Vec<&str> = existing.lines().map(str::trim).collect();
    let mut text = String::new();
    for (line, why) in LINES {
        if !have.contains(line) {
            text += &format!("# {why}\n{line}\n");
        }
    }
    if text.is_empty() {
        return text;
    }
    let mut head = String::new();
    if !existing.is_empty() && !existing.ends_with('\n') {
        head.push('\n');
    }
    if !existing.is_empty() {
        head.push('\n');
    }
    head + "# Written by `pipeline init`: what the pipeline keeps for itself.\n" + &text
}

/// Writes or completes `DIR/.gitignore`; true when it changed.
pub fn write(dir: &Path) -> std::io::Result<bool> {
    let path = dir.join(".gitignore");
    let existing = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
        Err(e) => return Err(e),
    };
    let add = missing_lines(&existing);
    if add.is_empty() {
        return Ok(false);
    }
    super::init::write_atomic(&path, &(existing + &add))?;
    Ok(true)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn appends_only_what_is_missing_and_then_nothing() {
        let first = missing_lines("");
        assert!(first.starts_with("# Written by"), "{first}");
        for (line, _) in LINES {
            assert!(first.lines().any(|l| l == *line), "{line} in {first}");
        }
        assert_eq!(missing_lines(&first), "");
        let partial = "target\n/artifacts/";
        let add = missing_lines(partial);
        assert!(add.starts_with("\n\n# Written by"), "{add:?}");
        assert!(!add.contains("/artifacts/"), "{add}");
        assert_eq!(missing_lines(&(partial.to_string() + &add)), "");
    }
}
