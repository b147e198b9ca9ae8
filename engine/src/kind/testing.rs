//! Helpers for unit-testing a stage kind without a pipeline file or a store.

use crate::kind::StageKind;
use crate::kind::context::{InputData, StageContext, StageError, StageOutputs};
use crate::kind::memo::DecodeCache;
use std::collections::BTreeMap;
use std::sync::Arc;

/// Runs `kind` once, in memory: checks `params`, connects each `(input name, items)` pair
/// and returns the outputs and metrics (or the stage's error, or the param error as a
/// StageError). The instance label is the kind name; `seed` is used as the derived seed.
/// No decode cache: every decoding and memo is computed.
pub fn run_kind(
    kind: &dyn StageKind,
    seed: u64,
    params: &serde_json::Value,
    inputs: &[(&str, Vec<Vec<u8>>)],
) -> Result<StageOutputs, StageError> {
    run_kind_in(kind, seed, params, inputs, None)
}

/// [`run_kind`] with `cache` as the run's cache of decoded inputs and memo values, as the
/// executors pass it: several calls with one cache behave like instances of one run.
pub fn run_kind_with_cache(
    kind: &dyn StageKind,
    seed: u64,
    params: &serde_json::Value,
    inputs: &[(&str, Vec<Vec<u8>>)],
    cache: &DecodeCache,
) -> Result<StageOutputs, StageError> {
    run_kind_in(kind, seed, params, inputs, Some(cache))
}

fn run_kind_in(
    kind: &dyn StageKind,
    seed: u64,
    params: &serde_json::Value,
    inputs: &[(&str, Vec<Vec<u8>>)],
    cache: Option<&DecodeCache>,
) -> Result<StageOutputs, StageError> {
    kind.check_params(params)
        .map_err(|e| StageError::new(format!("bad params: {e}")))?;
    let data: BTreeMap<String, InputData> = inputs
        .iter()
        .map(|(name, items)| {
            let items = items.iter().map(|b| Arc::from(b.as_slice())).collect();
            (
                name.to_string(),
                InputData {
                    source: format!("test.{name}"),
                    items,
                    names: Vec::new(),
                    digests: Vec::new(),
                },
            )
        })
        .collect();
    let label = kind.name();
    let mut ctx = StageContext::new(kind, label, seed, params, &data);
    if let Some(cache) = cache {
        ctx = ctx.with_decode_cache(cache);
    }
    kind.run(&mut ctx)?;
    ctx.finish()
}
