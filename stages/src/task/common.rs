//! Shared plumbing of the task stages: typed inputs (task, demonstration table, transition
//! tensor, affordance network) read with errors that name the input and its source, the
//! BIRL settings every learning stage shares, one BIRL run turned into a learned policy with
//! its tie sets (its chain shared by the run's instances that run the same one), and the
//! names used in tables.

use bayesnet::Network;
use engine::{InputSpec, ParamError, StageContext, StageError};
use irl::{BirlConfig, BirlResult, Mdp, Walk, policy_walk, walk};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::sync::{Arc, OnceLock};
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
/// The demonstration a stage learns from unless told (Demo1, the error-free one).
pub(crate) fn default_demonstration() -> String {
    "Demo1".into()
}

/// The inputs of the stages that learn from one demonstration of the table and score what
/// they learn against its optimal sets (`experimentation_run`, `undemonstrated`,
/// `held_out`).
pub(crate) const DEMONSTRATION_INPUTS: [InputSpec; 3] = LearningInputs::specs(
    "demonstration table (datasets/recycling/demos.yaml): the demonstration and the optimal sets",
);

/// The BIRL settings of docs/modelling.md §5, as every learning stage records them in its outputs.
/// The params a user writes for them are declared once, by [`birl_params!`].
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

/// Declares the params struct of a stage that learns by BIRL: the stage's own fields as
/// written, with the BIRL settings (`eta`, `gamma`, `rmax`, `delta`, `steps`, `refine_map`:
/// their names, defaults and docs, declared here once) in place of the line
/// `..BirlSettings,`, and `fn birl(&self) -> BirlSettings` that gathers them.
///
/// The settings are spelled out as flat fields rather than a `#[serde(flatten)]` member
/// because flattening does not combine with `deny_unknown_fields`: a misspelt param stays
/// an error naming it, and serde's message lists the fields in the order written here.
macro_rules! birl_params {
    (
        $(#[$meta:meta])*
        pub struct $name:ident {
            $( $(#[$before_meta:meta])* pub $before:ident : $before_ty:ty, )*
            ..BirlSettings,
            $( $(#[$after_meta:meta])* pub $after:ident : $after_ty:ty, )*
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, serde::Deserialize)]
        #[serde(deny_unknown_fields)]
        pub struct $name {
            $( $(#[$before_meta])* pub $before: $before_ty, )*
            /// Confidence in the demonstrator (softmax inverse temperature on Q).
            #[serde(default = "crate::task::common::default_eta")]
            pub eta: f64,
            /// Discount.
            #[serde(default = "crate::task::common::default_gamma")]
            pub gamma: f64,
            /// Rewards live in `[-rmax, rmax]^|X|`.
            #[serde(default = "crate::task::common::default_rmax")]
            pub rmax: f64,
            /// Reward grid step.
            #[serde(default = "crate::task::common::default_delta")]
            pub delta: f64,
            /// PolicyWalk proposals.
            #[serde(default = "crate::task::common::default_steps")]
            pub steps: usize,
            /// Refine the MAP reward by coordinate ascent (irl's `refine_map`).
            #[serde(default)]
            pub refine_map: bool,
            $( $(#[$after_meta])* pub $after: $after_ty, )*
        }

        impl $name {
            /// The BIRL settings among these params.
            pub fn birl(&self) -> $crate::task::common::BirlSettings {
                $crate::task::common::BirlSettings {
                    eta: self.eta,
                    gamma: self.gamma,
                    rmax: self.rmax,
                    delta: self.delta,
                    steps: self.steps,
                    refine_map: self.refine_map,
                }
            }
        }
    };
}
pub(crate) use birl_params;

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

    /// The plan-time checks of the settings (see [`crate::limits::birl`]) for a stage that
    /// runs `runs` BIRL runs, counted by the param at `runs_path` if any.
    pub fn validate(&self, runs: u64, runs_path: Option<&str>) -> Vec<ParamError> {
        let mut errors = Vec::new();
        crate::limits::birl(&mut errors, self, runs, runs_path);
        errors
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

/// The inputs every stage that learns from the demonstration table reads: `task`, `demos`
/// and `tensor`, each checked against the task and decoded once per run.
pub(crate) struct LearningInputs {
    pub task: Arc<Task>,
    pub demos: Arc<DemoTable>,
    pub tensor: Arc<TransitionTensor>,
}

impl LearningInputs {
    /// The specs of the inputs [`LearningInputs::read`] reads, `demos` with the stage's doc.
    pub const fn specs(demos_doc: &'static str) -> [InputSpec; 3] {
        [TENSOR_INPUT, TASK_INPUT, InputSpec::one("demos", demos_doc)]
    }

    /// Checks the settings' discount, then reads the inputs.
    pub(crate) fn read(
        ctx: &StageContext<'_>,
        settings: &BirlSettings,
    ) -> Result<Self, StageError> {
        check_gamma(settings.gamma)?;
        Ok(LearningInputs {
            task: shared_task(ctx, "task")?,
            demos: shared_demos(ctx, "demos", "task")?,
            tensor: shared_tensor(ctx, "tensor", "task")?,
        })
    }

    /// The MDP the learner plans in: the model with the settings' discount.
    pub(crate) fn mdp(&self, settings: &BirlSettings) -> Result<Mdp, StageError> {
        mdp_of(&self.tensor, settings.gamma)
    }

    /// The (state, action) pairs of the demonstration named by the param `demonstration`.
    pub(crate) fn demonstration_pairs(
        &self,
        demonstration: &str,
    ) -> Result<Vec<(usize, usize)>, StageError> {
        self.demos
            .pairs(demonstration)
            .map_err(|e| StageError::new(format!("param `demonstration`: {e}")))
    }
}

/// The task declaration (`datasets/recycling/task.yaml`).
pub(crate) fn read_task(ctx: &StageContext<'_>, name: &str) -> Result<Task, StageError> {
    let source = ctx.input_source(name).unwrap_or(name).to_string();
    Task::from_yaml(ctx.input_text(name)?, &source).map_err(|e| ctx.input_error(name, e))
}

/// The demonstration table (`datasets/recycling/demos.yaml`), checked against `task`.
pub(crate) fn read_demos(
    ctx: &StageContext<'_>,
    name: &str,
    task: &Task,
) -> Result<DemoTable, StageError> {
    let source = ctx.input_source(name).unwrap_or(name).to_string();
    DemoTable::from_yaml(ctx.input_text(name)?, &source, task).map_err(|e| ctx.input_error(name, e))
}

/// Marker types naming the decodings below in the run's cache of decoded inputs.
struct TaskYaml;
struct DemosYaml;
struct TensorJson;

/// [`read_task`], decoded once per run for every instance whose input holds the same bytes
/// (see `engine::kind::memo`).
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
    Network::from_json(ctx.input_text(name)?).map_err(|e| ctx.input_error(name, e))
}

/// The transition tensor written by `extract_transitions`, checked to belong to `task`.
pub(crate) fn read_tensor(
    ctx: &StageContext<'_>,
    name: &str,
    task: &Task,
) -> Result<TransitionTensor, StageError> {
    let tensor =
        TransitionTensor::from_json(ctx.input_text(name)?).map_err(|e| ctx.input_error(name, e))?;
    check_tensor(&tensor, task).map_err(|e| ctx.input_error(name, e))?;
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
    check_tie_tol(tie_tol)?;
    let result = policy_walk(mdp, pairs, &settings.config(), rng).map_err(birl_error)?;
    Ok(Learned::from_result(&result, tie_tol))
}

/// Marker type naming the PolicyWalk chains in the run's memo.
struct WalkMemo;

/// A chain from the memo, and where it left the random stream.
struct SharedWalk {
    walk: Walk,
    word_pos: u128,
    /// The walk's result without and with the MAP refinement (`[refine_map as usize]`),
    /// kept by the first instance that asks: the result is a pure function of the walk, the
    /// MDP and the pairs (all in the memo key) and `refine_map`, and instances that share a
    /// chain often want the same one (the 27 members of `experimentation_sensitivity` ask
    /// for each of their 80 chains' refined result; `imitate` and `table1` share chains).
    results: [OnceLock<BirlResult>; 2],
}

impl SharedWalk {
    fn run(
        mdp: &Mdp,
        pairs: &[(usize, usize)],
        config: &BirlConfig,
        mut stream: ChaCha8Rng,
    ) -> Result<Self, StageError> {
        let walk = walk(mdp, pairs, config, &mut stream).map_err(birl_error)?;
        Ok(SharedWalk {
            walk,
            word_pos: stream.get_word_pos(),
            results: Default::default(),
        })
    }

    /// The learned policy under `config`'s `refine_map`.
    fn learned(
        &self,
        mdp: &Mdp,
        pairs: &[(usize, usize)],
        config: &BirlConfig,
        tie_tol: f64,
    ) -> Result<Learned, StageError> {
        let cell = &self.results[usize::from(config.refine_map)];
        let result = match cell.get() {
            Some(result) => result,
            None => {
                // Two instances computing it at once compute the same value; the first
                // stored is kept. Errors are not kept (the next caller gets the same one).
                let result = self
                    .walk
                    .result(mdp, pairs, config.refine_map)
                    .map_err(birl_error)?;
                cell.get_or_init(|| result)
            }
        };
        Ok(Learned::from_result(result, tie_tol))
    }
}

/// [`learn`], with the chain shared across the run's instances through the engine's memo
/// ([`StageContext::memo`]): instances that run the same chain (the same MDP, pairs,
/// settings but `refine_map`, and position in the same random stream) run it once. The MAP
/// refinement is a climb that draws no random number, so the members of a sweep over
/// `refine_map` pay for each chain once; the chain's result under each `refine_map` (the
/// climb and the MAP reward's Q-values) is kept with it, so instances that ask for the same
/// one compute it once. `rng` ends where the chain left it either way, and the result
/// equals [`learn`]'s bit for bit.
pub fn learn_shared(
    ctx: &StageContext<'_>,
    mdp: &Mdp,
    pairs: &[(usize, usize)],
    settings: &BirlSettings,
    tie_tol: f64,
    rng: &mut ChaCha8Rng,
) -> Result<Learned, StageError> {
    check_tie_tol(tie_tol)?;
    let config = settings.config();
    let shared = ctx.memo::<WalkMemo, SharedWalk>(&walk_key(mdp, pairs, &config, rng), || {
        SharedWalk::run(mdp, pairs, &config, rng.clone())
    })?;
    rng.set_word_pos(shared.word_pos);
    shared.learned(mdp, pairs, &config, tie_tol)
}

/// [`learn_shared`] for PolicyWalk runs on `pairs`, run `i` from a fresh stream
/// `ChaCha8Rng::seed_from_u64(seeds[i])`: the learned policies in the order of `seeds`.
/// Through [`StageContext::memo_all`]: two instances that need the same chains at the same
/// time (the members of a sweep over `refine_map` become ready together) split them.
pub fn learn_all(
    ctx: &StageContext<'_>,
    mdp: &Mdp,
    pairs: &[(usize, usize)],
    settings: &BirlSettings,
    tie_tol: f64,
    seeds: &[u64],
) -> Result<Vec<Learned>, StageError> {
    check_tie_tol(tie_tol)?;
    let config = settings.config();
    let keys: Vec<Vec<u8>> = seeds
        .iter()
        .map(|&seed| walk_key(mdp, pairs, &config, &ChaCha8Rng::seed_from_u64(seed)))
        .collect();
    let walks = ctx.memo_all::<WalkMemo, SharedWalk>(&keys, |i| {
        SharedWalk::run(mdp, pairs, &config, ChaCha8Rng::seed_from_u64(seeds[i]))
    })?;
    walks
        .iter()
        .map(|shared| shared.learned(mdp, pairs, &config, tie_tol))
        .collect()
}

/// Everything a PolicyWalk chain depends on, as bytes: the MDP's discount and every
/// transition probability (bits), the pairs, the settings with `refine_map` left out, and the
/// random stream's seed, stream and position.
fn walk_key(mdp: &Mdp, pairs: &[(usize, usize)], config: &BirlConfig, rng: &ChaCha8Rng) -> Vec<u8> {
    let (n, m) = (mdp.n_states(), mdp.n_actions());
    let mut key = Vec::with_capacity(64 + 8 * n * n * m + 16 * pairs.len());
    key.extend_from_slice(b"irl::walk\0");
    for v in [n as u64, m as u64, mdp.gamma().to_bits()] {
        key.extend_from_slice(&v.to_le_bytes());
    }
    for a in 0..m {
        for x in 0..n {
            for p in mdp.row(a, x) {
                key.extend_from_slice(&p.to_bits().to_le_bytes());
            }
        }
    }
    key.extend_from_slice(&(pairs.len() as u64).to_le_bytes());
    for &(x, a) in pairs {
        key.extend_from_slice(&(x as u64).to_le_bytes());
        key.extend_from_slice(&(a as u64).to_le_bytes());
    }
    let chain = BirlConfig {
        refine_map: false,
        ..config.clone()
    };
    // serde_json writes every f64 so that it reads back to the same bits.
    key.extend_from_slice(
        serde_json::to_string(&chain)
            .expect("a BirlConfig serializes")
            .as_bytes(),
    );
    key.push(0);
    key.extend_from_slice(&rng.get_seed());
    key.extend_from_slice(&rng.get_stream().to_le_bytes());
    key.extend_from_slice(&rng.get_word_pos().to_le_bytes());
    key
}

fn check_tie_tol(tie_tol: f64) -> Result<(), StageError> {
    if tie_tol.is_finite() && tie_tol >= 0.0 {
        Ok(())
    } else {
        Err(StageError::new(format!(
            "param `tie_tol` = {tie_tol}: expected a finite number >= 0"
        )))
    }
}

fn birl_error(e: irl::BirlError) -> StageError {
    StageError::new(format!("BIRL: {e}"))
}

impl Learned {
    fn from_result(result: &BirlResult, tie_tol: f64) -> Self {
        Learned {
            policy: result.map_policy.clone(),
            ties: result.map_q.optimal_action_sets(tie_tol),
            reward: result.map_reward.clone(),
            log_likelihood: result.map_log_likelihood,
            acceptance_rate: result.acceptance_rate,
        }
    }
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
    engine::base::seed::derive(stage_seed, &format!("repetition {index}"))
}

/// The stage's own seed, then `derived` seeds derived from it ([`repetition_seed`]): the
/// seeds of a stage that learns at its own seed and scores that again over repetitions.
pub fn own_and_derived_seeds(stage_seed: u64, derived: usize) -> Vec<u64> {
    std::iter::once(stage_seed)
        .chain((0..derived).map(|i| repetition_seed(stage_seed, i)))
        .collect()
}

/// The name of each action in `actions`.
pub fn action_names(task: &Task, actions: &[usize]) -> Vec<String> {
    actions
        .iter()
        .map(|&a| task.actions()[a].name.clone())
        .collect()
}

/// "**TcL**, TcR": a state's tie set with the greedy action, the one that is scored, in bold.
pub fn ties_with_greedy(ties: &[String], greedy: &str) -> String {
    ties.iter()
        .map(|a| {
            if a == greedy {
                format!("**{a}**")
            } else {
                a.clone()
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// The `tensor` input every BIRL experiment takes: the extracted model.
pub const TENSOR_INPUT: engine::InputSpec = engine::InputSpec::one(
    "tensor",
    "the model P[a][x][y] (extract_transitions.tensor)",
);

/// The `task` input every BIRL experiment takes.
pub const TASK_INPUT: engine::InputSpec =
    engine::InputSpec::one("task", "task declaration (datasets/recycling/task.yaml)");

#[cfg(test)]
mod tests {
    use super::BirlSettings;
    use crate::task::experimentation::RunParams;
    use crate::task::fig9::Fig9TrialParams;
    use crate::task::imitate::ImitateParams;
    use engine::kind::decode_params;
    use serde_json::json;

    #[test]
    fn a_misspelt_param_is_rejected_naming_it_and_the_fields_as_declared() {
        // The field order of the declaration before the settings were declared once.
        let e =
            decode_params::<Fig9TrialParams>(&json!({"error_rate": 0.1, "trial": 0, "etta": 3}))
                .unwrap_err();
        assert_eq!(
            e.message,
            "unknown field `etta`, expected one of `error_rate`, `trial`, `policies`, `eta`, \
             `gamma`, `rmax`, `delta`, `steps`, `refine_map`, `error_model`, `confusion_evidence`"
        );
        let e = decode_params::<ImitateParams>(&json!({"refine": true})).unwrap_err();
        assert_eq!(
            e.message,
            "unknown field `refine`, expected one of `eta`, `gamma`, `rmax`, `delta`, `steps`, \
             `refine_map`, `seeds`, `tie_tol`"
        );
    }

    #[test]
    fn the_settings_default_to_modelling_md_and_are_gathered_field_by_field() {
        let p = decode_params::<ImitateParams>(&json!({})).unwrap();
        let paper = BirlSettings {
            eta: 5.0,
            gamma: 0.9,
            rmax: 1.0,
            delta: 0.1,
            steps: 3000,
            refine_map: false,
        };
        assert_eq!(p.birl(), paper);
        assert_eq!(BirlSettings::default(), paper);
        let p = decode_params::<RunParams>(&json!({
            "level": 0.2, "repetition": 1, "eta": 3, "gamma": 0.8, "rmax": 2, "delta": 0.25,
            "steps": 10, "refine_map": true
        }))
        .unwrap();
        let set = BirlSettings {
            eta: 3.0,
            gamma: 0.8,
            rmax: 2.0,
            delta: 0.25,
            steps: 10,
            refine_map: true,
        };
        assert_eq!((p.birl(), p.level, p.repetition), (set, 0.2, 1));
    }
}
