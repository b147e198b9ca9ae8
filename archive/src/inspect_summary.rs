//! What `pipeline inspect` prints for a run archive by default: one line per stage (its kind,
//! what happened to its instances and how long that took, its outputs' count and size), what
//! each `command` stage runs, and totals for the run files, inputs, artifacts and metrics,
//! with every attachment that fails its hash check named. The full listing (every artifact,
//! input file and metric, the environment) is [`InspectReport`]'s own `Display`, which the
//! paper's archive makes 7,104 lines long (issue 28.17).

use std::fmt;

use crate::inspect::{InspectReport, StageSummary, write_kinds};

/// The summary view of a report (`format!("{}", report.summary())`).
pub struct Summary<'a>(pub &'a InspectReport);

impl InspectReport {
    /// The report as one line per stage (see [`Summary`]).
    pub fn summary(&self) -> Summary<'_> {
        Summary(self)
    }
}

/// A duration for people: milliseconds below 10 s, seconds with one decimal below 10 min,
/// minutes and seconds above.
pub fn human_ms(ms: u64) -> String {
    match ms {
        0..10_000 => format!("{ms} ms"),
        10_000..600_000 => format!("{:.1} s", ms as f64 / 1e3),
        _ => format!("{} min {} s", ms / 60_000, (ms % 60_000) / 1000),
    }
}

/// A size for people, in binary units.
pub fn human_bytes(n: u64) -> String {
    const UNITS: [&str; 4] = ["KiB", "MiB", "GiB", "TiB"];
    if n < 1024 {
        return format!("{n} B");
    }
    let mut v = n as f64 / 1024.0;
    let mut unit = 0;
    while v >= 1024.0 && unit + 1 < UNITS.len() {
        v /= 1024.0;
        unit += 1;
    }
    format!("{v:.1} {}", UNITS[unit])
}

/// What happened to a stage's instances and how long it took: `finished in 3 ms`,
/// `1650 cached, computed in 95.2 s`, `3 finished in 40 ms; 2 cached`, `1 failed`.
pub fn stage_state(s: &StageSummary) -> String {
    let count = |n: u64| {
        if s.instances > 1 {
            format!("{n} ")
        } else {
            String::new()
        }
    };
    let mut parts = Vec::new();
    if s.finished > 0 {
        parts.push(format!(
            "{}finished in {}",
            count(s.finished),
            human_ms(s.total_duration_ms)
        ));
    }
    if s.cached > 0 {
        let computed = match s.computed_ms {
            0 => String::new(),
            ms => format!(", computed in {}", human_ms(ms)),
        };
        parts.push(format!("{}cached{computed}", count(s.cached)));
    }
    if s.failed > 0 {
        parts.push(format!("{}failed", count(s.failed)));
    }
    if s.skipped > 0 {
        parts.push(format!("{}skipped", count(s.skipped)));
    }
    if parts.is_empty() {
        parts.push("not run".to_string());
    }
    parts.join("; ")
}

/// The stages as the summary lists them: a sweep's members' stages
/// (`eta_sensitivity/eta=1,seed=2/table1`) folded into one row per group and stage
/// (`eta_sensitivity/*/table1`), their counts and durations added up; others as they are.
fn folded(stages: &[StageSummary]) -> Vec<(StageSummary, usize)> {
    let mut rows: Vec<(StageSummary, usize)> = Vec::new();
    for s in stages {
        let Some((group, rest)) = s.stage.split_once('/') else {
            rows.push((s.clone(), 1));
            continue;
        };
        let stage = rest.rsplit('/').next().unwrap_or(rest);
        let name = format!("{group}/*/{stage}");
        match rows.iter_mut().find(|(r, _)| r.stage == name) {
            Some((r, members)) => {
                *members += 1;
                r.instances += s.instances;
                r.planned += s.planned;
                r.cached += s.cached;
                r.started += s.started;
                r.finished += s.finished;
                r.failed += s.failed;
                r.skipped += s.skipped;
                r.total_duration_ms = r.total_duration_ms.saturating_add(s.total_duration_ms);
                r.computed_ms = r.computed_ms.saturating_add(s.computed_ms);
                r.outputs += s.outputs;
                r.output_bytes = r.output_bytes.saturating_add(s.output_bytes);
                r.failures.extend(s.failures.iter().cloned());
            }
            None => rows.push((
                StageSummary {
                    stage: name,
                    ..s.clone()
                },
                1,
            )),
        }
    }
    rows
}

