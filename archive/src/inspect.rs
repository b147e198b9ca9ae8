//! `pipeline inspect`: a summary of a run archive (stages, artifacts and input files with their
//! hash checks, metrics, environment), for people (`Display`) and scripts (`Serialize`).
//!
//! Unlike [`crate::read_run_archive`], a hash mismatch is reported per artifact instead of
//! failing the whole read, so that a reviewer sees every bad attachment at once; structural
//! damage (bad CRC, truncation, foreign file) is still an error.

use crate::stage_kinds::{StageKindInfo, stage_kinds};
use std::collections::BTreeMap;
use std::fmt;

use serde::Serialize;

use crate::error::ArchiveError;
use crate::run_archive::{Decoded, EventKind, HashCheck, Metric, ScanCounts, decode_bytes};

/// Summary of one stage over all its instances.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StageSummary {
    pub stage: String,
    /// Distinct instances seen (1 for a plain stage).
    pub instances: u64,
    pub planned: u64,
    pub cached: u64,
    pub started: u64,
    pub finished: u64,
    pub failed: u64,
    /// Instances not run because something they need failed.
    pub skipped: u64,
    /// Sum of the durations of its finished and failed events.
    pub total_duration_ms: u64,
    /// Sum of the durations its cached events record: how long computing those results
    /// took, when they were computed (0 when the run cache did not record it).
    pub computed_ms: u64,
    /// Its artifacts (outputs of all its instances) and their total size in bytes.
    pub outputs: u64,
    pub output_bytes: u64,
    /// Messages of its failed events.
    pub failures: Vec<String>,
}

/// One artifact and the result of checking it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ArtifactCheck {
    pub stage: String,
    pub instance: Option<String>,
    pub output: String,
    pub file_name: String,
    pub blake3: String,
    pub size: u64,
    pub check: HashCheck,
}

/// One of the run's own files (pipeline file, lock) and its check.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunFileCheck {
    pub name: String,
    pub blake3: String,
    pub check: HashCheck,
}

/// One input file of the pipeline and its check.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct InputCheck {
    /// The path as the pipeline names it.
    pub path: String,
    pub size: u64,
    pub blake3: String,
    pub check: HashCheck,
}

/// What `pipeline inspect` prints.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct InspectReport {
    /// The Header record's library string.
    pub library: String,
    pub counts: ScanCounts,
    pub environment: BTreeMap<String, String>,
    pub overrides: Vec<(String, String)>,
    /// Stages in order of their first event.
    pub stages: Vec<StageSummary>,
    /// Each stage's kind and, for `command` stages, what it runs.
    pub kinds: Vec<StageKindInfo>,
    pub run_files: Vec<RunFileCheck>,
    /// The pipeline's file inputs, in the order it first reads them.
    pub inputs: Vec<InputCheck>,
    pub artifacts: Vec<ArtifactCheck>,
    pub metrics: Vec<Metric>,
    pub events: u64,
}

impl InspectReport {
    /// True when no attachment failed its hash check.
    pub fn all_verified(&self) -> bool {
        self.run_files
            .iter()
            .map(|f| &f.check)
            .chain(self.inputs.iter().map(|i| &i.check))
            .chain(self.artifacts.iter().map(|a| &a.check))
            .all(|c| !matches!(c, HashCheck::Mismatch { .. }))
    }

    /// Names of every attachment whose bytes do not match their hash (run files, inputs,
    /// artifacts), in the order the report lists them.
    pub fn mismatched_attachments(&self) -> Vec<String> {
        let mut out = Vec::new();
        for r in &self.run_files {
            if matches!(r.check, HashCheck::Mismatch { .. }) {
                out.push(r.name.clone());
            }
        }
        for i in &self.inputs {
            if matches!(i.check, HashCheck::Mismatch { .. }) {
                out.push(format!(
                    "{}{}",
                    crate::run_archive::INPUT_ATTACHMENT_PREFIX,
                    i.path
                ));
            }
        }
        for a in self.mismatches() {
            out.push(match &a.instance {
                Some(i) => format!("artifacts/{}[{}]/{}/{}", a.stage, i, a.output, a.file_name),
                None => format!("artifacts/{}/{}/{}", a.stage, a.output, a.file_name),
            });
        }
        out
    }

