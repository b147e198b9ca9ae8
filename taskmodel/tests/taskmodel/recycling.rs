//! The recycling game end to end: task file, state enumeration, extraction against a hand
//! construction from docs/modelling.md §4's table, outputs, and the true world.
// Index loops mirror the P[a][x][y] notation of the hand construction.
#![allow(clippy::needless_range_loop)]

use crate::common::{OUT, TableModel, hand_tensor, recycling};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use taskmodel::*;

#[test]
fn states_follow_the_paper_convention() {
    let task = recycling();
    assert_eq!(task.num_states(), 17);
    assert_eq!(task.invalid_state(), 16);
    assert_eq!(
        task.action_names(),
        ["TcL", "TcR", "TpL", "TpR", "GrL", "GrR"]
    );
    let objects = ["E", "Ball", "Box", "ball"];
    for (il, l) in objects.iter().enumerate() {
        for (ir, r) in objects.iter().enumerate() {
            let x = 4 * il + ir;
            let name = format!("({l}, {r})");
            assert_eq!(task.state_name(x), name);
            assert_eq!(task.parse_state(&name), Some(x));
            assert_eq!(task.parse_state(&format!("({l},{r})")), Some(x));
            assert_eq!(task.state_slots(x), Some(vec![il, ir]));
        }
    }
    assert_eq!(task.state_name(16), "INV");
    assert_eq!(task.parse_state("INV"), Some(16));
    assert_eq!(
        task.parse_state("(E, BALL)"),
        None,
        "names are case-sensitive"
    );
    assert_eq!(task.parse_state("(E, Ball, Box)"), None);
    assert_eq!(
        task.objects()[1].features,
        [
            ("Shape".to_string(), "circle".to_string()),
            ("Size".to_string(), "big".to_string())
        ]
    );
}

#[test]
fn extraction_matches_hand_construction() {
    let task = recycling();
    let ex = extract(&task, &TableModel, Projection::Normalize).unwrap();
    let hand = hand_tensor();
    for a in 0..6 {
        for x in 0..17 {
            for y in 0..17 {
                let got = ex.tensor.p[a][x][y];
                assert!(
                    (got - hand[a][x][y]).abs() < 1e-12,
                    "P[{a}][{x}][{y}] = {got}, hand {}",
                    hand[a][x][y]
                );
            }
        }
    }
    ex.tensor.validate().unwrap();
    assert!(ex.tensor.max_row_sum_error() < 1e-12);
    // The table's rows already sum to 1, so normalisation moves nothing.
    assert!(ex.report.frobenius < 1e-12, "{:?}", ex.report);
    assert!(ex.report.max_equality_violation < 1e-12);
}

#[test]
fn outcome_table_reproduces_domain_table() {
    let task = recycling();
    let table = slot_outcomes(&task, &TableModel).unwrap();
    assert_eq!(table.entries.len(), 9);
    let prims = ["Touch", "Tap", "Grasp"];
    for (o, name) in ["Ball", "Box", "ball"].iter().enumerate() {
        for (p, prim) in prims.iter().enumerate() {
            let e = table.get_by_name(name, prim).unwrap();
            let want = OUT[o + 1][p];
            let got = [
                e.probabilities.removed,
                e.probabilities.same,
                e.probabilities.invalid,
            ];
            for k in 0..3 {
                assert!(
                    (got[k] - want[k]).abs() < 1e-12,
                    "{name} {prim}: {got:?} vs {want:?}"
                );
            }
        }
    }
    assert_eq!(
        table.get_by_name("Ball", "Touch").unwrap().source,
        OutcomeSource::Fixed
    );
    assert_eq!(
        table.get_by_name("Box", "Grasp").unwrap().source,
        OutcomeSource::Network
    );
}

#[test]
fn structure_absorbing_states_and_empty_slot_self_loops() {
    let task = recycling();
    let p = extract(&task, &TableModel, Projection::Qp).unwrap().tensor;
    for a in 0..6 {
        assert_eq!(p.p[a][0][0], 1.0, "(E, E) absorbing under {a}");
        assert_eq!(p.p[a][16][16], 1.0, "INV absorbing under {a}");
        let side = a % 2;
        for x in 0..16 {
            let s: f64 = p.p[a][x].iter().sum();
            assert!((s - 1.0).abs() < 1e-12, "row sum {s}");
            let o = if side == 0 { x / 4 } else { x % 4 };
            if o == 0 {
                assert_eq!(
                    p.p[a][x][x], 1.0,
                    "acting on an empty slot is a self-loop: a={a} x={x}"
                );
            }
            // Acting on one slot never changes the other.
            for y in 0..16 {
                if p.p[a][x][y] > 0.0 {
                    let keep = if side == 0 {
                        (x % 4, y % 4)
                    } else {
                        (x / 4, y / 4)
                    };
                    assert_eq!(keep.0, keep.1, "a={a} x={x} y={y}");
                }
            }
        }
    }
}

