//! Shared plumbing of the task stages: typed inputs (task, demonstration table, transition
//! tensor, affordance network) read with errors that name the input and its source, the
//! BIRL settings every learning stage shares, one BIRL run turned into a learned policy with
//! its tie sets, and the names used in tables.

use bayesnet::Network;
use engine::{StageContext, StageError};
use irl::{BirlConfig, Mdp, policy_walk};
use rand::Rng;
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use taskmodel::{DemoTable, Task, TransitionTensor};

/// Actions whose Q-value is within this of the best count as tied (docs/modelling.md §5, ties).
pub const DEFAULT_TIE_TOL: f64 = 1e-6;

pub(crate) fn default_eta() -> f64 {
    5.0
}
pub(crate) fn default_gamma() -> f64 {
    0.9
}
pub(crate) fn default_rmax() -> f64 {
    1.0
}
pub(crate) fn default_delta() -> f64 {
    0.1
}
pub(crate) fn default_steps() -> usize {
    3000
}
pub(crate) fn default_tie_tol() -> f64 {
    DEFAULT_TIE_TOL
}

/// The BIRL settings of docs/modelling.md §5, as every learning stage records them in its outputs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BirlSettings {
    /// Confidence in the demonstrator (softmax inverse temperature on Q).
    pub eta: f64,
    /// Discount.
    pub gamma: f64,
    /// Rewards live in `[-rmax, rmax]^|X|`.
    pub rmax: f64,
    /// Reward grid step.
    pub delta: f64,
    /// PolicyWalk proposals.
    pub steps: usize,
    /// Climb from the best visited reward to a local likelihood maximum (irl's
    /// `refine_map`); off in the paper's protocol.
    #[serde(default)]
    pub refine_map: bool,
}

impl BirlSettings {
    pub fn config(&self) -> BirlConfig {
        BirlConfig {
            eta: self.eta,
            rmax: self.rmax,
            delta: self.delta,
            steps: self.steps,
            refine_map: self.refine_map,
            ..BirlConfig::default()
        }
    }
}

impl Default for BirlSettings {
    fn default() -> Self {
        BirlSettings {
            eta: default_eta(),
            gamma: default_gamma(),
            rmax: default_rmax(),
            delta: default_delta(),
            steps: default_steps(),
            refine_map: false,
        }
    }
}

/// `input `name` (source)` for messages.
pub(crate) fn describe_input(ctx: &StageContext<'_>, name: &str) -> String {
    format!(
        "input `{name}` ({})",
        ctx.input_source(name).unwrap_or("unconnected")
    )
}

pub(crate) fn input_error(
    ctx: &StageContext<'_>,
    name: &str,
    e: impl std::fmt::Display,
) -> StageError {
    StageError::new(format!("{}: {e}", describe_input(ctx, name)))
}

/// A single input as UTF-8 text.
pub(crate) fn input_text<'a>(ctx: &'a StageContext<'_>, name: &str) -> Result<&'a str, StageError> {
    let bytes = ctx.input(name)?;
    std::str::from_utf8(bytes).map_err(|e| input_error(ctx, name, format!("not UTF-8 text: {e}")))
}

/// The task declaration (`datasets/recycling/task.yaml`).
pub(crate) fn read_task(ctx: &StageContext<'_>, name: &str) -> Result<Task, StageError> {
    let source = ctx.input_source(name).unwrap_or(name).to_string();
    Task::from_yaml(input_text(ctx, name)?, &source).map_err(|e| input_error(ctx, name, e))
}

/// The demonstration table (`datasets/recycling/demos.yaml`), checked against `task`.
pub(crate) fn read_demos(
    ctx: &StageContext<'_>,
    name: &str,
    task: &Task,
) -> Result<DemoTable, StageError> {
    let source = ctx.input_source(name).unwrap_or(name).to_string();
    DemoTable::from_yaml(input_text(ctx, name)?, &source, task)
        .map_err(|e| input_error(ctx, name, e))
}

/// Marker types naming the decodings below in the run's cache of decoded inputs.
struct TaskYaml;
struct DemosYaml;
struct TensorJson;

/// [`read_task`], decoded once per run for every instance whose input holds the same bytes
/// (see `engine::memo`).
pub(crate) fn shared_task(ctx: &StageContext<'_>, name: &str) -> Result<Arc<Task>, StageError> {
    ctx.decoded::<TaskYaml, _>(&[name], |ctx| read_task(ctx, name))
}

/// [`read_demos`] checked against the task of input `task`, decoded once per run.
pub(crate) fn shared_demos(
    ctx: &StageContext<'_>,
    name: &str,
    task: &str,
) -> Result<Arc<DemoTable>, StageError> {
    ctx.decoded::<DemosYaml, _>(&[name, task], |ctx| {
        let task: Arc<Task> = shared_task(ctx, task)?;
        read_demos(ctx, name, &task)
    })
}

