//! `report` through the stage API: with every input connected it has every section, the
//! paper's numbers, the BLAKE3 of every input and the figures embedded in the HTML; with
//! some inputs missing it says which.

use crate::task_common::*;
use engine::kind::testing::run_kind;
use serde_json::json;
use stages::affordance::recognition_sweep::{
    EvidenceErrors, RecognitionPoint, RecognitionSensitivity,
};
use stages::robustness::Robustness;
use stages::task::experimentation::{Experimentation, ExperimentationRun};
use stages::task::extract::ExtractTransitions;
use stages::task::fig7::Fig7;
use stages::task::fig9::{Fig9, Fig9Trial};
use stages::task::fig9_models::Fig9Models;
use stages::task::held_out::HeldOut;
use stages::task::imitate::Imitate;
use stages::task::report::{Report, demote_headings};
use stages::task::table1::Table1;
use stages::task::undemonstrated::Undemonstrated;

const SVG: &str =
    "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"10\" height=\"10\"><text>net</text></svg>\n";

/// The outputs of a learning stage `kind` (seed, params) on the model `tensor` and Demo1.
fn learned(
    kind: &dyn engine::StageKind,
    seed: u64,
    params: &serde_json::Value,
    tensor: &[u8],
) -> std::collections::BTreeMap<String, Vec<u8>> {
    run_kind(kind, seed, params, &learning_inputs(tensor))
        .unwrap()
        .outputs
}