#[test]
fn qp_and_normalize_agree_on_a_consistent_estimate() {
    let task = recycling();
    let n = extract(&task, &TableModel, Projection::Normalize).unwrap();
    let q = extract(&task, &TableModel, Projection::Qp).unwrap();
    for a in 0..6 {
        for x in 0..17 {
            for y in 0..17 {
                assert!((n.tensor.p[a][x][y] - q.tensor.p[a][x][y]).abs() < 1e-8);
            }
        }
    }
    assert!(q.report.frobenius < 1e-7, "{:?}", q.report);
    assert_eq!(q.report.equalities, ["left-right mirror"]);
}

/// A seeded, deterministic perturbation in [-0.1, 0.1].
fn noise(seed: u64) -> f64 {
    let mut z = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0xD1B5_4A32_D192_ED03;
    z ^= z >> 31;
    z = z.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z ^= z >> 29;
    (z % 20001) as f64 / 100_000.0 - 0.1
}

#[test]
fn qp_with_mirror_equals_exact_projection_of_mirrored_averages() {
    let task = recycling();
    let ex = extract(&task, &TableModel, Projection::Normalize).unwrap();
    let allowed = structural_support(&task);
    let mut raw = ex.raw.clone();
    for a in 0..6 {
        for x in 0..17 {
            for y in 0..17 {
                if allowed[a][x][y] {
                    raw.p[a][x][y] += noise((a * 289 + x * 17 + y) as u64);
                }
            }
        }
    }
    let (p, report) = project(&task, &raw, Projection::Qp).unwrap();
    // With P(a)[x][y] tied to P(mirror a)[mirror x][mirror y], the least-squares optimum is
    // the exact simplex projection of the average of the two raw rows.
    let mirror_state = |x: usize| if x == 16 { 16 } else { 4 * (x % 4) + x / 4 };
    let mirror_action = |a: usize| a ^ 1;
    let mut worst: f64 = 0.0;
    for a in 0..6 {
        for x in 0..17 {
            let (ma, mx) = (mirror_action(a), mirror_state(x));
            let avg: Vec<f64> = (0..17)
                .map(|y| 0.5 * (raw.p[a][x][y] + raw.p[ma][mx][mirror_state(y)]))
                .collect();
            let exact = project_simplex_exact(&avg, &allowed[a][x]).unwrap();
            for y in 0..17 {
                let d = (p.p[a][x][y] - exact[y]).abs();
                worst = worst.max(d);
                assert!((p.p[a][x][y] - p.p[ma][mx][mirror_state(y)]).abs() < 1e-8);
            }
        }
    }
    assert!(
        worst < 1e-7,
        "QP differs from the exact projection by {worst}"
    );
    p.validate().unwrap();
    assert!(
        report.frobenius > 0.01 && report.max_abs > 0.0,
        "{report:?}"
    );
    assert!(report.max_equality_violation < 1e-8);

    // `normalize` refuses negative estimates, keeps the asymmetry and says so.
    let err = project(&task, &raw, Projection::Normalize)
        .unwrap_err()
        .to_string();
    assert!(
        err.starts_with("normalize: the raw estimate P[") && err.contains("is negative"),
        "{err}"
    );
    let mut positive = raw.clone();
    for m in positive.p.iter_mut() {
        for row in m.iter_mut() {
            row.iter_mut().for_each(|v| *v = v.max(0.0));
        }
    }
    let (_, nrep) = project(&task, &positive, Projection::Normalize).unwrap();
    assert!(nrep.max_equality_violation > 1e-3, "{nrep:?}");
}

