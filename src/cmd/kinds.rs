//! `pipeline kinds`: the stage kinds this binary knows, with their inputs and outputs.

use crate::Global;
use crate::error::{CmdResult, Outcome};
use engine::Registry;

#[derive(clap::Args)]
pub struct Args {}

pub fn main(g: &Global, reg: &Registry, _a: Args) -> CmdResult {
    if g.json {
        let kinds: Vec<_> = reg
            .kinds()
            .map(|k| {
                serde_json::json!({
                    "name": k.name(), "version": k.version(), "doc": k.doc(),
                    "inputs": k.inputs().iter().map(|i| serde_json::json!({"name": i.name, "many": i.many, "optional": i.optional, "doc": i.doc})).collect::<Vec<_>>(),
                    "outputs": k.outputs().iter().map(|o| serde_json::json!({"name": o.name, "file": o.file, "publish": o.publish, "doc": o.doc})).collect::<Vec<_>>(),
                })
            })
            .collect();
        super::print_json(&kinds);
        return Ok(Outcome::Success);
    }
    for k in reg.kinds() {
        println!("{} (v{}): {}", k.name(), k.version(), k.doc());
        for i in k.inputs() {
            let mut tags = Vec::new();
            if i.many {
                tags.push("many");
            }
            if i.optional {
                tags.push("optional");
            }
            let tags = if tags.is_empty() {
                String::new()
            } else {
                format!(" [{}]", tags.join(", "))
            };
            println!("    in  {}{tags}: {}", i.name, i.doc);
        }
        for o in k.outputs() {
            println!(
                "    out {} -> {}{}: {}",
                o.name,
                o.file,
                if o.publish { " (published)" } else { "" },
                o.doc
            );
        }
    }
    Ok(Outcome::Success)
}