    /// Artifacts whose bytes do not match their hash.
    pub fn mismatches(&self) -> Vec<&ArtifactCheck> {
        self.artifacts
            .iter()
            .filter(|a| matches!(a.check, HashCheck::Mismatch { .. }))
            .collect()
    }
}

/// Summarises a run archive and checks every attachment against its recorded hash.
/// (`RunArchiveFile::inspect` does the same for an archive read from its file.)
pub fn inspect(bytes: &[u8]) -> Result<InspectReport, ArchiveError> {
    Ok(report(&decode_bytes(bytes)?))
}

/// The report of a decoded archive.
pub(crate) fn report(d: &Decoded) -> InspectReport {
    let a = &d.archive;
    let mut stages: Vec<StageSummary> = Vec::new();
    let mut index: BTreeMap<&str, usize> = BTreeMap::new();
    let mut instances: BTreeMap<&str, std::collections::BTreeSet<Option<&str>>> = BTreeMap::new();
    for e in &a.events {
        let i = *index.entry(e.stage.as_str()).or_insert_with(|| {
            stages.push(StageSummary {
                stage: e.stage.clone(),
                instances: 0,
                planned: 0,
                cached: 0,
                started: 0,
                finished: 0,
                failed: 0,
                skipped: 0,
                total_duration_ms: 0,
                computed_ms: 0,
                outputs: 0,
                output_bytes: 0,
                failures: Vec::new(),
            });
            stages.len() - 1
        });
        instances
            .entry(e.stage.as_str())
            .or_default()
            .insert(e.instance.as_deref());
        let s = &mut stages[i];
        match e.kind {
            EventKind::Planned => s.planned += 1,
            EventKind::Cached => s.cached += 1,
            EventKind::Started => s.started += 1,
            EventKind::Finished => s.finished += 1,
            EventKind::Failed => {
                s.failed += 1;
                s.failures.push(e.message.clone().unwrap_or_default());
            }
            EventKind::Skipped => s.skipped += 1,
        }
        let ms = e.duration_ms.unwrap_or(0);
        match e.kind {
            EventKind::Finished | EventKind::Failed => {
                s.total_duration_ms = s.total_duration_ms.saturating_add(ms);
            }
            EventKind::Cached => s.computed_ms = s.computed_ms.saturating_add(ms),
            _ => {}
        }
    }
    for s in &mut stages {
        s.instances = instances
            .get(s.stage.as_str())
            .map_or(0, |v| v.len() as u64);
    }
    for e in &a.artifacts {
        if let Some(&i) = index.get(e.stage.as_str()) {
            stages[i].outputs += 1;
            stages[i].output_bytes = stages[i].output_bytes.saturating_add(e.size);
        }
    }
    let artifacts = a
        .artifacts
        .iter()
        .zip(&d.artifact_checks)
        .map(|(e, (check, _))| ArtifactCheck {
            stage: e.stage.clone(),
            instance: e.instance.clone(),
            output: e.output.clone(),
            file_name: e.file_name.clone(),
            blake3: e.blake3.clone(),
            size: e.size,
            check: check.clone(),
        })
        .collect();
    let run_files = d
        .run_file_checks
        .iter()
        .map(|(name, check, _, recorded)| RunFileCheck {
            name: name.clone(),
            blake3: recorded.clone(),
            check: check.clone(),
        })
        .collect();
    let inputs = a
        .inputs
        .iter()
        .zip(&d.input_checks)
        .zip(&d.input_spans)
        .map(|((i, (check, _)), span)| InputCheck {
            path: i.path.clone(),
            size: span.len,
            blake3: i.blake3.clone(),
            check: check.clone(),
        })
        .collect();
    InspectReport {
        library: d.library.clone(),
        counts: d.scanned_summary.clone(),
        environment: a.environment.clone(),
        overrides: a.overrides.clone(),
        stages,
        kinds: stage_kinds(&a.lock_yaml, &a.pipeline_yaml, &a.inputs),
        run_files,
        inputs,
        artifacts,
        metrics: a.metrics.clone(),
        events: a.events.len() as u64,
    }
}