/// [`read_tensor`] checked against the task of input `task`, decoded once per run.
pub(crate) fn shared_tensor(
    ctx: &StageContext<'_>,
    name: &str,
    task: &str,
) -> Result<Arc<TransitionTensor>, StageError> {
    ctx.decoded::<TensorJson, _>(&[name, task], |ctx| {
        let task: Arc<Task> = shared_task(ctx, task)?;
        read_tensor(ctx, name, &task)
    })
}

/// A network in the `bayesnet::Network` JSON form.
pub(crate) fn read_network(ctx: &StageContext<'_>, name: &str) -> Result<Network, StageError> {
    Network::from_json(input_text(ctx, name)?).map_err(|e| input_error(ctx, name, e))
}

/// The transition tensor written by `extract_transitions`, checked to belong to `task`.
pub(crate) fn read_tensor(
    ctx: &StageContext<'_>,
    name: &str,
    task: &Task,
) -> Result<TransitionTensor, StageError> {
    let tensor = TransitionTensor::from_json(input_text(ctx, name)?)
        .map_err(|e| input_error(ctx, name, e))?;
    check_tensor(&tensor, task).map_err(|e| input_error(ctx, name, e))?;
    Ok(tensor)
}

/// The tensor's state and action names are the task's, in the task's order.
pub fn check_tensor(tensor: &TransitionTensor, task: &Task) -> Result<(), String> {
    let (states, actions) = (task.state_names(), task.action_names());
    if tensor.states != states {
        return Err(format!(
            "the tensor's states ({}) are not the task `{}`'s ({})",
            tensor.states.join(", "),
            task.name(),
            states.join(", ")
        ));
    }
    if tensor.actions != actions {
        return Err(format!(
            "the tensor's actions ({}) are not the task `{}`'s ({})",
            tensor.actions.join(", "),
            task.name(),
            actions.join(", ")
        ));
    }
    Ok(())
}

/// The MDP the learner plans in: the tensor with discount `gamma`.
pub fn mdp_of(tensor: &TransitionTensor, gamma: f64) -> Result<Mdp, StageError> {
    Mdp::new(gamma, tensor.p.clone()).map_err(|e| StageError::new(format!("model MDP: {e}")))
}

/// A policy learned by one BIRL run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Learned {
    /// Greedy action per state (first-index tie-break), the one that is scored.
    pub policy: Vec<usize>,
    /// Every action within the tie tolerance of the best, per state.
    pub ties: Vec<Vec<usize>>,
    /// The MAP reward.
    pub reward: Vec<f64>,
    pub log_likelihood: f64,
    pub acceptance_rate: f64,
}

/// PolicyWalk on `pairs` with `settings`; the MAP reward's greedy policy and tie sets.
pub fn learn<R: Rng + ?Sized>(
    mdp: &Mdp,
    pairs: &[(usize, usize)],
    settings: &BirlSettings,
    tie_tol: f64,
    rng: &mut R,
) -> Result<Learned, StageError> {
    if !(tie_tol.is_finite() && tie_tol >= 0.0) {
        return Err(StageError::new(format!(
            "param `tie_tol` = {tie_tol}: expected a finite number >= 0"
        )));
    }
    let result = policy_walk(mdp, pairs, &settings.config(), rng)
        .map_err(|e| StageError::new(format!("BIRL: {e}")))?;
    Ok(Learned {
        policy: result.map_policy,
        ties: result.map_q.optimal_action_sets(tie_tol),
        reward: result.map_reward,
        log_likelihood: result.map_log_likelihood,
        acceptance_rate: result.acceptance_rate,
    })
}

/// Checks the discount before anything is built from it.
pub(crate) fn check_gamma(gamma: f64) -> Result<(), StageError> {
    if (0.0..1.0).contains(&gamma) {
        Ok(())
    } else {
        Err(StageError::new(format!(
            "param `gamma` = {gamma}: expected a discount in [0, 1)"
        )))
    }
}

/// "TcL, TcR" for a set of action indices; "–" for an empty one.
pub fn action_list(task: &Task, actions: &[usize]) -> String {
    if actions.is_empty() {
        return "–".to_string();
    }
    actions
        .iter()
        .map(|&a| task.actions()[a].name.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

/// A seed per repetition, derived from the stage's own seed (independent streams).
pub fn repetition_seed(stage_seed: u64, index: usize) -> u64 {
    engine::seed::derive(stage_seed, &format!("repetition {index}"))
}

/// The `tensor` input every BIRL experiment takes: the extracted model.
pub const TENSOR_INPUT: engine::InputSpec = engine::InputSpec {
    name: "tensor",
    many: false,
    optional: false,
    doc: "the model P[a][x][y] (extract_transitions.tensor)",
};

/// The `task` input every BIRL experiment takes.
pub const TASK_INPUT: engine::InputSpec = engine::InputSpec {
    name: "task",
    many: false,
    optional: false,
    doc: "task declaration (datasets/recycling/task.yaml)",
};
