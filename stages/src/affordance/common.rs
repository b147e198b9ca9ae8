//! Shared plumbing of the affordance stages: reading typed inputs (world, cluster model,
//! network, discrete trial tables) with errors that name the input and its source, and the
//! variables of the affordance network as the trial tables declare them.

use bayesnet::{Dataset, Network, ReadOptions, Variable};
use engine::{InputSpec, StageContext, StageError};
use robotworld::{ClusterModel, World};

/// The object-feature and action variables of the Baltazar data, in table order.
pub(crate) const ACTION: &str = "Action";
pub(crate) const OBJECT_FEATURES: [&str; 3] = ["Color", "Shape", "Size"];
pub(crate) const EFFECTS: [&str; 4] = ["ObjVel", "ObjHandVel", "HandVel", "Contact"];

/// The world declaration (`datasets/world.yaml`).
pub(crate) fn read_world(ctx: &StageContext<'_>, name: &str) -> Result<World, StageError> {
    World::from_yaml(ctx.input_text(name)?).map_err(|e| ctx.input_error(name, e))
}

/// The robot's own cluster model (from `discretize`).
pub(crate) fn read_clusters(
    ctx: &StageContext<'_>,
    name: &str,
) -> Result<ClusterModel, StageError> {
    ClusterModel::from_json(ctx.input_text(name)?).map_err(|e| ctx.input_error(name, e))
}

/// The `network` input of a stage that recognises with the learned network.
pub(crate) const NETWORK_INPUT: InputSpec =
    InputSpec::one("network", "the learned network JSON (learn_affordances)");

/// The `clusters` input of a stage that discretizes what it perceives as the robot does.
pub(crate) const OWN_CLUSTERS_INPUT: InputSpec =
    InputSpec::one("clusters", "the robot's own cluster model (discretize)");

/// A network in the `bayesnet::Network` JSON form.
pub(crate) fn read_network(ctx: &StageContext<'_>, name: &str) -> Result<Network, StageError> {
    Network::from_json(ctx.input_text(name)?).map_err(|e| ctx.input_error(name, e))
}

/// The eight variables of a discrete trial table: action and object features with the
/// Baltazar states, effects with the states of `clusters` when given (so a state no trial
/// reached is still a state of the network), else the Baltazar names.
pub(crate) fn trial_variables(clusters: Option<&ClusterModel>) -> Vec<Variable> {
    let mut vars = bayesnet::affordance::variables();
    if let Some(model) = clusters {
        for v in &model.variables {
            if let Some(slot) = vars.iter_mut().find(|x| x.name == v.name) {
                slot.states = v.states.clone();
            }
        }
    }
    vars
}

/// Reads a discrete trial table (Baltazar TSV form, `Exp` column dropped) with the given
/// declared variables; every declared variable must be a column.
pub(crate) fn parse_trials(
    text: &str,
    origin: &str,
    variables: &[Variable],
    skip_columns: &[String],
) -> Result<Dataset, String> {
    let options = ReadOptions {
        skip_columns: skip_columns.to_vec(),
        states: Some(variables.to_vec()),
        ..ReadOptions::default()
    };
    let data = Dataset::from_delimited(text, &options).map_err(|e| format!("{origin}: {e}"))?;
    let names = data.variable_names();
    let missing: Vec<&str> = variables
        .iter()
        .map(|v| v.name.as_str())
        .filter(|n| !names.contains(n))
        .collect();
    if !missing.is_empty() {
        return Err(format!(
            "{origin}: missing column{} {}; a trial table has the columns Exp Action Color Shape Size ObjVel ObjHandVel HandVel Contact",
            if missing.len() > 1 { "s" } else { "" },
            missing.join(", ")
        ));
    }
    // Reorder to the declared variable order (extra columns are an error: they would enter
    // the network as variables nobody declared).
    if names.len() != variables.len() {
        let extra: Vec<&str> = names
            .iter()
            .copied()
            .filter(|n| !variables.iter().any(|v| v.name == *n))
            .collect();
        return Err(format!(
            "{origin}: unexpected column{} {}; drop {} with `skip_columns`",
            if extra.len() > 1 { "s" } else { "" },
            extra.join(", "),
            if extra.len() > 1 { "them" } else { "it" }
        ));
    }
    let order: Vec<&str> = variables.iter().map(|v| v.name.as_str()).collect();
    data.select_variables(&order)
        .map_err(|e| format!("{origin}: {e}"))
}

/// Reads the discrete trials input `name` with the declared variables.
pub(crate) fn read_trials(
    ctx: &StageContext<'_>,
    name: &str,
    variables: &[Variable],
) -> Result<Dataset, StageError> {
    let text = ctx.input_text(name)?;
    parse_trials(
        text,
        &ctx.describe_input(name),
        variables,
        &["Exp".to_string()],
    )
    .map_err(StageError::new)
}

/// Writes a data set over the eight trial variables as a Baltazar table (`Exp` numbered
/// from 1, tab-separated, `\n` line ends).
pub(crate) fn trials_tsv(data: &Dataset) -> String {
    let mut out = String::from("Exp");
    for v in data.variables() {
        out.push('\t');
        out.push_str(&v.name);
    }
    out.push('\n');
    for r in 0..data.n_rows() {
        out.push_str(&(r + 1).to_string());
        for (j, v) in data.variables().iter().enumerate() {
            out.push('\t');
            out.push_str(&v.states[data.value(r, j)]);
        }
        out.push('\n');
    }
    out
}

/// Index of a variable by name in a network (the affordance variables must all be there).
pub(crate) fn var_index(net: &Network, name: &str, what: &str) -> Result<usize, StageError> {
    net.var_index(name)
        .map_err(|e| StageError::new(format!("{what}: {e}")))
}

/// Formats a probability for tables.
pub(crate) fn p3(p: f64) -> String {
    figures::format_fixed(p, 3)
}

/// A figure error as a stage error naming the figure.
pub(crate) fn figure_error(what: &str) -> impl Fn(figures::FigureError) -> StageError + '_ {
    move |e| StageError::new(format!("drawing {what}: {e}"))
}
