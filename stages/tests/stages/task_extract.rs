//! `extract_transitions` through the stage API: rows sum to 1, docs/modelling.md §4's table is
//! reproduced from the S1 network, the QP projection equals the exact simplex projection
//! where no equality touches a row, and bad declarations are reported.

#![allow(clippy::needless_range_loop)] // tensors are indexed [action][state][next]

use crate::task_common::*;
use engine::kind::testing::run_kind;
use serde_json::json;
use stages::task::extract::{ExtractTransitions, ProjectionSummary};
use taskmodel::{Task, TransitionTensor, project_simplex_exact, structural_support};

fn run(params: serde_json::Value, task_yaml: &str) -> engine::StageOutputs {
    run_kind(
        &ExtractTransitions,
        1,
        &params,
        &[
            ("network", vec![s1_network_json()]),
            ("task", vec![task_yaml.as_bytes().to_vec()]),
            ("paper", vec![PAPER_YAML.as_bytes().to_vec()]),
        ],
    )
    .unwrap()
}

fn tensor(out: &engine::StageOutputs) -> TransitionTensor {
    TransitionTensor::from_json(std::str::from_utf8(&out.outputs["tensor"]).unwrap()).unwrap()
}

#[test]
fn every_extracted_row_sums_to_one_with_either_projection() {
    for projection in ["normalize", "qp"] {
        let out = run(json!({ "projection": projection }), TASK_YAML);
        let t = tensor(&out);
        assert_eq!(t.p.len(), 6);
        for (a, m) in t.p.iter().enumerate() {
            assert_eq!(m.len(), 17);
            for (x, row) in m.iter().enumerate() {
                let s: f64 = row.iter().sum();
                assert!(
                    (s - 1.0).abs() < 1e-9,
                    "{projection}: P[{a}][{x}] sums to {s}"
                );
                assert!(row.iter().all(|&v| v >= 0.0));
            }
        }
        let summary: ProjectionSummary =
            serde_json::from_slice(&out.outputs["projection"]).unwrap();
        assert!(summary.max_row_sum_error < 1e-9);
        assert_eq!(summary.rows, 6 * 17);
    }
}

#[test]
fn the_s1_network_reproduces_the_reference_outcome_table() {
    let out = run(json!({}), TASK_YAML);
    let csv = std::str::from_utf8(&out.outputs["table_csv"]).unwrap();
    let rows = figures::parse_csv(csv).unwrap();
    let header = &rows[0];
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    assert_eq!(rows.len(), 1 + 9, "three objects x three primitives");
    for r in &rows[1..] {
        for o in ["removed", "same", "invalid"] {
            let ours: f64 = r[col(o)].parse().unwrap();
            let reference: f64 = r[col(&format!("ref_{o}"))].parse().unwrap();
            // The reference is printed with two decimals.
            assert!(
                (ours - reference).abs() <= 0.005 + 1e-9,
                "{} {} {o}: ours {ours}, reference {reference}",
                r[0],
                r[2]
            );
        }
    }
    let md = std::str::from_utf8(&out.outputs["table_md"]).unwrap();
    assert!(
        md.contains("ref. removed") && md.contains("fitted to the 254 public Baltazar trials"),
        "{md}"
    );
    assert!(md.contains("Largest difference from ours: 0.00"), "{md}");
}

/// The recycling task without its mirror equality.
fn task_without_equalities() -> String {
    let start = TASK_YAML.find("\nequalities:\n").unwrap();
    let end = TASK_YAML.find("\n# Real-world behaviour").unwrap();
    format!("{}\n{}", &TASK_YAML[..start], &TASK_YAML[end..])
}

