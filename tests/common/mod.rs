//! Helpers for the end-to-end tests: a temp workspace and a way to run the real binary in it.
#![allow(dead_code)]

pub mod servers;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub struct Ws {
    pub dir: tempfile::TempDir,
}

pub struct Run {
    pub code: i32,
    pub stdout: String,
    pub stderr: String,
}

impl Run {
    fn from(o: Output) -> Run {
        Run {
            code: o.status.code().unwrap_or(-1),
            stdout: String::from_utf8_lossy(&o.stdout).into_owned(),
            stderr: String::from_utf8_lossy(&o.stderr).into_owned(),
        }
    }
    pub fn json(&self) -> serde_json::Value {
        serde_json::from_str(&self.stdout).unwrap_or_else(|e| {
            panic!(
                "stdout is not JSON ({e}):\n{}\nstderr:\n{}",
                self.stdout, self.stderr
            )
        })
    }
}

impl Ws {
    pub fn new(pipeline: &str) -> Ws {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("pipeline.yaml"), pipeline).unwrap();
        Ws { dir }
    }
    pub fn path(&self) -> &Path {
        self.dir.path()
    }
    pub fn file(&self, rel: &str) -> PathBuf {
        self.dir.path().join(rel)
    }
    pub fn write(&self, rel: &str, text: &str) {
        let p = self.file(rel);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, text).unwrap();
    }
    pub fn read(&self, rel: &str) -> String {
        std::fs::read_to_string(self.file(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
    }
    pub fn cmd(&self, args: &[&str]) -> Command {
        let mut c = Command::new(env!("CARGO_BIN_EXE_pipeline"));
        c.current_dir(self.path())
            .args(args)
            .env("PIPELINE_TEST_KINDS", "1");
        c
    }
    pub fn run(&self, args: &[&str]) -> Run {
        Run::from(self.cmd(args).output().unwrap())
    }
    /// Runs and asserts the exit code, showing the output on failure.
    pub fn ok(&self, args: &[&str]) -> Run {
        self.expect(args, 0)
    }
    pub fn expect(&self, args: &[&str], code: i32) -> Run {
        let r = self.run(args);
        assert_eq!(
            r.code, code,
            "pipeline {args:?} exited {}, expected {code}\nstdout:\n{}\nstderr:\n{}",
            r.code, r.stdout, r.stderr
        );
        r
    }
    /// Every file path of the store's objects.
    pub fn objects(&self) -> Vec<PathBuf> {
        let mut out = Vec::new();
        for sub in std::fs::read_dir(self.file("artifacts/objects"))
            .into_iter()
            .flatten()
            .flatten()
        {
            for f in std::fs::read_dir(sub.path())
                .into_iter()
                .flatten()
                .flatten()
            {
                out.push(f.path());
            }
        }
        out.sort();
        out
    }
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
    let ws = Ws::new(BASIC);
    ws.write("data/offset.json", "[1, 2, 3]\n");
    ws
}
