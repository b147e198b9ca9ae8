//! Coherence of the task model with Table I: a demonstrator who maximises reaching (E, E)
//! in the true world (the extracted model plus the right-tap quirk) picks exactly Demo1's
//! action sets (docs/modelling.md §4: single-object states have a unique optimum, two-object
//! states tie on the clearing order, and the quirk rules out TpR with the left slot occupied).
#![allow(clippy::needless_range_loop)]

use taskmodel::*;

/// Optimal actions (within `tol` of the best Q) for reward 1 in `goal`, 0 elsewhere.
fn optimal_sets(p: &TransitionTensor, goal: usize, gamma: f64, tol: f64) -> Vec<Vec<usize>> {
    let (na, n) = (p.num_actions(), p.num_states());
    let reward = |x: usize| if x == goal { 1.0 } else { 0.0 };
    let q_of = |v: &[f64], a: usize, x: usize| {
        reward(x) + gamma * (0..n).map(|y| p.p[a][x][y] * v[y]).sum::<f64>()
    };
    let mut v = vec![0.0; n];
    for _ in 0..2000 {
        v = (0..n)
            .map(|x| {
                (0..na)
                    .map(|a| q_of(&v, a, x))
                    .fold(f64::NEG_INFINITY, f64::max)
            })
            .collect();
    }
    (0..n)
        .map(|x| {
            let q: Vec<f64> = (0..na).map(|a| q_of(&v, a, x)).collect();
            let best = q.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            (0..na).filter(|&a| q[a] >= best - tol).collect()
        })
        .collect()
}

#[test]
fn true_world_optimum_is_demo1() {
    let task = crate::common::recycling();
    let demos = DemoTable::from_yaml(crate::common::DEMOS_YAML, "demos.yaml", &task).unwrap();
    let ex = extract(&task, &crate::common::TableModel, Projection::Qp).unwrap();
    let truth = true_world(&task, &ex.tensor).unwrap();
    let sets = optimal_sets(&truth, 0, 0.9, 1e-9);
    let demo1 = demos.optimal_sets();
    for x in 1..16 {
        let mut want = demo1.sets[x].clone().unwrap();
        want.sort();
        assert_eq!(sets[x], want, "state {}", task.state_name(x));
    }
    // In the extracted model (no quirk) TpR ties with the left-slot action in (Box, ball).
    let model_sets = optimal_sets(&ex.tensor, 0, 0.9, 1e-9);
    let x = task.parse_state("(Box, ball)").unwrap();
    assert_eq!(
        model_sets[x],
        [
            task.action_index("TpR").unwrap(),
            task.action_index("GrL").unwrap()
        ]
    );
}
