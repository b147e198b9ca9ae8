//! Policies executed in the simulated true world: sampled rollouts against the exact
//! time-to-goal distribution of the Markov chain the policy induces, and that distribution
//! against a closed form (two geometric stages) on the model of the hand-made effect table.

use crate::common::TableModel;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use taskmodel::*;

fn setup() -> (Task, TransitionTensor, Vec<usize>) {
    let task = crate::common::recycling();
    let ex = extract(&task, &TableModel, Projection::Normalize).unwrap();
    let world = true_world(&task, &ex.tensor).unwrap();
    let demos = DemoTable::from_yaml(crate::common::DEMOS_YAML, "demos.yaml", &task).unwrap();
    // The first Demo1 action in every state that has one; TcL elsewhere.
    let sets = demos.optimal_sets();
    let policy = (0..task.num_states())
        .map(|x| sets.sets[x].as_ref().map_or(0, |s| s[0]))
        .collect();
    (task, world, policy)
}

#[test]
fn the_exact_goal_time_matches_two_geometric_stages() {
    let (task, world, policy) = setup();
    let start = task.parse_state("(Box, ball)").unwrap();
    let a = |n: &str| task.action_index(n).unwrap();
    assert_eq!(
        (
            policy[start],
            policy[task.parse_state("(E, ball)").unwrap()]
        ),
        (a("GrL"), a("TpR"))
    );
    // GrL on the Box: removed .51, same .24, invalid .25; then TpR on the lone small ball:
    // removed .48, same .05, invalid .47. Success = (.51 / .76) (.48 / .95).
    let t = goal_time(&task, &world, &policy, start, 400);
    let closed = (0.51 / 0.76) * (0.48 / 0.95);
    assert!(
        (t.success() - closed).abs() < 1e-12,
        "{} vs {closed}",
        t.success()
    );
    assert!(
        (t.success() + t.invalid - 1.0).abs() < 1e-12,
        "absorbed with certainty"
    );
    // Mean actions given success: 1/(1-.24) + 1/(1-.05) (each stage geometric, conditioned).
    let mean = 1.0 / 0.76 + 1.0 / 0.95;
    assert!((t.mean_steps_given_success().unwrap() - mean).abs() < 1e-9);
    // At least two actions are needed.
    assert_eq!(t.first_hit[0], 0.0);
    assert!((t.first_hit[1] - 0.51 * 0.48).abs() < 1e-15);
}

#[test]
fn sampled_rollouts_agree_with_the_exact_distribution() {
    let (task, world, policy) = setup();
    let goal = goal_state(&task);
    for name in ["(Box, ball)", "(Ball, Box)", "(ball, ball)"] {
        let start = task.parse_state(name).unwrap();
        let exact = goal_time(&task, &world, &policy, start, 20);
        let mut rng = ChaCha8Rng::seed_from_u64(42);
        let n = 20_000;
        let (mut hits, mut steps) = (0usize, 0usize);
        for _ in 0..n {
            let r = rollout(&task, &world, &policy, start, 20, &mut rng);
            for s in &r.steps {
                if let Some(o) = s.outcome {
                    assert_eq!(successor(&task, s.state, s.action, o), s.next);
                }
            }
            match r.end {
                RolloutEnd::Goal => {
                    assert_eq!(r.final_state(), goal);
                    hits += 1;
                    steps += r.steps.len();
                }
                RolloutEnd::Invalid => assert_eq!(r.final_state(), task.invalid_state()),
                RolloutEnd::OutOfSteps => assert_eq!(r.steps.len(), 20),
            }
        }
        let p = exact.success();
        let rate = hits as f64 / n as f64;
        assert!(
            (rate - p).abs() < 5.0 * (p * (1.0 - p) / n as f64).sqrt(),
            "{name}: sampled {rate}, exact {p}"
        );
        let mean = steps as f64 / hits as f64;
        let want = exact.mean_steps_given_success().unwrap();
        assert!(
            (mean - want).abs() < 0.05,
            "{name}: mean steps {mean} vs {want}"
        );
    }
}

#[test]
fn the_quirk_makes_a_right_tap_with_the_left_occupied_useless() {
    let (task, world, mut policy) = setup();
    let start = task.parse_state("(Box, ball)").unwrap();
    policy[start] = task.action_index("TpR").unwrap();
    let t = goal_time(&task, &world, &policy, start, 50);
    assert_eq!(t.success(), 0.0, "the blocked tap never moves the ball");
    let r = rollout(
        &task,
        &world,
        &policy,
        start,
        7,
        &mut ChaCha8Rng::seed_from_u64(1),
    );
    assert_eq!(r.end, RolloutEnd::OutOfSteps);
    assert!(r.steps.iter().all(|s| s.outcome == Some(SlotOutcome::Same)));
}
