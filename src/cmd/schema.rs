//! `pipeline schema`: prints the JSON Schema (draft 2020-12) of the pipeline file, the kinds'
//! params included (built by `engine::ops::schema` from this binary's registry). The book
//! publishes the same text at `docs/reference/pipeline.schema.json`; an editor with the YAML
//! language server uses it through a first line
//! `# yaml-language-server: $schema=docs/reference/pipeline.schema.json` (or a file written by
//! `pipeline schema > pipeline.schema.json`).

use super::write_stdout;
use crate::Global;
use crate::error::{CliError, CmdResult, Outcome};
use engine::Registry;

#[derive(clap::Args)]
pub struct Args {}

pub fn main(_g: &Global, reg: &Registry, _a: Args) -> CmdResult {
    let schema = engine::ops::schema::pipeline_schema(reg);
    let text = serde_json::to_string_pretty(&schema)
        .map_err(|e| CliError::usage(format!("cannot encode the schema: {e}")))?;
    write_stdout(&(text + "\n"))?;
    Ok(Outcome::Success)
}
