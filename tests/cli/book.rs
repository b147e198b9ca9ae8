//! The README and the book under `docs/` kept true: every local link resolves and every book
//! page is in `SUMMARY.md` (mdBook refuses nothing of that by itself); the README's headline
//! table is the report's summary table; the generated reference pages (the CLI's help, the
//! stage kinds, the pipeline file's JSON Schema) are what the binary prints today; and the tutorial's `sh` blocks run, in
//! order, in one shell, on a fresh workspace, after which the experiments page's `exp diff`
//! sample is what the binary prints for the tutorial's experiment.
//!
//! A stale generated page fails with the command that rewrites it:
//! `PIPELINE_BLESS=1 cargo test --release --test cli book::`.

use crate::common::pipeline;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;
use testsupport::prerequisite::python3_with;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// README.md and every Markdown file below `docs/`, sorted.
fn markdown_files() -> Vec<PathBuf> {
    let mut files = vec![root().join("README.md")];
    let mut stack = vec![root().join("docs")];
    while let Some(dir) = stack.pop() {
        for entry in fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|e| e == "md") {
                files.push(path);
            }
        }
    }
    files.sort();
    files
}

/// The lines of `text` outside fenced code blocks, with their 1-based numbers.
fn prose_lines(text: &str) -> Vec<(usize, &str)> {
    let mut fenced = false;
    let mut lines = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
        } else if !fenced {
            lines.push((i + 1, line));
        }
    }
    lines
}

/// The targets of the Markdown links `[label](target)` on one line.
fn link_targets(line: &str) -> Vec<&str> {
    let mut targets = Vec::new();
    let mut rest = line;
    while let Some(at) = rest.find("](") {
        let after = &rest[at + 2..];
        let end = after.find(')').unwrap_or(after.len());
        targets.push(&after[..end]);
        rest = &after[end..];
    }
    targets
}

fn is_local(target: &str) -> bool {
    !(target.is_empty()
        || target.starts_with('#')
        || target.contains("://")
        || target.starts_with("mailto:"))
}

#[test]
fn every_local_link_of_the_readme_and_the_book_resolves() {
    let mut broken = Vec::new();
    for file in markdown_files() {
        let text = fs::read_to_string(&file).unwrap();
        for (line_no, line) in prose_lines(&text) {
            for target in link_targets(line).into_iter().filter(|t| is_local(t)) {
                let path = target.split('#').next().unwrap();
                if !file.parent().unwrap().join(path).exists() {
                    let rel = file.strip_prefix(root()).unwrap().display();
                    broken.push(format!("{rel}:{line_no}: {target}"));
                }
            }
        }
    }
    assert!(
        broken.is_empty(),
        "links to nothing:\n{}",
        broken.join("\n")
    );
}

#[test]
fn every_book_page_is_in_the_summary_and_every_chapter_exists() {
    let docs = root().join("docs");
    let summary = fs::read_to_string(docs.join("SUMMARY.md")).unwrap();
    let chapters: Vec<&str> = summary.lines().flat_map(link_targets).collect();
    for chapter in &chapters {
        assert!(
            docs.join(chapter).exists(),
            "SUMMARY.md names {chapter}, which is missing"
        );
    }
    for file in markdown_files().iter().filter(|f| f.starts_with(&docs)) {
        let rel = file
            .strip_prefix(&docs)
            .unwrap()
            .to_string_lossy()
            .into_owned();
        assert!(
            rel == "SUMMARY.md" || chapters.contains(&rel.as_str()),
            "docs/{rel} is not a chapter of docs/SUMMARY.md"
        );
    }
}

/// The rows of the first Markdown table after `heading` in `text`.
fn table_after<'a>(text: &'a str, heading: &str) -> Vec<&'a str> {
    let lines: Vec<&str> = text.lines().collect();
    let start = lines
        .iter()
        .position(|l| l.starts_with(heading))
        .unwrap_or_else(|| panic!("no line starting with {heading:?}"));
    lines[start + 1..]
        .iter()
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .copied()
        .collect()
}

#[test]
fn the_readme_headline_table_is_the_reports_summary() {
    let report = fs::read_to_string(root().join("results/report/report.md")).unwrap();
    let readme = fs::read_to_string(root().join("README.md")).unwrap();
    let summary = table_after(&report, "## Summary");
    assert!(summary.len() > 3, "the report has no summary table");
    let headline = table_after(&readme, "<!-- headline");
    if headline != summary {
        bless_or_fail(
            "README.md",
            &replace_table(&readme, "<!-- headline", &summary),
            "the README's headline table differs from results/report/report.md's summary",
        );
    }
}

fn replace_table(text: &str, heading: &str, rows: &[&str]) -> String {
    let old = table_after(text, heading).join("\n");
    text.replacen(&old, &rows.join("\n"), 1)
}

