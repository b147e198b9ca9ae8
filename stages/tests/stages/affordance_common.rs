//! Shared helpers of the affordance stage tests: the example pipeline's chain of stages run
//! in memory through `engine::kind::testing::run_kind`, with the seeds the engine would derive
//! for the stage names of `examples/affordances.yaml`.

use engine::StageKind;
use engine::kind::testing::run_kind;
use serde_json::{Value, json};
use stages::affordance::{discretize, learn, recognition, simulate};
use std::path::PathBuf;

/// The repository root.
pub fn repo() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
}

/// A file of the repository.
pub fn file(rel: &str) -> Vec<u8> {
    std::fs::read(repo().join(rel)).unwrap_or_else(|e| panic!("reading {rel}: {e}"))
}

/// Runs `kind` and returns its outputs, panicking with the stage's message on failure.
pub fn run(
    kind: &dyn StageKind,
    seed: u64,
    params: Value,
    inputs: &[(&str, Vec<u8>)],
) -> engine::StageOutputs {
    let inputs: Vec<(&str, Vec<Vec<u8>>)> =
        inputs.iter().map(|(n, b)| (*n, vec![b.clone()])).collect();
    run_kind(kind, seed, &params, &inputs)
        .unwrap_or_else(|e| panic!("{}: {}", kind.name(), e.message()))
}

/// One output's bytes.
pub fn out(o: &engine::StageOutputs, name: &str) -> Vec<u8> {
    o.outputs
        .get(name)
        .unwrap_or_else(|| panic!("no output {name}"))
        .clone()
}

/// The chain of `examples/affordances.yaml` for one pipeline seed.
pub struct Chain {
    pub world: Vec<u8>,
    pub discrete: Vec<u8>,
    pub clusters: Vec<u8>,
    pub learned: engine::StageOutputs,
}

impl Chain {
    /// simulate_trials → discretize → learn_affordances with the example's stage names.
    pub fn new(pipeline_seed: u64, learn_params: Value) -> Chain {
        Self::with_world(
            pipeline_seed,
            learn_params,
            file("datasets/world.yaml"),
            254,
        )
    }

    pub fn with_world(
        pipeline_seed: u64,
        learn_params: Value,
        world: Vec<u8>,
        trials: usize,
    ) -> Chain {
        let seed = |name: &str| engine::base::seed::derive(pipeline_seed, name);
        let sim = run(
            &simulate::SimulateTrials,
            seed("trials"),
            json!({ "trials": trials }),
            &[("world", world.clone())],
        );
        let trials_csv = out(&sim, "trials");
        let disc = run(
            &discretize::Discretize,
            seed("discretize"),
            json!({}),
            &[("trials", trials_csv)],
        );
        let discrete = out(&disc, "trials");
        let clusters = out(&disc, "clusters");
        let learned = run(
            &learn::LearnAffordances,
            seed("affordances"),
            learn_params,
            &[("trials", discrete.clone()), ("clusters", clusters.clone())],
        );
        Chain {
            world,
            discrete,
            clusters,
            learned,
        }
    }

    pub fn network(&self) -> Vec<u8> {
        out(&self.learned, "network")
    }

    pub fn network_parsed(&self) -> bayesnet::Network {
        bayesnet::Network::from_json(std::str::from_utf8(&self.network()).unwrap()).unwrap()
    }

    /// The recognition stage of the example, with the given params.
    pub fn recognition(&self, pipeline_seed: u64, params: Value) -> engine::StageOutputs {
        run(
            &recognition::Recognition,
            engine::base::seed::derive(pipeline_seed, "recognition"),
            params,
            &[
                ("network", self.network()),
                ("trials", self.discrete.clone()),
                ("clusters", self.clusters.clone()),
                ("world", self.world.clone()),
            ],
        )
    }
}

/// Errors per (condition, evidence, action) from recognition's errors.csv.
pub fn errors(o: &engine::StageOutputs) -> Vec<(String, String, String, f64)> {
    let text = String::from_utf8(out(o, "errors")).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (
                f[0].to_string(),
                f[1].to_string(),
                f[2].to_string(),
                f[5].parse().unwrap(),
            )
        })
        .collect()
}