#[test]
fn qp_projection_equals_the_exact_simplex_projection_where_no_equality_applies() {
    let plain = task_without_equalities();
    let task = Task::from_yaml(&plain, "task.yaml").unwrap();
    assert!(task.equalities().is_empty());
    // An equality given as a param ties the Box grasp's removal to the small ball tap's:
    // the QP moves those rows; all others must equal the exact projection of the raw rows.
    let params = json!({
        "projection": "qp",
        "equalities": [{"name": "grasp like tap", "entries": [
            {"action": "GrL", "from": "(Box, E)", "to": "(E, E)"},
            {"action": "TpL", "from": "(ball, E)", "to": "(E, E)"}]}]
    });
    let qp = tensor(&run(params, &plain));
    let raw = tensor(&run(json!({ "projection": "normalize" }), &plain));
    let allowed = structural_support(&task);
    let tied = [
        (
            task.action_index("GrL").unwrap(),
            task.parse_state("(Box, E)").unwrap(),
        ),
        (
            task.action_index("TpL").unwrap(),
            task.parse_state("(ball, E)").unwrap(),
        ),
    ];
    let (mut compared, mut moved) = (0, 0.0f64);
    for a in 0..6 {
        for x in 0..17 {
            let exact = project_simplex_exact(&raw.p[a][x], &allowed[a][x]).unwrap();
            let diff = qp.p[a][x]
                .iter()
                .zip(&exact)
                .map(|(u, v)| (u - v).abs())
                .fold(0.0, f64::max);
            if tied.contains(&(a, x)) {
                moved = moved.max(diff);
            } else {
                assert!(diff < 1e-7, "P[{a}][{x}]: qp differs from exact by {diff}");
                compared += 1;
            }
        }
    }
    assert_eq!(compared, 6 * 17 - 2);
    assert!(
        moved > 0.01,
        "the declared equality moves its rows ({moved})"
    );
    let (g, t) = (tied[0], tied[1]);
    let e = task.parse_state("(E, E)").unwrap();
    assert!((qp.p[g.0][g.1][e] - qp.p[t.0][t.1][e]).abs() < 1e-7);
}

/// The error of extracting S1's transitions for the recycling task with `params`.
fn extraction_error(params: &serde_json::Value) -> String {
    run_kind(
        &ExtractTransitions,
        1,
        params,
        &[
            ("network", vec![s1_network_json()]),
            ("task", vec![TASK_YAML.as_bytes().to_vec()]),
        ],
    )
    .unwrap_err()
    .to_string()
}

#[test]
fn conflicting_or_unknown_equalities_are_errors_naming_them() {
    let params = json!({"equalities": [{"name": "left-right mirror",
        "mirror": {"Left": "Right", "Right": "Left"}}]});
    let err = extraction_error(&params);
    assert!(
        err.contains("declared twice") && err.contains("param `equalities`"),
        "{err}"
    );
    let params = json!({"equalities": [
        {"name": "touch like grasp", "entries": [
            {"action": "TcL", "from": "(Ball, E)", "to": "(E, E)"},
            {"action": "GrL", "from": "(Box, E)", "to": "(E, E)"}]},
        {"name": "grasp removes as often as it fails", "entries": [
            {"action": "GrL", "from": "(Box, E)", "to": "(E, E)"},
            {"action": "GrL", "from": "(Box, E)", "to": "(Box, E)"}]}]});
    let err = extraction_error(&params);
    assert!(
        err.contains("touch like grasp") && err.contains("grasp removes as often"),
        "{err}"
    );
}

#[test]
fn diagrams_have_a_panel_per_slot_and_object() {
    let out = run(json!({}), TASK_YAML);
    let svg = std::str::from_utf8(&out.outputs["svg"]).unwrap();
    // One document (the panels are drawn on one canvas), one titled panel per slot and
    // object.
    assert_eq!(svg.matches("<svg").count(), 1, "one SVG document");
    assert_eq!(
        svg.matches("Left slot: ").count(),
        3,
        "3 objects in the left slot"
    );
    assert_eq!(
        svg.matches("Right slot: ").count(),
        3,
        "3 objects in the right slot"
    );
    assert!(svg.contains("Left slot: Box") && svg.contains("Right slot: small ball"));
    let dot = std::str::from_utf8(&out.outputs["dot"]).unwrap();
    assert_eq!(dot.matches("digraph").count(), 6);
    // Fig. 6 arcs carry the numbers of the MDP: Box grasp removes with 0.51.
    assert!(dot.contains("GrL 0.51"), "{dot}");
}
