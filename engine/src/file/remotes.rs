//! The pipeline file's `remotes:` section (and the same section of a workspace's
//! `.pipeline/config.yaml`): remote caches by name, and a default. A URL written in a file
//! never carries credentials (the file is shared and archived); those come from the
//! environment. Which remote a command uses is decided later (`remote::config`).

use crate::base::names::is_identifier;
use crate::base::url::{has_userinfo, is_url, redact_url};
use crate::file::{OrderedMap, PipelineError};

/// The remotes one file declares.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Remotes {
    /// The declaring file, for messages.
    pub file: String,
    /// Name → URL, in declaration order.
    pub entries: Vec<(String, String)>,
    /// The `default:` entry: a name among `entries`, or a URL.
    pub default: Option<String>,
}

impl Remotes {
    /// Checks a `remotes:` mapping as written in `file`.
    pub fn from_section(
        section: &OrderedMap<String>,
        file: &str,
    ) -> Result<Remotes, PipelineError> {
        let mut r = Remotes {
            file: file.to_string(),
            ..Default::default()
        };
        for e in &section.0 {
            let err = |m: String| PipelineError::new(file, Some(e.pos), m);
            if has_userinfo(&e.value) {
                return Err(err(format!(
                    "remote `{}`: `{}` carries credentials; a file must not (it is shared and \
                     archived): set them in the environment instead (see docs/remote.md)",
                    e.key,
                    redact_url(&e.value)
                )));
            }
            if e.value.contains("${") {
                return Err(err(format!(
                    "remote `{}`: `{}` holds a `${{...}}` reference, which remotes do not substitute (it would be taken literally as part of the URL); write the URL out, or give it with `--remote URL` or PIPELINE_REMOTE",
                    e.key, e.value
                )));
            }
            if e.key == "default" {
                r.default = Some(e.value.clone());
                continue;
            }
            if !is_identifier(&e.key) {
                return Err(PipelineError::new(
                    file,
                    Some(e.key_pos),
                    format!("remote name `{}` must match [a-z][a-z0-9_]*", e.key),
                ));
            }
            if !is_url(&e.value) {
                return Err(err(format!(
                    "remote `{}`: `{}` is not a URL (e.g. https://host/path, s3://bucket/prefix, \
                     file:///dir)",
                    e.key,
                    redact_url(&e.value)
                )));
            }
            r.entries.push((e.key.clone(), e.value.clone()));
        }
        if let Some(d) = &r.default
            && !is_url(d)
            && r.url_of(d).is_none()
        {
            let pos = section.get("default").map(|e| e.pos);
            return Err(PipelineError::new(
                file,
                pos,
                format!(
                    "remotes: default `{d}` is neither a URL nor a remote declared here ({})",
                    r.names()
                ),
            ));
        }
        Ok(r)
    }

    pub fn url_of(&self, name: &str) -> Option<&str> {
        self.entries
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, u)| u.as_str())
    }

    fn names(&self) -> String {
        if self.entries.is_empty() {
            "none".into()
        } else {
            self.entries
                .iter()
                .map(|(n, _)| format!("`{n}`"))
                .collect::<Vec<_>>()
                .join(", ")
        }
    }
}

/// The `remotes:` section of a YAML text, checked (for the tests of this module and of
/// `remote::config`).
#[cfg(test)]
pub(crate) fn section(yaml: &str, file: &str) -> Result<Remotes, PipelineError> {
    #[derive(serde::Deserialize)]
    struct W {
        remotes: OrderedMap<String>,
    }
    let w: W = crate::file::parse_yaml(yaml, file).map_err(|e| {
        PipelineError::new(file, e.pos, format!("not a remotes section: {}", e.message))
    })?;
    Remotes::from_section(&w.remotes, file)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sections_parse_and_check() {
        let r = section(
            "remotes:\n  default: lab\n  lab: http://h/c\n  s3: s3://b/p\n",
            "pipeline.yaml",
        )
        .unwrap();
        assert_eq!(r.default.as_deref(), Some("lab"));
        assert_eq!(r.url_of("s3"), Some("s3://b/p"));
        let e = section("remotes:\n  lab: http://u:pw@h/c\n", "pipeline.yaml").unwrap_err();
        assert!(e.to_string().starts_with("pipeline.yaml:2:8:"), "{e}");
        assert!(e.to_string().contains("environment"), "{e}");
        assert!(!e.to_string().contains("pw"), "{e}");
        let e = section("remotes:\n  lab: somewhere\n", "p.yaml").unwrap_err();
        assert!(e.to_string().contains("not a URL"), "{e}");
        let e = section("remotes:\n  default: nowhere\n  lab: http://h\n", "p.yaml").unwrap_err();
        assert!(e.to_string().contains("`lab`"), "{e}");
        let e = section("remotes:\n  Lab: http://h\n", "p.yaml").unwrap_err();
        assert!(e.to_string().contains("[a-z]"), "{e}");
    }
}
