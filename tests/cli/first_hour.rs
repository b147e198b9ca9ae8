//! What a newcomer sees, through the real binary in temp workspaces: `run` ends by naming the
//! file to read first, `show` of a binary artifact on a terminal prints its path rather than
//! its bytes (and the bytes when piped), and `--help` says which commands `--json` changes.

use crate::common::{Ws, workspace};
use std::process::Command;

/// Two sinks with Markdown outputs (`notes`, declared first, and `summary`, declared last and
/// reading `table`), so the one named must be the last declared sink, not any Markdown file.
const REPORTING: &str = r#"version: 1
seed: 1
stages:
  notes:
    uses: command
    shell: true
    run: 'printf "notes\n" > {outputs.md}'
    outputs: {md: notes.md}
  table:
    uses: command
    shell: true
    run: 'printf "| a |\n" > {outputs.md}'
    outputs: {md: table.md}
  summary:
    uses: command
    shell: true
    run: 'cat {inputs.table} > {outputs.md}'
    inputs: {table: table.md}
    outputs: {md: summary.md}
"#;

#[test]
fn run_names_the_report_whenever_it_completed_it() {
    let ws = workspace(REPORTING);
    let r = ws.ok(&["run", "-j", "1"]);
    let last = r.stderr.lines().last().unwrap_or_default();
    assert!(
        last.contains("; wrote 3 files under results/ (report: results/summary/summary.md)"),
        "{}",
        r.stderr
    );
    assert_eq!(ws.read("results/summary/summary.md"), "| a |\n");

    // A rerun writes nothing (the bytes are already there), and still names it: a fresh
    // clone whose results/ are committed never writes them on its first run.
    let r = ws.ok(&["run"]);
    assert!(
        r.stderr.contains("3 instances: 0 executed, 3 cached")
            && r.stderr
                .contains("; results in results/ (report: results/summary/summary.md)"),
        "{}",
        r.stderr
    );

    // A run of other targets (here `notes`, a sink declared before `summary`) did not make
    // the report: it is not named.
    let r = ws.ok(&["run", "notes"]);
    assert!(!r.stderr.contains("report:"), "{}", r.stderr);

    // Quiet and --json runs print no such line.
    let r = ws.ok(&["run", "-q"]);
    assert_eq!(r.stderr, "");
    let j = ws.ok(&["--json", "run"]).json();
    assert_eq!(j["cached"], 3);
}

#[test]
fn a_pipeline_without_a_markdown_sink_names_no_report() {
    let ws = workspace(
        r#"version: 1
seed: 1
stages:
  page:
    uses: command
    shell: true
    run: 'printf x > {outputs.o}'
    outputs: {o: page.txt}
"#,
    );
    let r = ws.ok(&["run"]);
    assert!(
        r.stderr.contains("; wrote results/page/page.txt") && !r.stderr.contains("report:"),
        "{}",
        r.stderr
    );
}

/// A stage whose output is binary: a NUL byte in otherwise valid UTF-8 (`nul`), or bytes that
/// are not UTF-8 (`latin`).
const BINARY: &str = r#"version: 1
seed: 1
stages:
  nul:
    uses: command
    shell: true
    run: 'printf "ab\000cd" > {outputs.o}'
    outputs: {o: nul.bin}
  latin:
    uses: command
    shell: true
    run: 'printf "caf\351" > {outputs.o}'
    outputs: {o: latin.txt}
"#;

/// Runs `pipeline ARGS` in `ws` with stdout on a pseudo-terminal (util-linux `script`) and
/// returns what the terminal showed.
fn on_a_terminal(ws: &Ws, args: &str) -> String {
    let cmd = format!("{} {args}", crate::common::pipeline().path().display());
    let o = Command::new("script")
        .current_dir(ws.path())
        .args(["-qec", &cmd, "/dev/null"])
        .output()
        .expect("running util-linux `script` (Debian package bsdutils)");
    assert!(o.status.success(), "{cmd}: {o:?}");
    String::from_utf8_lossy(&o.stdout).replace("\r\n", "\n")
}

