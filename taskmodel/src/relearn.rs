//! The task model learned again while acting, the paper's mechanism (Sec. II-A, III): each
//! time the robot applies a primitive to an object it perceives a trial (the action, the
//! object's features and the effects), adds it to its effect model's counts (the online
//! update) and, after an episode, extracts the task's transition model from the updated
//! effect model again ([`extract`], the same projection as the first extraction).
//!
//! Two sides, both behind traits so that this crate knows no network:
//! - [`LearningEffectModel`]: the robot's effect model, which predicts (it is an
//!   [`EffectModel`]) and takes trials;
//! - [`TrialSource`]: the world's side, a trial drawn given the action and the object.
//!
//! A step `x --a--> y` of the world fixes the acted-on slot's outcome (removed, same or
//! invalid). The trial the robot perceives is drawn from the source given the action and
//! the object, among the trials whose effects the operator's mapping sends to that outcome
//! (rejection, at most `max_draws` draws; a rule with a fixed outcome takes the first
//! draw). So where a quirk of the world overrides what the effects would give, the robot
//! perceives effects that agree with what it saw happen, and the effect model, which knows
//! no state, carries them to every state with that object and primitive.

use rand::Rng;
use thiserror::Error;

use crate::extract::{
    EffectModel, ExtractError, Extracted, Projection, Projector, extract_with, successor,
};
use crate::outcome::SlotOutcome;
use crate::task::{OutcomeMapping, Task};

/// One perceived trial: (variable, state) for every variable of the effect model.
pub type Trial = Vec<(String, String)>;

/// The robot's effect model, which learns from trials.
pub trait LearningEffectModel: EffectModel {
    /// Adds the trials to the model's counts (its online update).
    fn add_trials(&mut self, trials: &[Trial]) -> Result<(), String>;
}

/// The world's side: what the robot perceives when it acts.
pub trait TrialSource {
    /// One trial drawn given `evidence` (the action variable and the object's features).
    fn draw<R: Rng + ?Sized>(
        &self,
        evidence: &[(&str, &str)],
        rng: &mut R,
    ) -> Result<Trial, String>;
}

/// Why an observation or a re-extraction failed.
#[derive(Debug, Error, PartialEq)]
pub enum RelearnError {
    #[error("state {from} --{action}--> {to} is no outcome of the action on its slot")]
    NoOutcome {
        action: String,
        from: String,
        to: String,
    },
    #[error("drawing a trial of {primitive} on {object}: {message}")]
    Source {
        object: String,
        primitive: String,
        message: String,
    },
    #[error("a perceived trial of {primitive} on {object} has no state for `{variable}`")]
    Incomplete {
        object: String,
        primitive: String,
        variable: String,
    },
    #[error("adding {trials} trials to the effect model: {message}")]
    Update { trials: usize, message: String },
    #[error(transparent)]
    Extract(#[from] ExtractError),
}

/// How often the model is extracted again, and how hard a trial is searched for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RelearnConfig {
    pub projection: Projection,
    /// Extract after every `every`-th episode (when trials were added since the last).
    pub every: usize,
    /// Draws per observation before giving up on a trial with the seen outcome.
    pub max_draws: usize,
}

/// What the learner did, for the record.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RelearnStats {
    /// Trials added to the effect model.
    pub trials: usize,
    /// Observations on an object for which no trial with the seen outcome was drawn.
    pub unperceived: usize,
    /// Extractions after the first.
    pub extractions: usize,
}

/// The robot's effect model, the world's trials, and the trials not yet added.
pub struct EffectLearner<'t, M, S> {
    task: &'t Task,
    /// The task's projection structure, built once for every extraction.
    projector: Projector<'t>,
    model: M,
    source: S,
    config: RelearnConfig,
    pending: Vec<Trial>,
    stats: RelearnStats,
}

impl<'t, M: LearningEffectModel, S: TrialSource> EffectLearner<'t, M, S> {
    pub fn new(task: &'t Task, model: M, source: S, config: RelearnConfig) -> Self {
        EffectLearner {
            task,
            projector: Projector::new(task),
            model,
            source,
            config,
            pending: Vec::new(),
            stats: RelearnStats::default(),
        }
    }

    /// The first extraction, before any trial is added.
    pub fn extract(&self) -> Result<Extracted, ExtractError> {
        extract_with(&self.projector, &self.model, self.config.projection)
    }

    pub fn model(&self) -> &M {
        &self.model
    }

    pub fn stats(&self) -> RelearnStats {
        self.stats
    }

    /// One world step `x --a--> y`: the trial the robot perceives, queued for the next
    /// update (module doc). Steps that act on no object (an empty slot, the invalid state)
    /// give no trial.
    pub fn observe<R: Rng + ?Sized>(
        &mut self,
        x: usize,
        a: usize,
        y: usize,
        rng: &mut R,
    ) -> Result<(), RelearnError> {
        let task = self.task;
        let action = &task.actions()[a];
        let Some(slots) = task.state_slots(x) else {
            return Ok(());
        };
        let o = slots[action.slot];
        if o == task.empty_object() {
            return Ok(());
        }
        let outcome = SlotOutcome::ALL
            .into_iter()
            .find(|&k| successor(task, x, a, k) == y)
            .ok_or_else(|| RelearnError::NoOutcome {
                action: action.name.clone(),
                from: task.state_name(x),
                to: task.state_name(y),
            })?;
        let object = &task.objects()[o];
        let primitive = &task.primitives()[action.primitive];
        let vocab = task.network();
        let mut evidence: Vec<(&str, &str)> = vec![(
            vocab.action_variable.as_str(),
            primitive.network_action.as_str(),
        )];
        evidence.extend(
            object
                .features
                .iter()
                .map(|(v, s)| (v.as_str(), s.as_str())),
        );
        let rule = task
            .rule_for(o, action.primitive)
            .expect("validation guarantees a rule for every object and primitive");
        for _ in 0..self.config.max_draws.max(1) {
            let trial =
                self.source
                    .draw(&evidence, rng)
                    .map_err(|message| RelearnError::Source {
                        object: object.name.clone(),
                        primitive: primitive.name.clone(),
                        message,
                    })?;
            let agrees = match &rule.mapping {
                OutcomeMapping::Fixed(_) => true,
                mapping => {
                    let effects = vocab
                        .effects
                        .iter()
                        .map(|v| {
                            trial
                                .iter()
                                .find(|(name, _)| name == v)
                                .map(|(_, s)| s.as_str())
                                .ok_or_else(|| RelearnError::Incomplete {
                                    object: object.name.clone(),
                                    primitive: primitive.name.clone(),
                                    variable: v.clone(),
                                })
                        })
                        .collect::<Result<Vec<&str>, _>>()?;
                    mapping.classify(&effects) == Some(outcome)
                }
            };
            if agrees {
                self.pending.push(trial);
                return Ok(());
            }
        }
        self.stats.unperceived += 1;
        Ok(())
    }

    /// After episode `episode` (from 1): on every `every`-th episode with trials queued,
    /// adds them to the effect model and extracts the task model again.
    pub fn refresh(&mut self, episode: usize) -> Result<Option<Extracted>, RelearnError> {
        if self.pending.is_empty() || !episode.is_multiple_of(self.config.every.max(1)) {
            return Ok(None);
        }
        let trials = std::mem::take(&mut self.pending);
        self.model
            .add_trials(&trials)
            .map_err(|message| RelearnError::Update {
                trials: trials.len(),
                message,
            })?;
        self.stats.trials += trials.len();
        self.stats.extractions += 1;
        Ok(Some(self.extract()?))
    }
}
