//! `update_affordances`: the online update of a learned network (paper Sec. II-A, issue item
//! 7): the counts of new discrete trials are added to the network's Dirichlet counts and the
//! CPTs recomputed (`bayesnet::Network::update`); the structure stays. The result equals
//! `learn_affordances` with the same fixed structure on all trials.

use engine::{InputSpec, OutputSpec, Stage, StageContext, StageError};
use serde::Deserialize;

use super::common::{read_network, read_trials};

/// `update_affordances` has no params.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UpdateParams {}

/// The stage kind.
pub struct UpdateAffordances;

impl Stage for UpdateAffordances {
    type Params = UpdateParams;
    const NAME: &'static str = "update_affordances";
    const VERSION: u32 = 1;
    const DOC: &'static str = "online update: add new trials' counts to a learned network (equals batch learning on all trials)";
    const INPUTS: &'static [InputSpec] = &[
        InputSpec::one(
            "network",
            "a learned network JSON (from learn_affordances; it carries its counts and prior)",
        ),
        InputSpec::one("trials", "new discrete trials, Baltazar TSV"),
    ];
    const OUTPUTS: &'static [OutputSpec] = &[
        OutputSpec::published(
            "network",
            "network.json",
            "the updated network (bayesnet::Network JSON)",
        ),
        OutputSpec::published("bif", "network.bif", "the updated network as BIF"),
    ];

    fn run(&self, _p: UpdateParams, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        let mut net = read_network(ctx, "network")?;
        // The new trials must use the network's own states (matched by name).
        let data = read_trials(ctx, "trials", net.variables())?;
        net.update(&data).map_err(|e| {
            StageError::new(format!(
                "updating the network with {} trials from {}: {e}",
                data.n_rows(),
                ctx.input_source("trials").unwrap_or("?")
            ))
        })?;
        ctx.metric("new_trials", data.n_rows() as f64);
        ctx.output_json("network", &net)?;
        let bif = net
            .to_bif()
            .map_err(|e| StageError::new(format!("writing BIF: {e}")))?;
        ctx.output("bif", bif.into_bytes())
    }
}
