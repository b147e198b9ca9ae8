//! A program under test and what one run of it gave: exit code, stdout, stderr.

use std::fmt::Display;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The program a suite tests, with the environment variables set on every run of it. The
/// root suite names the `pipeline` binary with `env!("CARGO_BIN_EXE_pipeline")`, which only
/// an integration test of that package can expand; so the suite passes the path in.
#[derive(Debug, Clone)]
pub struct Binary {
    path: PathBuf,
    env: Vec<(String, String)>,
}

impl Binary {
    pub fn new(path: impl Into<PathBuf>) -> Binary {
        Binary {
            path: path.into(),
            env: Vec::new(),
        }
    }

    /// The same program with `name=value` in the environment of every run.
    pub fn with_env(mut self, name: &str, value: &str) -> Binary {
        self.env.push((name.to_string(), value.to_string()));
        self
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The program with `args`, in `dir`, not yet started (for callers that add to it).
    pub fn command(&self, dir: &Path, args: &[&str]) -> Command {
        let mut c = Command::new(&self.path);
        c.current_dir(dir).args(args);
        for (name, value) in &self.env {
            c.env(name, value);
        }
        c
    }

    /// Runs the program with `args` in `dir` to its end.
    pub fn run(&self, dir: &Path, args: &[&str]) -> Run {
        Run::of(&mut self.command(dir, args))
    }

    /// Runs and asserts the exit code, showing the output on failure.
    pub fn expect(&self, dir: &Path, args: &[&str], code: i32) -> Run {
        let name = self.path.file_name().unwrap_or_default().to_string_lossy();
        self.run(dir, args)
            .expect_code(code, format_args!("{name} {args:?}"))
    }
}

/// What a finished process gave: its exit code (-1 when a signal ended it) and its output as
/// text (lossily: a test compares text, and invalid UTF-8 shows up as U+FFFD).
#[derive(Debug, Clone)]
pub struct Run {
    pub code: i32,
    pub stdout: String,
    pub stderr: String,
}

impl Run {
    /// Runs `cmd` to its end; a command that cannot start fails the test.
    pub fn of(cmd: &mut Command) -> Run {
        let o = cmd
            .output()
            .unwrap_or_else(|e| panic!("cannot run {:?}: {e}", cmd.get_program()));
        Run::from(o)
    }

    /// Asserts the exit code, showing `what` ran and its output on failure.
    pub fn expect_code(self, code: i32, what: impl Display) -> Run {
        assert_eq!(
            self.code, code,
            "{what} exited {}, expected {code}\nstdout:\n{}\nstderr:\n{}",
            self.code, self.stdout, self.stderr
        );
        self
    }

    /// Stdout parsed as JSON; output that is not JSON fails the test, showing it.
    pub fn json(&self) -> serde_json::Value {
        serde_json::from_str(&self.stdout).unwrap_or_else(|e| {
            panic!(
                "stdout is not JSON ({e}):\n{}\nstderr:\n{}",
                self.stdout, self.stderr
            )
        })
    }
}

impl From<Output> for Run {
    fn from(o: Output) -> Run {
        Run {
            code: o.status.code().unwrap_or(-1),
            stdout: String::from_utf8_lossy(&o.stdout).into_owned(),
            stderr: String::from_utf8_lossy(&o.stderr).into_owned(),
        }
    }
}
