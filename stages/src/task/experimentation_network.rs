//! `experimentation_network_run`: experimentation through the affordance network, the
//! paper's own mechanism (issue 26 item 3), beside `experimentation_run`'s count model.
//!
//! 1. The robot's network is inaccurate at a declared `level`: it is the learned network's
//!    structure fitted (`bayesnet::Network::fit`, its own prior) to the robot's trials with
//!    that fraction of them perceived wrongly, every effect of such a trial replaced by a
//!    uniformly random state (`bayesnet::Dataset::with_scrambled`). Level 0 is the learned
//!    network itself; level 1 a network whose effects tell nothing about action or object.
//! 2. Its task model is extracted (`taskmodel::extract`, the projection of `transitions`),
//!    and the reward learned from the demonstration by BIRL on it.
//! 3. It acts in the same simulated true world as the count model (the extracted model of the
//!    learned network with the task's quirks), ε-greedy on its policy. Every action on an
//!    object gives a perceived trial, drawn from the learned network given the action and
//!    the object and agreeing with the outcome the world produced
//!    (`taskmodel::relearn`); after every `extract_every`-th episode the trials are added to
//!    the robot's network counts (the online update of the `updated` stage), the task model
//!    is extracted again and the policy replanned with the learned reward (fixed).
//!
//! Scored as `experimentation_run` is (states correct and value loss after every episode).

use engine::{InputSpec, OutputSpec, ParamError, Stage, StageContext, StageError};
use irl::{ExploreError, Mdp, ModelLearner};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use taskmodel::{EffectLearner, Projection, RelearnConfig, RelearnStats};

use super::common::{LearningInputs, birl_params, default_demonstration, mdp_of, read_network};
use super::experimentation::{
    Acting, RunResult, act_and_score, default_episodes, default_epsilon, default_max_steps, stream,
};
use crate::affordance::common::read_trials;
use crate::effects::{LearningNetwork, NetworkTrials};

pub struct ExperimentationNetworkRun;

birl_params! {
    pub struct NetworkRunParams {
        /// The fraction of the robot's trials whose effects it perceived wrongly, in [0, 1].
        pub level: f64,
        /// Repetition number (a label: the randomness comes from the instance's seed).
        pub repetition: usize,
        /// Episodes of experimentation (default 200).
        #[serde(default = "default_episodes")]
        pub episodes: usize,
        /// Actions per episode at most (default 10).
        #[serde(default = "default_max_steps")]
        pub max_steps: usize,
        /// Probability of a random action (default 0.1).
        #[serde(default = "default_epsilon")]
        pub epsilon: f64,
        /// Extract the task model again after every this many episodes (default 1).
        #[serde(default = "one")]
        pub extract_every: usize,
        /// Draws per observation for a trial agreeing with the seen outcome (default 1000).
        #[serde(default = "default_draws")]
        pub max_draws: usize,
        /// How extraction makes the model row-stochastic (default qp, as `transitions`).
        #[serde(default = "default_projection")]
        pub projection: Projection,
        /// The demonstration the reward is learned from (default Demo1).
        #[serde(default = "default_demonstration")]
        pub demonstration: String,
        ..BirlSettings,
    }
}

fn one() -> usize {
    1
}
fn default_draws() -> usize {
    1000
}
fn default_projection() -> Projection {
    Projection::Qp
}

/// One run: the count model's scores plus what the network learned.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetworkRunResult {
    /// The scores (`prior_strength` 0: the network's prior is its trials).
    pub run: RunResult,
    /// Trials the robot's network was fitted to before acting.
    pub network_trials: usize,
    /// Perceived trials added to it while acting.
    pub trials_added: usize,
    /// Actions on an object for which no trial agreeing with the outcome was drawn.
    pub unperceived: usize,
    /// Extractions after the first.
    pub extractions: usize,
    pub extract_every: usize,
}