/// Writes `fresh` over the file under `PIPELINE_BLESS=1`; fails naming the command otherwise.
fn bless_or_fail(rel: &str, fresh: &str, what: &str) {
    let path = root().join(rel);
    if std::env::var_os("PIPELINE_BLESS").is_some() {
        fs::write(&path, fresh).unwrap();
        return;
    }
    let old = fs::read_to_string(&path).unwrap_or_default();
    let line = old
        .lines()
        .zip(fresh.lines())
        .position(|(a, b)| a != b)
        .map_or(old.lines().count().min(fresh.lines().count()) + 1, |i| {
            i + 1
        });
    panic!(
        "{what} (from {rel}:{line}); regenerate with \
         `PIPELINE_BLESS=1 cargo test --release --test cli book::` and commit {rel}"
    );
}

/// `pipeline ARGS --help` as the binary prints it.
fn help(args: &[&str]) -> String {
    let out = Command::new(pipeline().path())
        .args(args)
        .arg("--help")
        .output()
        .unwrap();
    assert!(out.status.success(), "pipeline {args:?} --help failed");
    String::from_utf8(out.stdout).unwrap()
}

/// The subcommands a help text lists under `Commands:` (not `help`).
fn subcommands(help: &str) -> Vec<String> {
    help.lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|name| *name != "help")
        .map(str::to_string)
        .collect()
}

/// The help of `pipeline` and of every (nested) subcommand, one section each.
fn cli_reference() -> String {
    let mut page = String::from(
        "# Command-line reference\n\n\
         Generated from the binary's own `--help` of every command by `tests/cli/book.rs`, which \
         fails when this page is stale (`PIPELINE_BLESS=1 cargo test --release --test cli \
         book::` rewrites it). Exit codes everywhere: 0 success; 1 a stage failed or a \
         verification found a difference; 2 bad usage, a bad pipeline file or an unreadable \
         input; 130 interrupted.\n",
    );
    let mut queue = vec![Vec::<String>::new()];
    while let Some(path) = queue.pop() {
        let args: Vec<&str> = path.iter().map(String::as_str).collect();
        let text = help(&args);
        let title = std::iter::once("pipeline").chain(args.iter().copied());
        page += &format!(
            "\n## {}\n\n```text\n{}```\n",
            title.collect::<Vec<_>>().join(" "),
            text
        );
        for sub in subcommands(&text).into_iter().rev() {
            let mut child = path.clone();
            child.push(sub);
            queue.push(child);
        }
    }
    page
}

#[test]
fn the_cli_reference_page_is_what_the_binary_prints() {
    let fresh = cli_reference();
    let rel = "docs/reference/cli.md";
    if fs::read_to_string(root().join(rel)).ok().as_deref() != Some(fresh.as_str()) {
        bless_or_fail(rel, &fresh, "the CLI reference is stale");
    }
}

#[test]
fn the_published_schema_is_what_the_binary_prints() {
    let out = Command::new(pipeline().path())
        .arg("schema")
        .output()
        .unwrap();
    assert!(out.status.success(), "pipeline schema failed");
    let fresh = String::from_utf8(out.stdout).unwrap();
    let rel = "pipeline.schema.json";
    if fs::read_to_string(root().join(rel)).ok().as_deref() != Some(fresh.as_str()) {
        bless_or_fail(rel, &fresh, "the published JSON Schema is stale");
    }
}

/// The stage kinds, from `pipeline kinds --json`: one section per kind with its ports.
fn kinds_reference() -> String {
    let out = Command::new(pipeline().path())
        .args(["kinds", "--json"])
        .output()
        .unwrap();
    let kinds: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let mut page = String::from(
        "# Stage kinds\n\n\
         Generated from `pipeline kinds --json` (the registry) by `tests/cli/book.rs`, which \
         fails when this page is stale. A stage's `uses:` names its kind.\n",
    );
    for kind in kinds.as_array().unwrap() {
        page += &format!(
            "\n## `{}` (version {})\n\n{}\n",
            kind["name"].as_str().unwrap(),
            kind["version"],
            markdown_text(kind["doc"].as_str().unwrap())
        );
        page += &ports_table(&kind["inputs"], "input");
        page += &ports_table(&kind["outputs"], "output");
    }
    page
}

