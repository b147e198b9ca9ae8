//! `pipeline completions SHELL` and `pipeline man [COMMAND...] [--dir DIR]`: the shell
//! completion script (clap_complete) and the manual pages (clap_mangen, roff), both generated
//! from the same clap definitions as `--help`, so they cannot drift from it. Hidden commands
//! (`worker`, `bench-engine`) get no page (clap_complete's scripts still complete their
//! names, as they are valid commands).

use super::write_stdout_bytes;
use crate::Global;
use crate::error::{CliError, CmdResult, Outcome};
use engine::Registry;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct CompletionsArgs {
    /// The shell to complete for. Install e.g. with `pipeline completions bash >
    /// ~/.local/share/bash-completion/completions/pipeline`, `pipeline completions zsh >
    /// ~/.zfunc/_pipeline` (with ~/.zfunc in fpath) or `pipeline completions fish >
    /// ~/.config/fish/completions/pipeline.fish`.
    #[arg(value_enum)]
    pub shell: clap_complete::Shell,
}

pub fn completions(_g: &Global, _reg: &Registry, a: CompletionsArgs) -> CmdResult {
    let mut cmd = crate::cli_command();
    let mut script = Vec::new();
    clap_complete::generate(a.shell, &mut cmd, "pipeline", &mut script);
    write_stdout_bytes(&script)?;
    Ok(Outcome::Success)
}

#[derive(clap::Args)]
pub struct ManArgs {
    /// The (sub)command whose page to print, e.g. `run` or `exp run` [default: the page of
    /// `pipeline` itself].
    pub command: Vec<String>,
    /// Write every page (pipeline.1, pipeline-run.1, pipeline-exp-run.1, ...) into DIR
    /// instead, e.g. `pipeline man --dir ~/.local/share/man/man1` (then `man pipeline-run`).
    #[arg(long, value_name = "DIR", conflicts_with = "command")]
    pub dir: Option<PathBuf>,
}

pub fn man(g: &Global, _reg: &Registry, a: ManArgs) -> CmdResult {
    let mut cmd = crate::cli_command().disable_help_subcommand(true);
    cmd.build();
    if let Some(dir) = &a.dir {
        std::fs::create_dir_all(dir)
            .and_then(|()| clap_mangen::generate_to(cmd, dir))
            .map_err(|e| {
                CliError::usage(format!(
                    "cannot write the pages into {}: {e}",
                    dir.display()
                ))
            })?;
        if !g.quiet {
            eprintln!("wrote the manual pages into {}", dir.display());
        }
        return Ok(Outcome::Success);
    }
    let mut page = &cmd;
    for (i, name) in a.command.iter().enumerate() {
        page = page
            .get_subcommands()
            .find(|s| s.get_name() == name && !s.is_hide_set())
            .ok_or_else(|| {
                let known: Vec<&str> = page
                    .get_subcommands()
                    .filter(|s| !s.is_hide_set())
                    .map(|s| s.get_name())
                    .collect();
                let parent: Vec<&str> = std::iter::once("pipeline")
                    .chain(a.command[..i].iter().map(String::as_str))
                    .collect();
                CliError::usage(format!(
                    "`{}` has no subcommand `{name}` (its subcommands: {})",
                    parent.join(" "),
                    known.join(", ")
                ))
            })?;
    }
    let mut roff = Vec::new();
    clap_mangen::Man::new(page.clone())
        .render(&mut roff)
        .map_err(CliError::Stdout)?;
    write_stdout_bytes(&roff)?;
    Ok(Outcome::Success)
}