#[test]
fn markdown_csv_and_json_outputs() {
    let task = recycling();
    let ex = extract(&task, &TableModel, Projection::Qp).unwrap();
    let md = outcome_table_markdown(&task, &ex.outcomes);
    assert!(md.contains("| Box | Grasp | 0.51 | 0.24 | 0.25 |"), "{md}");
    assert!(
        md.contains("| Large Ball | Touch (fixed) | 1.00 | 0 | 0 |"),
        "{md}"
    );
    assert!(
        md.contains("| small ball | Tap | 0.48 | 0.05 | 0.47 |"),
        "{md}"
    );
    assert!(
        md.trim_end()
            .ends_with("| E (empty) | any | - | 1.00 | - |"),
        "{md}"
    );
    let csv = outcome_table_csv(&ex.outcomes);
    assert_eq!(csv.lines().count(), 10);
    assert!(
        csv.lines()
            .any(|l| l.starts_with("Box,Box,Grasp,network,0.51,0.24,0.25,")),
        "{csv}"
    );
    let json = ex.tensor.to_json();
    let back = TransitionTensor::from_json(&json).unwrap();
    assert_eq!(back, ex.tensor);
    assert_eq!(back.states[16], "INV");
    // The whole extraction record serialises too (for the pipeline's artifacts).
    let all = serde_json::to_string(&ex).unwrap();
    assert!(all.contains("\"method\":\"qp\""));
}

#[test]
fn fig6_style_diagrams() {
    let task = recycling();
    let ex = extract(&task, &TableModel, Projection::Normalize).unwrap();
    let diagrams = slot_diagrams(&task, &ex.tensor);
    assert_eq!(diagrams.len(), 6, "2 slots x 3 objects");
    let box_left = diagrams
        .iter()
        .find(|d| d.slot == "Left" && d.object == "Box")
        .unwrap();
    let edge = |action: &str, outcome: SlotOutcome| {
        box_left
            .edges
            .iter()
            .find(|e| e.action == action && e.outcome == outcome)
            .map(|e| e.probability)
    };
    assert!((edge("GrL", SlotOutcome::Removed).unwrap() - 0.51).abs() < 1e-12);
    assert!((edge("TcL", SlotOutcome::Invalid).unwrap() - 0.01).abs() < 1e-12);
    assert_eq!(
        edge("TpL", SlotOutcome::Removed),
        None,
        "zero arcs are left out"
    );
    assert!(box_left.edges.iter().all(|e| e.action.ends_with('L')));
    // Outgoing arcs of each action sum to 1.
    for d in &diagrams {
        for a in task.action_names() {
            let s: f64 = d
                .edges
                .iter()
                .filter(|e| e.action == a)
                .map(|e| e.probability)
                .sum();
            assert!(
                s == 0.0 || (s - 1.0).abs() < 1e-12,
                "{} {} {a}: {s}",
                d.slot,
                d.object
            );
        }
    }
    let dot = box_left.to_dot();
    assert!(dot.starts_with("digraph \"Left slot: Box\" {"), "{dot}");
    assert!(
        dot.contains("\"Box\" -> \"E\" [label=\"GrL 0.51\"];"),
        "{dot}"
    );
    assert!(
        dot.contains("\"Box\" -> \"INV\" [label=\"GrL 0.25\"];"),
        "{dot}"
    );
    let ball_right = diagrams
        .iter()
        .find(|d| d.slot == "Right" && d.object == "Ball")
        .unwrap();
    assert!(
        ball_right
            .to_dot()
            .contains("\"Ball\" -> \"E\" [label=\"TcR 1.00\"];")
    );
}

#[test]
fn true_world_applies_the_right_tap_quirk_only() {
    let task = recycling();
    let ex = extract(&task, &TableModel, Projection::Normalize).unwrap();
    let truth = true_world(&task, &ex.tensor).unwrap();
    truth.validate().unwrap();
    let tpr = task.action_index("TpR").unwrap();
    let mut changed = Vec::new();
    for a in 0..6 {
        for x in 0..17 {
            if truth.p[a][x] != ex.tensor.p[a][x] {
                changed.push((a, task.state_name(x)));
            }
        }
    }
    assert_eq!(
        changed,
        [
            (tpr, "(Ball, ball)".to_string()),
            (tpr, "(Box, ball)".to_string()),
            (tpr, "(ball, ball)".to_string())
        ]
    );
    let x = task.parse_state("(Box, ball)").unwrap();
    assert_eq!(truth.p[tpr][x][x], 1.0);
    // The model believes TpR(X, ball) = TpR(E, ball).
    let e_ball = task.parse_state("(E, ball)").unwrap();
    assert!(
        (ex.tensor.p[tpr][x][task.parse_state("(Box, E)").unwrap()] - ex.tensor.p[tpr][e_ball][0])
            .abs()
            < 1e-15
    );
    assert_eq!(
        applicable_quirk(&task, x, tpr).unwrap().name,
        "right tap blocked by a left object"
    );
    assert!(applicable_quirk(&task, e_ball, tpr).is_none());
}

