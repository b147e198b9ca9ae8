//! The command lines a replayed `status` or no-op `run` is given, parsed without clap.
//!
//! Building clap's command (the top level and the subcommand's arguments) and parsing with it
//! is about a quarter of a replayed status's instructions. The few argument vectors a script
//! or a make-like loop repeats, `status`, `run` with `-j N`, the global `-q`, `--json` and
//! `-f FILE`, are parsed here into exactly the [`Cli`] clap would give; anything else (help,
//! version, an error, a repeated flag, a target, any other flag or command, an argument that
//! is not UTF-8) is left to clap, which parses, explains or refuses it as before (ripgrep's
//! and cargo's split of a fast path and the full parser). A unit test holds every vector this
//! accepts, over a generated corpus, to clap's parse of it.

use crate::cmd::events::EventsArgs;
use crate::cmd::executor::{ExecutorArgs, Kind};
use crate::global::{Executes, LargeArgs, OutsideArgs, TopLevel, ViewArgs, With};
use crate::{Cli, Command, cmd};
use std::ffi::OsString;
use std::path::PathBuf;

#[derive(Clone, Copy, PartialEq, Eq)]
enum Sub {
    Status,
    Run,
}

/// `args` (the program's name first, as `std::env::args_os` gives) as clap would parse it,
/// or None when clap must parse it.
pub(crate) fn parse(args: &[OsString]) -> Option<Cli> {
    let mut file: Option<PathBuf> = None;
    let mut json = false;
    let mut quiet = false;
    let mut sub: Option<Sub> = None;
    let mut jobs: Option<usize> = None;
    let mut words = args.get(1..)?.iter();
    while let Some(word) = words.next() {
        let word = word.to_str()?;
        // A flag's value as clap takes it: the next word, unless it looks like a flag.
        let mut value = || -> Option<&str> {
            let v = words.next()?.to_str()?;
            (!v.is_empty() && !v.starts_with('-')).then_some(v)
        };
        match word {
            "-q" | "--quiet" if !quiet => quiet = true,
            "--json" if !json => json = true,
            "-f" | "--file" if file.is_none() => file = Some(PathBuf::from(value()?)),
            _ if file.is_none() && word.starts_with("--file=") => {
                let v = &word["--file=".len()..];
                if v.is_empty() || v.starts_with('-') {
                    return None;
                }
                file = Some(PathBuf::from(v));
            }
            "status" if sub.is_none() => sub = Some(Sub::Status),
            "run" if sub.is_none() => sub = Some(Sub::Run),
            "-j" | "--jobs" if sub == Some(Sub::Run) && jobs.is_none() => {
                jobs = Some(cmd::parse_jobs(value()?).ok()?);
            }
            _ if sub == Some(Sub::Run) && jobs.is_none() => {
                let v = word
                    .strip_prefix("--jobs=")
                    .or_else(|| word.strip_prefix("-j"))?;
                if v.is_empty() || v.starts_with(['=', '-']) {
                    return None;
                }
                jobs = Some(cmd::parse_jobs(v).ok()?);
            }
            _ => return None,
        }
    }
    let global = TopLevel {
        file,
        json,
        quiet,
        view: ViewArgs::default(),
        large: LargeArgs::default(),
        outside: OutsideArgs::default(),
    };
    let command = match sub? {
        Sub::Status => Command::Status(With {
            args: cmd::status::Args {
                targets: Vec::new(),
                why: false,
                force: Vec::new(),
            },
            scope: Executes::default(),
        }),
        Sub::Run => Command::Run(With {
            args: cmd::run::Args {
                targets: Vec::new(),
                jobs,
                force: Vec::new(),
                dry_run: false,
                from_archive: None,
                keep: None,
                allow_commands: false,
                executor: ExecutorArgs {
                    executor: Kind::Local,
                    partition: None,
                    account: None,
                    time: None,
                    mem: None,
                    max_jobs: None,
                    chunk: None,
                },
                remote: None,
                no_remote: false,
                push: false,
                events: EventsArgs::default(),
            },
            scope: Executes::default(),
        }),
    };
    Some(Cli { global, command })
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    /// What a parse gave, for the two commands this module parses (None for any other).
    fn describe(cli: &Cli) -> Option<String> {
        match &cli.command {
            Command::Status(w) => Some(format!(
                "{:?} status {:?} {:?}",
                cli.global, w.args, w.scope
            )),
            Command::Run(w) => Some(format!("{:?} run {:?} {:?}", cli.global, w.args, w.scope)),
            _ => None,
        }
    }

    fn argv(words: &[&str]) -> Vec<OsString> {
        std::iter::once("pipeline")
            .chain(words.iter().copied())
            .map(OsString::from)
            .collect()
    }

    /// Checks one vector: if this module accepts it, clap accepts it and gives the same.
    /// Returns whether this module accepted it.
    fn check(words: &[&str]) -> bool {
        let args = argv(words);
        let Some(fast) = parse(&args) else {
            return false;
        };
        let full = Cli::try_parse_from(&args)
            .unwrap_or_else(|e| panic!("{words:?}: accepted here, refused by clap: {e}"));
        assert_eq!(describe(&fast), describe(&full), "{words:?}");
        assert!(describe(&fast).is_some(), "{words:?}");
        true
    }

    /// The words the corpus is made of: what this module accepts, its near misses and what
    /// only clap knows.
    const WORDS: &[&str] = &[
        "status",
        "run",
        "-q",
        "--quiet",
        "--json",
        "-f",
        "--file",
        "p.yaml",
        "-j",
        "--jobs",
        "1",
        "4",
        " 2",
        "0",
        "99999",
        "x",
        "-j1",
        "-j0",
        "-j=1",
        "-jx",
        "--jobs=3",
        "--jobs=",
        "-j-1",
        "-qj1",
        "-f=p",
        "--file=p.yaml",
        "-",
        "--",
        "",
        "--why",
        "--force",
        "-h",
        "--help",
        "-V",
        "--set",
        "a=1",
        "--allow-large",
        "dag",
        "-n",
    ];

    #[test]
    fn every_vector_accepted_is_parsed_as_clap_parses_it() {
        let mut accepted = 0;
        let mut total = 0;
        for a in WORDS {
            for b in WORDS {
                for c in WORDS {
                    for words in [&[*a][..], &[*a, *b], &[*a, *b, *c]] {
                        total += 1;
                        accepted += usize::from(check(words));
                    }
                }
            }
        }
        // Longer vectors, drawn from the words (a fixed linear congruential sequence).
        let mut state: u64 = 0x2545_f491_4f6c_dd1d;
        let mut next = |n: usize| {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 33) as usize % n
        };
        // Mostly words this module knows, so that many long vectors are accepted.
        let known = &WORDS[..14];
        for _ in 0..20_000 {
            let len = 4 + next(4);
            let words: Vec<&str> = (0..len)
                .map(|_| {
                    if next(8) == 0 {
                        WORDS[next(WORDS.len())]
                    } else {
                        known[next(known.len())]
                    }
                })
                .collect();
            total += 1;
            accepted += usize::from(check(&words));
        }
        assert!(accepted > 1_000, "{accepted} of {total} accepted");
    }

    #[test]
    fn the_replayed_commands_are_parsed_here() {
        for words in [
            &["status"][..],
            &["status", "-q"],
            &["-q", "status"],
            &["--json", "status"],
            &["-f", "p.yaml", "status", "-q"],
            &["--file=p.yaml", "status"],
            &["run"],
            &["run", "-q", "-j1"],
            &["-q", "run", "-j", "1"],
            &["run", "--jobs=4", "--quiet"],
            &["-f", "p.yaml", "run", "-j", "2"],
        ] {
            assert!(check(words), "{words:?}");
        }
        for words in [
            &["status", "-q", "-q"][..],
            &["run", "-j1", "-j2"],
            &["-j1", "run"],
            &["status", "-j1"],
            &["run", "-j0"],
            &["run", "stage"],
            &["status", "--why"],
            &["--help"],
            &["-q"],
            &[],
        ] {
            assert!(!check(words), "{words:?}");
        }
    }
}
