//! The Fig. 9 demonstration protocol (docs/modelling.md) on Table I's Demo1 sets: shape of a
//! trial, in-set actions without errors, and the error rate and the uniform choice of the
//! replacement action checked by counting over many draws.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use taskmodel::*;

fn sets() -> (Task, ActionSets) {
    let task = crate::common::recycling();
    let demos = DemoTable::from_yaml(crate::common::DEMOS_YAML, "demos.yaml", &task).unwrap();
    let sets = demos.optimal_sets();
    (task, sets)
}

#[test]
fn error_free_trial_is_three_optimal_policies_over_the_fifteen_states() {
    let (task, sets) = sets();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let pairs = sets.noisy_demonstration(3, 0.0, 6, &mut rng).unwrap();
    assert_eq!(pairs.len(), 45);
    let states: Vec<usize> = (0..task.num_states())
        .filter(|&x| sets.sets[x].is_some())
        .collect();
    assert_eq!(states.len(), 15);
    for (k, chunk) in pairs.chunks(15).enumerate() {
        let seen: Vec<usize> = chunk.iter().map(|p| p.state).collect();
        assert_eq!(seen, states, "pass {k} visits every state once, in order");
    }
    for p in &pairs {
        assert!(!p.is_error());
        assert!(sets.contains(p.state, p.action));
    }
}

#[test]
fn ties_are_broken_uniformly_and_errors_happen_at_the_declared_rate() {
    let (task, sets) = sets();
    let ball_ball = task.parse_state("(Ball, Ball)").unwrap();
    let (tcl, tcr) = (
        task.action_index("TcL").unwrap(),
        task.action_index("TcR").unwrap(),
    );
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let (mut errors, mut total) = (0usize, 0usize);
    let (mut left, mut right) = (0usize, 0usize);
    let mut replacement = [0usize; 6];
    let eps = 0.2;
    for _ in 0..2000 {
        for p in sets.noisy_demonstration(3, eps, 6, &mut rng).unwrap() {
            total += 1;
            if p.state == ball_ball {
                if p.intended == tcl {
                    left += 1;
                } else if p.intended == tcr {
                    right += 1;
                } else {
                    panic!("intended action outside the set");
                }
            }
            if p.is_error() {
                errors += 1;
                if p.intended == tcl {
                    replacement[p.action] += 1;
                }
            }
        }
    }
    // Binomial standard errors: the rate over 90,000 pairs, the tie split over 6,000.
    let rate = errors as f64 / total as f64;
    assert!(
        (rate - eps).abs() < 5.0 * (eps * (1.0 - eps) / total as f64).sqrt(),
        "{rate}"
    );
    let split = left as f64 / (left + right) as f64;
    assert!(
        (split - 0.5).abs() < 5.0 * (0.25 / (left + right) as f64).sqrt(),
        "{split}"
    );
    // Replacements of TcL never give TcL back and spread evenly over the other five.
    assert_eq!(replacement[tcl], 0);
    let n: usize = replacement.iter().sum();
    for (a, &c) in replacement.iter().enumerate() {
        if a != tcl {
            let f = c as f64 / n as f64;
            assert!(
                (f - 0.2).abs() < 5.0 * (0.16 / n as f64).sqrt(),
                "action {a}: {f}"
            );
        }
    }
}

#[test]
fn every_pair_is_an_error_at_rate_one_and_bad_settings_are_named() {
    let (_, sets) = sets();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let pairs = sets.noisy_demonstration(2, 1.0, 6, &mut rng).unwrap();
    assert!(pairs.iter().all(NoisyPair::is_error));
    let e = sets.noisy_demonstration(1, 1.5, 6, &mut rng).unwrap_err();
    assert!(e.to_string().contains("error_rate"), "{e}");
    let e = sets.noisy_demonstration(1, 0.1, 3, &mut rng).unwrap_err();
    assert!(e.to_string().contains("n_actions"), "{e}");
}

#[test]
fn the_uniform_error_model_draws_exactly_the_pairs_of_the_plain_protocol() {
    let (_, sets) = sets();
    for seed in 0..20 {
        let plain = sets
            .noisy_demonstration(3, 0.3, 6, &mut ChaCha8Rng::seed_from_u64(seed))
            .unwrap();
        let with = sets
            .noisy_demonstration_with(
                3,
                0.3,
                6,
                ErrorModel::Uniform,
                &mut ChaCha8Rng::seed_from_u64(seed),
            )
            .unwrap();
        assert_eq!(plain, with);
    }
}

#[test]
fn weighted_errors_follow_the_weights_and_never_pick_an_unweighted_action() {
    let (task, sets) = sets();
    // Touch is mistaken for Tap 3 times as often as for Grasp, on the same slot; Tap and
    // Grasp are never mistaken (their rows have no weight off the diagonal).
    let n = 6;
    let mut weights = vec![vec![0.0; n]; n];
    for (a, row) in weights.iter_mut().enumerate() {
        let act = &task.actions()[a];
        if task.primitives()[act.primitive].name != "Touch" {
            row[a] = 5.0; // the diagonal is ignored
            continue;
        }
        for (b, other) in task.actions().iter().enumerate() {
            if other.slot == act.slot {
                match task.primitives()[other.primitive].name.as_str() {
                    "Tap" => row[b] = 3.0,
                    "Grasp" => row[b] = 1.0,
                    _ => {}
                }
            }
        }
    }
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let (mut touches, mut errors, mut to_tap) = (0usize, 0usize, 0usize);
    for _ in 0..3000 {
        for p in sets
            .noisy_demonstration_with(3, 0.25, n, ErrorModel::Weighted(&weights), &mut rng)
            .unwrap()
        {
            let intended = &task.actions()[p.intended];
            let is_touch = task.primitives()[intended.primitive].name == "Touch";
            if !is_touch {
                assert!(!p.is_error(), "only touches can be replaced here");
                continue;
            }
            touches += 1;
            if p.is_error() {
                errors += 1;
                let told = &task.actions()[p.action];
                assert_eq!(told.slot, intended.slot, "errors stay on the slot");
                if task.primitives()[told.primitive].name == "Tap" {
                    to_tap += 1;
                }
            }
        }
    }
    let rate = errors as f64 / touches as f64;
    assert!(
        (rate - 0.25).abs() < 5.0 * (0.25 * 0.75 / touches as f64).sqrt(),
        "{rate}"
    );
    let tap_share = to_tap as f64 / errors as f64;
    assert!(
        (tap_share - 0.75).abs() < 5.0 * (0.75 * 0.25 / errors as f64).sqrt(),
        "{tap_share}"
    );
}

#[test]
fn a_malformed_replacement_matrix_is_named() {
    let (_, sets) = sets();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let short = vec![vec![0.0; 6]; 5];
    let e = sets
        .noisy_demonstration_with(1, 0.1, 6, ErrorModel::Weighted(&short), &mut rng)
        .unwrap_err()
        .to_string();
    assert!(e.contains("error_model") && e.contains("5 rows"), "{e}");
    let mut negative = vec![vec![0.0; 6]; 6];
    negative[2][3] = -1.0;
    let e = sets
        .noisy_demonstration_with(1, 0.1, 6, ErrorModel::Weighted(&negative), &mut rng)
        .unwrap_err()
        .to_string();
    assert!(e.contains("row 2 holds weight -1"), "{e}");
}
