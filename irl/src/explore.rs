//! Experimentation (the paper's Sec. III: with an inaccurate model the robot "may only be able
//! to determine a sub-optimal policy and will need to resort to experimentation to improve
//! this policy"): a model-based learner that keeps the inferred reward fixed, acts in the
//! world, counts the transitions it sees and replans on its updated model.
//!
//! The model is the posterior mean of a Dirichlet per (action, state) row whose prior is the
//! initial (inaccurate) model with `strength` pseudo-observations:
//! `P̂(y | x, a) = (strength · P₀(y | x, a) + n(x, a, y)) / (strength + n(x, a))`. After each
//! episode the policy is the optimal one for the reward on `P̂` (policy iteration). Episodes
//! start in a state drawn uniformly from `starts`; the robot takes its policy's action, or
//! with probability `epsilon` a uniformly random one (so that it also learns what its policy
//! does not do); an episode ends in a terminal state or after `max_steps` actions.

use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::mdp::{Mdp, MdpError};

/// A bad setting or a model that does not fit the world.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ExploreError {
    #[error("experimentation: `{field}` = {value}: {expected}")]
    Setting {
        field: &'static str,
        value: String,
        expected: String,
    },
    #[error(transparent)]
    Mdp(#[from] MdpError),
    /// The learner could not take an observation in or give its model.
    #[error("experimentation: the model learner: {0}")]
    Learner(String),
}

/// What the robot learns its model with: it is told every transition it sees and, after
/// each episode, gives the model to replan on.
pub trait ModelLearner {
    /// One observed transition `x --a--> y`.
    fn observe(&mut self, x: usize, a: usize, y: usize) -> Result<(), ExploreError>;
    /// The model after episode `episode` (counted from 1), or None to keep the policy
    /// (nothing the learner knows changed, or it re-estimates less often).
    fn model_after(&mut self, episode: usize) -> Result<Option<Mdp>, ExploreError>;
}

impl ModelLearner for CountModel {
    fn observe(&mut self, x: usize, a: usize, y: usize) -> Result<(), ExploreError> {
        CountModel::observe(self, x, a, y);
        Ok(())
    }

    /// The posterior-mean model after every episode.
    fn model_after(&mut self, _episode: usize) -> Result<Option<Mdp>, ExploreError> {
        Ok(Some(self.estimate()?))
    }
}

fn setting(field: &'static str, value: impl ToString, expected: impl Into<String>) -> ExploreError {
    ExploreError::Setting {
        field,
        value: value.to_string(),
        expected: expected.into(),
    }
}

/// Transition counts on top of a prior model.
#[derive(Debug, Clone, PartialEq)]
pub struct CountModel {
    prior: Mdp,
    strength: f64,
    /// `counts[(a * n + x) * n + y]`.
    counts: Vec<f64>,
}

impl CountModel {
    /// No observation yet: the estimate is `prior`. `strength` must be finite and > 0.
    pub fn new(prior: Mdp, strength: f64) -> Result<Self, ExploreError> {
        if !(strength.is_finite() && strength > 0.0) {
            return Err(setting(
                "prior_strength",
                strength,
                "expected a finite number of pseudo-observations > 0",
            ));
        }
        let n = prior.n_states();
        let counts = vec![0.0; prior.n_actions() * n * n];
        Ok(CountModel {
            prior,
            strength,
            counts,
        })
    }

    /// One observed transition `x --a--> y`.
    pub fn observe(&mut self, x: usize, a: usize, y: usize) {
        let n = self.prior.n_states();
        self.counts[(a * n + x) * n + y] += 1.0;
    }

    /// Transitions observed from `x` under `a`.
    pub fn visits(&self, x: usize, a: usize) -> f64 {
        let n = self.prior.n_states();
        self.counts[(a * n + x) * n..(a * n + x + 1) * n]
            .iter()
            .sum()
    }

    /// The posterior-mean model (same discount as the prior).
    pub fn estimate(&self) -> Result<Mdp, MdpError> {
        let (n, m) = (self.prior.n_states(), self.prior.n_actions());
        let mut p = vec![vec![vec![0.0; n]; n]; m];
        for (a, pa) in p.iter_mut().enumerate() {
            for (x, row) in pa.iter_mut().enumerate() {
                let seen = self.visits(x, a);
                let z = self.strength + seen;
                for (y, v) in row.iter_mut().enumerate() {
                    *v = (self.strength * self.prior.p(a, x, y) + self.counts[(a * n + x) * n + y])
                        / z;
                }
                // Renormalise away rounding so the row passes Mdp's check exactly.
                let s: f64 = row.iter().sum();
                row.iter_mut().for_each(|v| *v /= s);
            }
        }
        Mdp::new(self.prior.gamma(), p)
    }
}

/// Settings of [`experiment`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentConfig {
    pub episodes: usize,
    pub max_steps: usize,
    /// Probability of a uniformly random action instead of the policy's.
    pub epsilon: f64,
    /// Pseudo-observations the initial model is worth, per (state, action).
    pub prior_strength: f64,
}