/// One line per stage (a sweep's members folded, see [`folded`]), its columns aligned.
fn write_stages(f: &mut fmt::Formatter<'_>, r: &InspectReport) -> fmt::Result {
    let stages = folded(&r.stages);
    let rows: Vec<[String; 4]> = stages
        .iter()
        .map(|(s, members)| {
            let name = match (s.instances, members) {
                (0 | 1, 1) => s.stage.clone(),
                (n, 1) => format!("{} ×{n}", s.stage),
                (n, m) => format!("{} ×{n} in {m} members", s.stage),
            };
            // A member's stage has the kind of the stage of that name.
            let base = s.stage.rsplit('/').next().unwrap_or(&s.stage);
            let kind = r
                .kinds
                .iter()
                .find(|k| k.stage == s.stage || k.stage == base)
                .map_or("?", |k| k.kind.as_str())
                .to_string();
            let outputs = match s.outputs {
                0 => "no outputs".to_string(),
                n => format!(
                    "{n} output{}, {}",
                    if n == 1 { "" } else { "s" },
                    human_bytes(s.output_bytes)
                ),
            };
            [name, kind, stage_state(s), outputs]
        })
        .collect();
    let width = |c: usize| rows.iter().map(|r| r[c].chars().count()).max().unwrap_or(0);
    let (w0, w1, w2) = (width(0), width(1), width(2));
    writeln!(f, "stages ({}; {} events):", r.stages.len(), r.events)?;
    for (row, (s, _)) in rows.iter().zip(&stages) {
        let pad = |t: &str, w: usize| format!("{t}{}", " ".repeat(w - t.chars().count()));
        writeln!(
            f,
            "  {}  {}  {}  {}",
            pad(&row[0], w0),
            pad(&row[1], w1),
            pad(&row[2], w2),
            row[3]
        )?;
        for m in &s.failures {
            writeln!(f, "    failed: {m}")?;
        }
    }
    Ok(())
}

impl fmt::Display for Summary<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let r = self.0;
        let c = &r.counts;
        writeln!(
            f,
            "run archive: {} ({} bytes), written by {}",
            human_bytes(c.file_size),
            c.file_size,
            r.library
        )?;
        if !r.overrides.is_empty() {
            let set: Vec<String> = r
                .overrides
                .iter()
                .map(|(k, v)| format!("--set {k}={v}"))
                .collect();
            writeln!(f, "overrides: {}", set.join(" "))?;
        }
        write_stages(f, r)?;
        write_kinds(f, &r.kinds, true)?;
        let input_bytes: u64 = r.inputs.iter().map(|i| i.size).sum();
        let with_bytes = r
            .artifacts
            .iter()
            .filter(|a| !matches!(a.check, crate::HashCheck::HashOnly))
            .count();
        let artifact_bytes: u64 = r.artifacts.iter().map(|a| a.size).sum();
        writeln!(
            f,
            "{} run files, {} input file(s) ({}), {} artifacts ({} with their bytes, {}), {} metrics",
            r.run_files.len(),
            r.inputs.len(),
            human_bytes(input_bytes),
            r.artifacts.len(),
            with_bytes,
            human_bytes(artifact_bytes),
            r.metrics.len()
        )?;
        let bad = r.mismatched_attachments();
        if bad.is_empty() {
            writeln!(f, "all attachments match their recorded hashes")?;
        } else {
            for name in &bad {
                writeln!(f, "  {name}: MISMATCH")?;
            }
            writeln!(f, "SOME ATTACHMENTS DO NOT MATCH THEIR RECORDED HASHES")?;
        }
        write!(
            f,
            "(`pipeline inspect --full` lists the environment and every input file, artifact \
             and metric)"
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stage(instances: u64, finished: u64, cached: u64, ms: u64, computed: u64) -> StageSummary {
        StageSummary {
            stage: "s".into(),
            instances,
            planned: instances,
            cached,
            started: finished,
            finished,
            failed: 0,
            skipped: 0,
            total_duration_ms: ms,
            computed_ms: computed,
            outputs: 0,
            output_bytes: 0,
            failures: Vec::new(),
        }
    }

    #[test]
    fn states_say_what_happened_and_how_long_it_took() {
        assert_eq!(stage_state(&stage(1, 1, 0, 3, 0)), "finished in 3 ms");
        assert_eq!(
            stage_state(&stage(1, 0, 1, 0, 2500)),
            "cached, computed in 2500 ms"
        );
        assert_eq!(
            stage_state(&stage(5, 3, 2, 40_000, 0)),
            "3 finished in 40.0 s; 2 cached"
        );
        assert_eq!(stage_state(&stage(1, 0, 0, 0, 0)), "not run");
    }

    #[test]
    fn a_sweeps_members_fold_into_one_row_per_stage() {
        let mut a = stage(1, 1, 0, 3, 0);
        a.stage = "eta/eta=1/table1".into();
        let mut b = stage(1, 0, 1, 0, 7);
        b.stage = "eta/eta=5/table1".into();
        let rows = folded(&[stage(1, 1, 0, 2, 0), a, b]);
        assert_eq!(rows.len(), 2);
        let (t, members) = &rows[1];
        assert_eq!((t.stage.as_str(), *members), ("eta/*/table1", 2));
        assert_eq!((t.instances, t.finished, t.cached), (2, 1, 1));
        assert_eq!((t.total_duration_ms, t.computed_ms), (3, 7));
    }

    #[test]
    fn sizes_and_durations_for_people() {
        assert_eq!(human_bytes(1000), "1000 B");
        assert_eq!(human_bytes(15_185_330), "14.5 MiB");
        assert_eq!(human_ms(9_999), "9999 ms");
        assert_eq!(human_ms(725_000), "12 min 5 s");
    }
}
