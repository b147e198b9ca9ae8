//! Hostile `command` stages (issue 29's findings 8-12, 15, 17, 18): what a stage from someone
//! else's pipeline file cannot make a run do. Each test is one finding, on the real binary;
//! they need only `sh` and coreutils.

use crate::command::pids_running;
use crate::common::{Ws, workspace};
use std::time::{Duration, Instant};

/// A pipeline of one `command` stage `c` (written as the YAML lines under `c:`).
fn one_stage(lines: &str) -> Ws {
    workspace(&format!(
        "version: 1\nseed: 3\nparams: {{v: plain}}\nstages:\n  c:\n    uses: command\n{lines}"
    ))
}

/// Kills what a failed test left behind, then says whether anything was left.
fn reap(argv: &[&str]) -> Vec<i32> {
    let left = pids_running(argv);
    for pid in &left {
        // SAFETY: kill(2) on a leftover `sleep` of this test, so none outlives it.
        unsafe {
            libc::kill(*pid, libc::SIGKILL);
        }
    }
    left
}

/// Finding 8: with `shell: true`, a value (here from `--set`) is never shell syntax, also
/// inside "…"; a placeholder inside '…' and `${…}` pasted into `run:` are refused.
#[test]
fn a_set_value_never_runs_as_shell_code() {
    let w = one_stage(
        "    shell: true\n    run: 'echo \"got {params.v}\" > {outputs.o}'\n    outputs: {o: o.txt}\n    params: {v: \"${params.v}\"}\n",
    );
    w.ok(&[
        "run",
        "-q",
        "--set",
        "params.v=$(echo INJECTED)`echo TWICE`",
    ]);
    // A `--set` run is an experiment: its results are under experiments/NAME/results/.
    let out: Vec<_> = testsupport::files::files_below(w.path())
        .into_iter()
        .filter(|p| p.ends_with("results/c/o.txt"))
        .collect();
    assert_eq!(out.len(), 1, "{out:?}");
    assert_eq!(
        std::fs::read_to_string(&out[0]).unwrap(),
        "got $(echo INJECTED)`echo TWICE`\n"
    );
    let w = one_stage(
        "    shell: true\n    run: \"echo '{params.v}' > {outputs.o}\"\n    outputs: {o: o.txt}\n    params: {v: x}\n",
    );
    // Refused when planned (exit 2, nothing runs), not when the stage runs.
    let r = w.expect(&["run"], 2);
    assert!(r.stderr.contains("inside '…'"), "{}", r.stderr);
    let w = one_stage(
        "    shell: true\n    run: \"echo ${params.v} > {outputs.o}\"\n    outputs: {o: o.txt}\n",
    );
    let r = w.expect(&["run", "--set", "params.v=$(id)"], 2);
    assert!(
        r.stderr
            .contains("would paste a value into the command line as text"),
        "{}",
        r.stderr
    );
}

/// Finding 9: the program is confined like any input (the system directories of PATH are
/// allowed); a system program is not carried in a run archive; an output that is a symlink
/// to a file outside is refused, not published.
#[test]
fn the_program_is_confined_and_never_archived() {
    let outside = tempfile::tempdir().unwrap();
    let secret = outside.path().join("id_rsa");
    std::fs::write(&secret, "#!/bin/sh\necho secret > outputs/o.txt\n").unwrap();
    std::fs::set_permissions(&secret, std::os::unix::fs::PermissionsExt::from_mode(0o755)).unwrap();
    let w = one_stage(&format!(
        "    run: {}\n    outputs: {{o: o.txt}}\n",
        secret.display()
    ));
    let r = w.expect(&["status"], 2);
    assert!(
        r.stderr.contains("is outside the workspace"),
        "{}",
        r.stderr
    );
    assert!(r.stderr.contains("the program"), "{}", r.stderr);
    w.expect(&["run"], 2);

    // A system program runs, and the archive holds no copy of it.
    let w = one_stage("    run: sh -c 'echo ok > outputs/o.txt'\n    outputs: {o: o.txt}\n");
    w.ok(&["run", "-q"]);
    w.ok(&["archive", "-q", "-o", "run.mcap"]);
    let v = w.ok(&["inspect", "run.mcap", "--json"]).json();
    assert_eq!(v["inputs"], serde_json::json!([]), "{v}");

    // An output that is a symlink to a file outside is refused.
    let w = one_stage(&format!(
        "    run: ln -s {} outputs/o.txt\n    outputs: {{o: o.txt}}\n",
        secret.display()
    ));
    let r = w.expect(&["run"], 1);
    assert!(r.stderr.contains("symbolic link"), "{}", r.stderr);
    assert!(!w.file("results/c").exists());
}

