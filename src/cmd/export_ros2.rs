//! `pipeline export --ros2 OUT.mcap RECORDING.mcap...`: the project's demonstrations and
//! Fig. 7 rollouts (e.g. `results/demonstrations/demonstrations.mcap`,
//! `results/fig7/fig7.mcap`) as one ROS 2 bag of CDR messages (`archive::ros2::export_ros2`):
//! each recording's topics under `/` + its file stem. Exit 2, with nothing written, when a
//! recording does not read or the output exists (without `--force`).

use crate::Global;
use crate::error::{CliError, CmdResult, Outcome};
use engine::Registry;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// Write a ROS 2 bag (one MCAP file, profile ros2) here.
    #[arg(long, value_name = "OUT.mcap", required = true)]
    pub ros2: PathBuf,
    /// Demonstrations or rollout recordings (MCAP files written by the pipeline).
    #[arg(value_name = "RECORDING.mcap", required = true)]
    pub recordings: Vec<PathBuf>,
    /// Replace OUT.mcap if it exists.
    #[arg(long)]
    pub force: bool,
}

/// `/` + the file stem with every character but letters, digits and `_` as `_`.
fn prefix_of(path: &std::path::Path) -> String {
    let stem = path
        .file_stem()
        .map_or_else(String::new, |s| s.to_string_lossy().into());
    let clean: String = stem
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    format!("/{clean}")
}

fn export(a: &Args) -> Result<usize, String> {
    if a.ros2.exists() && !a.force {
        return Err(format!(
            "{} exists; pass --force to replace it",
            a.ros2.display()
        ));
    }
    let mut read = Vec::new();
    for p in &a.recordings {
        let shown = p.display();
        let bytes = std::fs::read(p).map_err(|e| format!("cannot read {shown}: {e}"))?;
        let d = archive::read_demonstrations(&bytes).map_err(|e| format!("{shown}: {e}"))?;
        read.push((prefix_of(p), d));
    }
    let given: Vec<(&str, &archive::Demonstrations)> =
        read.iter().map(|(p, d)| (p.as_str(), d)).collect();
    let bytes = archive::ros2::export_ros2(&given).map_err(|e| e.to_string())?;
    engine::base::atomic::write_beside(&a.ros2, &bytes)
        .map_err(|e| format!("cannot write {}: {e}", a.ros2.display()))?;
    Ok(read.iter().map(|(_, d)| d.steps.len()).sum())
}

pub fn main(_g: &Global, _reg: &Registry, a: Args) -> CmdResult {
    let steps = export(&a).map_err(CliError::usage)?;
    eprintln!(
        "wrote {} ({} recording{}, {steps} steps)",
        a.ros2.display(),
        a.recordings.len(),
        if a.recordings.len() == 1 { "" } else { "s" }
    );
    Ok(Outcome::Success)
}
