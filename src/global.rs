//! The global options, listed under their own heading ("Global options") and offered only by
//! the subcommands they apply to: `-f`, `--json` and `-q` everywhere; `--set` and `--exp`
//! where a command works on one view of the workspace (the baseline or an experiment);
//! `--allow-large` where a size over a limit would be executed (or, for `status`, previewed
//! as `run` would); `--allow-outside` wherever a plan reads the file inputs.
//!
//! Each may also stand before the subcommand's name (`pipeline --set eta=5 run`, as scripts
//! written before the headings do); [`TopLevel::global`] merges both places into the one
//! [`Global`] every command reads, and refuses a flag given before a subcommand it does not
//! apply to, rather than ignoring it.

use crate::error::CliError;
use std::path::PathBuf;

/// The help heading of every global option.
pub const HEADING: &str = "Global options";

// The doc for rustdoc only: clap takes a flattened type's doc as the command's
// `about`, which with deferred subcommands (src/main.rs) would replace the command's.
#[cfg_attr(
    doc,
    doc = "`--set` and `--exp`: which view of the workspace a command works on."
)]
#[derive(clap::Args, Clone, Debug, Default)]
pub struct ViewArgs {
    /// Override a value: STAGE.PARAM=VALUE, params.NAME=VALUE, STAGE.matrix.AXIS=VALUES or
    /// seed=N (VALUE is YAML). A run with overrides is an experiment: it writes under
    /// experiments/NAME/, never pipeline.lock or results/.
    #[arg(long = "set", value_name = "KEY=VALUE", help_heading = HEADING)]
    pub set: Vec<String>,
    /// Work on experiment NAME (its lock and results under experiments/NAME/; with --set, the
    /// overrides it runs with; without, the ones it recorded) [default with --set: a name
    /// made from the overrides, e.g. eta=5].
    #[arg(long = "exp", value_name = "NAME", help_heading = HEADING)]
    pub exp: Option<String>,
}

// The doc for rustdoc only: clap takes a flattened type's doc as the command's
// `about`, which with deferred subcommands (src/main.rs) would replace the command's.
#[cfg_attr(doc, doc = "`--allow-large`.")]
#[derive(clap::Args, Clone, Debug, Default)]
pub struct LargeArgs {
    /// Accept sizes over the limits (trials, MCMC steps, clusters, matrix instances, BIRL
    /// steps, network tables...); without it, a size over a limit is refused at plan time
    /// with the estimated cost (docs/guide/limits.md).
    #[arg(long = "allow-large", help_heading = HEADING)]
    pub allow_large: bool,
}

// The doc for rustdoc only: clap takes a flattened type's doc as the command's
// `about`, which with deferred subcommands (src/main.rs) would replace the command's.
#[cfg_attr(doc, doc = "`--allow-outside`.")]
#[derive(clap::Args, Clone, Debug, Default)]
pub struct OutsideArgs {
    /// Let file inputs name files outside the workspace (the pipeline file's directory and
    /// the places its `allow_paths:` lists); `archive` then embeds them.
    #[arg(long = "allow-outside", help_heading = HEADING)]
    pub allow_outside: bool,
}

/// The global options as parsed before the subcommand's name.
#[derive(clap::Args, Clone, Debug)]
pub struct TopLevel {
    /// The pipeline file; its directory is the workspace [default: pipeline.yaml here or in
    /// the nearest parent directory that has one].
    #[arg(short = 'f', long = "file", global = true, help_heading = HEADING)]
    pub file: Option<PathBuf>,
    /// Machine-readable output on stdout, as JSON, for run, status, verify, dag, gc, push,
    /// pull, kinds, query, birl, learn, archive, inspect, metrics and every exp subcommand;
    /// show, export, init, schema, completions, man, ui, bench-engine and worker ignore it.
    #[arg(long, global = true, help_heading = HEADING)]
    pub json: bool,
    /// No progress or notices (errors still go to stderr).
    #[arg(short, long, global = true, help_heading = HEADING)]
    pub quiet: bool,
    #[command(flatten)]
    pub view: ViewArgs,
    #[command(flatten)]
    pub large: LargeArgs,
    #[command(flatten)]
    pub outside: OutsideArgs,
}

/// Which of the scoped global options a subcommand offers (see the types below).
pub trait Applies {
    fn view(&self) -> Option<&ViewArgs> {
        None
    }
    fn large(&self) -> Option<&LargeArgs> {
        None
    }
    fn outside(&self) -> Option<&OutsideArgs> {
        None
    }
}

