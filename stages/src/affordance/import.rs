//! `import_trials`: real discrete trials in the Baltazar table form (e.g. the Baltazar robot's
//! `affdata.tsv`, read where it lies) in place of simulation. The output has the same form
//! as `discretize`'s discrete trials, so either can feed `learn_affordances`.
//!
//! The imported table is *not* published to `results/`: real data sets may carry a licence
//! (the Baltazar trials are GPL) that forbids copying them into a repository, and `results/`
//! is meant to be committed. Only a summary of counts is published.

use engine::{InputSpec, OutputSpec, Stage, StageContext, StageError};
use serde::Deserialize;

use super::common::{parse_trials, trials_tsv};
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
    const DOC: &'static str =
        "real discrete trials (Baltazar table) in place of simulation, in discretize's output form";
    const INPUTS: &'static [InputSpec] = &[InputSpec::one(
        "trials",
        "a discrete trial table: Exp Action Color Shape Size ObjVel ObjHandVel HandVel Contact",
    )];
    const OUTPUTS: &'static [OutputSpec] = &[
        OutputSpec::unpublished(
            "trials",
            "trials.tsv",
            "the trials in discretize's Baltazar TSV form (not published: real data may be licensed)",
        ),
        OutputSpec::published("summary", "summary.md", "state counts of every variable"),
    ];

    fn run(&self, p: ImportParams, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        let mut variables = bayesnet::affordance::variables();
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
        let origin = ctx.describe_input("trials");
        let data = parse_trials(
            ctx.input_text("trials")?,
            &origin,
            &variables,
            &p.skip_columns,
        )
        .map_err(StageError::new)?;
        if data.n_rows() == 0 {
            return Err(StageError::new(format!(
                "{origin}: the table has no trials"
            )));
        }
        let mut summary = format!(
            "# Imported trials\n\n{} trials from `{}`.\n\n| variable | state | trials |\n|---|---|---:|\n",
            data.n_rows(),
            ctx.input_source("trials").unwrap_or("?")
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
