//! Test fixtures: the paper's recycling MDP (docs/modelling.md §4), the Table I demonstrations
//! (docs/modelling.md §6) and random MDPs. Shared by the integration tests and the speed example.
#![allow(dead_code)]

use irl::Mdp;
use rand::RngExt;

/// Slot contents, indexed as in docs/modelling.md §4: `OBJ = [E, Ball, Box, ball]`.
pub const E: usize = 0;
pub const BIG: usize = 1;
pub const BOX: usize = 2;
pub const SMALL: usize = 3;
pub const OBJECT_NAMES: [&str; 4] = ["E", "Ball", "Box", "ball"];
pub const INV: usize = 16;
pub const N_STATES: usize = 17;
pub const ACTION_NAMES: [&str; 6] = ["TcL", "TcR", "TpL", "TpR", "GrL", "GrR"];
pub const TCL: usize = 0;
pub const TCR: usize = 1;
pub const TPL: usize = 2;
pub const TPR: usize = 3;
pub const GRL: usize = 4;
pub const GRR: usize = 5;

/// State index of (left, right).
pub const fn state(left: usize, right: usize) -> usize {
    4 * left + right
}

pub fn state_name(x: usize) -> String {
    if x == INV {
        "INV".into()
    } else {
        format!("({}, {})", OBJECT_NAMES[x / 4], OBJECT_NAMES[x % 4])
    }
}

/// docs/modelling.md §4: (removed, same, invalid) for (object, primitive), primitives in the order
/// Touch, Tap, Grasp (the action index divided by 2).
fn outcome(object: usize, primitive: usize) -> [f64; 3] {
    match (object, primitive) {
        (BOX, 2) => [0.51, 0.24, 0.25],
        (BOX, 1) => [0.0, 0.51, 0.49],
        (BOX, 0) => [0.0, 0.99, 0.01],
        (SMALL, 2) => [0.0, 0.11, 0.89],
        (SMALL, 1) => [0.48, 0.05, 0.47],
        (SMALL, 0) => [0.0, 0.99, 0.01],
        (BIG, 2) => [0.0, 0.71, 0.29],
        (BIG, 1) => [0.0, 0.27, 0.73],
        (BIG, 0) => [1.0, 0.0, 0.0],
        _ => unreachable!("no outcome for object {object}, primitive {primitive}"),
    }
}

/// The 17-state recycling MDP: an action on one slot changes only that slot; (E, E) and INV
/// are absorbing; acting on an empty slot is a self-loop.
pub fn recycling_mdp(gamma: f64) -> Mdp {
    let mut p = vec![vec![vec![0.0; N_STATES]; N_STATES]; 6];
    for (a, pa) in p.iter_mut().enumerate() {
        let (primitive, side) = (a / 2, a % 2);
        for (x, row) in pa.iter_mut().enumerate() {
            if x == INV || x == state(E, E) {
                row[x] = 1.0;
                continue;
            }
            let (left, right) = (x / 4, x % 4);
            let object = if side == 0 { left } else { right };
            if object == E {
                row[x] = 1.0;
                continue;
            }
            let emptied = if side == 0 {
                state(E, right)
            } else {
                state(left, E)
            };
            let [removed, same, invalid] = outcome(object, primitive);
            row[emptied] += removed;
            row[x] += same;
            row[INV] += invalid;
        }
    }
    Mdp::new(gamma, p).expect("the recycling MDP is valid")
}

/// Table I, Demo1: the set of demonstrated (optimal) actions in each of the 15 non-goal states.
pub fn demo1_sets() -> Vec<(usize, Vec<usize>)> {
    vec![
        (state(E, BIG), vec![TCR]),
        (state(E, BOX), vec![GRR]),
        (state(E, SMALL), vec![TPR]),
        (state(BIG, E), vec![TCL]),
        (state(BIG, BIG), vec![TCL, TCR]),
        (state(BIG, BOX), vec![TCL, GRR]),
        (state(BIG, SMALL), vec![TCL]),
        (state(BOX, E), vec![GRL]),
        (state(BOX, BIG), vec![GRL, TCR]),
        (state(BOX, BOX), vec![GRL, GRR]),
        (state(BOX, SMALL), vec![GRL]),
        (state(SMALL, E), vec![TPL]),
        (state(SMALL, BIG), vec![TPL, TCR]),
        (state(SMALL, BOX), vec![TPL, GRR]),
        (state(SMALL, SMALL), vec![TPL]),
    ]
}

/// Demo1 as pairs: every listed action once (21 pairs).
pub fn demo1() -> Vec<(usize, usize)> {
    demo1_sets()
        .into_iter()
        .flat_map(|(x, actions)| actions.into_iter().map(move |a| (x, a)))
        .collect()
}

/// Table I, Demo2: incomplete (no pair at (E, Ball)) and inaccurate (GrR at (Ball, Ball)).
pub fn demo2() -> Vec<(usize, usize)> {
    vec![
        (state(E, BOX), GRR),
        (state(E, SMALL), TPR),
        (state(BIG, E), TCL),
        (state(BIG, BIG), GRR),
        (state(BIG, BOX), TCL),
        (state(BIG, SMALL), TCL),
        (state(BOX, E), GRL),
        (state(BOX, BIG), GRL),
        (state(BOX, BOX), GRL),
        (state(BOX, SMALL), GRL),
        (state(SMALL, E), TPL),
        (state(SMALL, BIG), TPL),
        (state(SMALL, BOX), TPL),
        (state(SMALL, SMALL), TPL),
    ]
}

/// Table I, Learned2 (the paper's learned policy for Demo2), per non-goal state: Demo2 with
/// its wrong pair corrected (TcL at (Ball, Ball), not GrR) and the undemonstrated state
/// completed (TcR at (E, Ball)).
pub fn learned2() -> Vec<(usize, usize)> {
    let mut pairs = demo2();
    for pair in &mut pairs {
        if pair.0 == state(BIG, BIG) {
            pair.1 = TCL;
        }
    }
    pairs.insert(0, (state(E, BIG), TCR));
    pairs
}

/// A random MDP with dense rows (independent uniforms, normalised).
pub fn random_mdp<R: rand::Rng + ?Sized>(
    n_states: usize,
    n_actions: usize,
    gamma: f64,
    rng: &mut R,
) -> Mdp {
    let p = (0..n_actions)
        .map(|_| {
            (0..n_states)
                .map(|_| {
                    let row: Vec<f64> = (0..n_states).map(|_| rng.random::<f64>() + 1e-3).collect();
                    let sum: f64 = row.iter().sum();
                    row.into_iter().map(|v| v / sum).collect()
                })
                .collect()
        })
        .collect();
    Mdp::new(gamma, p).expect("random rows are normalised")
}

/// Random demonstration pairs.
pub fn random_demos<R: rand::Rng + ?Sized>(
    n_states: usize,
    n_actions: usize,
    n_pairs: usize,
    rng: &mut R,
) -> Vec<(usize, usize)> {
    (0..n_pairs)
        .map(|_| {
            (
                rng.random_range(0..n_states),
                rng.random_range(0..n_actions),
            )
        })
        .collect()
}

/// A proptest configuration of `debug` cases in a debug build and `release` in a release
/// build, with no failure persistence (the suites run from any directory).
pub fn proptest_cases(debug: u32, release: u32) -> proptest::test_runner::Config {
    proptest::test_runner::Config {
        cases: if cfg!(debug_assertions) {
            debug
        } else {
            release
        },
        failure_persistence: None,
        ..proptest::test_runner::Config::default()
    }
}
