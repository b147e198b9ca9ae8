//! The Clarabel QP projection against the exact sort-based simplex projection, and the
//! naming of declared equalities that cannot hold.

use proptest::prelude::*;
use taskmodel::*;

/// Rows of raw estimates in [-0.5, 1.5] with at least one allowed entry each.
fn matrix() -> impl Strategy<Value = (Vec<Vec<f64>>, Vec<Vec<bool>>)> {
    (1usize..6, 1usize..7).prop_flat_map(|(rows, cols)| {
        let row = (
            prop::collection::vec(-0.5f64..1.5, cols),
            prop::collection::vec(any::<bool>(), cols),
            0..cols,
        )
            .prop_map(|(values, mut allowed, forced)| {
                allowed[forced] = true;
                (values, allowed)
            });
        prop::collection::vec(row, rows).prop_map(|rows| rows.into_iter().unzip())
    })
}

fn assert_row_stochastic(p: &[Vec<f64>], allowed: &[Vec<bool>]) {
    for (row, ok) in p.iter().zip(allowed) {
        let s: f64 = row.iter().sum();
        assert!((s - 1.0).abs() < 1e-12, "row sums to {s}");
        for (v, a) in row.iter().zip(ok) {
            assert!(*v >= 0.0);
            if !a {
                assert_eq!(*v, 0.0, "structural zero violated");
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    #[test]
    fn qp_equals_exact_simplex_projection((raw, allowed) in matrix()) {
        let qp = project_rows_qp(&raw, &allowed, &[]).unwrap();
        assert_row_stochastic(&qp, &allowed);
        for r in 0..raw.len() {
            let exact = project_simplex_exact(&raw[r], &allowed[r]).unwrap();
            for c in 0..exact.len() {
                prop_assert!((qp[r][c] - exact[c]).abs() < 1e-8, "row {} col {}: qp {} exact {}", r, c, qp[r][c], exact[c]);
            }
        }
    }

    /// One structure reused for several raw estimates gives every projection the bits (or
    /// the error) of a projection built afresh.
    #[test]
    fn a_reused_structure_projects_as_a_fresh_one((raw, allowed) in matrix(), tie in any::<bool>()) {
        let cols = raw[0].len();
        let groups: Vec<EqualityGroup> = if tie && raw.len() >= 2 {
            vec![EqualityGroup { name: "tie".into(), sets: (0..cols).map(|c| vec![(0, c), (1, c)]).collect() }]
        } else {
            Vec::new()
        };
        let reused = RowQp::new(allowed.clone(), groups.clone());
        let bits = |p: Result<Vec<Vec<f64>>, ProjectionError>| {
            p.map(|rows| rows.iter().flatten().map(|v| v.to_bits()).collect::<Vec<u64>>())
        };
        for k in 0..4 {
            let shifted: Vec<Vec<f64>> = raw
                .iter()
                .enumerate()
                .map(|(r, row)| row.iter().enumerate().map(|(c, v)| v * (1.0 + 0.3 * k as f64) - 0.1 * ((r + c + k) % 3) as f64).collect())
                .collect();
            prop_assert_eq!(bits(reused.project(&shifted)), bits(project_rows_qp(&shifted, &allowed, &groups)));
        }
    }

    /// Tying two rows entry by entry makes the optimum the projection of their average.
    #[test]
    fn tied_rows_project_their_average((raw, allowed) in matrix()) {
        prop_assume!(raw.len() >= 2);
        let cols = raw[0].len();
        let mut allowed = allowed;
        allowed[1] = allowed[0].clone();
        let group = EqualityGroup { name: "tie".into(), sets: (0..cols).map(|c| vec![(0, c), (1, c)]).collect() };
        let qp = project_rows_qp(&raw, &allowed, &[group]).unwrap();
        assert_row_stochastic(&qp, &allowed);
        let avg: Vec<f64> = (0..cols).map(|c| 0.5 * (raw[0][c] + raw[1][c])).collect();
        let exact = project_simplex_exact(&avg, &allowed[0]).unwrap();
        for c in 0..cols {
            prop_assert!((qp[0][c] - exact[c]).abs() < 1e-8);
            prop_assert!((qp[1][c] - exact[c]).abs() < 1e-8);
        }
    }

    #[test]
    fn exact_projection_is_the_closest_point((raw, allowed) in matrix(), seed in any::<u64>()) {
        // Any other feasible point (a random convex combination of allowed vertices) is no closer.
        let row = &raw[0];
        let ok = &allowed[0];
        let x = project_simplex_exact(row, ok).unwrap();
        let support: Vec<usize> = (0..row.len()).filter(|&i| ok[i]).collect();
        let mut w: Vec<f64> = support.iter().enumerate().map(|(k, _)| ((seed >> (k % 60)) & 0xff) as f64 + 1.0).collect();
        let t: f64 = w.iter().sum();
        w.iter_mut().for_each(|v| *v /= t);
        let mut other = vec![0.0; row.len()];
        for (k, &i) in support.iter().enumerate() { other[i] = w[k]; }
        let d = |p: &[f64]| p.iter().zip(row).map(|(a, b)| (a - b) * (a - b)).sum::<f64>();
        prop_assert!(d(&x) <= d(&other) + 1e-12);
    }
}

#[test]
fn normalize_rejects_rows_without_mass() {
    assert_eq!(
        normalize_rows(&[vec![1.0, 3.0]]).unwrap(),
        [vec![0.25, 0.75]]
    );
    assert!(matches!(
        normalize_rows(&[vec![0.0, 0.0]]),
        Err(ProjectionError::ZeroRow { row: 0, .. })
    ));
}

#[test]
fn generic_conflict_is_minimal() {
    // Row 0 may only use column 0; row 1 uses columns 0 and 1.
    let raw = vec![vec![1.0, 0.0], vec![0.5, 0.5]];
    let allowed = vec![vec![true, false], vec![true, true]];
    let harmless = EqualityGroup {
        name: "harmless".into(),
        sets: vec![vec![(1, 0), (1, 0)]],
    };
    let a = EqualityGroup {
        name: "a".into(),
        sets: vec![vec![(0, 0), (1, 0)]],
    }; // forces P[1][0] = 1
    let b = EqualityGroup {
        name: "b".into(),
        sets: vec![vec![(1, 0), (1, 1)]],
    }; // forces P[1][0] = P[1][1]
    assert!(project_rows_qp(&raw, &allowed, std::slice::from_ref(&a)).is_ok());
    assert!(project_rows_qp(&raw, &allowed, std::slice::from_ref(&b)).is_ok());
    let err = project_rows_qp(&raw, &allowed, &[harmless, a, b]).unwrap_err();
    assert_eq!(
        err,
        ProjectionError::Infeasible {
            groups: vec![1, 2],
            empty_row: None
        }
    );
    // Tying an entry to a structural zero empties row 0.
    let z = EqualityGroup {
        name: "z".into(),
        sets: vec![vec![(0, 0), (0, 1)]],
    };
    let err = project_rows_qp(&raw, &allowed, &[z]).unwrap_err();
    assert_eq!(
        err,
        ProjectionError::Infeasible {
            groups: vec![0],
            empty_row: Some(0)
        }
    );
}

/// The recycling task with extra equalities appended to its `equalities:` list.
fn with_equalities(extra: &str) -> Task {
    let text =
        crate::common::TASK_YAML.replace("\nequalities:\n", &format!("\nequalities:\n{extra}"));
    Task::from_yaml(&text, "task.yaml").unwrap()
}

#[test]
fn infeasible_declared_equalities_are_named() {
    // Touching a Large Ball always removes it, so P[TcL][(Ball, E)][(E, E)] = 1. Tying that
    // entry to the Box grasp's "removed" (A) is fine alone, and tying the Box grasp's
    // "removed" and "same" (B) is fine alone, but together they need 1 + 1 <= 1.
    let task = with_equalities(
        "  - name: touch like grasp
    entries:
      - {action: TcL, from: \"(Ball, E)\", to: \"(E, E)\"}
      - {action: GrL, from: \"(Box, E)\", to: \"(E, E)\"}
  - name: grasp removes as often as it fails
    entries:
      - {action: GrL, from: \"(Box, E)\", to: \"(E, E)\"}
      - {action: GrL, from: \"(Box, E)\", to: \"(Box, E)\"}
",
    );
    let err = extract(&task, &crate::common::TableModel, Projection::Qp).unwrap_err();
    let ExtractError::Infeasible {
        constraints,
        empty_row,
    } = &err
    else {
        panic!("{err}")
    };
    assert_eq!(constraints.len(), 2, "{err}");
    assert!(
        constraints[0].starts_with("`touch like grasp` (line ")
            && constraints[1].starts_with("`grasp removes as often as it fails` (line "),
        "{err}"
    );
    assert_eq!(*empty_row, None);
    let msg = err.to_string();
    assert!(
        !msg.contains("left-right mirror"),
        "the feasible mirror is not blamed: {msg}"
    );
    assert!(msg.contains("cannot all hold"), "{msg}");
    // `normalize` does not enforce equalities, so it still works and reports the violation.
    let ok = extract(&task, &crate::common::TableModel, Projection::Normalize).unwrap();
    assert!(ok.report.max_equality_violation > 0.2);
}

#[test]
fn equality_with_a_structural_zero_names_the_emptied_row() {
    // Tapping a Box never removes it (no case maps to removed), so tying the Large Ball
    // touch (the only allowed entry of its row) to that structural zero empties the row.
    let task = with_equalities(
        "  - name: tap removes boxes
    entries:
      - {action: TpL, from: \"(Box, E)\", to: \"(E, E)\"}
      - {action: TcL, from: \"(Ball, E)\", to: \"(E, E)\"}
",
    );
    let err = extract(&task, &crate::common::TableModel, Projection::Qp)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("`tap removes boxes`") && err.contains("P[TcL][(Ball, E)]"),
        "{err}"
    );
}

#[test]
fn feasible_extra_equality_is_enforced() {
    // Declare that a small ball's tap outcome on the right does not depend on the left slot
    // (what the affordance model assumes anyway): feasible, nothing moves.
    let task = with_equalities(
        "  - name: right tap ignores the left slot
    entries:
      - {action: TpR, from: \"(Box, ball)\", to: \"(Box, E)\"}
      - {action: TpR, from: \"(E, ball)\", to: \"(E, E)\"}
",
    );
    let ex = extract(&task, &crate::common::TableModel, Projection::Qp).unwrap();
    assert!(
        ex.report.frobenius < 1e-7 && ex.report.max_equality_violation < 1e-9,
        "{:?}",
        ex.report
    );
    assert_eq!(ex.report.equalities.len(), 2);
}

#[test]
fn equalities_declared_outside_the_task_file_are_enforced_like_declared_ones() {
    let entries = "  - name: grasp removes boxes as often as a tap removes small balls
    entries:
      - {action: GrL, from: \"(Box, E)\", to: \"(E, E)\"}
      - {action: TpL, from: \"(ball, E)\", to: \"(E, E)\"}
";
    let in_file = with_equalities(entries);
    // The same declaration as JSON text (what a stage's params give), added afterwards.
    let json = r#"[{"name": "grasp removes boxes as often as a tap removes small balls",
        "entries": [{"action": "GrL", "from": "(Box, E)", "to": "(E, E)"},
                    {"action": "TpL", "from": "(ball, E)", "to": "(E, E)"}]}]"#;
    let added = crate::common::recycling()
        .with_equalities(json, "params.equalities")
        .unwrap();
    assert_eq!(added.equalities().len(), 2);
    let a = extract(&in_file, &crate::common::TableModel, Projection::Qp).unwrap();
    let b = extract(&added, &crate::common::TableModel, Projection::Qp).unwrap();
    assert!(a.report.frobenius > 0.01, "the equality moves the estimate");
    for (ma, mb) in a.tensor.p.iter().zip(&b.tensor.p) {
        for (ra, rb) in ma.iter().zip(mb) {
            for (va, vb) in ra.iter().zip(rb) {
                assert!((va - vb).abs() < 1e-12);
            }
        }
    }
}

#[test]
fn added_equalities_are_checked_and_named() {
    let task = crate::common::recycling();
    let dup = r#"[{"name": "left-right mirror", "mirror": {"Left": "Right", "Right": "Left"}}]"#;
    let e = task.with_equalities(dup, "params.equalities").unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("params.equalities") && msg.contains("declared twice"),
        "{msg}"
    );
    let bad = r#"[{"name": "x", "entries": [{"action": "Kick", "from": "(E, E)", "to": "(E, E)"},
        {"action": "TcL", "from": "(E, E)", "to": "(E, E)"}]}]"#;
    let msg = task
        .with_equalities(bad, "params.equalities")
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("equalities[0].entries[0].action") && msg.contains("Kick"),
        "{msg}"
    );
    let msg = task
        .with_equalities("{not: a list}", "params.equalities")
        .unwrap_err()
        .to_string();
    assert!(msg.contains("params.equalities"), "{msg}");
}