#[test]
fn show_prints_the_path_of_a_binary_artifact_on_a_terminal_and_its_bytes_into_a_pipe() {
    let ws = workspace(BINARY);
    ws.ok(&["run"]);
    for (sel, file, bytes) in [
        ("nul", "results/nul/nul.bin", &b"ab\0cd"[..]),
        ("latin", "results/latin/latin.txt", &b"caf\xe9"[..]),
    ] {
        assert_eq!(std::fs::read(ws.file(file)).unwrap(), bytes);
        // Piped: the bytes, exactly.
        let o = ws.cmd(&["show", sel]).output().unwrap();
        assert!(o.status.success(), "{o:?}");
        assert_eq!(o.stdout, bytes, "{sel} piped");
        // On a terminal: the path (of the published copy) and, on stderr, why and the size.
        let shown = on_a_terminal(&ws, &format!("show {sel}"));
        let first = shown.lines().next().unwrap_or_default();
        assert!(
            std::path::Path::new(first).ends_with(file),
            "{sel}: {shown:?}"
        );
        assert_eq!(std::fs::read(first).unwrap(), bytes, "{sel}: {first}");
        assert!(
            shown.contains(&format!("is binary, {} bytes", bytes.len())),
            "{sel}: {shown:?}"
        );
        assert!(
            !shown.contains("ab\u{0}cd") && !shown.contains("caf\u{fffd}"),
            "{sel}: no bytes on the terminal: {shown:?}"
        );
    }
    // Text still prints on a terminal.
    let ws = workspace(REPORTING);
    ws.ok(&["run"]);
    assert_eq!(on_a_terminal(&ws, "show notes").trim_end(), "notes");
}

/// The commands `--help` says `--json` changes, and the ones it says ignore it.
fn json_help() -> (Vec<String>, Vec<String>) {
    let ws = workspace("version: 1\nstages: {}\n");
    let help = ws.ok(&["--help"]).stdout;
    // The flag's line and its continuation lines, up to the next option.
    let mut lines = help
        .lines()
        .skip_while(|l| !l.trim_start().starts_with("--json"));
    let first = lines.next().expect("--help documents --json");
    let mut para = first.trim_start().trim_start_matches("--json").to_string();
    for l in lines.take_while(|l| !l.trim().is_empty() && !l.trim_start().starts_with('-')) {
        para.push(' ');
        para.push_str(l.trim());
    }
    let para = para.split_whitespace().collect::<Vec<_>>().join(" ");
    let names = |s: &str| -> Vec<String> {
        s.split([',', ' '])
            .filter(|w| !w.is_empty() && *w != "and")
            .map(str::to_string)
            .collect()
    };
    let (changes, ignores) = para
        .split_once(" for ")
        .and_then(|(_, rest)| rest.split_once("; "))
        .unwrap_or_else(|| panic!("--json help: {para}"));
    let listed = names(&changes.replace(" and every exp subcommand", ", exp"));
    let ignored = names(ignores.split(" ignore it").next().unwrap());
    (listed, ignored)
}

#[test]
fn help_lists_every_command_json_changes() {
    let (listed, ignored) = json_help();
    // Every command of `--help` is classified, one way or the other.
    let ws = crate::common::basic();
    let help = ws.ok(&["--help"]).stdout;
    let commands: Vec<&str> = help
        .split("Commands:")
        .nth(1)
        .unwrap()
        .split("Options:")
        .next()
        .unwrap()
        .lines()
        .filter_map(|l| {
            let rest = l.strip_prefix("  ")?;
            if rest.starts_with(' ') {
                None
            } else {
                rest.split_whitespace().next()
            }
        })
        .filter(|c| *c != "help")
        .collect();
    assert!(commands.len() > 15, "{commands:?}");
    for c in &commands {
        assert!(
            listed.iter().any(|l| l == c) != ignored.iter().any(|l| l == c),
            "{c}: listed {listed:?}, ignored {ignored:?}"
        );
    }
    // The listed ones that run on a small workspace do print JSON on stdout...
    ws.ok(&["run", "-q"]);
    for args in [
        &["--json", "run"][..],
        &["--json", "status"],
        &["--json", "verify"],
        &["--json", "dag"],
        &["--json", "kinds"],
        &["--json", "metrics"],
        &["--json", "gc"],
        &["--json", "exp", "list"],
    ] {
        assert!(listed.iter().any(|l| l == args[1]), "{args:?}: {listed:?}");
        ws.ok(args).json();
    }
    // ...and an ignoring one prints what it prints without it.
    assert!(ignored.iter().any(|l| l == "show"), "{ignored:?}");
    assert_eq!(
        ws.ok(&["--json", "show", "total"]).stdout,
        ws.ok(&["show", "total"]).stdout
    );
}