/// The policy after each episode (`policies[0]` is the initial one, before any episode).
#[derive(Debug, Clone, PartialEq)]
pub struct ExperimentLog {
    pub policies: Vec<Vec<usize>>,
    /// Actions taken in each episode.
    pub steps: Vec<usize>,
}

/// Runs the experimentation loop (module doc) and returns the policy after every episode.
/// `world` is where the robot acts (it samples successors from it and never reads it
/// otherwise), `initial` the model it starts from, `terminal` marks states that end an
/// episode.
pub fn experiment<R: Rng + ?Sized>(
    world: &Mdp,
    initial: &Mdp,
    reward: &[f64],
    terminal: &[bool],
    starts: &[usize],
    config: &ExperimentConfig,
    rng: &mut R,
) -> Result<ExperimentLog, ExploreError> {
    check_shape(world, initial, terminal, starts, config)?;
    let mut model = CountModel::new(initial.clone(), config.prior_strength)?;
    experiment_with(
        world, initial, &mut model, reward, terminal, starts, config, rng,
    )
}

/// The experimentation loop with any model learner: `initial` gives the first policy,
/// `learner` is told every transition and gives the model after each episode (the loop of
/// [`experiment`], which uses a [`CountModel`]; `config.prior_strength` is the count
/// model's and is not read here). Draws from `rng` exactly as [`experiment`] does.
#[allow(clippy::too_many_arguments)]
pub fn experiment_with<R: Rng + ?Sized, L: ModelLearner + ?Sized>(
    world: &Mdp,
    initial: &Mdp,
    learner: &mut L,
    reward: &[f64],
    terminal: &[bool],
    starts: &[usize],
    config: &ExperimentConfig,
    rng: &mut R,
) -> Result<ExperimentLog, ExploreError> {
    check_shape(world, initial, terminal, starts, config)?;
    let m = world.n_actions();
    let mut policy = initial.policy_iteration(reward, None)?.policy;
    let mut log = ExperimentLog {
        policies: vec![policy.clone()],
        steps: Vec::with_capacity(config.episodes),
    };
    for episode in 1..=config.episodes {
        let mut x = starts[rng.random_range(0..starts.len())];
        let mut taken = 0;
        while !terminal[x] && taken < config.max_steps {
            let a = if rng.random::<f64>() < config.epsilon {
                rng.random_range(0..m)
            } else {
                policy[x]
            };
            let y = sample(world.row(a, x), x, rng);
            learner.observe(x, a, y)?;
            x = y;
            taken += 1;
        }
        if let Some(model) = learner.model_after(episode)? {
            policy = model.policy_iteration(reward, Some(&policy))?.policy;
        }
        log.policies.push(policy.clone());
        log.steps.push(taken);
    }
    Ok(log)
}

/// The settings and shapes both loops need.
fn check_shape(
    world: &Mdp,
    initial: &Mdp,
    terminal: &[bool],
    starts: &[usize],
    config: &ExperimentConfig,
) -> Result<(), ExploreError> {
    let (n, m) = (world.n_states(), world.n_actions());
    if initial.n_states() != n || initial.n_actions() != m {
        return Err(setting(
            "initial",
            format!(
                "{} states x {} actions",
                initial.n_states(),
                initial.n_actions()
            ),
            format!("the world's shape, {n} states x {m} actions"),
        ));
    }
    if terminal.len() != n {
        return Err(setting(
            "terminal",
            format!("{} flags", terminal.len()),
            format!("one per state ({n})"),
        ));
    }
    if let Some(&x) = starts.iter().find(|&&x| x >= n) {
        return Err(setting("starts", x, format!("states in 0..{n}")));
    }
    if starts.is_empty() {
        return Err(setting("starts", "[]", "at least one start state"));
    }
    if !(0.0..=1.0).contains(&config.epsilon) {
        return Err(setting(
            "epsilon",
            config.epsilon,
            "expected a probability in [0, 1]",
        ));
    }
    Ok(())
}

/// Inverse-CDF draw of one successor (one uniform number).
fn sample<R: Rng + ?Sized>(row: &[f64], fallback: usize, rng: &mut R) -> usize {
    let u: f64 = rng.random();
    let mut acc = 0.0;
    let mut last = fallback;
    for (y, &p) in row.iter().enumerate() {
        if p > 0.0 {
            acc += p;
            last = y;
            if u < acc {
                return y;
            }
        }
    }
    last
}

/// Mean over `scored` states of `V*(x) - V^π(x)` in `world` for `reward`: how much the
/// policy loses against the optimal one, in the reward's units (exact, by LU).
pub fn value_loss(
    world: &Mdp,
    reward: &[f64],
    policy: &[usize],
    scored: &[usize],
) -> Result<f64, MdpError> {
    let best = world.policy_iteration(reward, None)?.values;
    let mine = world.policy_values(policy, reward)?;
    if scored.is_empty() {
        return Ok(0.0);
    }
    Ok(scored.iter().map(|&x| best[x] - mine[x]).sum::<f64>() / scored.len() as f64)
}
