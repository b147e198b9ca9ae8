//! What the suite's modules share: the `pipeline` binary, a temporary workspace it runs in
//! (with the engine's test kinds), the small pipeline most modules start from, and the
//! paper's workspace with its clones for the remote-cache modules. The generic parts
//! (running a binary, workspaces, files, prerequisites, servers) are `testsupport`'s.

pub use testsupport::{Binary, Run, Ws};

/// The `pipeline` binary this package builds, run as a user runs it.
pub fn pipeline() -> Binary {
    Binary::new(env!("CARGO_BIN_EXE_pipeline"))
}

/// A temporary workspace whose `pipeline.yaml` is `pipeline_yaml`; the binary runs there
/// with the engine's test kinds (`PIPELINE_TEST_KINDS=1`: `random_vector`, `combine`, …).
pub fn workspace(pipeline_yaml: &str) -> Ws {
    Ws::new(
        &pipeline().with_env("PIPELINE_TEST_KINDS", "1"),
        pipeline_yaml,
    )
}

/// A small pipeline: a file input, a plain stage, a matrix, and two combiners.
pub const BASIC: &str = r#"version: 1
seed: 2007
params:
  n: 3
  offset_file: data/offset.json
stages:
  base:
    uses: random_vector
    params: {n: "${params.n}", scale: 2}
    inputs:
      offset: ${params.offset_file}
  sweep:
    uses: random_vector
    matrix:
      trial: {range: [0, 4]}
      scale: [1, 10]
    params: {n: "${params.n}", scale: "${matrix.scale}"}
  total:
    uses: combine
    params: {op: sum}
    inputs:
      parts: sweep.vector
  count:
    uses: combine
    params: {op: length}
    inputs:
      parts: base.vector
  report:
    uses: combine
    params: {op: concat}
    inputs:
      parts: count.combined
"#;

pub fn basic() -> Ws {
    let ws = workspace(BASIC);
    ws.write("data/offset.json", "[1, 2, 3]\n");
    ws
}

/// A workspace with the paper's pipeline and datasets (`pipeline init`).
pub fn paper() -> Ws {
    let ws = workspace("");
    ws.ok(&["init", "--force", "."]);
    ws
}

/// Copies the pipeline file, its inputs and the lock of `from` into a fresh workspace with
/// an empty store: a second clone of the same commit.
pub fn clone_of(from: &Ws) -> Ws {
    let to = workspace("");
    testsupport::files::copy_tree(from.path(), to.path(), &["artifacts", "results"]);
    to
}
