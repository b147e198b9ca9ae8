//! `import_trials`: real discrete trials in the Baltazar table form (e.g. the Baltazar robot's
//! `affdata.tsv`, read where it lies), or a robot's ROS 2 bag with the `ros2` param saying
//! which topic and field is the action, each object feature and each effect (continuous
//! effects discretized with the `clusters` input), in place of simulation. The output has the
//! same form as `discretize`'s discrete trials, so either can feed `learn_affordances`.
//!
//! The imported table is *not* published to `results/`: real data sets may carry a licence
//! (the Baltazar trials are GPL) that forbids copying them into a repository, and `results/`
//! is meant to be committed. Only a summary of counts is published.

use engine::{InputSpec, OutputSpec, ParamError, Stage, StageContext, StageError};
use serde::Deserialize;

use super::bag::{BAG_INPUT, TrialBagMapping, bag_trials_table, check_keys, one_source};
use super::common::{parse_trials, read_clusters, trial_variables, trials_tsv};
use super::discretize::StateNames;

/// Params of `import_trials`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImportParams {
    /// Header names of columns to drop (default `[Exp]`).
    #[serde(default = "default_skip")]
    pub skip_columns: Vec<String>,
    /// Effect state names in index order, when they differ from the Baltazar names.
    #[serde(default)]
    pub states: StateNames,
    /// With the `bag` input: which topic and field is each trial's action, object features
    /// and effects.
    #[serde(default)]
    pub ros2: Option<TrialBagMapping>,
}

fn default_skip() -> Vec<String> {
    vec!["Exp".to_string()]
}

/// The stage kind.
pub struct ImportTrials;

impl Stage for ImportTrials {
    type Params = ImportParams;
    const NAME: &'static str = "import_trials";
    const VERSION: u32 = 1;
    const DOC: &'static str = "real discrete trials (Baltazar table or ROS 2 bag) in place of \
                               simulation, in discretize's output form";
    const INPUTS: &'static [InputSpec] = &[
        InputSpec::optional(
            "trials",
            "a discrete trial table: Exp Action Color Shape Size ObjVel ObjHandVel HandVel Contact",
        ),
        BAG_INPUT,
        InputSpec::optional(
            "clusters",
            "cluster model (discretize), for a bag's continuous effects",
        ),
    ];
    const OUTPUTS: &'static [OutputSpec] = &[
        OutputSpec::unpublished(
            "trials",
            "trials.tsv",
            "the trials in discretize's Baltazar TSV form (not published: real data may be licensed)",
        ),
        OutputSpec::published("summary", "summary.md", "state counts of every variable"),
    ];

    fn validate(&self, p: &ImportParams) -> Vec<ParamError> {
        p.ros2.as_ref().map_or_else(Vec::new, |m| {
            check_keys("ros2", &m.object, &m.effects, true)
        })
    }

    fn run(&self, p: ImportParams, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        let clusters = if ctx.has_input("clusters") {
            Some(read_clusters(ctx, "clusters")?)
        } else {
            None
        };
        let mut variables = trial_variables(clusters.as_ref());
        for (name, given) in [
            ("ObjVel", &p.states.obj_vel),
            ("ObjHandVel", &p.states.obj_hand_vel),
            ("HandVel", &p.states.hand_vel),
            ("Contact", &p.states.contact),
        ] {
            if let Some(states) = given
                && let Some(v) = variables.iter_mut().find(|v| v.name == name)
            {
                v.states = states.clone();
            }
        }
        let (input, text) = match (ctx.has_input("bag"), &p.ros2) {
            (true, Some(map)) if !ctx.has_input("trials") => (
                "bag",
                bag_trials_table(ctx, map, &variables, clusters.as_ref())?,
            ),
            (false, None) if ctx.has_input("trials") => {
                ("trials", ctx.input_text("trials")?.to_string())
            }
            (bag, mapped) => {
                return Err(StageError::new(one_source(
                    bag,
                    mapped.is_some(),
                    "`trials` (a Baltazar table)",
                    "the action, each object feature and each effect",
                )));
            }
        };
        let origin = ctx.describe_input(input);
        let data =
            parse_trials(&text, &origin, &variables, &p.skip_columns).map_err(StageError::new)?;
        if data.n_rows() == 0 {
            return Err(StageError::new(format!(
                "{origin}: the table has no trials"
            )));
        }
        let mut summary = format!(
            "# Imported trials\n\n{} trials from `{}`.\n\n| variable | state | trials |\n|---|---|---:|\n",
            data.n_rows(),
            ctx.input_source(input).unwrap_or("?")
        );
        for (j, v) in data.variables().iter().enumerate() {
            for (s, n) in v.states.iter().zip(data.state_counts(j)) {
                summary.push_str(&format!("| {} | {s} | {n} |\n", v.name));
            }
        }
        ctx.metric("trials", data.n_rows() as f64);
        ctx.output("trials", trials_tsv(&data).into_bytes())?;
        ctx.output("summary", summary.into_bytes())
    }
}