/// The `kinds:` section: every stage's kind (only `command` stages' with `commands_only`),
/// and what each `command` stage runs (a reviewer's check before `run --from-archive
/// --allow-commands`).
pub(crate) fn write_kinds(
    f: &mut fmt::Formatter<'_>,
    kinds: &[StageKindInfo],
    commands_only: bool,
) -> fmt::Result {
    let shown: Vec<&StageKindInfo> = kinds
        .iter()
        .filter(|k| !commands_only || k.command.is_some())
        .collect();
    if shown.is_empty() {
        return Ok(());
    }
    writeln!(f, "kinds:")?;
    for k in shown {
        writeln!(f, "  {}: {}", k.stage, k.kind)?;
        if let Some(c) = &k.command {
            let how = if c.shell { "sh -c " } else { "" };
            writeln!(f, "    runs: {how}{:?}", c.run)?;
            if let Some(p) = &c.program {
                writeln!(f, "    program: {p}")?;
            }
            if !c.env.is_empty() {
                writeln!(f, "    env: {}", c.env.join(", "))?;
            }
        }
    }
    let commands = kinds.iter().filter(|k| k.command.is_some()).count();
    if commands > 0 {
        writeln!(
            f,
            "  {commands} command stage(s) run programs with your rights: `run --from-archive` \
             refuses them unless --allow-commands"
        )?;
    }
    Ok(())
}

fn check_word(c: &HashCheck) -> String {
    match c {
        HashCheck::Verified => "ok".into(),
        HashCheck::HashOnly => "hash only".into(),
        HashCheck::Mismatch { actual } => format!("MISMATCH (bytes hash to {actual})"),
    }
}

impl fmt::Display for InspectReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let c = &self.counts;
        writeln!(
            f,
            "run archive: {} bytes, written by {}; {} messages in {} chunks, {} attachments, {} metadata records",
            c.file_size, self.library, c.messages, c.chunks, c.attachments, c.metadata
        )?;
        if !self.environment.is_empty() {
            writeln!(f, "environment:")?;
            for (k, v) in &self.environment {
                writeln!(f, "  {k}: {v}")?;
            }
        }
        if !self.overrides.is_empty() {
            writeln!(f, "overrides:")?;
            for (k, v) in &self.overrides {
                writeln!(f, "  --set {k}={v}")?;
            }
        }
        writeln!(f, "stages ({}; {} events):", self.stages.len(), self.events)?;
        for s in &self.stages {
            write!(
                f,
                "  {}: {} instance(s), {} finished, {} cached, {} failed",
                s.stage, s.instances, s.finished, s.cached, s.failed
            )?;
            if s.skipped > 0 {
                write!(f, ", {} skipped", s.skipped)?;
            }
            write!(f, ", {} ms", s.total_duration_ms)?;
            for m in &s.failures {
                write!(f, "\n    failed: {m}")?;
            }
            writeln!(f)?;
        }
        write_kinds(f, &self.kinds, false)?;
        writeln!(f, "run files:")?;
        for r in &self.run_files {
            writeln!(f, "  {}  {}  {}", r.name, r.blake3, check_word(&r.check))?;
        }
        if !self.inputs.is_empty() {
            writeln!(f, "inputs ({}):", self.inputs.len())?;
            for i in &self.inputs {
                writeln!(
                    f,
                    "  {}  {} bytes  blake3 {}  {}",
                    i.path,
                    i.size,
                    i.blake3,
                    check_word(&i.check)
                )?;
            }
        }
        writeln!(f, "artifacts ({}):", self.artifacts.len())?;
        for a in &self.artifacts {
            let stage = match &a.instance {
                Some(i) => format!("{}[{}]", a.stage, i),
                None => a.stage.clone(),
            };
            writeln!(
                f,
                "  {stage}.{} {}  {} bytes  blake3 {}  {}",
                a.output,
                a.file_name,
                a.size,
                a.blake3,
                check_word(&a.check)
            )?;
        }
        if !self.metrics.is_empty() {
            writeln!(f, "metrics ({}):", self.metrics.len())?;
            for m in &self.metrics {
                let stage = match &m.instance {
                    Some(i) => format!("{}[{}]", m.stage, i),
                    None => m.stage.clone(),
                };
                writeln!(f, "  {stage} {} = {}", m.name, m.value)?;
            }
        }
        if self.all_verified() {
            write!(f, "all attachments match their recorded hashes")
        } else {
            write!(f, "SOME ATTACHMENTS DO NOT MATCH THEIR RECORDED HASHES")
        }
    }
}
