//! Comparing a re-run's artifacts with an archive's, for `pipeline run --from-archive`: the
//! reviewer's check that re-executing the archived pipeline reproduces every archived hash.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::run_archive::ArtifactEntry;

/// One way a re-run differs from the archive.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(tag = "difference", rename_all = "snake_case")]
pub enum ArtifactDifference {
    /// The archive has this artifact; the re-run did not produce it.
    Missing {
        key: String,
        archived_blake3: String,
    },
    /// The re-run produced an artifact the archive does not have.
    Extra { key: String, rerun_blake3: String },
    /// Both have it, with different contents.
    HashDiffers {
        key: String,
        archived_blake3: String,
        rerun_blake3: String,
    },
}

impl ArtifactDifference {
    /// `<stage>[<instance>].<output> (<file>)`, the artifact the difference is about.
    pub fn key(&self) -> &str {
        match self {
            ArtifactDifference::Missing { key, .. }
            | ArtifactDifference::Extra { key, .. }
            | ArtifactDifference::HashDiffers { key, .. } => key,
        }
    }
}

impl std::fmt::Display for ArtifactDifference {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ArtifactDifference::Missing {
                key,
                archived_blake3,
            } => {
                write!(
                    f,
                    "{key}: archived (blake3 {archived_blake3}) but not produced by the re-run"
                )
            }
            ArtifactDifference::Extra { key, rerun_blake3 } => {
                write!(
                    f,
                    "{key}: produced by the re-run (blake3 {rerun_blake3}) but not in the archive"
                )
            }
            ArtifactDifference::HashDiffers {
                key,
                archived_blake3,
                rerun_blake3,
            } => write!(
                f,
                "{key}: archived blake3 {archived_blake3}, re-run gives {rerun_blake3}"
            ),
        }
    }
}

fn key(e: &ArtifactEntry) -> String {
    let stage = match &e.instance {
        Some(i) => format!("{}[{}]", e.stage, i),
        None => e.stage.clone(),
    };
    format!("{stage}.{} ({})", e.output, e.file_name)
}

/// Every difference between the archived artifacts and a re-run's, by hash only (bytes are
/// not needed): archived artifacts in archive order first, then the re-run's extras in its
/// order. Empty means the re-run reproduced the archive exactly.
pub fn compare_artifacts(
    archived: &[ArtifactEntry],
    rerun: &[ArtifactEntry],
) -> Vec<ArtifactDifference> {
    let rerun_by_key: BTreeMap<String, &ArtifactEntry> =
        rerun.iter().map(|e| (key(e), e)).collect();
    let archived_keys: std::collections::BTreeSet<String> = archived.iter().map(key).collect();
    let mut out = Vec::new();
    for a in archived {
        let k = key(a);
        match rerun_by_key.get(&k) {
            None => out.push(ArtifactDifference::Missing {
                key: k,
                archived_blake3: a.blake3.clone(),
            }),
            Some(r) if r.blake3 != a.blake3 => out.push(ArtifactDifference::HashDiffers {
                key: k,
                archived_blake3: a.blake3.clone(),
                rerun_blake3: r.blake3.clone(),
            }),
            Some(_) => {}
        }
    }
    for r in rerun {
        let k = key(r);
        if !archived_keys.contains(&k) {
            out.push(ArtifactDifference::Extra {
                key: k,
                rerun_blake3: r.blake3.clone(),
            });
        }
    }
    out
}
