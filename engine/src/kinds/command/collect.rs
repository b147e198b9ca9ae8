//! Collecting a `command` stage's outputs from `outputs/` ([`collect_outputs`]): each declared
//! file read, any other file there an error naming it.

use super::CommandParams;
use super::process::Ran;
use crate::kind::context::{StageContext, StageError};
use std::path::Path;

/// Reads each declared output from `outputs/`; any other file there fails the stage.
pub(super) fn collect_outputs(
    ctx: &mut StageContext<'_>,
    p: &CommandParams,
    root: &Path,
    program: &str,
    ran: &Ran,
) -> Result<(), StageError> {
    let declared: Vec<&String> = p.outputs.values().collect();
    let extra: Vec<String> = files_under(&root.join("outputs"))
        .into_iter()
        .filter(|f| !declared.contains(&f))
        .collect();
    if !extra.is_empty() {
        return Err(StageError::new(format!(
            "`{program}` wrote undeclared output{} under outputs/: {} (declared: {}); declare {} under `outputs:` or write elsewhere",
            if extra.len() > 1 { "s" } else { "" },
            extra.join(", "),
            declared
                .iter()
                .map(|d| d.as_str())
                .collect::<Vec<_>>()
                .join(", "),
            if extra.len() > 1 { "them" } else { "it" }
        )));
    }
    for (name, file) in &p.outputs {
        let path = root.join("outputs").join(file);
        let bytes = std::fs::read(&path).map_err(|_| {
            StageError::new(format!(
                "`{program}` did not write declared output `{name}` (outputs/{file}); {}",
                ran.tail()
            ))
        })?;
        ctx.output(name, bytes)?;
    }
    Ok(())
}

/// Every file under `dir`, as paths relative to it.
fn files_under(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if let Ok(r) = p.strip_prefix(dir) {
                out.push(r.display().to_string());
            }
        }
    }
    out.sort();
    out
}