/// Declares a set of scoped options a subcommand offers: a clap group of those fields and
/// its [`Applies`].
macro_rules! scope {
    ($(#[$doc:meta])* $name:ident { $($field:ident: $ty:ty),* }) => {
        // The doc for rustdoc only: clap would take it as the `about` of a subcommand whose
        // arguments are this type, and with deferred subcommands (src/main.rs) it would
        // replace the command's own.
        $(#[cfg_attr(doc, $doc)])*
        #[derive(clap::Args, Clone, Debug, Default)]
        pub struct $name {
            $(#[command(flatten)] pub $field: $ty,)*
        }
        impl Applies for $name {
            $(fn $field(&self) -> Option<&$ty> { Some(&self.$field) })*
        }
    };
}

scope!(
    /// Executes (or previews, as `status` and `run -n` do) a view of the workspace: run,
    /// status, verify.
    Executes { view: ViewArgs, large: LargeArgs, outside: OutsideArgs }
);
scope!(
    /// Reads a view of the workspace through its plan: dag, show, query, archive.
    Reads { view: ViewArgs, outside: OutsideArgs }
);
scope!(
    /// Plans the baseline's file without a view of its own: push, pull, and every `exp`
    /// subcommand but `run` and `rm` (they name experiments as arguments).
    Plans { outside: OutsideArgs }
);
scope!(
    /// Executes a declared sweep: `exp run`.
    Sweeps { large: LargeArgs, outside: OutsideArgs }
);
scope!(
    /// Reads a view's lock, without a plan: metrics.
    Selects { view: ViewArgs }
);
scope!(
    /// Executes a computation of its own that has a size limit: birl.
    Sizes { large: LargeArgs }
);
scope!(
    /// None of the scoped options: init, kinds, inspect, export, learn, gc, schema, ...
    Nothing {}
);

// The doc for rustdoc only, as the scopes' above.
#[cfg_attr(
    doc,
    doc = "A subcommand's own arguments and the scoped global options it offers."
)]
#[derive(clap::Args, Clone, Debug)]
pub struct With<A: clap::Args, S: clap::Args + Applies> {
    #[command(flatten)]
    pub args: A,
    #[command(flatten)]
    pub scope: S,
}

/// What every command reads of the global options, wherever they were given.
#[derive(Clone, Debug, Default)]
pub struct Global {
    pub file: Option<PathBuf>,
    pub set: Vec<String>,
    pub exp: Option<String>,
    pub json: bool,
    pub quiet: bool,
    pub allow_large: bool,
    pub allow_outside: bool,
}

impl TopLevel {
    /// The options for `pipeline COMMAND` whose scoped options are `scope`: those given
    /// before its name and those after it, together (`--set` in that order). A scoped option
    /// given before a command that does not offer it is a usage error. A command without
    /// `--allow-large` executes nothing, so a size over a limit is no reason for it to refuse
    /// a plan: it plans as if allowed.
    pub fn global(&self, command: &str, scope: &dyn Applies) -> Result<Global, CliError> {
        let not_here = |flag: &str| {
            CliError::usage(format!(
                "{flag} does not apply to `pipeline {command}` (`pipeline {command} --help` lists what does)"
            ))
        };
        let view = match scope.view() {
            Some(v) => v.clone(),
            None if !self.view.set.is_empty() => return Err(not_here("--set")),
            None if self.view.exp.is_some() => return Err(not_here("--exp")),
            None => ViewArgs::default(),
        };
        if scope.large().is_none() && self.large.allow_large {
            return Err(not_here("--allow-large"));
        }
        if scope.outside().is_none() && self.outside.allow_outside {
            return Err(not_here("--allow-outside"));
        }
        let exp = match (&self.view.exp, &view.exp) {
            (Some(a), Some(b)) if a != b => {
                return Err(CliError::usage(format!(
                    "--exp given twice, as `{a}` and as `{b}`: name one experiment"
                )));
            }
            (a, b) => b.clone().or_else(|| a.clone()),
        };
        Ok(Global {
            file: self.file.clone(),
            set: self.view.set.iter().chain(&view.set).cloned().collect(),
            exp,
            json: self.json,
            quiet: self.quiet,
            allow_large: scope
                .large()
                .is_none_or(|l| l.allow_large || self.large.allow_large),
            allow_outside: scope
                .outside()
                .is_some_and(|o| o.allow_outside || self.outside.allow_outside),
        })
    }
}

impl Global {
    /// What every plan this command builds may accept (`--allow-large`, `--allow-outside`):
    /// passed down to the engine, which keeps no global of its own.
    pub fn plan_options(&self) -> engine::plan::PlanOptions {
        engine::plan::PlanOptions {
            allow_large: self.allow_large,
            allow_outside: self.allow_outside,
        }
    }

    /// The pipeline file: `-f FILE`, else the nearest `pipeline.yaml` from the current
    /// directory upwards (like git finds its repository), else `./pipeline.yaml` (whose
    /// absence is then reported by the command).
    pub fn pipeline_file(&self) -> PathBuf {
        self.located_pipeline_file().0
    }

    /// [`Self::pipeline_file`], and whether it was found there as a file by the search
    /// upwards (false for `-f FILE`, which is not looked at here, and for the fallback), so
    /// that the caller need not `stat` it again.
    pub fn located_pipeline_file(&self) -> (PathBuf, bool) {
        if let Some(f) = &self.file {
            return (f.clone(), false);
        }
        let here = std::env::current_dir().unwrap_or_else(|_| PathBuf::from("."));
        here.ancestors()
            .map(|d| d.join("pipeline.yaml"))
            .find(|p| p.is_file())
            .map(|p| (p, true))
            .unwrap_or_else(|| (here.join("pipeline.yaml"), false))
    }
}
