//! Which remote a command uses, and where remotes are declared.
//!
//! Remotes are named in the pipeline file's `remotes:` section (shared with everyone who has
//! the file) and in the workspace's own `.pipeline/config.yaml` (this checkout only; its
//! entries win), in the same form:
//!
//! ```yaml
//! remotes:
//!   default: lab                           # the remote used when none is named
//!   lab: https://cache.lab.example/pipeline
//!   archive: s3://lab-results/pipeline
//! ```
//!
//! The remote of a command is `--remote NAME|URL`, else `PIPELINE_REMOTE` (a name or a URL),
//! else the config file's default, else the pipeline file's default, else none. A URL in a
//! file never carries credentials (the pipeline file is committed and archived): those come
//! from the environment. Remotes are not part of any cache key or of the lock.

use crate::base::url::is_url;
use crate::file::remotes::Remotes;
use crate::file::{OrderedMap, PipelineError, parse_yaml};
use serde::Deserialize;
use std::path::{Path, PathBuf};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawConfig {
    #[serde(default)]
    remotes: OrderedMap<String>,
}

/// `<workspace>/.pipeline/config.yaml`.
pub fn config_path(ws_dir: &Path) -> PathBuf {
    ws_dir.join(".pipeline").join("config.yaml")
}

/// The remotes of the workspace's config file, if it has one.
pub fn load_config(ws_dir: &Path) -> Result<Option<Remotes>, PipelineError> {
    let path = config_path(ws_dir);
    let shown = ".pipeline/config.yaml";
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(PipelineError::new(shown, None, format!("cannot read: {e}"))),
    };
    if text.trim().is_empty() {
        return Ok(None);
    }
    let raw: RawConfig = parse_yaml(&text, shown)?;
    Remotes::from_section(&raw.remotes, shown).map(Some)
}

/// The remote a command uses, and where that choice came from (for messages).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Chosen {
    /// The URL (it may carry credentials when it came from the command line or the
    /// environment; print it only through `redact_url`).
    pub url: String,
    /// `--remote`, `PIPELINE_REMOTE`, `.pipeline/config.yaml` or the pipeline file's name,
    /// with the remote's name if it has one.
    pub from: String,
}

/// Picks the remote: `flag`, else `env`, else the config file's default, else the pipeline
/// file's default. A name is looked up in the config file first, then in the pipeline file.
pub fn choose(
    flag: Option<&str>,
    env: Option<&str>,
    config: Option<&Remotes>,
    pipeline: &Remotes,
) -> Result<Option<Chosen>, String> {
    let files: Vec<&Remotes> = config.into_iter().chain([pipeline]).collect();
    let resolve = |value: &str, from: &str| -> Result<Chosen, String> {
        if is_url(value) {
            return Ok(Chosen {
                url: value.to_string(),
                from: from.to_string(),
            });
        }
        for f in &files {
            if let Some(u) = f.url_of(value) {
                return Ok(Chosen {
                    url: u.to_string(),
                    from: format!("{from}: remote `{value}` of {}", f.file),
                });
            }
        }
        let known: Vec<String> = files
            .iter()
            .flat_map(|f| f.entries.iter().map(|(n, _)| format!("`{n}`")))
            .collect();
        Err(format!(
            "{from}: `{value}` is neither a URL nor a declared remote (declared: {}); remotes \
             are declared under `remotes:` in the pipeline file or .pipeline/config.yaml",
            if known.is_empty() {
                "none".to_string()
            } else {
                known.join(", ")
            }
        ))
    };
    if let Some(v) = flag.filter(|v| !v.is_empty()) {
        return resolve(v, "--remote").map(Some);
    }
    if let Some(v) = env.filter(|v| !v.trim().is_empty()) {
        return resolve(v.trim(), "PIPELINE_REMOTE").map(Some);
    }
    for f in &files {
        if let Some(d) = &f.default {
            let from = format!("{} (default)", f.file);
            return resolve(d, &from).map(Some);
        }
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::file::remotes::section;

    #[test]
    fn the_choice_follows_flag_env_config_pipeline() {
        let pipeline = section(
            "remotes:\n  default: lab\n  lab: http://lab/c\n  other: http://other/c\n",
            "pipeline.yaml",
        )
        .unwrap();
        let config = section(
            "remotes:\n  default: mine\n  mine: file:///tmp/x\n  lab: http://lab2/c\n",
            ".pipeline/config.yaml",
        )
        .unwrap();
        let url = |c: Result<Option<Chosen>, String>| c.unwrap().map(|c| c.url);
        assert_eq!(
            url(choose(
                Some("http://f"),
                Some("other"),
                Some(&config),
                &pipeline
            ))
            .as_deref(),
            Some("http://f")
        );
        assert_eq!(
            url(choose(None, Some("other"), Some(&config), &pipeline)).as_deref(),
            Some("http://other/c")
        );
        // The config file's entry of the same name wins.
        assert_eq!(
            url(choose(Some("lab"), None, Some(&config), &pipeline)).as_deref(),
            Some("http://lab2/c")
        );
        assert_eq!(
            url(choose(None, None, Some(&config), &pipeline)).as_deref(),
            Some("file:///tmp/x")
        );
        assert_eq!(
            url(choose(None, None, None, &pipeline)).as_deref(),
            Some("http://lab/c")
        );
        assert_eq!(url(choose(None, None, None, &Remotes::default())), None);
        let e = choose(Some("nope"), None, None, &pipeline).unwrap_err();
        assert!(e.contains("`lab`, `other`"), "{e}");
    }
}
