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

use crate::mdp::{Mdp, MdpError, PolicyWorkspace};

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
    /// (nothing the learner knows changed, or it re-estimates less often). The model is
    /// the learner's own (it may keep it and update it in place for the next episode).
    fn model_after(&mut self, episode: usize) -> Result<Option<&Mdp>, ExploreError>;
}

impl ModelLearner for CountModel {
    fn observe(&mut self, x: usize, a: usize, y: usize) -> Result<(), ExploreError> {
        CountModel::observe(self, x, a, y);
        Ok(())
    }

    /// The posterior-mean model after every episode, or None after an episode that
    /// observed nothing once there is one: policy iteration warm-started from its own
    /// result on the same model returns that result, so replanning would change nothing.
    fn model_after(&mut self, _episode: usize) -> Result<Option<&Mdp>, ExploreError> {
        if self.current.is_some() && self.changed.is_empty() {
            return Ok(None);
        }
        Ok(Some(self.posterior()?))
    }
}

fn setting(field: &'static str, value: impl ToString, expected: impl Into<String>) -> ExploreError {
    ExploreError::Setting {
        field,
        value: value.to_string(),
        expected: expected.into(),
    }
}

/// Transition counts on top of a prior model, and the posterior-mean model they give, kept
/// up to date row by row.
#[derive(Debug, Clone, PartialEq)]
pub struct CountModel {
    prior: Mdp,
    strength: f64,
    /// `counts[(a * n + x) * n + y]`.
    counts: Vec<f64>,
    /// The posterior mean as of the last [`CountModel::posterior`] (None before the first).
    current: Option<Mdp>,
    /// Rows `a * n + x` observed since then, each once (`observed[row]` says which).
    changed: Vec<usize>,
    observed: Vec<bool>,
    /// One row's estimate, before it is checked into `current`.
    scratch: Vec<f64>,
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
        let (n, m) = (prior.n_states(), prior.n_actions());
        Ok(CountModel {
            prior,
            strength,
            counts: vec![0.0; m * n * n],
            current: None,
            changed: Vec::new(),
            observed: vec![false; m * n],
            scratch: vec![0.0; n],
        })
    }

    /// One observed transition `x --a--> y`.
    pub fn observe(&mut self, x: usize, a: usize, y: usize) {
        let n = self.prior.n_states();
        let row = a * n + x;
        self.counts[row * n + y] += 1.0;
        if !self.observed[row] {
            self.observed[row] = true;
            self.changed.push(row);
        }
    }

    /// Transitions observed from `x` under `a`.
    pub fn visits(&self, x: usize, a: usize) -> f64 {
        let n = self.prior.n_states();
        self.counts[(a * n + x) * n..(a * n + x + 1) * n]
            .iter()
            .sum()
    }

    /// The posterior-mean model (same discount as the prior), built anew.
    pub fn estimate(&self) -> Result<Mdp, MdpError> {
        let (n, m) = (self.prior.n_states(), self.prior.n_actions());
        let mut p = vec![0.0; m * n * n];
        for (row, out) in p.chunks_exact_mut(n).enumerate() {
            self.posterior_row(row, out);
        }
        Mdp::from_flat(n, m, self.prior.gamma(), p)
    }

    /// The posterior-mean model, the same bits as [`CountModel::estimate`]: built whole the
    /// first time, then only the rows observed since the last call are recomputed (a row
    /// depends on its own counts only) and checked (every other row passed the check
    /// before), in the order [`Mdp::from_flat`] checks them, so a bad row gives the error
    /// a whole build would.
    pub fn posterior(&mut self) -> Result<&Mdp, MdpError> {
        let mut model = match self.current.take() {
            Some(model) => model,
            None => self.estimate()?,
        };
        let updated = self.update_changed_rows(&mut model);
        if updated.is_ok() {
            self.forget_changes();
        }
        let model = self.current.insert(model);
        updated.map(|()| &*model)
    }

    /// Recomputes and checks the rows observed since the last [`CountModel::posterior`] in
    /// ascending order (after a whole build they are already right; recomputing them gives
    /// the same bits).
    fn update_changed_rows(&mut self, model: &mut Mdp) -> Result<(), MdpError> {
        self.changed.sort_unstable();
        let n = self.prior.n_states();
        let mut out = std::mem::take(&mut self.scratch);
        let mut updated = Ok(());
        for &row in &self.changed {
            self.posterior_row(row, &mut out);
            updated = model.set_row(row / n, row % n, &out);
            if updated.is_err() {
                break;
            }
        }
        self.scratch = out;
        updated
    }

    fn forget_changes(&mut self) {
        for &row in &self.changed {
            self.observed[row] = false;
        }
        self.changed.clear();
    }

    /// Row `a * n + x` of the posterior mean:
    /// `(strength · P₀(y | x, a) + n(x, a, y)) / (strength + n(x, a))`, renormalised.
    fn posterior_row(&self, row: usize, out: &mut [f64]) {
        let n = self.prior.n_states();
        let (a, x) = (row / n, row % n);
        let counts = &self.counts[row * n..(row + 1) * n];
        let seen: f64 = counts.iter().sum();
        let z = self.strength + seen;
        for ((v, &p), &c) in out.iter_mut().zip(self.prior.row(a, x)).zip(counts) {
            *v = (self.strength * p + c) / z;
        }
        // Renormalise away rounding so the row passes Mdp's check exactly.
        let s: f64 = out.iter().sum();
        out.iter_mut().for_each(|v| *v /= s);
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
    let mut workspace = PolicyWorkspace::default();
    let mut policy = vec![0; world.n_states()];
    initial.policy_iteration_in(reward, &mut policy, &mut workspace)?;
    let mut log = ExperimentLog {
        policies: Vec::with_capacity(config.episodes + 1),
        steps: Vec::with_capacity(config.episodes),
    };
    log.policies.push(policy.clone());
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
            model.policy_iteration_in(reward, &mut policy, &mut workspace)?;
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

#[cfg(test)]
mod tests {
    //! The loop against the one it replaced, kept here as the reference: a nested-`Vec`
    //! posterior built whole after every episode and checked by [`Mdp::new`], and policy
    //! iteration by nalgebra's LU with freshly allocated matrices.
    use super::*;
    use nalgebra::DVector;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn reference_estimate(m: &CountModel) -> Result<Mdp, MdpError> {
        let (n, actions) = (m.prior.n_states(), m.prior.n_actions());
        let mut p = vec![vec![vec![0.0; n]; n]; actions];
        for (a, pa) in p.iter_mut().enumerate() {
            for (x, row) in pa.iter_mut().enumerate() {
                let z = m.strength + m.visits(x, a);
                for (y, v) in row.iter_mut().enumerate() {
                    *v = (m.strength * m.prior.p(a, x, y) + m.counts[(a * n + x) * n + y]) / z;
                }
                let s: f64 = row.iter().sum();
                row.iter_mut().for_each(|v| *v /= s);
            }
        }
        Mdp::new(m.prior.gamma(), p)
    }

    fn reference_policy_iteration(
        mdp: &Mdp,
        r: &[f64],
        mut policy: Vec<usize>,
    ) -> Result<Vec<usize>, MdpError> {
        let (n, actions) = (mdp.n_states(), mdp.n_actions());
        let tol = crate::mdp::improvement_tol(mdp.gamma(), r);
        loop {
            let v = mdp
                .policy_system(&policy)
                .lu()
                .solve(&DVector::from_column_slice(r))
                .ok_or(MdpError::Singular)?;
            if v.iter().any(|x| !x.is_finite()) {
                return Err(MdpError::Singular);
            }
            let mut q = vec![0.0; n * actions];
            for x in 0..n {
                for a in 0..actions {
                    let expected: f64 =
                        mdp.row(a, x).iter().zip(v.iter()).map(|(p, v)| p * v).sum();
                    q[x * actions + a] = r[x] + mdp.gamma() * expected;
                }
            }
            let q = crate::QValues::from_row_major(n, actions, q).expect("n x m values");
            let mut changed = false;
            for (x, current) in policy.iter_mut().enumerate() {
                let (row, best) = (q.row(x), q.max(x));
                if best > row[*current] + tol {
                    *current = row.iter().position(|&q| q == best).unwrap_or(*current);
                    changed = true;
                }
            }
            if !changed {
                return Ok(policy);
            }
        }
    }

    fn reference_experiment(
        world: &Mdp,
        initial: &Mdp,
        reward: &[f64],
        terminal: &[bool],
        starts: &[usize],
        config: &ExperimentConfig,
        rng: &mut ChaCha8Rng,
    ) -> Result<ExperimentLog, ExploreError> {
        let mut model = CountModel::new(initial.clone(), config.prior_strength)?;
        let mut policy = reference_policy_iteration(initial, reward, vec![0; world.n_states()])?;
        let mut log = ExperimentLog {
            policies: vec![policy.clone()],
            steps: Vec::new(),
        };
        for _ in 0..config.episodes {
            let mut x = starts[rng.random_range(0..starts.len())];
            let mut taken = 0;
            while !terminal[x] && taken < config.max_steps {
                let a = if rng.random::<f64>() < config.epsilon {
                    rng.random_range(0..world.n_actions())
                } else {
                    policy[x]
                };
                let y = sample(world.row(a, x), x, rng);
                model.observe(x, a, y);
                x = y;
                taken += 1;
            }
            policy = reference_policy_iteration(&reference_estimate(&model)?, reward, policy)?;
            log.policies.push(policy.clone());
            log.steps.push(taken);
        }
        Ok(log)
    }

    /// A random MDP: each row has about `sparsity` of its entries exactly zero (as the
    /// task's models have), never all.
    fn random_mdp(n: usize, m: usize, gamma: f64, sparsity: f64, rng: &mut ChaCha8Rng) -> Mdp {
        let mut p = Vec::with_capacity(m * n * n);
        for _ in 0..m * n {
            let mut row: Vec<f64> = (0..n)
                .map(|_| {
                    if rng.random::<f64>() < sparsity {
                        0.0
                    } else {
                        rng.random::<f64>()
                    }
                })
                .collect();
            row[rng.random_range(0..n)] += 0.5;
            let s: f64 = row.iter().sum();
            p.extend(row.iter().map(|v| v / s));
        }
        Mdp::from_flat(n, m, gamma, p).expect("rows normalised")
    }

    #[test]
    fn the_loop_is_the_reference_loop_bit_for_bit_on_random_worlds() {
        let mut rng = ChaCha8Rng::seed_from_u64(30);
        let mut changed_policies = 0;
        for case in 0..150 {
            let n = rng.random_range(2..24);
            let m = rng.random_range(1..7);
            let gamma = [0.0, 0.5, 0.9, 0.95, 0.99][case % 5];
            let world = random_mdp(n, m, gamma, 0.7, &mut rng);
            let initial = random_mdp(n, m, gamma, 0.5, &mut rng);
            let reward: Vec<f64> = (0..n)
                .map(|_| {
                    if rng.random::<f64>() < 0.3 {
                        0.0
                    } else {
                        rng.random_range(-1.0..1.0)
                    }
                })
                .collect();
            let terminal: Vec<bool> = (0..n).map(|_| rng.random::<f64>() < 0.2).collect();
            let starts: Vec<usize> = (0..n).filter(|_| rng.random::<f64>() < 0.5).collect();
            let starts = if starts.is_empty() { vec![0] } else { starts };
            let config = ExperimentConfig {
                episodes: rng.random_range(1..120),
                max_steps: rng.random_range(0..15),
                epsilon: [0.0, 0.1, 0.5, 1.0][case % 4],
                prior_strength: [0.5, 1.0, 5.0, 50.0][(case / 4) % 4],
            };
            let seed = rng.random::<u64>();
            let ours = experiment(
                &world,
                &initial,
                &reward,
                &terminal,
                &starts,
                &config,
                &mut ChaCha8Rng::seed_from_u64(seed),
            );
            let theirs = reference_experiment(
                &world,
                &initial,
                &reward,
                &terminal,
                &starts,
                &config,
                &mut ChaCha8Rng::seed_from_u64(seed),
            );
            assert_eq!(ours, theirs, "case {case}: n {n}, m {m}, {config:?}");
            if let Ok(log) = ours {
                changed_policies += log.policies.windows(2).filter(|w| w[0] != w[1]).count();
            }
        }
        assert!(
            changed_policies > 100,
            "the worlds made the policy change: {changed_policies} times"
        );
    }

    /// The row-by-row posterior is the whole estimate, bit for bit, after every batch of
    /// observations (including none).
    #[test]
    fn the_posterior_kept_up_to_date_is_the_estimate_built_whole() {
        let mut rng = ChaCha8Rng::seed_from_u64(31);
        let prior = random_mdp(9, 4, 0.9, 0.6, &mut rng);
        let mut model = CountModel::new(prior, 3.0).unwrap();
        for batch in 0..60 {
            for _ in 0..rng.random_range(0..12) {
                model.observe(
                    rng.random_range(0..9),
                    rng.random_range(0..4),
                    rng.random_range(0..9),
                );
            }
            let whole = reference_estimate(&model).unwrap();
            assert_eq!(model.estimate().unwrap(), whole, "batch {batch}");
            assert_eq!(model.posterior().unwrap(), &whole, "batch {batch}");
        }
    }
}
