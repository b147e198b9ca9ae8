//! The worker side of the SLURM executor: what `pipeline worker --store DIR JOBS.json` does
//! inside a batch job.
//!
//! A job file lists the instances of one chunk (one stage); the worker runs them in order
//! with [`run_instance_with`], against the shared store, so every object and run-cache entry is
//! written with the same atomic rename a local run uses. The coordinator learns each result
//! by reading the run-cache entry under the instance's key; an instance that fails leaves a
//! small [`FailureRecord`] beside the job file instead, and never a partial artifact. A worker
//! that cannot see the store refuses with a message naming the path it looked for.
//!
//! The job file is not trusted to say what it computes: before running an instance the worker
//! recomputes its cache key from the spec (kind, this binary's code, params, seed, input
//! digests) and refuses the instance if it differs from the key the file names, so a job
//! file edited while the job waited in the queue cannot store a result under the key of
//! another computation.

use super::instance::{Failure, InstanceSpec, Shared, run_instance_with};
use crate::base::canonical::{Digest, canonical_json};
use crate::kind::memo::DecodeCache;
use crate::kind::registry::Registry;
use crate::store::Store;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Version of the job-file format; a worker refuses others (2: inputs carry their shape, so
/// the worker recomputes each key).
pub const JOB_FILE_FORMAT: u32 = 2;

/// The work of one batch job.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobFile {
    pub format: u32,
    /// The stage the instances belong to (for messages).
    pub stage: String,
    pub instances: Vec<InstanceSpec>,
}

/// Why one instance of a job failed, written to `failed/<key>.json` beside the job file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FailureRecord {
    pub label: String,
    pub key: Digest,
    pub message: String,
    #[serde(default)]
    pub corrupt_input: bool,
    /// The node it ran on.
    pub node: String,
}

/// Where the failure record of `key` lives for the job whose files are in `job_dir`.
pub fn failure_path(job_dir: &Path, key: &Digest) -> PathBuf {
    job_dir.join("failed").join(format!("{}.json", key.hex()))
}

/// Why a worker could not start at all.
#[derive(Debug, thiserror::Error)]
pub enum WorkerError {
    #[error(
        "node {node} cannot see the store: {reason}. The workspace (its artifacts/ directory) \
         must be on a filesystem shared by all nodes, the one that runs `pipeline run` and every \
         compute node (a home or project directory, not /tmp or a node-local disk)"
    )]
    StoreNotVisible { node: String, reason: String },
    #[error("job file {path}: {message}")]
    BadJobFile { path: PathBuf, message: String },
}

/// How a worker's instances went.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct WorkerSummary {
    pub ok: usize,
    pub failed: usize,
}

/// The name of this node, for messages: SLURM's name for it, else the kernel's.
pub fn node_name() -> String {
    std::env::var("SLURMD_NODENAME")
        .ok()
        .or_else(|| {
            std::fs::read_to_string("/proc/sys/kernel/hostname")
                .ok()
                .map(|s| s.trim().to_string())
        })
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "(unknown node)".into())
}