/// Text that Markdown shows as written: no table cell breaks, no HTML tags.
fn markdown_text(text: &str) -> String {
    text.replace('|', "\\|")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn ports_table(ports: &serde_json::Value, what: &str) -> String {
    let ports = ports.as_array().unwrap();
    if ports.is_empty() {
        return String::new();
    }
    let mut table = format!("\n| {what} | | what it is |\n|---|---|---|\n");
    for port in ports {
        let flags: Vec<&str> = [
            ("many", "many"),
            ("optional", "optional"),
            ("publish", "published"),
        ]
        .iter()
        .filter(|(key, _)| port[*key].as_bool() == Some(true))
        .map(|(_, word)| *word)
        .collect();
        let file = port["file"]
            .as_str()
            .map(|f| format!("`{f}` "))
            .unwrap_or_default();
        let doc = markdown_text(port["doc"].as_str().unwrap_or(""));
        table += &format!(
            "| `{}` | {file}{} | {doc} |\n",
            port["name"].as_str().unwrap(),
            flags.join(", ")
        );
    }
    table
}

#[test]
fn the_stage_kinds_page_is_what_the_registry_says() {
    let fresh = kinds_reference();
    let rel = "docs/reference/kinds.md";
    if fs::read_to_string(root().join(rel)).ok().as_deref() != Some(fresh.as_str()) {
        bless_or_fail(rel, &fresh, "the stage-kind reference is stale");
    }
}

/// The `sh` blocks of a Markdown page, in order.
fn shell_blocks(text: &str) -> Vec<String> {
    let mut blocks = Vec::new();
    let mut current: Option<String> = None;
    for line in text.lines() {
        match (&mut current, line.trim_end()) {
            (None, "```sh") => current = Some(String::new()),
            (Some(block), "```") => {
                blocks.push(std::mem::take(block));
                current = None;
            }
            (Some(block), _) => {
                block.push_str(line);
                block.push('\n');
            }
            (None, _) => {}
        }
    }
    blocks
}

#[test]
#[ignore = "needs python3 (the tutorial's own stage is a Python script); run with --ignored"]
fn the_getting_started_tutorial_runs_as_written() {
    if python3_with(&[]).is_none() {
        return;
    }
    let page = fs::read_to_string(root().join("docs/getting-started.md")).unwrap();
    let blocks = shell_blocks(&page);
    assert!(blocks.len() >= 5, "the tutorial lost its commands");
    let dir = tempfile::tempdir().unwrap();
    let bin_dir = pipeline().path().parent().unwrap().to_path_buf();
    let path = format!(
        "{}:{}",
        bin_dir.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let script = format!("set -euo pipefail\n{}", blocks.join("\n"));
    let out = Command::new("bash")
        .arg("-c")
        .arg(&script)
        .current_dir(dir.path())
        .env("PATH", path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "the tutorial failed:\n--- stdout\n{}\n--- stderr\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let ws = dir.path().join("paper");
    assert!(ws.join("results/report/report.md").exists());
    assert!(ws.join("experiments/eta=5/pipeline.lock").exists());
    let squares = fs::read_to_string(ws.join("lab.results/squares/squares.json")).unwrap();
    assert!(squares.contains("\"sum_of_squares\": 285"), "{squares}");
    // The experiments page shows what `exp diff` prints for the tutorial's experiment.
    let diff = Command::new(pipeline().path())
        .args(["exp", "diff", "baseline", "eta=5"])
        .current_dir(&ws)
        .output()
        .unwrap();
    assert!(
        diff.status.success(),
        "{}",
        String::from_utf8_lossy(&diff.stderr)
    );
    let rel = "docs/guide/experiments.md";
    let page = fs::read_to_string(root().join(rel)).unwrap();
    let fresh = with_diff_sample(&page, &String::from_utf8(diff.stdout).unwrap());
    if fresh != page {
        bless_or_fail(
            rel,
            &fresh,
            "the `exp diff baseline eta=5` sample is not what the binary prints",
        );
    }
}

/// The experiments page with the block after its `exp diff baseline eta=5` heading line
/// replaced by `diff`.
fn with_diff_sample(page: &str, diff: &str) -> String {
    let intro = "`exp diff baseline eta=5` on the paper pipeline:\n\n```\n";
    let start = page.find(intro).expect("the page lost its exp diff sample") + intro.len();
    let end = start
        + page[start..]
            .find("```\n")
            .expect("the sample's block is not closed");
    format!("{}{diff}{}", &page[..start], &page[end..])
}

#[test]
fn the_documented_binary_size_is_the_built_one() {
    // "The binary is N MB (B bytes on DATE)": the bytes are a measurement of one day; the
    // binary may grow or shrink a little with every change, not by a fifth unnoticed.
    let page = fs::read_to_string(root().join("docs/contributing.md")).unwrap();
    let text = page.split_whitespace().collect::<Vec<_>>().join(" ");
    let bytes: f64 = text
        .split_once("The binary is ")
        .and_then(|(_, rest)| rest.split_once(" MB ("))
        .and_then(|(_, rest)| rest.split_once(" bytes"))
        .map(|(n, _)| n.replace(',', ""))
        .and_then(|n| n.parse().ok())
        .expect("docs/contributing.md says `The binary is N MB (B bytes on DATE)`");
    let built = fs::metadata(pipeline().path()).unwrap().len() as f64;
    assert!(
        (built / bytes - 1.0).abs() < 0.2,
        "docs/contributing.md says {bytes} bytes, the built binary has {built}: measure it again"
    );
}
