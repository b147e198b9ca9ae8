//! The affordance stages on the real Baltazar trials (GPL, read from the directory that
//! `BALTAZAR_DATA` names and never copied): import, the published log marginal likelihoods of S1
//! and S2 through `learn_affordances` (docs/modelling.md §1), constrained MCMC leaving Color
//! isolated, and own-view leave-one-out recognition. Each test is `#[ignore]`d (the data is
//! not in the repository): `BALTAZAR_DATA=DIR cargo test --release -p stages --test stages
//! affordance_baltazar:: -- --ignored` runs them; without it they fail under `CI=true`,
//! saying what is missing, and are reported and skipped elsewhere.

use crate::affordance_common::{errors, out, run};
use serde_json::json;
use stages::affordance::{import, learn, recognition};
use testsupport::prerequisite::baltazar_dir;

/// The real trials through `import_trials`, or `None` when `BALTAZAR_DATA` is missing.
fn imported() -> Option<Vec<u8>> {
    let raw = std::fs::read(baltazar_dir()?.join("affdata.tsv")).unwrap();
    Some(out(
        &run(&import::ImportTrials, 0, json!({}), &[("trials", raw)]),
        "trials",
    ))
}

#[test]
#[ignore = "needs the Baltazar trials: BALTAZAR_DATA=DIR holding affdata.tsv; run with --ignored"]
fn import_reads_the_254_real_trials() {
    let Some(dir) = baltazar_dir() else {
        return;
    };
    let raw = std::fs::read(dir.join("affdata.tsv")).unwrap();
    let o = run(&import::ImportTrials, 0, json!({}), &[("trials", raw)]);
    assert_eq!(o.metrics["trials"], 254.0);
    let summary = String::from_utf8(out(&o, "summary")).unwrap();
    // Counts of docs/modelling.md §1.
    for line in [
        "| Action | grasp | 105 |",
        "| Action | tap | 107 |",
        "| Action | touch | 42 |",
        "| Shape | circle | 153 |",
        "| Size | big | 34 |",
        "| Color | blue | 25 |",
    ] {
        assert!(summary.contains(line), "missing {line} in\n{summary}");
    }
    // The output is the discrete-trials form discretize writes: it re-imports unchanged.
    let t = out(&o, "trials");
    let again = run(
        &import::ImportTrials,
        0,
        json!({}),
        &[("trials", t.clone())],
    );
    assert_eq!(out(&again, "trials"), t);
}

#[test]
#[ignore = "needs the Baltazar trials: BALTAZAR_DATA=DIR holding affdata.tsv; run with --ignored"]
fn s1_and_s2_log_marginal_likelihoods_through_the_stage() {
    let Some(trials) = imported() else {
        return;
    };
    for (structure, expected) in [("S1", -1322.1), ("S2", -1356.5)] {
        let o = run(
            &learn::LearnAffordances,
            0,
            json!({"structure": structure}),
            &[("trials", trials.clone())],
        );
        let l = o.metrics["log_marginal_likelihood"];
        println!("ln p(D | {structure}) = {l:.3} (expected {expected})");
        assert!((l - expected).abs() < 0.05, "{structure}: {l}");
        assert_eq!(o.metrics["color_isolated"], 1.0);
    }
}

#[test]
#[ignore = "needs the Baltazar trials: BALTAZAR_DATA=DIR holding affdata.tsv; run with --ignored"]
fn constrained_mcmc_on_real_data_leaves_color_isolated() {
    let Some(trials) = imported() else {
        return;
    };
    let o = run(
        &learn::LearnAffordances,
        2007,
        json!({}),
        &[("trials", trials)],
    );
    let summary = String::from_utf8(out(&o, "summary")).unwrap();
    println!("{summary}");
    assert_eq!(o.metrics["color_isolated"], 1.0);
    // An independent numpy implementation's most frequent constrained sample reached
    // -1313.3; S1 has -1322.1.
    assert!(o.metrics["log_marginal_likelihood"] > -1322.1);
}

#[test]
#[ignore = "needs the Baltazar trials: BALTAZAR_DATA=DIR holding affdata.tsv; run with --ignored"]
fn own_view_recognition_on_real_data() {
    let Some(trials) = imported() else {
        return;
    };
    let s1 = run(
        &learn::LearnAffordances,
        0,
        json!({"structure": "S1"}),
        &[("trials", trials.clone())],
    );
    let o = run(
        &recognition::Recognition,
        0,
        json!({}),
        &[("network", out(&s1, "network")), ("trials", trials)],
    );
    for (cond, ev, action, e) in errors(&o) {
        assert_eq!(cond, "own_view_loo");
        println!(
            "S1, leave-one-out, {ev}, {action}: error {:.1} %",
            100.0 * e
        );
        if ev == "effects" {
            // docs/modelling.md §1: leave-one-out recognition from effects under S1 is 254/254.
            assert_eq!(e, 0.0, "{action}");
        } else {
            assert!(e <= 0.05, "{action}: {e}");
        }
    }
}