impl Stage for ExperimentationNetworkRun {
    type Params = NetworkRunParams;
    const NAME: &'static str = "experimentation_network_run";
    const VERSION: u32 = 1;
    const DOC: &'static str = "one run of experimentation through the affordance network: perceived trials added to the network's counts, the task model extracted again, the policy replanned";
    const INPUTS: &'static [InputSpec] = &[
        super::common::TENSOR_INPUT,
        super::common::TASK_INPUT,
        InputSpec::one(
            "demos",
            "demonstration table (datasets/recycling/demos.yaml): the demonstration and the optimal sets",
        ),
        InputSpec::one(
            "network",
            "the learned affordance network with its counts (learn_affordances): the world's trials and the robot's structure and prior",
        ),
        InputSpec::one(
            "trials",
            "the discrete trials the network was learned from (discretize), which the robot misperceives at the level",
        ),
    ];
    const OUTPUTS: &'static [OutputSpec] = &[OutputSpec::unpublished(
        "result",
        "run.json",
        "the states correct and the value loss after every episode, and what the network learned",
    )];

    fn validate(&self, p: &NetworkRunParams) -> Vec<ParamError> {
        let mut e = Vec::new();
        crate::limits::probability(&mut e, "level", p.level);
        crate::limits::probability(&mut e, "epsilon", p.epsilon);
        crate::limits::repetitions(&mut e, "episodes", p.episodes, "episodes");
        crate::limits::repetitions(&mut e, "max_steps", p.max_steps, "steps per episode");
        crate::limits::repetitions(&mut e, "extract_every", p.extract_every, "episodes");
        crate::limits::repetitions(&mut e, "max_draws", p.max_draws, "draws");
        e.extend(p.birl().validate(1, None));
        e
    }

    fn run(&self, p: NetworkRunParams, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        let settings = p.birl();
        let inputs = LearningInputs::read(ctx, &settings)?;
        let truth = read_network(ctx, "network")?;
        let prior = truth.prior().ok_or_else(|| {
            ctx.input_error(
                "network",
                "the network carries no counts (learn it from data)",
            )
        })?;
        let trials = read_trials(ctx, "trials", truth.variables())?;
        let seed = ctx.seed();
        let effects: Vec<&str> = truth
            .variables()
            .iter()
            .map(|v| v.name.as_str())
            .filter(|name| !bayesnet::affordance::ROOT_NODES.contains(name))
            .collect();
        let misperceived = trials
            .with_scrambled(&effects, p.level, &mut stream(seed, "perturbation"))
            .map_err(|e| StageError::new(format!("param `level`: {e}")))?;
        let robot_network = bayesnet::Network::fit(truth.dag(), &misperceived, prior)
            .map_err(|e| StageError::new(format!("fitting the robot's network: {e}")))?;
        let learner = EffectLearner::new(
            &inputs.task,
            LearningNetwork::new(robot_network).map_err(StageError::from_display)?,
            NetworkTrials { network: &truth },
            RelearnConfig {
                projection: p.projection,
                every: p.extract_every,
                max_draws: p.max_draws,
            },
        );
        let first = learner
            .extract()
            .map_err(|e| StageError::new(format!("extracting the robot's model: {e}")))?;
        let acting = Acting {
            level: p.level,
            repetition: p.repetition,
            episodes: p.episodes,
            max_steps: p.max_steps,
            epsilon: p.epsilon,
            prior_strength: 0.0,
            demonstration: &p.demonstration,
            settings,
        };
        let relearning = Relearning {
            learner,
            rng: stream(seed, "perception"),
            gamma: p.gamma,
            model: None,
        };
        let (run, relearning) =
            act_and_score(ctx, &inputs, &acting, first.tensor, |_| Ok(relearning))?;
        let stats: RelearnStats = relearning.learner.stats();
        let result = NetworkRunResult {
            run,
            network_trials: trials.n_rows(),
            trials_added: stats.trials,
            unperceived: stats.unperceived,
            extractions: stats.extractions,
            extract_every: p.extract_every,
        };
        ctx.metric("correct_before", result.run.correct[0] as f64);
        ctx.metric(
            "correct_after",
            *result.run.correct.last().unwrap_or(&0) as f64,
        );
        ctx.metric("trials_added", stats.trials as f64);
        ctx.output_json("result", &result)
    }
}

/// The network learner as the experimentation loop's model learner.
struct Relearning<'t, 'n> {
    learner: EffectLearner<'t, LearningNetwork, NetworkTrials<'n>>,
    /// The perception stream (which trial agrees with the seen outcome).
    rng: ChaCha8Rng,
    gamma: f64,
    /// The last model extracted (the loop replans on it by reference).
    model: Option<Mdp>,
}

impl ModelLearner for Relearning<'_, '_> {
    fn observe(&mut self, x: usize, a: usize, y: usize) -> Result<(), ExploreError> {
        self.learner
            .observe(x, a, y, &mut self.rng)
            .map_err(|e| ExploreError::Learner(e.to_string()))
    }

    fn model_after(&mut self, episode: usize) -> Result<Option<&Mdp>, ExploreError> {
        let extracted = self
            .learner
            .refresh(episode)
            .map_err(|e| ExploreError::Learner(e.to_string()))?;
        let Some(ex) = extracted else {
            return Ok(None);
        };
        let model =
            mdp_of(&ex.tensor, self.gamma).map_err(|e| ExploreError::Learner(e.to_string()))?;
        Ok(Some(self.model.insert(model)))
    }
}