/// Every input the report takes, produced by the task stages on the S1 model (short
/// chains) and, for the affordance half, small stand-ins.
fn all_inputs() -> Vec<(&'static str, Vec<Vec<u8>>)> {
    let ex = run_kind(
        &ExtractTransitions,
        1,
        &json!({}),
        &[
            ("network", vec![s1_network_json()]),
            ("task", vec![TASK_YAML.as_bytes().to_vec()]),
            ("paper", vec![PAPER_YAML.as_bytes().to_vec()]),
        ],
    )
    .unwrap()
    .outputs;
    let tensor = ex["tensor"].clone();
    let t1 = learned(&Table1, 2, &json!({"steps": 300, "seeds": 1}), &tensor);
    let trials: Vec<Vec<u8>> = [0.0, 0.1]
        .iter()
        .map(|&r| {
            learned(
                &Fig9Trial,
                3,
                &json!({"error_rate": r, "trial": 0, "steps": 300}),
                &tensor,
            )["result"]
                .clone()
        })
        .collect();
    let f9 = run_kind(
        &Fig9,
        4,
        &json!({}),
        &[
            ("trials", trials.clone()),
            ("paper", vec![PAPER_YAML.as_bytes().to_vec()]),
        ],
    )
    .unwrap()
    .outputs;
    let demos = demos();
    let task = task();
    let pairs = json!({"task": "recycling", "pairs": demos.pairs("Demo1").unwrap().iter()
        .map(|&(x, a)| json!({"state": task.state_name(x), "action": task.actions()[a].name}))
        .collect::<Vec<_>>()});
    let mut im_inputs = learning_inputs(&tensor);
    im_inputs.push(("pairs", vec![serde_json::to_vec(&pairs).unwrap()]));
    let im = run_kind(&Imitate, 5, &json!({"steps": 300, "seeds": 1}), &im_inputs)
        .unwrap()
        .outputs;
    let confusion: Vec<Vec<u8>> = trials
        .iter()
        .map(|t| {
            let mut v: serde_json::Value = serde_json::from_slice(t).unwrap();
            v["error_model"] = json!("confusion");
            serde_json::to_vec(&v).unwrap()
        })
        .collect();
    let f9m = run_kind(
        &Fig9Models,
        4,
        &json!({}),
        &[
            ("uniform", trials.clone()),
            ("confusion", confusion),
            ("paper", vec![PAPER_YAML.as_bytes().to_vec()]),
        ],
    )
    .unwrap()
    .outputs;
    let f7 = run_kind(
        &Fig7,
        6,
        &json!({"rollouts": 50, "rollouts_per_state": 5}),
        &[
            ("tensor", vec![tensor.clone()]),
            ("task", vec![TASK_YAML.as_bytes().to_vec()]),
            ("table1", vec![t1["summary"].clone()]),
        ],
    )
    .unwrap()
    .outputs;
    let un = learned(
        &Undemonstrated,
        7,
        &json!({"steps": 300, "seeds": 1}),
        &tensor,
    );
    let runs: Vec<Vec<u8>> = [0.0, 1.0]
        .iter()
        .map(|&level| {
            learned(
                &ExperimentationRun,
                8,
                &json!({"level": level, "repetition": 0, "episodes": 3, "steps": 300}),
                &tensor,
            )["result"]
                .clone()
        })
        .collect();
    let ex8 = run_kind(&Experimentation, 9, &json!({}), &[("runs", runs)])
        .unwrap()
        .outputs;
    let held = learned(
        &HeldOut,
        11,
        &json!({"steps": 300, "sizes": [1], "subsets": 2, "seeds": 1}),
        &tensor,
    );
    let robots = run_kind(
        &Robustness,
        12,
        &json!({"sweep": "robots", "points": [{"seed": 1}, {"seed": 2}], "key": "seed",
                "criteria": [{"label": "Fig. 9 target", "metrics": ["w"], "at_most": 2}]}),
        &[(
            "metrics",
            vec![br#"{"w": 1.5}"#.to_vec(), br#"{"w": 2.5}"#.to_vec()],
        )],
    )
    .unwrap()
    .outputs;
    let point = |noise: f64, speed: f64, e: f64| {
        serde_json::to_vec(&RecognitionPoint {
            noise_scale: noise,
            speed_scale: speed,
            demonstrations_per_action: 10,
            by_evidence: vec![EvidenceErrors {
                evidence: "effects_and_object".into(),
                actions: vec!["grasp".into(), "tap".into()],
                errors: vec![e, e / 2.0],
                n: vec![10, 10],
                confusion: vec![vec![9, 1], vec![0, 10]],
            }],
        })
        .unwrap()
    };
    let sens = run_kind(
        &RecognitionSensitivity,
        10,
        &json!({}),
        &[
            (
                "noise",
                vec![
                    point(0.75, 1.0, 0.07),
                    point(1.0, 1.0, 0.12),
                    point(1.25, 1.0, 0.2),
                ],
            ),
            (
                "speed",
                vec![
                    point(1.0, 0.75, 0.5),
                    point(1.0, 1.0, 0.12),
                    point(1.0, 1.25, 0.03),
                ],
            ),
        ],
    )
    .unwrap()
    .outputs;
    let errors_csv = "condition,evidence,action,n,errors,error,in_band\n\
        external_view,effects,grasp,100,12,0.12,1\nexternal_view,effects,tap,100,11,0.11,1\n\
        external_view,effects_and_object,grasp,100,13,0.13,1\n";
    let b = |s: &str| vec![s.as_bytes().to_vec()];
    vec![
        ("paper", b(PAPER_YAML)),
        (
            "network_summary",
            b("# Affordance network\n\nColor isolated: yes\n"),
        ),
        (
            "network_edges",
            b(
                "from,to,posterior,in_network\nAction,Contact,1,1\nColor,Contact,0.02,0\nShape,Contact,0.7,1\n",
            ),
        ),
        ("network_svg", b(SVG)),
        (
            "recognition",
            b("# Action recognition\n\nexternal view 12 %\n"),
        ),
        ("recognition_errors", b(errors_csv)),
        ("recognition_svg", b(&SVG.replace("net", "recognition"))),
        ("outcomes", vec![ex["table_md"].clone()]),
        ("outcomes_csv", vec![ex["table_csv"].clone()]),
        ("projection", vec![ex["projection"].clone()]),
        ("fig6_svg", vec![ex["svg"].clone()]),
        ("table1", vec![t1["markdown"].clone()]),
        ("table1_summary", vec![t1["summary"].clone()]),
        ("fig9", vec![f9["markdown"].clone()]),
        ("fig9_summary", vec![f9["summary"].clone()]),
        ("fig9_svg", vec![f9["svg"].clone()]),
        (
            "demonstrations",
            b("# Recorded demonstrations\n\n21 steps\n"),
        ),
        ("imitate", vec![im["markdown"].clone()]),
        ("imitate_summary", vec![im["summary"].clone()]),
        ("recognition_sensitivity", vec![sens["markdown"].clone()]),
        (
            "recognition_sensitivity_summary",
            vec![sens["summary"].clone()],
        ),
        ("recognition_noise_svg", vec![sens["noise_svg"].clone()]),
        ("recognition_speed_svg", vec![sens["speed_svg"].clone()]),
        (
            "table1_sweep",
            b("# Table I sweep\n\nExp. 2 passes at eta 3 with refine_map.\n"),
        ),
        ("table1_sweep_svg", b(&SVG.replace("net", "sweep"))),
        (
            "mapping_table1",
            b("# Table I per mapping\n\nExp. 2 passes under every mapping.\n"),
        ),
        (
            "mapping_fig7",
            b("# Fig. 7 per mapping\n\nThe goal in 0.455 of the rollouts.\n"),
        ),
        (
            "birl_table1",
            b("# Table I per BIRL setting\n\nExp. 2 fails at gamma 0.5.\n"),
        ),
        (
            "birl_fig7",
            b("# Fig. 7 per BIRL setting\n\nThe goal in 0.455 at gamma 0.9.\n"),
        ),
        (
            "mapping_fig9",
            b("# Fig. 9 per mapping\n\nWorst mean 1.2 %.\n"),
        ),
        (
            "birl_fig9",
            b("# Fig. 9 per BIRL setting\n\nWorst mean 1.4 %.\n"),
        ),
        ("robots", vec![robots["markdown"].clone()]),
        ("robots_summary", vec![robots["summary"].clone()]),
        ("held_out", vec![held["markdown"].clone()]),
        // Stand-ins for the three-slot task's Table I and Fig. 9: the same kinds' outputs.
        ("three_slots_table1", vec![t1["markdown"].clone()]),
        ("three_slots_table1_summary", vec![t1["summary"].clone()]),
        ("three_slots_fig9", vec![f9["markdown"].clone()]),
        ("three_slots_fig9_summary", vec![f9["summary"].clone()]),
        ("undemonstrated", vec![un["markdown"].clone()]),
        ("undemonstrated_summary", vec![un["summary"].clone()]),
        ("fig7", vec![f7["markdown"].clone()]),
        ("fig7_summary", vec![f7["summary"].clone()]),
        ("fig7_svg", vec![f7["svg"].clone()]),
        ("fig9_models", vec![f9m["markdown"].clone()]),
        ("fig9_models_summary", vec![f9m["summary"].clone()]),
        ("fig9_models_svg", vec![f9m["svg"].clone()]),
        ("experimentation", vec![ex8["markdown"].clone()]),
        ("experimentation_summary", vec![ex8["summary"].clone()]),
        (
            "experimentation_correct_svg",
            vec![ex8["correct_svg"].clone()],
        ),
        ("experimentation_loss_svg", vec![ex8["loss_svg"].clone()]),
        (
            "experimentation_compare",
            b("# Through the network\n\nActing lowered the value loss at level 1.\n"),
        ),
        (
            "experimentation_compare_loss_svg",
            b(&SVG.replace("net", "compare loss")),
        ),
        (
            "experimentation_compare_correct_svg",
            b(&SVG.replace("net", "compare correct")),
        ),
        (
            "experimentation_sweep",
            b("# Experimentation sweep\n\nAt epsilon 0.3 acting helps most.\n"),
        ),
    ]
}

const SECTIONS: [&str; 22] = [
    "## Summary: the paper beside this run",
    "## 1. Affordance network",
    "## 2. Action recognition",
    "### 2.1 Sensitivity to the calibrated viewpoint",
    "## 3. World model: extracted transitions",
    "## 4. Table I",
    "### 4.2 Table I over η, refine_map and pipeline seed",
    "### 4.3 Undemonstrated states",
    "### 4.4 Table I and Fig. 7 under other readings of the mapping",
    "### 4.5 Table I and Fig. 7 against γ, δ and the chain length",
    "## 5. Fig. 7: the learned policy executed",
    "## 6. Fig. 9: sensitivity to recognition errors",
    "### 6.1 Fig. 9 under both error models",
    "## 7. End to end: imitation from recognised demonstrations",
    "## 8. Experimentation: improving a policy by acting (beyond the paper)",
    "### 8.1 Through the affordance network",
    "### 8.2 The count model against ε, prior strength and episode length",
    "## 9. Robustness over robots: other pipeline seeds (beyond the paper)",
    "## 10. Limits",
    "### 10.1 A three-slot task",
    "### 10.2 Several states left out, and the affordances ablated",
    "## Artifacts shown",
];

#[test]
fn the_full_report_has_every_section_paper_number_and_hash() {
    let inputs = all_inputs();
    let out = run_kind(&Report, 1, &json!({}), &inputs).unwrap().outputs;
    let md = std::str::from_utf8(&out["markdown"]).unwrap();
    let html = std::str::from_utf8(&out["html"]).unwrap();
    for s in SECTIONS {
        assert!(md.contains(&format!("\n{s}")), "missing section {s}");
    }
    assert!(!md.contains("not connected"), "every input is connected");
    for (name, items) in &inputs {
        let hash = testsupport::blake3_hex(&items[0]);
        assert!(md.contains(&hash), "markdown lacks the hash of `{name}`");
        assert!(html.contains(&hash), "html lacks the hash of `{name}`");
    }
    // The paper's figures beside ours.
    for needle in [
        "Acting lowered the value loss at level 1.",
        "At epsilon 0.3 acting helps most.",
        "10–15 % for every action",
        "≈ 1 %",
        "15/15 states",
        "only 1%",
    ] {
        assert!(md.contains(needle), "missing `{needle}`");
    }
    assert!(
        // 12 of 100 with its Wilson interval: 0.0700–0.1981 (computed by hand).
        md.contains("grasp 12.0 % [7.0, 19.8], tap 11.0 %"),
        "recognition errors from the CSV"
    );
    // The upstream titles are dropped under the report's own section headings (no
    // "## 1. Affordance network" followed by "### Affordance network").
    assert!(
        !md.contains("\n### Affordance network\n"),
        "doubled heading"
    );
    assert!(!md.contains("\n### Table I: learning"), "doubled heading");
    assert!(
        !md.contains("\n#### Undemonstrated states\n"),
        "doubled heading"
    );
    assert_no_doubled_headings(md);
    // A second document in a section keeps its title.
    assert!(md.contains("\n### Recorded demonstrations\n"));
    // A table of contents linking to every numbered section by the HTML's ids.
    let toc_at = md.find("\n## Contents\n").expect("a table of contents");
    assert!(toc_at < md.find("\n## Summary").unwrap());
    for (link, id) in [
        (
            "[1. Affordance network](#1-affordance-network)",
            "1-affordance-network",
        ),
        (
            "[6.1 Fig. 9 under both error models](#6-1-fig-9-under-both-error-models)",
            "6-1-fig-9-under-both-error-models",
        ),
        ("[Artifacts shown](#artifacts-shown)", "artifacts-shown"),
    ] {
        assert!(md.contains(link), "toc lacks {link}");
        assert!(
            html.contains(&format!(" id=\"{id}\"")),
            "html has no id {id}"
        );
    }
    // The projection report is a table, not a line of JSON.
    assert!(!md.contains("```json"), "raw JSON in the report");
    assert!(md.contains("| `report.frobenius`"), "projection table");
    // Fig. 4 in the summary, judged against its target.
    assert!(md.contains("Fig. 4: affordance network"), "Fig. 4 row");
    assert!(
        md.contains("largest posterior of an arc at Color 0.020"),
        "{md}"
    );
    // Every row says what kind of agreement it is.
    let header = md.lines().find(|l| l.starts_with("| result")).unwrap();
    let cells: Vec<&str> = header.split('|').map(str::trim).collect();
    assert_eq!(
        cells,
        ["", "result", "paper", "this run", "target", "status", ""],
        "{header}"
    );
    for needle in [
        "**calibrated**: the viewpoint's noise terms",
        "with the noise ×0.75 the errors are 3.5–7.0 %, ×1.25 10.0–20.0 %",
        "**calibrated**: η (the paper gives none), set by looking at Exp. 2; refine_map",
        "this run uses η = 5",
        "uniform errors: mean ",
        "beyond the paper (section 8)",
        "(E, Ball) left out",
        // Robustness over robots in the headline: 1 of 2 members meets the target.
        "Robustness over robots: recognition and Fig. 9 at 2 pipeline seeds",
        "Fig. 9 target: 1/2 (95 % CI 9–91 %) seeds (missed at seed 2)",
        // The limits: the three-slot summary sentences and the ablation's table.
        "Table I on three slots: Exp. 1",
        "no affordances (uniform)",
    ] {
        assert!(md.contains(needle), "missing `{needle}`");
    }
    // Figures: referenced beside the Markdown, embedded in the HTML.
    let figures = [
        "network.svg",
        "recognition.svg",
        "recognition_noise.svg",
        "recognition_speed.svg",
        "fig6.svg",
        "table1_sweep.svg",
        "fig7.svg",
        "fig9.svg",
        "fig9_models.svg",
        "experimentation_correct.svg",
        "experimentation_loss.svg",
        "experimentation_compare_loss.svg",
        "experimentation_compare_correct.svg",
    ];
    for f in figures {
        assert!(md.contains(&format!("]({f})")), "{f} not shown");
    }
    assert_eq!(
        html.matches("src=\"data:image/svg+xml;base64,").count(),
        figures.len()
    );
    assert!(!html.contains("missing-asset\""), "every image resolved");
    assert_eq!(out["network_svg"], SVG.as_bytes());
}

/// No heading is followed (after blank lines) by a deeper heading with the same words.
fn assert_no_doubled_headings(md: &str) {
    let headings: Vec<(usize, &str)> = md
        .lines()
        .enumerate()
        .filter(|(_, l)| l.starts_with('#'))
        .collect();
    let words = |l: &str| -> String {
        l.trim_start_matches('#')
            .trim()
            .trim_start_matches(|c: char| c.is_ascii_digit() || c == '.')
            .trim()
            .to_lowercase()
    };
    for w in headings.windows(2) {
        let between = md.lines().skip(w[0].0 + 1).take(w[1].0 - w[0].0 - 1);
        let only_blank_or_figures = between
            .clone()
            .all(|l| l.trim().is_empty() || l.starts_with("!["));
        if only_blank_or_figures {
            let (a, b) = (words(w[0].1), words(w[1].1));
            assert!(
                !(b.starts_with(&a) || a.starts_with(&b)),
                "doubled heading: `{}` then `{}`",
                w[0].1,
                w[1].1
            );
        }
    }
}

/// Replaces the JSON input `name` with `edit` applied to it.
fn edited(
    mut inputs: Vec<(&'static str, Vec<Vec<u8>>)>,
    name: &str,
    edit: impl Fn(&mut serde_json::Value),
) -> Vec<(&'static str, Vec<Vec<u8>>)> {
    let item = &mut inputs.iter_mut().find(|(n, _)| *n == name).unwrap().1[0];
    let mut v: serde_json::Value = serde_json::from_slice(item).unwrap();
    edit(&mut v);
    *item = serde_json::to_vec(&v).unwrap();
    inputs
}

fn summary_row<'a>(md: &'a str, starts: &str) -> &'a str {
    md.lines()
        .find(|l| l.starts_with(&format!("| {starts}")))
        .unwrap_or_else(|| panic!("no summary row `{starts}`"))
}

