//! End to end: experiments never touch the baseline; sweeps run in one plan and share work;
//! `exp show/diff/plot/rm/promote`, `metrics`, `--exp` for verify and archive; refusals.

use crate::common::{Ws, workspace};
use std::path::Path;

/// A small pipeline with a shared param, a matrix stage, a stage reading a sweep, and the
/// sweep itself (also `second_hour`'s).
pub(crate) const EXP: &str = r#"version: 1
seed: 7
params:
  n: 3
  scale: 1
  opts: {a: 1}
stages:
  base:
    uses: random_vector
    params: {n: "${params.n}", scale: "${params.scale}"}
  sweep:
    uses: random_vector
    matrix:
      trial: {range: [0, 4]}
      scale: [1, 10]
    params: {n: "${params.n}", scale: "${matrix.scale}"}
  total:
    uses: combine
    params: {op: sum}
    inputs: {parts: sweep.vector}
  summary:
    uses: sweep_summary
    inputs: {metrics: experiments.grid.base.metrics}
    params:
      sweep: grid
      points: ${experiments.grid.points}
      stage: base
      columns: [sum]
      heatmap: {metric: sum, x: params.scale, y: seed}
experiments:
  grid:
    grid: {params.scale: [1, 2], seed: [1, 2, 3]}
    metrics: [base.sum, total.items]
"#;

fn ws() -> Ws {
    workspace(EXP)
}

