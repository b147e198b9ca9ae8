//! Deliberately inaccurate models: level 0 is the model, every perturbed row is a
//! distribution over the same three successors, one random outcome distribution per object
//! and primitive is shared by both slots, and the mixture has the declared weight.

#![allow(clippy::needless_range_loop)] // tensors are read by (action, state, next) indices

use crate::common::TableModel;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use taskmodel::*;

fn model() -> (Task, TransitionTensor) {
    let task = crate::common::recycling();
    let ex = extract(&task, &TableModel, Projection::Normalize).unwrap();
    (task, ex.tensor)
}

#[test]
fn level_zero_is_the_model_and_rows_stay_distributions() {
    let (task, m) = model();
    let same = perturb_model(&task, &m, 0.0, &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
    for a in 0..6 {
        for x in 0..17 {
            for y in 0..17 {
                assert!((same.p[a][x][y] - m.p[a][x][y]).abs() < 1e-15);
            }
        }
    }
    for level in [0.25, 0.5, 1.0] {
        let p = perturb_model(&task, &m, level, &mut ChaCha8Rng::seed_from_u64(2)).unwrap();
        p.validate().unwrap();
        let support = structural_support(&task);
        for a in 0..6 {
            for x in 0..17 {
                for y in 0..17 {
                    if !support[a][x][y] {
                        assert_eq!(p.p[a][x][y], 0.0, "level {level}: a {a} x {x} y {y}");
                    }
                }
            }
        }
    }
    assert!(perturb_model(&task, &m, 1.5, &mut ChaCha8Rng::seed_from_u64(1)).is_err());
}

#[test]
fn one_random_distribution_per_object_and_primitive_with_the_declared_weight() {
    let (task, m) = model();
    let (tpl, tpr) = (
        task.action_index("TpL").unwrap(),
        task.action_index("TpR").unwrap(),
    );
    let (left, right) = (
        task.parse_state("(ball, E)").unwrap(),
        task.parse_state("(Box, ball)").unwrap(),
    );
    let removed_left = |t: &TransitionTensor| t.p[tpl][left][0];
    let removed_right =
        |t: &TransitionTensor| t.p[tpr][right][task.parse_state("(Box, E)").unwrap()];
    let mut sum = 0.0;
    let n = 4000;
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for _ in 0..n {
        let p = perturb_model(&task, &m, 0.5, &mut rng).unwrap();
        // The same small-ball tap on either slot gets the same distribution.
        assert!((removed_left(&p) - removed_right(&p)).abs() < 1e-15);
        sum += removed_left(&p);
    }
    // E[removed] = 0.5 * 0.48 + 0.5 * 1/3; a uniform simplex coordinate has sd 1/sqrt(18).
    let want = 0.5 * 0.48 + 0.5 / 3.0;
    let se = 0.5 * (1.0f64 / 18.0).sqrt() / (n as f64).sqrt();
    assert!(
        ((sum / n as f64) - want).abs() < 5.0 * se,
        "{}",
        sum / n as f64
    );
}