/// Runs every instance of `job_file` against the store at `store_dir`; `log` receives one
/// line per instance (and whether it is about a failure).
pub fn run_job_file(
    registry: &Registry,
    store_dir: &Path,
    job_file: &Path,
    log: &mut dyn FnMut(bool, &str),
) -> Result<WorkerSummary, WorkerError> {
    let node = node_name();
    if !store_dir.is_dir() {
        return Err(WorkerError::StoreNotVisible {
            node,
            reason: format!("{} does not exist here", store_dir.display()),
        });
    }
    let bytes = std::fs::read(job_file).map_err(|e| WorkerError::StoreNotVisible {
        node: node.clone(),
        reason: format!("cannot read the job file {}: {e}", job_file.display()),
    })?;
    let job: JobFile = serde_json::from_slice(&bytes).map_err(|e| WorkerError::BadJobFile {
        path: job_file.to_path_buf(),
        message: format!("not a job file of this pipeline version ({e})"),
    })?;
    if job.format != JOB_FILE_FORMAT {
        return Err(WorkerError::BadJobFile {
            path: job_file.to_path_buf(),
            message: format!(
                "format {} (this pipeline binary reads format {JOB_FILE_FORMAT}; run every node with the same build)",
                job.format
            ),
        });
    }
    let job_dir = job_file.parent().unwrap_or(Path::new("."));
    let store = Store::open(store_dir);
    let mut summary = WorkerSummary::default();
    let decode_cache = DecodeCache::new();
    let scratch = crate::base::scratch::ScratchPool::new();
    let objects = super::objects::VerifiedObjects::new();
    let shared = Shared {
        decode_cache: Some(&decode_cache),
        scratch: Some(&scratch),
        objects: Some(&objects),
        keep_outputs: false,
    };
    for spec in &job.instances {
        let t0 = Instant::now();
        let result = match registry.get(&spec.kind) {
            Some(kind) => {
                // A kind whose stages declare their own inputs and outputs (`command`) is
                // rebuilt from the instance's spec, as the planner built it from the file.
                let kind = match kind.planning() {
                    Some(hook) => {
                        let inputs: Vec<(String, usize)> = spec
                            .inputs
                            .iter()
                            .map(|i| (i.name.clone(), i.items.len()))
                            .collect();
                        hook.kind_for_instance(&spec.params, &inputs)
                    }
                    None => kind,
                };
                match checked_key(kind, spec, job_file) {
                    Ok(()) => run_instance_with(kind, spec, &store, shared),
                    Err(f) => Err(f),
                }
            }
            None => Err(Failure {
                message: format!(
                    "this pipeline binary has no stage kind `{}` (run every node with the same build of pipeline)",
                    spec.kind
                ),
                corrupt_input: false,
            }),
        };
        let ms = t0.elapsed().as_secs_f64() * 1000.0;
        match result {
            Ok(_) => {
                summary.ok += 1;
                log(false, &format!("ran      {} ({ms:.1} ms)", spec.label));
            }
            Err(f) => {
                summary.failed += 1;
                log(true, &format!("FAILED   {}: {}", spec.label, f.message));
                let record = FailureRecord {
                    label: spec.label.clone(),
                    key: spec.key,
                    message: f.message,
                    corrupt_input: f.corrupt_input,
                    node: node.clone(),
                };
                let written = canonical_json(&record)
                    .map_err(|e| e.to_string())
                    .and_then(|b| {
                        store
                            .write_atomic(&failure_path(job_dir, &spec.key), &b)
                            .map_err(|e| e.to_string())
                    });
                if let Err(e) = written {
                    // The coordinator then reports the job's exit state and this log.
                    log(
                        true,
                        &format!("cannot write the failure record of {}: {e}", spec.label),
                    );
                }
            }
        }
    }
    Ok(summary)
}