/// Every file under `dir` (relative path → bytes), for before/after comparisons.
fn snapshot(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((
                    p.strip_prefix(dir).unwrap().display().to_string(),
                    std::fs::read(&p).unwrap(),
                ));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn an_override_run_is_an_experiment_and_never_touches_the_baseline() {
    let w = ws();
    w.ok(&["run"]);
    let lock = w.read("pipeline.lock");
    let results = snapshot(&w.file("results"));
    assert!(!results.is_empty());
    let r = w.ok(&["run", "--set", "params.n=5"]);
    assert!(
        r.stderr.contains("experiment `n=5`"),
        "the name is printed: {}",
        r.stderr
    );
    assert_eq!(
        w.read("pipeline.lock"),
        lock,
        "the baseline lock is untouched"
    );
    assert_eq!(
        snapshot(&w.file("results")),
        results,
        "results/ is untouched"
    );
    for f in [
        "pipeline.lock",
        "experiment.yaml",
        "metrics.json",
        "results/base/metrics.json",
    ] {
        assert!(w.file(&format!("experiments/n=5/{f}")).is_file(), "{f}");
    }
    let meta = w.read("experiments/n=5/experiment.yaml");
    assert!(
        meta.contains("overrides: [\"params.n=5\"]") && meta.contains("state: done"),
        "{meta}"
    );
    let vector: Vec<f64> =
        serde_json::from_str(&w.ok(&["--exp", "n=5", "show", "base.vector"]).stdout).unwrap();
    assert_eq!(vector.len(), 5, "the experiment ran with its override");
    // The baseline still verifies, and so does the experiment, by name or by its overrides.
    w.ok(&["verify"]);
    w.ok(&["verify", "--exp", "n=5"]);
    w.ok(&["verify", "--set", "params.n=5"]);
    w.ok(&["--exp", "n=5", "verify", "--rerun", "-j", "2"]);
    // The same overrides again: nothing to execute, nothing rewritten.
    let again = w.ok(&["--json", "run", "--set", "params.n=5"]).json();
    assert_eq!(again["executed"], 0);
    assert_eq!(again["experiment"], "n=5");
}

#[test]
fn exp_show_and_diff_name_what_differs() {
    let w = ws();
    w.ok(&["run"]);
    w.ok(&["run", "--set", "params.scale=3"]);
    let show = w
        .ok(&["--json", "exp", "show", "--metric", "base.sum"])
        .json();
    let rows = show["experiments"].as_array().unwrap();
    assert_eq!(rows[0]["name"], "baseline");
    assert_eq!(rows[0]["state"], "done");
    assert_eq!(rows[1]["name"], "scale=3");
    assert_eq!(rows[1]["params"]["params.scale"], 3);
    let (b, e) = (
        rows[0]["metrics"]["base.sum"].as_f64().unwrap(),
        rows[1]["metrics"]["base.sum"].as_f64().unwrap(),
    );
    // The same seed draws the same uniforms; the scale multiplies them.
    assert!((e - 3.0 * b).abs() < 1e-9, "{b} {e}");
    let d = w
        .ok(&["--json", "exp", "diff", "baseline", "scale=3"])
        .json();
    assert_eq!(d["overrides"][0]["key"], "params.scale");
    let metrics: Vec<&str> = d["metrics"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["metric"].as_str().unwrap())
        .collect();
    assert_eq!(metrics, ["base.sum"], "only base reads params.scale");
    assert_eq!(d["artifacts"]["first"][0], "base");
    let text = w.ok(&["exp", "diff", "baseline", "scale=3"]).stdout;
    assert!(text.contains("params.scale: 1 → 3"), "{text}");
    assert!(text.contains("base: param `scale` changed 1 → 3"), "{text}");
    // Editing the file makes the experiment stale.
    let edited = EXP.replace("  n: 3\n", "  n: 4\n");
    w.write("pipeline.yaml", &edited);
    let show = w.ok(&["--json", "exp", "show"]).json();
    assert_eq!(show["experiments"][1]["state"], "stale");
    assert_eq!(show["experiments"][0]["state"], "stale");
}

#[test]
fn a_matrix_bound_param_is_refused_and_a_matrix_axis_is_overridden_whole() {
    let w = ws();
    let r = w.expect(&["run", "--set", "sweep.scale=3"], 2);
    assert!(
        r.stderr.contains("bound to its matrix") && r.stderr.contains("sweep.matrix.scale"),
        "{}",
        r.stderr
    );
    assert!(!w.file("experiments").exists() && !w.file("pipeline.lock").exists());
    let r = w.expect(&["run", "--set", "sweep.matrix.nope=[1]"], 2);
    assert!(
        r.stderr
            .contains("no matrix axis `nope` (axes: `trial`, `scale`)"),
        "{}",
        r.stderr
    );
    w.ok(&[
        "run",
        "sweep",
        "--set",
        "sweep.matrix.trial={range: [0, 2]}",
    ]);
    let lock = w.read("experiments/sweep.matrix.trial=range_0_2/pipeline.lock");
    assert!(lock.contains("count: 4"), "2 trials x 2 scales: {lock}");
}

#[test]
fn a_sweep_runs_in_one_plan_shares_work_and_feeds_the_pipeline() {
    let w = ws();
    // The baseline reads the sweep: its members' `base` stages run with it.
    let r = w.ok(&["--json", "run"]).json();
    assert_eq!(
        r["executed"],
        1 + 8 + 1 + 6 + 1,
        "base, sweep x8, total, 6 members' base, summary"
    );
    let lock = w.read("pipeline.lock");
    assert!(
        lock.contains("  experiments.grid:\n    kind: \"sweep\"\n    version: 1\n    count: 6\n"),
        "{lock}"
    );
    let md = w.read("results/summary/summary.md");
    assert!(md.contains("6 members"), "{md}");
    w.ok(&["verify"]);
    // The sweep itself: members' `total` needs `sweep`, which does not read params.scale, so
    // the two scale values of one seed share it (3 seeds x 8 + 3 totals); `base` is cached.
    let s = w.ok(&["--json", "exp", "run", "grid", "-j", "2"]).json();
    assert_eq!(s["members"].as_array().unwrap().len(), 6);
    assert_eq!(s["executed"], 3 * 8 + 3, "{s}");
    assert!(w.file("experiments/grid/sweep.json").is_file());
    let m = w.read("experiments/grid/scale=2,seed=3/metrics.json");
    assert!(m.contains("\"items\": 8.0"), "{m}");
    // Bit-identical at any -j: a second workspace at -j 1 writes the same member locks.
    let w1 = ws();
    w1.ok(&["exp", "run", "grid", "-j", "1"]);
    for member in ["scale=1,seed=1", "scale=2,seed=3"] {
        let f = format!("experiments/grid/{member}/pipeline.lock");
        assert_eq!(w.read(&f), w1.read(&f), "{member}");
    }
    // A member verifies as an experiment.
    w.ok(&["verify", "--exp", "grid/scale=2,seed=3"]);
    // show and plot.
    let show = w.ok(&["--json", "exp", "show", "grid"]).json();
    let rows = show["experiments"].as_array().unwrap();
    assert_eq!(rows.len(), 6, "the members only");
    assert_eq!(
        show["metrics"],
        serde_json::json!(["base.sum", "total.items"])
    );
    assert!(rows.iter().all(|r| r["metrics"]["total.items"] == 8.0));
    let p = w.ok(&["exp", "plot", "grid", "--metric", "base.sum"]);
    assert!(
        p.stdout.contains("| seed \\ params.scale |"),
        "{}",
        p.stdout
    );
    for f in ["svg", "png", "md"] {
        assert!(
            w.file(&format!("experiments/grid/heatmap-base.sum.{f}"))
                .is_file(),
            "{f}"
        );
    }
    // Removing the sweep removes its members.
    let r = w.ok(&["--json", "exp", "rm", "grid"]).json();
    assert_eq!(r["removed"].as_array().unwrap().len(), 6);
    assert!(!w.file("experiments/grid").exists());
}

#[test]
fn verify_rerun_checks_a_sweep_group_without_the_store() {
    let w = ws();
    w.ok(&["run"]);
    // A fresh clone: the pipeline, its lock and results, no store.
    let c = workspace(EXP);
    c.write("pipeline.lock", &w.read("pipeline.lock"));
    let r = c.ok(&["verify", "--rerun", "-j", "2"]);
    assert!(r.stderr.contains("bit-identical"), "{}", r.stderr);
    // A tampered group digest is caught.
    let lock = w.read("pipeline.lock");
    let i = lock.find("      all: ").unwrap() + "      all: ".len();
    let mut bad = lock.clone();
    bad.replace_range(i..i + 4, "0000");
    c.write("pipeline.lock", &bad);
    let r = c.expect(&["verify", "--rerun"], 1);
    assert!(r.stderr.contains("experiments.grid"), "{}", r.stderr);
}

#[test]
fn matrix_metrics_overlay_across_experiments() {
    let w = ws();
    w.ok(&["run"]);
    w.ok(&["run", "--set", "params.n=6"]);
    let r = w
        .ok(&[
            "--json",
            "exp",
            "plot",
            "--metric",
            "sweep.sum",
            "--by",
            "scale",
        ])
        .json();
    assert_eq!(r["series"], 2);
    let csv = w.read("experiments/plots/sweep.sum-by-scale.csv");
    assert_eq!(csv.lines().count(), 1 + 2 * 2, "{csv}");
    assert!(csv.lines().any(|l| l.starts_with("n=6,10,")), "{csv}");
    let r = w.expect(&["exp", "plot", "--metric", "base.sum", "--by", "scale"], 2);
    assert!(r.stderr.contains("not a matrix stage"), "{}", r.stderr);
}

/// [`EXP`] where the sweep's reading stage needs the matrix stage `sweep` (through `total`),
/// so the baseline's run computes every member's `sweep` instances.
fn members_with_a_matrix_stage() -> String {
    EXP.replace(
        "inputs: {metrics: experiments.grid.base.metrics}",
        "inputs: {metrics: experiments.grid.total.metrics}",
    )
    .replace(
        "      stage: base\n      columns: [sum]\n      heatmap: {metric: sum, x: params.scale, y: seed}\n",
        "      stage: total\n      columns: [items]\n      heatmap: {metric: items, x: params.scale, y: seed}\n",
    )
}

#[test]
fn an_overlay_of_a_sweep_draws_the_members_the_baseline_computed_as_their_records() {
    let w = workspace(&members_with_a_matrix_stage());
    assert!(
        w.read("pipeline.yaml").contains("stage: total"),
        "the edit applied"
    );
    w.ok(&["run"]);
    let args = [
        "--json",
        "exp",
        "plot",
        "grid",
        "--metric",
        "sweep.sum",
        "--by",
        "scale",
    ];
    let r = w.ok(&args).json();
    // The baseline and the six members, none of them run as an experiment.
    assert_eq!(r["series"], 7, "{r}");
    let csv_path = "experiments/plots/sweep.sum-by-scale.csv";
    let in_baseline = w.read(csv_path);
    let curves: std::collections::BTreeSet<&str> = in_baseline
        .lines()
        .skip(1)
        .map(|l| {
            // A member's name holds a comma, so it is quoted.
            match l.strip_prefix('"') {
                Some(rest) => rest.split('"').next().unwrap(),
                None => l.split(',').next().unwrap(),
            }
        })
        .collect();
    assert_eq!(curves.len(), 7, "{in_baseline}");
    assert!(curves.contains("grid/scale=2,seed=3"), "{in_baseline}");
    // Each member's curve is what its own experiment run gives.
    w.ok(&["exp", "run", "grid"]);
    w.ok(&args);
    assert_eq!(w.read(csv_path), in_baseline);
    // A member named alone is drawn too; a name that is nothing is an error.
    w.ok(&["exp", "rm", "grid"]);
    let r = w
        .ok(&[
            "--json",
            "exp",
            "plot",
            "grid/scale=1,seed=2",
            "--metric",
            "sweep.sum",
            "--by",
            "scale",
        ])
        .json();
    assert_eq!(r["series"], 2, "{r}");
    let e = w.expect(
        &[
            "exp",
            "plot",
            "gird",
            "--metric",
            "sweep.sum",
            "--by",
            "scale",
        ],
        2,
    );
    assert!(e.stderr.contains("no experiment `gird`"), "{}", e.stderr);
}

#[test]
fn metrics_are_listed_per_stage_and_summarised_for_matrix_stages() {
    let w = ws();
    w.ok(&["run"]);
    let m = w.ok(&["--json", "metrics"]).json();
    let v: Vec<f64> = serde_json::from_str(
        &w.read("results/base/metrics.json")
            .replace("{\"sum\":", "[")
            .replace('}', "]"),
    )
    .unwrap();
    assert_eq!(m["flat"]["base.sum"].as_f64().unwrap(), v[0]);
    assert_eq!(m["flat"]["sweep.sum.n"], 8.0);
    assert_eq!(m["flat"]["total.items"], 8.0);
    let text = w.ok(&["metrics", "sweep"]).stdout;
    assert!(
        text.lines().count() == 4 && text.contains("sweep.sum.mean"),
        "{text}"
    );
    // From the published copies alone (a fresh clone), the plain stages' metrics.
    std::fs::remove_dir_all(w.file("artifacts")).unwrap();
    let m = w.ok(&["--json", "metrics"]).json();
    assert_eq!(m["flat"]["base.sum"].as_f64().unwrap(), v[0]);
    assert!(
        m["unavailable"]
            .as_array()
            .unwrap()
            .iter()
            .any(|s| s == "sweep")
    );
}

#[test]
fn gc_keeps_what_experiments_refer_to() {
    let w = ws();
    w.ok(&["run"]);
    w.ok(&["run", "--set", "params.n=5"]);
    w.ok(&["gc"]);
    w.ok(&["verify", "--exp", "n=5"]);
    let before = w.objects().len();
    w.ok(&["exp", "rm", "n=5"]);
    w.ok(&["gc"]);
    assert!(w.objects().len() < before);
    w.ok(&["verify"]);
}

#[test]
fn promote_writes_the_overrides_into_the_file_exactly_or_refuses() {
    let w = ws();
    w.ok(&["run"]);
    w.ok(&[
        "run",
        "--set",
        "params.n=4",
        "--set",
        "sweep.matrix.trial=[0, 1]",
    ]);
    let name = "n=4,sweep.matrix.trial=0_1";
    let exp_lock = w.read(&format!("experiments/{name}/pipeline.lock"));
    w.ok(&["exp", "promote", name]);
    let text = w.read("pipeline.yaml");
    assert!(
        text.contains("  n: 4\n") && text.contains("      trial: [0,1]\n"),
        "{text}"
    );
    w.ok(&["verify"]);
    let r = w.ok(&["--json", "run"]).json();
    assert_eq!(
        r["executed"], 0,
        "the promoted results are the baseline's now"
    );
    assert_eq!(
        w.read("pipeline.lock").replace("overrides: []", ""),
        exp_lock.replace(
            "overrides: [\"params.n=4\",\"sweep.matrix.trial=[0, 1]\"]",
            ""
        )
    );
    // A key inside a mapping cannot be written back exactly: refused, nothing written.
    w.ok(&["run", "--set", "params.opts.a=2"]);
    let before = w.read("pipeline.yaml");
    let r = w.expect(&["exp", "promote", "opts.a=2"], 2);
    assert!(r.stderr.contains("inside a mapping"), "{}", r.stderr);
    assert_eq!(w.read("pipeline.yaml"), before);
}

#[test]
fn archive_and_names_of_experiments() {
    let w = ws();
    w.ok(&["run", "--exp", "mine", "--set", "params.n=2"]);
    w.ok(&["archive", "--exp", "mine"]);
    assert!(w.file("experiments/mine/pipeline.mcap").is_file());
    w.ok(&["inspect", "experiments/mine/pipeline.mcap"]);
    // The same name with other overrides is refused; `baseline` is not an experiment name.
    let r = w.expect(&["run", "--exp", "mine", "--set", "params.n=3"], 2);
    assert!(r.stderr.contains("exists with overrides"), "{}", r.stderr);
    let r = w.expect(&["run", "--exp", "baseline"], 2);
    assert!(r.stderr.contains("not an experiment name"), "{}", r.stderr);
    let r = w.expect(&["exp", "show", "mien"], 2);
    assert!(r.stderr.contains("did you mean `mine`"), "{}", r.stderr);
    let r = w.expect(&["exp", "run", "gird"], 2);
    assert!(r.stderr.contains("did you mean `grid`"), "{}", r.stderr);
}

#[test]
fn bad_sweep_declarations_point_at_the_line() {
    let w = workspace(&EXP.replace(
        "grid: {params.scale: [1, 2], seed: [1, 2, 3]}",
        "grid: {params.scael: [1, 2]}",
    ));
    let r = w.expect(&["status"], 2);
    assert!(
        r.stderr.contains("pipeline.yaml:32:12:") && r.stderr.contains("no shared param `scael`"),
        "{}",
        r.stderr
    );
    let w = workspace(&EXP.replace(
        "experiments.grid.base.metrics",
        "experiments.grdi.base.metrics",
    ));
    let r = w.expect(&["status"], 2);
    assert!(
        r.stderr.contains("no sweep `grdi`") && r.stderr.contains("did you mean `grid`"),
        "{}",
        r.stderr
    );
}

#[test]
fn writes_respect_the_umask_and_a_closed_pipe_ends_quietly() {
    use std::os::unix::fs::PermissionsExt;
    let w = ws();
    let bin = crate::common::pipeline().path().display().to_string();
    let out = std::process::Command::new("sh")
        .current_dir(w.path())
        .arg("-c")
        .arg(format!("umask 027 && '{bin}' run -q"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mode = std::fs::metadata(w.file("results/base/metrics.json"))
        .unwrap()
        .permissions()
        .mode()
        & 0o777;
    assert_eq!(mode, 0o640);
    let mode = std::fs::metadata(w.file("pipeline.lock"))
        .unwrap()
        .permissions()
        .mode()
        & 0o777;
    assert_eq!(mode, 0o640);
    let out = std::process::Command::new("sh")
        .current_dir(w.path())
        .arg("-c")
        .arg(format!(
            "'{bin}' dag --format json | head -c 1 >/dev/null; '{bin}' kinds 2>&1 | head -n 1"
        ))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
}