#[test]
fn sampled_true_steps_follow_the_true_distribution() {
    let task = recycling();
    let ex = extract(&task, &TableModel, Projection::Normalize).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let tpr = task.action_index("TpR").unwrap();
    let blocked = task.parse_state("(Box, ball)").unwrap();
    for _ in 0..1000 {
        assert_eq!(
            sample_true_step(&task, &ex.outcomes, blocked, tpr, &mut rng),
            blocked
        );
    }
    let free = task.parse_state("(E, ball)").unwrap();
    let n = 20_000;
    let mut counts = [0usize; 17];
    for _ in 0..n {
        counts[sample_true_step(&task, &ex.outcomes, free, tpr, &mut rng)] += 1;
    }
    let mut tensor_counts = [0usize; 17];
    for _ in 0..n {
        tensor_counts[ex.tensor.sample_next(tpr, free, &mut rng)] += 1;
    }
    for (y, p) in [(0usize, 0.48), (free, 0.05), (16, 0.47)] {
        let sd = (p * (1.0 - p) / n as f64).sqrt();
        for c in [counts[y], tensor_counts[y]] {
            let f = c as f64 / n as f64;
            assert!((f - p).abs() < 5.0 * sd, "state {y}: frequency {f} vs {p}");
        }
    }
    assert_eq!(counts.iter().sum::<usize>(), n);
}

#[test]
fn true_world_rejects_a_foreign_tensor() {
    let task = recycling();
    let t = TransitionTensor::zeros(vec!["a".into(), "b".into()], task.action_names());
    assert!(matches!(
        true_world(&task, &t),
        Err(WorldError::Mismatch { .. })
    ));
}

#[test]
fn model_failures_and_bad_output_are_named() {
    struct Broken(&'static str);
    impl EffectModel for Broken {
        fn predict(
            &self,
            _: &[(&str, &str)],
            _: &[&str],
        ) -> Result<Vec<(Vec<String>, f64)>, String> {
            match self.0 {
                "fail" => Err("network not trained".into()),
                "state" => Ok(vec![(vec!["slow".into(), "forever".into()], 1.0)]),
                "negative" => Ok(vec![(vec!["slow".into(), "long".into()], -0.5)]),
                _ => Ok(vec![(vec!["slow".into(), "long".into()], 0.0)]),
            }
        }
    }
    let task = recycling();
    let e = extract(&task, &Broken("fail"), Projection::Qp)
        .unwrap_err()
        .to_string();
    // Touch on a Large Ball is fixed by the task, so the first query is Tap on it.
    assert!(
        e.contains("Tap on Ball")
            && e.contains("Action=tap, Shape=circle, Size=big")
            && e.contains("network not trained"),
        "{e}"
    );
    let e = extract(&task, &Broken("state"), Projection::Qp)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("`forever` is not a declared state of Contact (declared: short, long)"),
        "{e}"
    );
    let e = extract(&task, &Broken("negative"), Projection::Qp)
        .unwrap_err()
        .to_string();
    assert!(e.contains("-0.5"), "{e}");
    let e = extract(&task, &Broken("zero"), Projection::Qp)
        .unwrap_err()
        .to_string();
    assert!(e.contains("total probability 0 is not positive"), "{e}");
}

#[test]
fn unnormalised_model_output_is_projected() {
    /// Twice the table's mass: rows of the raw estimate sum to 2.
    struct Doubled;
    impl EffectModel for Doubled {
        fn predict(
            &self,
            ev: &[(&str, &str)],
            ef: &[&str],
        ) -> Result<Vec<(Vec<String>, f64)>, String> {
            Ok(TableModel
                .predict(ev, ef)?
                .into_iter()
                .map(|(t, p)| (t, 2.0 * p))
                .collect())
        }
    }
    let task = recycling();
    let hand = hand_tensor();
    for method in [Projection::Normalize, Projection::Qp] {
        let ex = extract(&task, &Doubled, method).unwrap();
        ex.tensor.validate().unwrap();
        assert!(ex.report.raw_row_sum_max > 1.99, "{:?}", ex.report);
        if method == Projection::Normalize {
            // Rows of the doubled estimate normalise back to the table.
            for a in 0..6 {
                for x in 0..17 {
                    for y in 0..17 {
                        assert!((ex.tensor.p[a][x][y] - hand[a][x][y]).abs() < 1e-12);
                    }
                }
            }
        }
    }
}
