//! Experimentation: the count model's posterior mean by hand, value loss against hand-solved
//! values, and the loop itself: a prior model that makes the robot prefer the worse action
//! is corrected by acting, until the policy is optimal in the true world (checked by value
//! iteration there); and with random actions the estimate converges to the world.

use irl::{
    CountModel, ExperimentConfig, Mdp, ModelLearner, experiment, experiment_with, value_loss,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// States: 0 start, 1 goal (absorbing), 2 failure (absorbing). From 0, action 0 reaches the
/// goal with probability `p0`, action 1 with `p1`; the rest fails.
fn chain(p0: f64, p1: f64) -> Mdp {
    let row = |p: f64| vec![0.0, p, 1.0 - p];
    let stay = |x: usize| {
        let mut r = vec![0.0; 3];
        r[x] = 1.0;
        r
    };
    Mdp::new(
        0.9,
        vec![
            vec![row(p0), stay(1), stay(2)],
            vec![row(p1), stay(1), stay(2)],
        ],
    )
    .unwrap()
}

const REWARD: [f64; 3] = [0.0, 1.0, -1.0];

#[test]
fn the_count_model_is_the_dirichlet_posterior_mean() {
    let prior = chain(0.5, 0.5);
    let mut m = CountModel::new(prior, 2.0).unwrap();
    for _ in 0..3 {
        m.observe(0, 0, 1);
    }
    assert_eq!(m.visits(0, 0), 3.0);
    let e = m.estimate().unwrap();
    // (2 * 0.5 + 3) / (2 + 3) = 0.8 to the goal, (2 * 0.5) / 5 = 0.2 to failure.
    assert!((e.p(0, 0, 1) - 0.8).abs() < 1e-15);
    assert!((e.p(0, 0, 2) - 0.2).abs() < 1e-15);
    // Rows never observed keep the prior.
    assert_eq!(e.p(1, 0, 1), 0.5);
    assert!(CountModel::new(chain(0.5, 0.5), 0.0).is_err());
}

#[test]
fn value_loss_matches_hand_solved_values() {
    let world = chain(0.9, 0.5);
    // V(goal) = 1 / (1 - 0.9) = 10, V(fail) = -10; V(start | a) = 0 + 0.9 (p 10 - (1-p) 10).
    let v = |p: f64| 0.9 * (10.0 * p - 10.0 * (1.0 - p));
    let loss = value_loss(&world, &REWARD, &[1, 0, 0], &[0]).unwrap();
    assert!((loss - (v(0.9) - v(0.5))).abs() < 1e-9, "{loss}");
    assert!(value_loss(&world, &REWARD, &[0, 0, 0], &[0]).unwrap().abs() < 1e-9);
}

#[test]
fn acting_corrects_a_model_that_prefers_the_worse_action() {
    let world = chain(0.9, 0.5);
    let wrong = chain(0.1, 0.5);
    let config = ExperimentConfig {
        episodes: 200,
        max_steps: 5,
        epsilon: 0.2,
        prior_strength: 2.0,
    };
    let terminal = [false, true, true];
    let best = world
        .value_iteration(&REWARD, 1e-12, 10_000)
        .unwrap()
        .policy;
    assert_eq!(best[0], 0);
    for seed in 0..10 {
        let log = experiment(
            &world,
            &wrong,
            &REWARD,
            &terminal,
            &[0],
            &config,
            &mut ChaCha8Rng::seed_from_u64(seed),
        )
        .unwrap();
        assert_eq!(log.policies.len(), 201);
        assert_eq!(log.policies[0][0], 1, "the wrong model prefers action 1");
        let last = log.policies.last().unwrap();
        assert_eq!(
            last[0], best[0],
            "seed {seed}: experimentation found the better action"
        );
        assert!(value_loss(&world, &REWARD, last, &[0]).unwrap().abs() < 1e-9);
        assert!(
            log.steps.iter().all(|&s| s == 1),
            "every episode ends after one action"
        );
    }
    // An accurate model starts right and ends right (unlucky failures may flip it for a while).
    let log = experiment(
        &world,
        &world,
        &REWARD,
        &terminal,
        &[0],
        &config,
        &mut ChaCha8Rng::seed_from_u64(3),
    )
    .unwrap();
    assert_eq!(
        (log.policies[0][0], log.policies.last().unwrap()[0]),
        (0, 0)
    );
}

#[test]
fn random_actions_make_the_estimate_converge_to_the_world() {
    let world = chain(0.7, 0.2);
    let mut m = CountModel::new(chain(0.5, 0.5), 1.0).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    use rand::RngExt;
    for _ in 0..20_000 {
        let a = rng.random_range(0..2);
        let u: f64 = rng.random();
        let y = if u < world.p(a, 0, 1) { 1 } else { 2 };
        m.observe(0, a, y);
    }
    let e = m.estimate().unwrap();
    for a in 0..2 {
        let n = m.visits(0, a);
        let p = world.p(a, 0, 1);
        assert!((e.p(a, 0, 1) - p).abs() < 5.0 * (p * (1.0 - p) / n).sqrt() + 1.0 / n);
    }
}

#[test]
fn bad_settings_are_named() {
    let world = chain(0.9, 0.5);
    let config = ExperimentConfig {
        episodes: 1,
        max_steps: 1,
        epsilon: 1.5,
        prior_strength: 1.0,
    };
    let e = experiment(
        &world,
        &world,
        &REWARD,
        &[false, true, true],
        &[0],
        &config,
        &mut ChaCha8Rng::seed_from_u64(1),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("`epsilon` = 1.5"), "{e}");
    let config = ExperimentConfig {
        epsilon: 0.1,
        ..config
    };
    let e = experiment(
        &world,
        &world,
        &REWARD,
        &[false, true],
        &[0],
        &config,
        &mut ChaCha8Rng::seed_from_u64(1),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("`terminal` = 2 flags"), "{e}");
}

/// A learner that records what it is told and gives the world's model after every third
/// episode only.
struct Recorder {
    seen: Vec<(usize, usize, usize)>,
    episodes: Vec<usize>,
    world: Mdp,
}

impl ModelLearner for Recorder {
    fn observe(&mut self, x: usize, a: usize, y: usize) -> Result<(), irl::ExploreError> {
        self.seen.push((x, a, y));
        Ok(())
    }

    fn model_after(&mut self, episode: usize) -> Result<Option<&Mdp>, irl::ExploreError> {
        self.episodes.push(episode);
        Ok(episode.is_multiple_of(3).then_some(&self.world))
    }
}

#[test]
fn the_loop_with_any_learner_is_the_count_models_loop_when_given_one() {
    let world = chain(0.9, 0.5);
    let wrong = chain(0.1, 0.5);
    let config = ExperimentConfig {
        episodes: 40,
        max_steps: 5,
        epsilon: 0.3,
        prior_strength: 2.0,
    };
    let terminal = [false, true, true];
    let plain = experiment(
        &world,
        &wrong,
        &REWARD,
        &terminal,
        &[0],
        &config,
        &mut ChaCha8Rng::seed_from_u64(5),
    )
    .unwrap();
    let mut counts = CountModel::new(wrong.clone(), 2.0).unwrap();
    let with = experiment_with(
        &world,
        &wrong,
        &mut counts,
        &REWARD,
        &terminal,
        &[0],
        &config,
        &mut ChaCha8Rng::seed_from_u64(5),
    )
    .unwrap();
    assert_eq!(plain, with);

    // A learner that gives a model every third episode: the policy changes only then, and it
    // is told every step (one per episode here: the start state is left in one action).
    let mut rec = Recorder {
        seen: Vec::new(),
        episodes: Vec::new(),
        world: world.clone(),
    };
    let log = experiment_with(
        &world,
        &wrong,
        &mut rec,
        &REWARD,
        &terminal,
        &[0],
        &config,
        &mut ChaCha8Rng::seed_from_u64(5),
    )
    .unwrap();
    assert_eq!(rec.episodes, (1..=40).collect::<Vec<_>>());
    assert_eq!(rec.seen.len(), log.steps.iter().sum::<usize>());
    assert!(rec.seen.iter().all(|&(x, _, y)| x == 0 && y != 0));
    assert_eq!(
        log.policies[1][0], 1,
        "no model after episode 1: the wrong policy stays"
    );
    assert_eq!(log.policies[2][0], 1);
    assert_eq!(log.policies[3][0], 0, "the world's model after episode 3");
}