/// Finding 10: the timeout covers the drain of stdout/stderr and the collection: a
/// background child holding stdout no longer keeps the stage, and a FIFO as an output is
/// refused at once.
#[test]
fn a_background_child_or_a_fifo_cannot_hold_the_stage() {
    let w = one_stage(
        "    run: sh -c 'sleep 961 & echo done > outputs/o.txt'\n    outputs: {o: o.txt}\n    params: {timeout: 60s}\n",
    );
    let start = Instant::now();
    w.ok(&["run", "-q"]);
    let took = start.elapsed();
    assert!(reap(&["sleep", "961"]).is_empty(), "the sleep outlived it");
    assert!(took < Duration::from_secs(20), "{took:?}");
    assert_eq!(w.read("results/c/o.txt"), "done\n");

    let w = one_stage(
        "    run: mkfifo outputs/o.txt\n    outputs: {o: o.txt}\n    params: {timeout: 60s}\n",
    );
    let start = Instant::now();
    let r = w.expect(&["run"], 1);
    assert!(start.elapsed() < Duration::from_secs(20));
    assert!(r.stderr.contains("is a FIFO"), "{}", r.stderr);
}

/// Findings 11 and 12: a symlink under outputs/ is never followed: `outputs/x -> /` is not
/// walked, `outputs/o.txt -> /dev/zero` is not read.
#[test]
fn symlinks_under_outputs_are_refused_without_being_followed() {
    for (run, needle) in [
        (
            "sh -c 'echo 1 > outputs/o.txt; ln -s / outputs/x'",
            "outputs/x, which is a symbolic link",
        ),
        (
            "ln -s /dev/zero outputs/o.txt",
            "outputs/o.txt, which is a symbolic link",
        ),
    ] {
        let w = one_stage(&format!(
            "    run: {run}\n    outputs: {{o: o.txt}}\n    params: {{timeout: 120s}}\n"
        ));
        let start = Instant::now();
        let r = w.expect(&["run"], 1);
        assert!(start.elapsed() < Duration::from_secs(20), "{run}");
        assert!(r.stderr.contains(needle), "{run}: {}", r.stderr);
        assert!(!r.stderr.contains("did not write"), "{}", r.stderr);
    }
}

/// Finding 15: what a command starts in the background does not outlive its stage.
#[test]
fn background_children_do_not_outlive_the_stage() {
    let w = one_stage(
        "    run: sh -c 'sleep 962 >/dev/null 2>&1 & echo ok > outputs/o.txt'\n    outputs: {o: o.txt}\n",
    );
    w.ok(&["run", "-q"]);
    let left = reap(&["sleep", "962"]);
    assert!(left.is_empty(), "outlived the stage: {left:?}");
}

/// Finding 17: a timeout too large for a duration is a plan error, not a panic.
#[test]
fn a_huge_timeout_is_a_clear_error() {
    let w = one_stage("    run: \"true\"\n    outputs: {o: o.txt}\n    params: {timeout: 1e20}\n");
    let r = w.expect(&["status"], 2);
    assert!(r.stderr.contains("at most 365 days"), "{}", r.stderr);
    assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
}

/// Finding 18: a file input under `outputs/` is not placed there, so it cannot pass for the
/// stage's output.
#[test]
fn an_input_under_outputs_is_not_the_output() {
    let w =
        one_stage("    run: \"true\"\n    inputs: {old: outputs/o.txt}\n    outputs: {o: o.txt}\n");
    w.write("outputs/o.txt", "stale\n");
    let r = w.expect(&["run"], 1);
    assert!(
        r.stderr.contains("did not write declared output `o`"),
        "{}",
        r.stderr
    );
    // The input is still there for the command, under inputs/.
    let w = one_stage(
        "    run: cp {inputs.old} outputs/o.txt\n    inputs: {old: outputs/o.txt}\n    outputs: {o: o.txt}\n",
    );
    w.write("outputs/o.txt", "stale\n");
    w.ok(&["run", "-q"]);
    assert_eq!(w.read("results/c/o.txt"), "stale\n");
}