/// Refuses `spec` unless its key is the one its contents give.
fn checked_key(
    kind: &dyn crate::kind::StageKind,
    spec: &InstanceSpec,
    job_file: &Path,
) -> Result<(), Failure> {
    let refuse = |why: String| Failure {
        message: format!(
            "refused: {why}; the job file {} was changed after it was submitted (run again to recompute it)",
            job_file.display()
        ),
        corrupt_input: false,
    };
    let key = spec.recomputed_key(kind).map_err(refuse)?;
    if key != spec.key {
        return Err(refuse(format!(
            "instance {} names key {} but its kind, params, seed and inputs give {}",
            spec.label,
            &spec.key.hex()[..12],
            &key.hex()[..12]
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn registry() -> Registry {
        let mut r = Registry::new();
        crate::kinds::register(&mut r);
        r
    }

    /// A spec whose key is the one its contents give (an arbitrary one for an unknown kind).
    fn spec(kind: &str, params: serde_json::Value, label: &str) -> InstanceSpec {
        let mut s = InstanceSpec {
            kind: kind.into(),
            version: 1,
            label: label.into(),
            seed: 3,
            params,
            key: Digest::of(label.as_bytes()),
            inputs: vec![],
        };
        if let Some(k) = registry().get(kind) {
            s.key = s.recomputed_key(k).unwrap();
        }
        s
    }

    #[test]
    fn an_edited_job_file_is_refused_and_stores_nothing_under_the_key() {
        let dir = tempfile::tempdir().unwrap();
        let store_dir = dir.path().join("artifacts");
        let job_dir = store_dir.join("slurm/j1");
        std::fs::create_dir_all(&job_dir).unwrap();
        let mut edited = spec("random_vector", serde_json::json!({"n": 2}), "s");
        edited.params = serde_json::json!({"n": 3});
        let job = JobFile {
            format: JOB_FILE_FORMAT,
            stage: "s".into(),
            instances: vec![edited.clone()],
        };
        let file = job_dir.join("jobs.json");
        std::fs::write(&file, serde_json::to_vec(&job).unwrap()).unwrap();
        let s = run_job_file(&registry(), &store_dir, &file, &mut |_, _| {}).unwrap();
        assert_eq!(s, WorkerSummary { ok: 0, failed: 1 });
        assert!(Store::open(&store_dir).run_entry(&edited.key).is_none());
        let rec: FailureRecord =
            serde_json::from_slice(&std::fs::read(failure_path(&job_dir, &edited.key)).unwrap())
                .unwrap();
        assert!(
            rec.message.contains("was changed after it was submitted"),
            "{rec:?}"
        );
    }

    #[test]
    fn runs_in_order_and_records_failures_beside_the_job_file() {
        let dir = tempfile::tempdir().unwrap();
        let store_dir = dir.path().join("artifacts");
        let job_dir = store_dir.join("slurm/j1");
        std::fs::create_dir_all(&job_dir).unwrap();
        let job = JobFile {
            format: JOB_FILE_FORMAT,
            stage: "s".into(),
            instances: vec![
                spec("random_vector", serde_json::json!({"n": 2}), "s[i=0]"),
                spec("fail", serde_json::json!({"message": "broken"}), "s[i=1]"),
                spec("no_such_kind", serde_json::json!({}), "s[i=2]"),
            ],
        };
        let file = job_dir.join("jobs.json");
        std::fs::write(&file, serde_json::to_vec(&job).unwrap()).unwrap();
        let mut lines = Vec::new();
        let s = run_job_file(&registry(), &store_dir, &file, &mut |_, l| {
            lines.push(l.to_string())
        })
        .unwrap();
        assert_eq!(s, WorkerSummary { ok: 1, failed: 2 });
        let store = Store::open(&store_dir);
        assert!(store.run_entry(&job.instances[0].key).is_some());
        assert!(store.run_entry(&job.instances[1].key).is_none());
        let rec: FailureRecord = serde_json::from_slice(
            &std::fs::read(failure_path(&job_dir, &job.instances[1].key)).unwrap(),
        )
        .unwrap();
        assert_eq!(rec.message, "broken");
        assert_eq!(rec.label, "s[i=1]");
        let rec: FailureRecord = serde_json::from_slice(
            &std::fs::read(failure_path(&job_dir, &job.instances[2].key)).unwrap(),
        )
        .unwrap();
        assert!(
            rec.message.contains("no stage kind `no_such_kind`"),
            "{rec:?}"
        );
        assert!(lines[0].starts_with("ran      s[i=0]"), "{lines:?}");
    }

    #[test]
    fn a_store_it_cannot_see_is_refused_naming_the_path() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("not-shared/artifacts");
        let e = run_job_file(
            &registry(),
            &missing,
            &missing.join("slurm/j/jobs.json"),
            &mut |_, _| {},
        )
        .unwrap_err();
        let m = e.to_string();
        assert!(m.contains(&missing.display().to_string()), "{m}");
        assert!(m.contains("shared by all nodes"), "{m}");
        let store_dir = dir.path().join("artifacts");
        std::fs::create_dir_all(&store_dir).unwrap();
        let e = run_job_file(
            &registry(),
            &store_dir,
            &store_dir.join("slurm/x.json"),
            &mut |_, _| {},
        )
        .unwrap_err();
        assert!(e.to_string().contains("cannot read the job file"), "{e}");
    }
}
