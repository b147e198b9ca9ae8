//! `pipeline schema`: prints the JSON Schema (draft 2020-12) of the pipeline file, the kinds'
//! params included (built by `engine::ops::schema` from this binary's registry). The
//! repository keeps the same text beside its pipeline file (`pipeline.schema.json`, checked
//! by a test) and `pipeline init` writes it beside the pipeline file it writes; an editor with
//! the YAML language server uses it through the pipeline file's first line
//! `# yaml-language-server: $schema=pipeline.schema.json`.

use super::write_stdout;
use crate::Global;
use crate::error::{CliError, CmdResult, Outcome};
use engine::Registry;

#[derive(clap::Args)]
pub struct Args {}

pub fn main(_g: &Global, reg: &Registry, _a: Args) -> CmdResult {
    write_stdout(&schema_text(reg)?)?;
    Ok(Outcome::Success)
}

/// The schema as `pipeline schema` prints it (and `init` writes it): pretty JSON, one
/// trailing newline.
pub fn schema_text(reg: &Registry) -> Result<String, CliError> {
    let schema = engine::ops::schema::pipeline_schema(reg);
    let text = serde_json::to_string_pretty(&schema)
        .map_err(|e| CliError::usage(format!("cannot encode the schema: {e}")))?;
    Ok(text + "\n")
}
