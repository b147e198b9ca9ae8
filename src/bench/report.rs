//! The tables `pipeline bench-engine` prints, in Markdown, and the section of the speed
//! page (`docs/speed.md`) it can rewrite with them ([`replace_section`]): per shape, every
//! scenario's wall and CPU ms per tool, and each peer's ratio to pipeline (the peer's
//! median over pipeline's: above 1, pipeline is faster).

use super::shapes::Shape;
use super::{Runs, Sample, Scenario, Subject, medians, per_stage, samples};

/// The line that opens the section of the speed page the bench writes.
pub const BEGIN: &str =
    "<!-- bench-engine: begin (written by `pipeline bench-engine --write-docs`) -->";
/// The line that closes it.
pub const END: &str = "<!-- bench-engine: end -->";

/// `median (min–max)`, or the one value.
fn range(v: &[f64]) -> String {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    match v.as_slice() {
        [] => "–".into(),
        [one] => format!("{one:.1}"),
        _ => format!(
            "{:.1} ({:.1}–{:.1})",
            super::median(&v),
            v[0],
            v[v.len() - 1]
        ),
    }
}

/// A tool's cell: wall ms as `median (min–max)`, then the median CPU ms.
fn cell(s: &[Sample]) -> String {
    match medians(s) {
        None => "–".into(),
        Some((_, cpu)) => {
            let wall: Vec<f64> = s.iter().map(|x| x.wall_ms).collect();
            format!("{}; CPU {cpu:.1}", range(&wall))
        }
    }
}

/// `peer ÷ pipeline` of the medians, wall then CPU.
fn ratio(peer: Option<(f64, f64)>, ours: Option<(f64, f64)>) -> String {
    match (peer, ours) {
        (Some((pw, pc)), Some((ow, oc))) if ow > 0.0 && oc > 0.0 => {
            format!("{:.2} (CPU {:.2})", pw / ow, pc / oc)
        }
        _ => "–".into(),
    }
}

/// The scenario pipeline's row is compared with for a peer: the peers have no no-op record,
/// so their no-op is set beside pipeline's replayed no-op, and nothing beside the planned ones.
fn peer_has(scenario: Scenario) -> bool {
    !matches!(scenario, Scenario::NoopPlanned | Scenario::StatusPlanned)
}

/// One shape's table (pipeline, then per peer its cell and its ratio) and the per-stage
/// overheads. `absent` names the peers asked for but not measured here, each with why (not
/// installed, or not run at this size).
pub fn shape_table(shape: &Shape, subjects: &[Subject], absent: &[(&str, &str)]) -> String {
    let ours = &subjects[0];
    let peers = &subjects[1..];
    let mut out = format!(
        "### {}\n\n| scenario | pipeline: wall ms; CPU ms |",
        shape.title
    );
    let mut rule = String::from("|---|---|");
    for p in peers {
        out += &format!(" {} | {} ÷ pipeline |", p.tool.title(), p.tool.title());
        rule += "---|---|";
    }
    for (m, _) in absent {
        out += &format!(" {m} |");
        rule += "---|";
    }
    out += &format!("\n{rule}\n");
    for (scenario, ms) in &ours.rows {
        out += &format!("| {} | {} |", scenario.label(), cell(ms));
        for p in peers {
            let theirs = samples(&p.rows, *scenario);
            if peer_has(*scenario) {
                out += &format!(
                    " {} | {} |",
                    cell(theirs),
                    ratio(medians(theirs), medians(ms))
                );
            } else {
                out += " – | – |";
            }
        }
        for (_, why) in absent {
            out += &format!(" {why} |");
        }
        out += "\n";
    }
    let n = shape.stages.len();
    let mine = per_stage(ours, n);
    let fmt = |x: Option<(f64, f64)>| match x {
        Some((w, c)) => format!("{w:.2} ms wall, {c:.2} ms CPU"),
        None => "–".into(),
    };
    out += &format!(
        "\nper executed stage (a forced run of all {n} minus the no-op that plans as much, over {n}): pipeline {}",
        fmt(mine)
    );
    for p in peers {
        let theirs = per_stage(p, n);
        out += &format!(
            "; {} {} (÷ pipeline: {})",
            p.tool.title(),
            fmt(theirs),
            ratio(theirs, mine)
        );
    }
    out + "\n"
}