/// The report on `inputs`, and its summary row starting with `starts`.
fn report_row(inputs: &[(&'static str, Vec<Vec<u8>>)], starts: &str) -> String {
    let out = run_kind(&Report, 1, &json!({}), inputs).unwrap().outputs;
    let md = String::from_utf8(out["markdown"].clone()).unwrap();
    summary_row(&md, starts).to_string()
}

#[test]
fn a_summary_row_flags_a_missed_target() {
    let base = all_inputs();
    // Exp. 1 holds in every state at every derived seed: met.
    let inputs = edited(base.clone(), "table1_summary", |v| {
        v["exp1"]["seeds_passing"] = v["exp1"]["seeds"].clone();
        v["exp1"]["own"]["matching"] = v["exp1"]["own"]["scored"].clone();
    });
    let out = run_kind(&Report, 1, &json!({}), &inputs).unwrap().outputs;
    let md = String::from_utf8(out["markdown"].clone()).unwrap();
    let row = summary_row(&md, "Table I, Exp. 1");
    assert!(
        row.contains("✓ met") && !row.contains("not reproduced"),
        "{row}"
    );

    // Exp. 1 fails at every derived seed: the row must say so.
    let inputs = edited(base.clone(), "table1_summary", |v| {
        v["exp1"]["seeds_passing"] = json!(0);
        v["exp2"]["seeds_passing"] = v["exp2"]["seeds"].clone();
        v["exp2"]["own"]["matching"] = v["exp2"]["own"]["scored"].clone();
    });
    let out = run_kind(&Report, 1, &json!({}), &inputs).unwrap().outputs;
    let md = String::from_utf8(out["markdown"].clone()).unwrap();
    let row = summary_row(&md, "Table I, Exp. 1");
    assert!(row.contains("✗ **missed**"), "{row}");
    assert!(row.contains("**not reproduced**"), "{row}");
    let other = summary_row(&md, "Table I, Exp. 2");
    assert!(other.contains("✓ met"), "{other}");

    // Fig. 9 above its target at a rate within the paper's range.
    let inputs = edited(base.clone(), "fig9_summary", |v| {
        v["target_met"] = json!(false);
        v["worst_mean_within"] = json!(7.5);
    });
    let out = run_kind(&Report, 1, &json!({}), &inputs).unwrap().outputs;
    let md = String::from_utf8(out["markdown"].clone()).unwrap();
    let row = summary_row(&md, "Fig. 9");
    assert!(
        row.contains("✗ **missed**") && row.contains("**not reproduced**"),
        "{row}"
    );

    // Fig. 9 meets its target under uniform errors: reproduced only while the confusion
    // model meets it too, else the error model is a chosen value.
    let fig9_met = |worst_confusion: f64| {
        let inputs = edited(base.clone(), "fig9_summary", |v| {
            v["target_met"] = json!(true);
            v["worst_mean_within"] = json!(0.5);
        });
        let inputs = edited(inputs, "fig9_models_summary", |v| {
            for m in v["models"].as_array_mut().unwrap() {
                if m["error_model"] == json!("confusion") {
                    m["worst_mean_within"] = json!(worst_confusion);
                }
            }
        });
        report_row(&inputs, "Fig. 9")
    };
    let both = fig9_met(1.0);
    assert!(both.contains("| **reproduced**"), "{both}");
    assert!(both.contains("confusion errors: met"), "{both}");
    let one = fig9_met(2.5);
    assert!(
        one.contains("| **chosen**: the error model") && one.contains("reach 2.50 %"),
        "{one}"
    );
    assert!(
        one.contains("✓ met") && !one.contains("not reproduced"),
        "{one}"
    );

    // Fig. 7 is judged against the best rate any policy reaches: a ceiling outside the
    // rollouts' interval misses it.
    let fig7_with_best = |best: f64| {
        let inputs = edited(base.clone(), "fig7_summary", |v| {
            v["from_start"]["rollouts"] = json!(1000);
            v["from_start"]["successes"] = json!(456);
            v["from_start"]["best_success"] = json!(best);
        });
        report_row(&inputs, "Fig. 7")
    };
    let row = fig7_with_best(0.6);
    assert!(row.contains("✗ **missed**"), "{row}");
    assert!(row.contains("456/1000 (95 % CI 43–49 %)"), "{row}");
    assert!(fig7_with_best(0.47).contains("✓ met"));

    // An arc at Color misses Fig. 4's target.
    let mut inputs = base;
    inputs
        .iter_mut()
        .find(|(n, _)| *n == "network_edges")
        .unwrap()
        .1[0] = b"from,to,posterior,in_network\nColor,Contact,0.9,1\n".to_vec();
    let out = run_kind(&Report, 1, &json!({}), &inputs).unwrap().outputs;
    let md = String::from_utf8(out["markdown"].clone()).unwrap();
    let row = summary_row(&md, "Fig. 4");
    assert!(row.contains("✗ **missed**"), "{row}");
}

#[test]
fn a_partial_report_names_what_is_not_connected() {
    let inputs: Vec<_> = all_inputs()
        .into_iter()
        .filter(|(n, _)| ["paper", "table1", "table1_summary"].contains(n))
        .collect();
    let out = run_kind(&Report, 1, &json!({}), &inputs).unwrap().outputs;
    let md = std::str::from_utf8(&out["markdown"]).unwrap();
    for s in SECTIONS {
        assert!(md.contains(s), "missing section {s}");
    }
    assert!(md.contains("input `network_summary` not connected"), "{md}");
    assert!(md.contains("input `fig9_svg` not connected"), "{md}");
    let svg = std::str::from_utf8(&out["fig9_svg"]).unwrap();
    assert!(svg.contains("is not connected"), "a placeholder figure");
}

#[test]
fn headings_are_demoted_outside_code_only() {
    let md = "# A\n\n```\n# not a heading\n```\n###### deep\n#hashtag\n";
    assert_eq!(
        demote_headings(md, 2),
        "### A\n\n```\n# not a heading\n```\n###### deep\n#hashtag\n"
    );
}
