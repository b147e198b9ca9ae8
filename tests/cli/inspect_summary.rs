//! `pipeline inspect` of a run archive (issue 28.17): by default one line per stage (kind,
//! what happened, how long it took, outputs' count and size), `--full` for the listing of
//! every artifact, input file and metric, `--json` the whole report, its shape only grown;
//! and a fully cached run's archive says how long each stage took when it was computed
//! (the run cache keeps the durations), where it used to say 0 ms.

use crate::common::{basic, workspace};
use serde_json::Value;

/// The summary's line of stage `stage` (its first column is the stage's name).
fn stage_line<'a>(text: &'a str, stage: &str) -> &'a str {
    let lines: Vec<&str> = text
        .lines()
        .filter(|l| l.trim_start().split("  ").next() == Some(stage))
        .collect();
    assert_eq!(lines.len(), 1, "one line for `{stage}` in:\n{text}");
    lines[0]
}

#[test]
fn inspect_gives_one_line_per_stage_and_full_lists_everything() {
    let ws = basic();
    ws.ok(&["run", "-q", "-j", "2"]);
    ws.ok(&["archive", "-q", "-o", "run.mcap"]);
    let summary = ws.ok(&["inspect", "run.mcap"]).stdout;
    let full = ws.ok(&["inspect", "--full", "run.mcap"]).stdout;
    let sweep = stage_line(&summary, "sweep ×8");
    for needle in ["random_vector", "8 finished in", "16 outputs, "] {
        assert!(sweep.contains(needle), "{needle:?} not in {sweep:?}");
    }
    for stage in ["base", "total", "count", "report"] {
        let line = stage_line(&summary, stage);
        assert!(
            line.contains("finished in ") && line.contains("2 outputs"),
            "{line}"
        );
    }
    assert!(
        stage_line(&summary, "total").contains("combine"),
        "{summary}"
    );
    assert!(
        summary.contains("all attachments match their recorded hashes"),
        "{summary}"
    );
    // The full listing names every artifact with its hash; the summary names none.
    let v = ws.ok(&["--json", "inspect", "run.mcap"]).json();
    let artifacts = v["artifacts"].as_array().unwrap();
    assert_eq!(artifacts.len(), 24);
    for a in artifacts {
        let blake3 = a["blake3"].as_str().unwrap();
        assert!(
            full.contains(blake3) && !summary.contains(blake3),
            "{blake3}"
        );
    }
    assert!(
        summary.lines().count() * 2 < full.lines().count(),
        "{summary}"
    );
    // The JSON report keeps its fields and gains the outputs and computed durations.
    let s = &v["stages"][1];
    assert_eq!(s["stage"], "sweep");
    assert_eq!(
        (s["instances"].as_u64(), s["finished"].as_u64()),
        (Some(8), Some(8))
    );
    assert_eq!(s["outputs"], 16);
    let bytes: u64 = artifacts
        .iter()
        .filter(|a| a["stage"] == "sweep")
        .map(|a| a["size"].as_u64().unwrap())
        .sum();
    assert_eq!(s["output_bytes"].as_u64(), Some(bytes));
    assert_eq!(s["computed_ms"], 0);
}

/// A stage that takes 300 ms.
const NAP: &str = "version: 1\nseed: 1\nstages:\n  nap:\n    uses: sleep\n    params: {ms: 300}\n";

#[test]
fn a_fully_cached_runs_archive_says_how_long_computing_each_stage_took() {
    let ws = workspace(NAP);
    ws.ok(&["run", "-q"]);
    let r = ws.ok(&["--json", "run", "-q"]).json();
    assert_eq!(
        (r["executed"].as_u64(), r["cached"].as_u64()),
        (Some(0), Some(1))
    );
    ws.ok(&["archive", "-q", "-o", "cached.mcap"]);
    let v = ws.ok(&["--json", "inspect", "cached.mcap"]).json();
    let nap: &Value = &v["stages"][0];
    assert_eq!(
        (nap["stage"].as_str(), nap["cached"].as_u64()),
        (Some("nap"), Some(1))
    );
    assert_eq!(
        nap["total_duration_ms"], 0,
        "nothing ran in the archived run"
    );
    let computed = nap["computed_ms"].as_u64().unwrap();
    assert!(
        (300..60_000).contains(&computed),
        "computed in {computed} ms"
    );
    let line = stage_line(&ws.ok(&["inspect", "cached.mcap"]).stdout, "nap").to_string();
    assert!(
        line.contains(&format!("cached, computed in {computed} ms")),
        "{line}"
    );
}