/// What was run, where and when: the opening paragraph of the output and of the section.
pub struct Header {
    /// The UTC time the bench started.
    pub started: String,
    pub load_before: String,
    pub load_after: String,
    pub runs: Runs,
    /// The command line given.
    pub command: String,
    /// `- make: GNU Make 4.3`, or not installed, per peer asked for.
    pub peers: Vec<String>,
}

impl Header {
    pub fn render(&self) -> String {
        let mut out = format!(
            "Measured by `{}` on {} UTC, machine load (1-minute average) {} before and {} after; \
             whole processes, median (min–max) of {} runs for pipeline and make, {} for \
             Snakemake and DVC, interleaved (each measurement runs every tool in turn). A \
             ratio is the peer's median over pipeline's: above 1, pipeline is faster. Every \
             stage runs the same shell command in every tool (`echo NAME > NAME.done`).\n\n",
            self.command,
            self.started,
            self.load_before,
            self.load_after,
            self.runs.fast,
            self.runs.slow
        );
        for p in &self.peers {
            out += &format!("- {p}\n");
        }
        out
    }
}

/// The footnote on what each peer's scenario is.
pub const PEER_NOTES: &str = "make is an mtime-only floor: its status is `make -q`, and \
reverting a param rebuilds. Snakemake: `--cores 1`, status `--dry-run`, the param through \
`--config`. DVC: `init --no-scm`, `repro -q`, status `status -q`, the param in params.yaml. \
pipeline: `-q`, `-j 1` where stages run; the no-op and status are replayed from the no-op \
record, the planned rows remove it first.\n";

/// `text` with the lines from [`BEGIN`] to [`END`] replaced by `section` (the markers
/// kept); an error when the markers are missing or out of order.
pub fn replace_section(text: &str, section: &str) -> Result<String, String> {
    let begin = text
        .find(BEGIN)
        .ok_or_else(|| format!("no line `{BEGIN}`"))?;
    let end = text[begin..]
        .find(END)
        .map(|e| begin + e)
        .ok_or_else(|| format!("no line `{END}` after `{BEGIN}`"))?;
    Ok(format!(
        "{}{BEGIN}\n{}\n{}",
        &text[..begin],
        section.trim_end(),
        &text[end..]
    ))
}

/// Seconds since the Unix epoch as `YYYY-MM-DD HH:MM` (UTC).
pub fn utc_minutes(unix_secs: u64) -> String {
    let days = (unix_secs / 86_400) as i64;
    let (h, m) = ((unix_secs % 86_400) / 3600, (unix_secs % 3600) / 60);
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let mo = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(mo <= 2);
    format!("{y:04}-{mo:02}-{d:02} {h:02}:{m:02}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates_are_civil_utc() {
        assert_eq!(utc_minutes(0), "1970-01-01 00:00");
        // 2000-02-29 12:34 UTC and 2026-12-24 00:50 UTC (from `date -u -d ... +%s`).
        assert_eq!(utc_minutes(951_827_640), "2000-02-29 12:34");
        assert_eq!(utc_minutes(1_798_073_400), "2026-12-24 00:50");
    }

    #[test]
    fn the_section_between_the_markers_is_replaced_and_the_rest_kept() {
        let page = format!("# Speed\n\nintro\n\n{BEGIN}\nold table\n{END}\n\nafter\n");
        let new = replace_section(&page, "new table\n").unwrap();
        assert_eq!(
            new,
            format!("# Speed\n\nintro\n\n{BEGIN}\nnew table\n{END}\n\nafter\n")
        );
        assert_eq!(replace_section(&new, "new table").unwrap(), new);
        assert!(
            replace_section("# Speed\n", "x")
                .unwrap_err()
                .contains("no line")
        );
        let reversed = format!("{END}\n{BEGIN}\n");
        assert!(replace_section(&reversed, "x").is_err());
    }

    #[test]
    fn a_ratio_is_the_peer_over_pipeline() {
        assert_eq!(ratio(Some((4.0, 2.0)), Some((2.0, 4.0))), "2.00 (CPU 0.50)");
        assert_eq!(ratio(None, Some((2.0, 4.0))), "–");
        assert_eq!(range(&[3.0, 1.0, 2.0]), "2.0 (1.0–3.0)");
    }
}
