//! What some tests need and a fresh clone lacks, and one rule for when it is missing: under
//! `CI=true` the test fails, saying what to provide (CI provides everything, so a missing
//! prerequisite there is a broken CI, never a pass); elsewhere the test reports what it
//! lacks on the terminal and returns without checking anything. Those tests are also
//! `#[ignore]`d with a reason, so the README's test command counts them as ignored, not
//! passed; `-- --ignored` runs them.
//!
//! The helpers are `#[track_caller]`: a failure points at the test that asked.
//!
//! A prerequisite that is present but wrong (`BALTAZAR_DATA` naming a directory without the
//! trials) fails the test everywhere: it was asked for.

use std::fmt::Display;
use std::io::Write;
use std::path::PathBuf;
use std::process::Command;

/// Whether this is CI's run (`CI=true`, as `.ci/run` and most CI services set it).
pub fn on_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| v == "true")
}

/// The calling test cannot run: `what` is missing (with how to provide it). Under `CI=true`
/// this fails the test with that message; elsewhere it writes `skipped <test>: <what>` to
/// the terminal (past libtest's capture of `eprintln!`, so it is seen) and returns `None`,
/// for `let Some(x) = … else { return };`.
#[track_caller]
pub fn missing<T>(what: impl Display) -> Option<T> {
    let current = std::thread::current();
    let test = current.name().unwrap_or("a test");
    assert!(!on_ci(), "{test}: {what}");
    let _ = writeln!(
        std::io::stderr().lock(),
        "skipped {test}: {what} (under CI=true this fails)"
    );
    None
}

/// `check`'s value, or [`missing`] with its reason.
#[track_caller]
pub fn require<T>(check: Result<T, String>) -> Option<T> {
    match check {
        Ok(v) => Some(v),
        Err(why) => missing(why),
    }
}

/// The real Baltazar trials: the directory `BALTAZAR_DATA` names, holding `affdata.tsv` and
/// `variables.tsv`. Unset, it is [`missing`]; set to a directory without them, the test fails.
#[track_caller]
pub fn baltazar_dir() -> Option<PathBuf> {
    let Some(dir) = std::env::var_os("BALTAZAR_DATA").filter(|d| !d.is_empty()) else {
        return missing(
            "set BALTAZAR_DATA to a directory holding affdata.tsv and variables.tsv (the Baltazar trials of github.com/giampierosalvi/AffordancesAndSpeech, bayesian_net/config/; GPL, never copied into this repository; docs/modelling.md)",
        );
    };
    let dir = PathBuf::from(dir);
    for file in ["affdata.tsv", "variables.tsv"] {
        assert!(
            dir.join(file).is_file(),
            "BALTAZAR_DATA={} has no {file}",
            dir.display()
        );
    }
    Some(dir)
}

/// `python3`, if it runs and imports every module of `modules` (e.g. `mcap.reader`); else
/// [`missing`], naming the pip packages (each module's first component) to install.
#[track_caller]
pub fn python3_with(modules: &[&str]) -> Option<&'static str> {
    let script: String = modules.iter().map(|m| format!("import {m}\n")).collect();
    let mut packages: Vec<&str> = modules
        .iter()
        .map(|m| m.split('.').next().unwrap_or(m))
        .collect();
    packages.dedup();
    let install = if packages.is_empty() {
        "install Python 3".to_string()
    } else {
        format!("`python3 -m pip install {}`", packages.join(" "))
    };
    require(
        answers(Command::new("python3").args(["-c", &script]))
            .map(|()| "python3")
            .map_err(|why| format!("needs python3 importing {modules:?} ({install}): {why}")),
    )
}

/// Whether `cmd` starts and exits 0; else why not (its stderr, or the error starting it).
pub fn answers(cmd: &mut Command) -> Result<(), String> {
    match cmd.output() {
        Ok(o) if o.status.success() => Ok(()),
        Ok(o) => Err(format!(
            "{:?} exited with {}: {}",
            cmd.get_program(),
            o.status,
            String::from_utf8_lossy(&o.stderr).trim()
        )),
        Err(e) => Err(format!("cannot run {:?}: {e}", cmd.get_program())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_prerequisite_fails_under_ci_and_is_skipped_elsewhere() {
        let outcome = std::panic::catch_unwind(|| missing::<()>("the moon (bring it)"));
        match outcome {
            Ok(skipped) => {
                assert!(!on_ci());
                assert_eq!(skipped, None);
            }
            Err(panic) => {
                assert!(on_ci());
                let message = panic.downcast_ref::<String>().unwrap();
                assert!(message.ends_with(": the moon (bring it)"), "{message}");
            }
        }
    }

    #[test]
    fn a_program_that_fails_says_how() {
        assert_eq!(answers(Command::new("sh").args(["-c", "exit 0"])), Ok(()));
        let why = answers(Command::new("sh").args(["-c", "echo nope >&2; exit 4"])).unwrap_err();
        assert!(
            why.contains("exit status: 4") && why.ends_with("nope"),
            "{why}"
        );
        let why = answers(&mut Command::new("/nonexistent/program")).unwrap_err();
        assert!(
            why.starts_with("cannot run \"/nonexistent/program\""),
            "{why}"
        );
    }
}
