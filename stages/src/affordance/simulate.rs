//! `simulate_trials`: the robot's own interaction trials in the simulated world
//! (`robotworld::simulate_trials`), drawn by the world's design or by a design given in the
//! params, written as continuous trials CSV.

use engine::ParamError;
use engine::{InputSpec, OutputSpec, Stage, StageContext, StageError};
use robotworld::world::{ActionWeights, Design, Exclusion};
use serde::Deserialize;
use std::collections::BTreeMap;

use super::common::read_world;

/// Params of `simulate_trials`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulateParams {
    /// Number of trials (default 254, the size of the real Baltazar set).
    #[serde(default = "default_trials")]
    pub trials: usize,
    /// Relative action frequencies; default: the world's `design.action_weights`.
    #[serde(default)]
    pub action_weights: Option<ActionWeights>,
    /// (action, shape, size) combinations never drawn; default: the world's `design.exclude`.
    #[serde(default)]
    pub exclude: Option<Vec<Exclusion>>,
    /// New sampling weights of some objects, by object name (the others keep theirs).
    #[serde(default)]
    pub object_weights: BTreeMap<String, f64>,
}

fn default_trials() -> usize {
    robotworld::DEFAULT_TRIALS
}

/// The stage kind.
pub struct SimulateTrials;

impl Stage for SimulateTrials {
    type Params = SimulateParams;
    const NAME: &'static str = "simulate_trials";
    const VERSION: u32 = 1;
    const DOC: &'static str =
        "the robot's own trials in the simulated world (world.yaml), as continuous CSV";
    const INPUTS: &'static [InputSpec] = &[InputSpec::one(
        "world",
        "world declaration (datasets/world.yaml)",
    )];
    const OUTPUTS: &'static [OutputSpec] = &[OutputSpec::published(
        "trials",
        "trials.csv",
        "continuous trials: Action,Color,Shape,Size,ObjVel,ObjHandVel,HandVel,Contact (m/s, m/s, m/s, s)",
    )];

    fn validate(&self, p: &SimulateParams) -> Vec<ParamError> {
        let mut e = Vec::new();
        crate::limits::trials(&mut e, "trials", p.trials);
        e
    }

    fn run(&self, p: SimulateParams, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        if p.trials == 0 {
            return Err(StageError::new(
                "param `trials` is 0; simulate at least one trial",
            ));
        }
        let world = read_world(ctx, "world")?;
        let design = Design {
            trials: p.trials,
            action_weights: p
                .action_weights
                .unwrap_or_else(|| world.design.action_weights.clone()),
            exclude: p.exclude.unwrap_or_else(|| world.design.exclude.clone()),
        };
        let weights: Vec<(String, f64)> = p.object_weights.into_iter().collect();
        let world = world
            .with_design(design, &weights)
            .map_err(|e| StageError::new(format!("params: {e}")))?;
        let mut rng = ctx.rng();
        let trials = robotworld::simulate_trials(&world, p.trials, &mut rng)
            .map_err(|e| ctx.input_error("world", e))?;
        for a in robotworld::Action::ALL {
            let n = trials.iter().filter(|t| t.action == a).count();
            ctx.metric(&format!("trials_{}", a.name()), n as f64);
        }
        ctx.output("trials", robotworld::trials_to_csv(&trials).into_bytes())
    }
}
