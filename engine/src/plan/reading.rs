//! How an input's text is read: a file path, or another stage's output `STAGE.OUTPUT`.
//!
//! A text with a `/` is always a path. A text without one (`a.txt`, `data`) is a stage's
//! output only when a stage of that name declares that output; otherwise it is a file. When
//! both readings are possible (stage `a` has an output `txt` and the file `a.txt` exists) the
//! plan refuses it and says how to write each, rather than guess. A text that is neither a
//! stage's output nor an existing file is read as a stage reference, so that a mistyped
//! stage name still gets the "no stage `x`, did you mean" message.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Mutex;

/// Which reading of an input text the plan takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Reading {
    /// A file (or directory, or glob) path relative to the pipeline file's directory.
    File,
    /// `STAGE.OUTPUT` (or `experiments.…`), checked by the caller.
    Stage,
}

/// Whether a file of each input text exists beside the pipeline file, looked at once per
/// text in a plan (every instance of a 1,000-way matrix reads the same texts), shared by
/// the baseline's and every sweep member's resolver.
#[derive(Default)]
pub(super) struct Present(Mutex<BTreeMap<String, bool>>);

impl Present {
    /// Whether `base/text` exists (as itself: a symlink is not followed).
    fn exists(&self, base: &Path, text: &str) -> bool {
        if let Some(known) = self.0.lock().ok().and_then(|m| m.get(text).copied()) {
            return known;
        }
        let found = std::fs::symlink_metadata(base.join(text)).is_ok();
        if let Ok(mut m) = self.0.lock() {
            m.insert(text.to_string(), found);
        }
        found
    }
}

/// Reads `text` (see the module doc). `output_of(stage, output)` says whether a stage named
/// `stage` exists (`Some`) and whether it declares `output` (`Some(true)`); `base` is the
/// directory relative paths are read from, and `present` what this plan found there.
pub(crate) fn reading(
    text: &str,
    base: &Path,
    present: &Present,
    output_of: impl Fn(&str, &str) -> Option<bool>,
) -> Result<Reading, String> {
    if text.contains('/') {
        return Ok(Reading::File);
    }
    if text.starts_with("experiments.") {
        return Ok(Reading::Stage);
    }
    let names_output = text
        .split_once('.')
        .is_some_and(|(stage, output)| output_of(stage, output) == Some(true));
    let file_exists = !text.is_empty() && present.exists(base, text);
    match (names_output, file_exists) {
        (true, true) => {
            let (stage, output) = text.split_once('.').unwrap_or((text, ""));
            Err(format!(
                "`{text}` could be stage `{stage}`'s output `{output}` or the file ./{text}; \
                 write `./{text}` for the file, or move the file away (or rename the stage) \
                 to read the output"
            ))
        }
        (true, false) => Ok(Reading::Stage),
        (false, true) => Ok(Reading::File),
        // Neither: a stage reference, so that its error names the missing stage or output
        // (and, for a text without `.`, that no file of that name exists).
        (false, false) if text.contains('.') => Ok(Reading::Stage),
        (false, false) => Ok(Reading::File),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn outputs(stage: &str, output: &str) -> Option<bool> {
        (stage == "a").then_some(output == "txt")
    }

    #[test]
    fn plain_names_are_files_unless_a_stage_has_that_output() {
        let dir = tempfile::tempdir().unwrap();
        let base = dir.path();
        let seen = Present::default();
        let reading = |t: &str, base: &Path, o| reading(t, base, &seen, o);
        std::fs::write(base.join("b.txt"), "x").unwrap();
        std::fs::write(base.join("a.csv"), "x").unwrap();
        std::fs::write(base.join("a.txt"), "x").unwrap();
        assert_eq!(reading("b.txt", base, outputs), Ok(Reading::File));
        assert_eq!(reading("a.csv", base, outputs), Ok(Reading::File));
        assert_eq!(reading("./a.txt", base, outputs), Ok(Reading::File));
        let both = reading("a.txt", base, outputs).unwrap_err();
        assert!(both.contains("stage `a`'s output `txt`"), "{both}");
        assert!(both.contains("./a.txt"), "{both}");
        std::fs::remove_file(base.join("a.txt")).unwrap();
        // A plan looks once: the file it found stays found for the rest of that plan.
        assert!(reading("a.txt", base, outputs).is_err());
        let fresh = Present::default();
        assert_eq!(
            super::reading("a.txt", base, &fresh, outputs),
            Ok(Reading::Stage)
        );
        // A typo stays a stage reference, so its error can suggest the stage.
        assert_eq!(reading("aa.vector", base, outputs), Ok(Reading::Stage));
        assert_eq!(reading("data", base, outputs), Ok(Reading::File));
        assert_eq!(
            reading("experiments.s.a.txt", base, outputs),
            Ok(Reading::Stage)
        );
    }
}
