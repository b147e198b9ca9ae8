//! A temporary workspace: a directory holding a `pipeline.yaml`, removed when the test ends,
//! in which the binary under test runs.

use crate::{Binary, Run};
use std::path::{Path, PathBuf};
use std::process::Command;

pub struct Ws {
    pub dir: tempfile::TempDir,
    bin: Binary,
}

impl Ws {
    /// A fresh directory whose `pipeline.yaml` is `pipeline`, where `bin` will run.
    pub fn new(bin: &Binary, pipeline: &str) -> Ws {
        let dir = tempfile::tempdir().expect("a temporary directory");
        std::fs::write(dir.path().join("pipeline.yaml"), pipeline).expect("writing pipeline.yaml");
        Ws {
            dir,
            bin: bin.clone(),
        }
    }
    pub fn path(&self) -> &Path {
        self.dir.path()
    }
    pub fn file(&self, rel: &str) -> PathBuf {
        self.dir.path().join(rel)
    }
    /// Writes `text` to `rel`, creating its directories.
    pub fn write(&self, rel: &str, text: &str) {
        let p = self.file(rel);
        std::fs::create_dir_all(p.parent().expect("a file below the workspace")).unwrap();
        std::fs::write(p, text).unwrap();
    }
    pub fn read(&self, rel: &str) -> String {
        std::fs::read_to_string(self.file(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
    }
    /// The binary with `args` in this workspace, not yet started.
    pub fn cmd(&self, args: &[&str]) -> Command {
        self.bin.command(self.path(), args)
    }
    pub fn run(&self, args: &[&str]) -> Run {
        self.bin.run(self.path(), args)
    }
    /// Runs and asserts exit code 0, showing the output on failure.
    pub fn ok(&self, args: &[&str]) -> Run {
        self.expect(args, 0)
    }
    /// Runs and asserts the exit code, showing the output on failure.
    pub fn expect(&self, args: &[&str], code: i32) -> Run {
        self.bin.expect(self.path(), args, code)
    }
    /// Every file path of the store's objects (`artifacts/objects/<2 hex>/<rest>`), sorted.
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
