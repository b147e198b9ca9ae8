//! `report` through the stage API: with every input connected it has every section, the
//! paper's numbers, the BLAKE3 of every input and the figures embedded in the HTML; with
//! some inputs missing it says which.

mod task_common;

use engine::testing::run_kind;
use serde_json::json;
use stages::task::extract::ExtractTransitions;
use stages::task::fig9::{Fig9, Fig9Trial};
use stages::task::imitate::Imitate;
use stages::task::report::{Report, demote_headings};
use stages::task::table1::Table1;
use task_common::*;

const SVG: &str =
    "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"10\" height=\"10\"><text>net</text></svg>\n";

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
    let t1 = run_kind(
        &Table1,
        2,
        &json!({"steps": 300, "seeds": 1}),
        &learning_inputs(&tensor),
    )
    .unwrap()
    .outputs;
    let trials: Vec<Vec<u8>> = [0.0, 0.1]
        .iter()
        .map(|&r| {
            run_kind(
                &Fig9Trial,
                3,
                &json!({"error_rate": r, "trial": 0, "steps": 300}),
                &learning_inputs(&tensor),
            )
            .unwrap()
            .outputs["result"]
                .clone()
        })
        .collect();
    let f9 = run_kind(
        &Fig9,
        4,
        &json!({}),
        &[
            ("trials", trials),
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
    ]
}

const SECTIONS: [&str; 8] = [
    "## Summary: the paper beside this run",
    "## 1. Affordance network",
    "## 2. Action recognition",
    "## 3. World model: extracted transitions",
    "## 4. Table I",
    "## 5. Fig. 9: sensitivity to recognition errors",
    "## 6. End to end: imitation from recognised demonstrations",
    "## Artifacts shown",
];

#[test]
fn the_full_report_has_every_section_paper_number_and_hash() {
    let inputs = all_inputs();
    let out = run_kind(&Report, 1, &json!({}), &inputs).unwrap().outputs;
    let md = std::str::from_utf8(&out["markdown"]).unwrap();
    let html = std::str::from_utf8(&out["html"]).unwrap();
    for s in SECTIONS {
        assert!(md.contains(&format!("\n{s}\n")), "missing section {s}");
    }
    assert!(!md.contains("not connected"), "every input is connected");
    for (name, items) in &inputs {
        let hash = blake3::hash(&items[0]).to_hex().to_string();
        assert!(md.contains(&hash), "markdown lacks the hash of `{name}`");
        assert!(html.contains(&hash), "html lacks the hash of `{name}`");
    }
    // The paper's figures beside ours.
    for needle in [
        "10–15 % for every action",
        "≈ 1 %",
        "15/15 states",
        "only 1%",
    ] {
        assert!(md.contains(needle), "missing `{needle}`");
    }
    assert!(
        md.contains("grasp 12.0 %, tap 11.0 %"),
        "recognition errors from the CSV"
    );
    // Upstream headings become subsections.
    assert!(md.contains("\n### Affordance network\n") && md.contains("\n### Table I"));
    // Figures: referenced beside the Markdown, embedded in the HTML.
    for f in ["network.svg", "recognition.svg", "fig6.svg", "fig9.svg"] {
        assert!(md.contains(&format!("]({f})")), "{f} not shown");
    }
    assert_eq!(html.matches("src=\"data:image/svg+xml;base64,").count(), 4);
    assert!(!html.contains("missing-asset\""), "every image resolved");
    assert_eq!(out["network_svg"], SVG.as_bytes());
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
