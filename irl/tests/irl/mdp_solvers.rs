//! MDP solver properties: policy iteration (exact LU evaluation) agrees with value
//! iteration on random MDPs, from cold and warm starts, and its policy is greedy for its
//! own values.

use crate::common::*;
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

proptest! {
    #![proptest_config(proptest_cases(64, 512))]

    #[test]
    fn policy_iteration_equals_value_iteration(
        n_states in 1usize..12,
        n_actions in 1usize..6,
        gamma in 0.0f64..0.97,
        seed in 0u64..1_000_000,
        warm in any::<bool>(),
    ) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mdp = random_mdp(n_states, n_actions, gamma, &mut rng);
        let r: Vec<f64> = random_demos(n_states, 21, n_states, &mut rng)
            .into_iter()
            .map(|(_, v)| v as f64 / 10.0 - 1.0)
            .collect();
        let init: Vec<usize> = (0..n_states).map(|x| (x * 7 + seed as usize) % n_actions).collect();
        let pi = mdp.policy_iteration(&r, warm.then_some(init.as_slice())).unwrap();
        let vi = mdp.value_iteration(&r, 1e-11, 1_000_000).unwrap();
        for x in 0..n_states {
            prop_assert!((pi.values[x] - vi.values[x]).abs() < 1e-9,
                "state {x}: PI {} VI {}", pi.values[x], vi.values[x]);
            // PI's action is optimal under VI's Q, and Q of PI is exactly its value.
            prop_assert!(vi.q.get(x, pi.policy[x]) >= vi.q.max(x) - 1e-9);
            prop_assert!((pi.q.get(x, pi.policy[x]) - pi.values[x]).abs() < 1e-9);
        }
        // Optimal Q-values agree action by action.
        for x in 0..n_states {
            for a in 0..n_actions {
                prop_assert!((pi.q.get(x, a) - vi.q.get(x, a)).abs() < 1e-9);
            }
        }
        // q_values() is the same optimum.
        let q = mdp.q_values(&r).unwrap();
        for x in 0..n_states {
            prop_assert!((q.max(x) - vi.values[x]).abs() < 1e-9);
        }
    }
}

/// The recycling MDP's structure (docs/modelling.md §1): rows sum to 1, (E, E) and INV absorb,
/// acting on an empty slot is a self-loop; and under a goal-only reward every single-object
/// state has the demonstrated action as its unique optimum (docs/modelling.md §4).
#[test]
fn recycling_mdp_structure_and_goal_only_optimum() {
    let mdp = recycling_mdp(0.9);
    for a in 0..6 {
        for x in 0..N_STATES {
            let sum: f64 = mdp.row(a, x).iter().sum();
            assert!((sum - 1.0).abs() < 1e-12);
        }
        assert_eq!(mdp.p(a, state(E, E), state(E, E)), 1.0);
        assert_eq!(mdp.p(a, INV, INV), 1.0);
    }
    assert_eq!(mdp.p(TCL, state(E, BOX), state(E, BOX)), 1.0);
    assert_eq!(mdp.p(GRR, state(BOX, E), state(BOX, E)), 1.0);
    let mut r = vec![0.0; N_STATES];
    r[state(E, E)] = 1.0;
    let q = mdp.q_values(&r).unwrap();
    let sets = q.optimal_action_sets(1e-9);
    for (x, demo) in demo1_sets() {
        let single_object = x / 4 == E || x % 4 == E;
        if single_object {
            assert_eq!(sets[x], demo, "state {}", state_name(x));
        }
    }
    // Two-object states: the order of clearing is a tie (values factorize), so both slots'
    // demonstrated actions are optimal where Table I lists two.
    assert_eq!(sets[state(BIG, BIG)], vec![TCL, TCR]);
    assert_eq!(sets[state(BOX, BOX)], vec![GRL, GRR]);
}
