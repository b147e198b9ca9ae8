//! The rest of issue 28's second hour, each on the real binary: a mistyped placeholder is
//! caught at plan time (8); a mistyped metric is named with the valid ones (9); the sweep
//! members a baseline run computed are seen by `exp show` (named or plain, with their
//! sweep) and `exp plot` alike (11), and compared by `exp diff` with the baseline, each
//! other and experiments, all three reading a stage a member shares with the baseline; a
//! shared param's mistakes point at where it is set (16); `birl`'s unknown field (18); and
//! standard CSV (quoted fields, CRLF, a BOM) read by `learn` (issue 23, item 7).

use crate::common::workspace;

/// A `command` stage whose `run:` names an input that is not declared (`tabel`).
const TYPO: &str = r#"version: 1
seed: 3
params: {n: 2}
stages:
  base:
    uses: random_vector
    params: {n: "${params.n}"}
  copy:
    uses: command
    run: cp {inputs.tabel} {outputs.copy}
    inputs: {table: base.vector}
    outputs: {copy: copy.json}
"#;

#[test]
fn an_unknown_placeholder_is_an_error_at_plan_time_where_it_is_written() {
    let w = workspace(TYPO);
    for args in [&["run"][..], &["status"]] {
        let e = w.expect(args, 2).stderr;
        // Line 10, `    run: cp {inputs.tabel}`: the placeholder's name is at column 14.
        assert!(
            e.contains("pipeline.yaml:10:14: stage `copy` run: unknown placeholder `{inputs.tabel}` (inputs: {inputs.table})"),
            "{args:?}: {e}"
        );
    }
    assert!(!w.file("results").exists(), "nothing ran");
    // Outputs and params are checked the same way, with shell: true too.
    let outputs = TYPO
        .replace(
            "{inputs.tabel} {outputs.copy}",
            "{inputs.table} {outputs.cpy}",
        )
        .replace("    run:", "    shell: true\n    run:");
    w.write("pipeline.yaml", &outputs);
    let e = w.expect(&["run"], 2).stderr;
    assert!(
        e.contains("pipeline.yaml:11:29:") && e.contains("(outputs: {outputs.copy})"),
        "{e}"
    );
    let params = TYPO.replace("{inputs.tabel}", "{params.m} {inputs.table}");
    w.write("pipeline.yaml", &params);
    let e = w.expect(&["run"], 2).stderr;
    assert!(
        e.contains("pipeline.yaml:10:14:") && e.contains("this stage has no params"),
        "{e}"
    );
    let namespace = TYPO.replace("{inputs.tabel}", "{input.table}");
    w.write("pipeline.yaml", &namespace);
    let e = w.expect(&["run"], 2).stderr;
    assert!(
        e.contains("placeholders are {inputs.table}, {outputs.copy}, {seed}"),
        "{e}"
    );
    // Written right, it runs.
    w.write("pipeline.yaml", &TYPO.replace("tabel", "table"));
    w.ok(&["run"]);
}

#[test]
fn sweep_members_of_a_baseline_run_are_shown_and_plotted_and_typos_name_the_metrics() {
    let w = workspace(crate::experiments::EXP);
    // Before anything ran, nothing is computed: the way to compute it is named.
    let e = w
        .expect(&["exp", "plot", "grid", "--metric", "base.sum"], 1)
        .stderr;
    assert!(e.contains("pipeline exp run grid"), "{e}");
    w.ok(&["run"]);
    // The baseline computed the members `summary` reads: both commands see all six.
    let show = w.ok(&["--json", "exp", "show", "grid"]).json();
    let rows = show["experiments"].as_array().unwrap();
    assert_eq!(rows.len(), 6, "{show}");
    assert!(
        rows.iter()
            .all(|r| r["state"] == "in baseline" && r["metrics"]["base.sum"].is_f64()),
        "{show}"
    );
    assert_eq!(rows[0]["params"]["params.scale"], 1);
    let p = w.ok(&["exp", "plot", "grid", "--metric", "base.sum"]);
    assert!(
        p.stdout.contains("(6 of 6 members have it)"),
        "{}",
        p.stdout
    );
    // A mistyped metric: exit 2, the recorded metrics named, no advice to run the sweep.
    for args in [
        &["exp", "plot", "grid", "--metric", "base.summ"][..],
        &["exp", "show", "grid", "--metric", "base.summ"],
    ] {
        let e = w.expect(args, 2).stderr;
        assert!(
            e.contains("--metric base.summ") && e.contains("(did you mean `base.sum`?)"),
            "{args:?}: {e}"
        );
        assert!(
            e.contains("; the metrics recorded: ") && e.matches("base.sum").count() >= 2,
            "the metrics recorded are listed: {e}"
        );
        assert!(!e.contains("exp run"), "{args:?}: {e}");
    }
    // A plain list stays a list of the experiments run.
    let list = w.ok(&["--json", "exp", "list"]).json();
    assert_eq!(
        list.as_array().unwrap().len(),
        1,
        "the baseline only: {list}"
    );
    // A plain show is everything, as the browser view lists it: the baseline, then the six
    // members with their sweep, in the table as in --json.
    let all = w.ok(&["--json", "exp", "show"]).json();
    let rows = all["experiments"].as_array().unwrap();
    let names: Vec<&str> = rows.iter().map(|r| r["name"].as_str().unwrap()).collect();
    assert_eq!(names.len(), 7, "{all}");
    assert_eq!(names[0], "baseline");
    assert!(rows[0].get("sweep").is_none(), "{all}");
    for r in &rows[1..] {
        assert!(r["name"].as_str().unwrap().starts_with("grid/"), "{r}");
        assert_eq!(r["state"], "in baseline", "{r}");
        assert_eq!(r["sweep"], "grid", "{r}");
    }
    assert_eq!(
        all["metrics"],
        serde_json::json!(["base.sum", "total.items"])
    );
    let text = w.ok(&["exp", "show"]).stdout;
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 8, "a header and seven rows: {text}");
    let columns: Vec<&str> = lines[0].split_whitespace().collect();
    assert_eq!(
        columns,
        [
            "experiment",
            "state",
            "sweep",
            "overrides",
            "base.sum",
            "total.items"
        ],
        "{text}"
    );
    for (line, row) in lines[1..].iter().zip(rows) {
        let name = row["name"].as_str().unwrap();
        assert!(line.starts_with(name), "{line} / {name}");
        let sweep = row["sweep"].as_str().unwrap_or("–");
        assert!(line.contains(&format!("  {sweep}  ")), "{line}");
    }
    let baseline: Vec<&str> = lines[1].split_whitespace().collect();
    assert_eq!(&baseline[..3], ["baseline", "done", "–"], "{text}");
}

/// [`crate::experiments::EXP`] with a second sweep that no stage reads (so `pipeline run`
/// computes none of its members).
fn with_unread_sweep() -> String {
    format!(
        "{}  unread:\n    grid: {{params.n: [2, 4]}}\n    metrics: [base.sum]\n",
        crate::experiments::EXP
    )
}

/// The metric `name` of a `exp diff --json` report: its value on each side.
fn diffed(report: &serde_json::Value, name: &str) -> Option<(Option<f64>, Option<f64>)> {
    report["metrics"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["metric"] == name)
        .map(|m| (m["a"].as_f64(), m["b"].as_f64()))
}

#[test]
fn exp_diff_compares_sweep_members_the_baseline_computed() {
    let w = workspace(&with_unread_sweep());
    let (one, two) = ("grid/scale=1,seed=1", "grid/scale=2,seed=1");
    // Before the baseline ran, a member is declared but not computed: how to compute it.
    let e = w.expect(&["exp", "diff", one, two], 2).stderr;
    assert!(
        e.contains(&format!("sweep member `{one}` is not computed yet"))
            && e.contains("so `pipeline run` computes it"),
        "{e}"
    );
    w.ok(&["run"]);
    let show = w.ok(&["--json", "exp", "show", "grid"]).json();
    let sum_of = |name: &str| {
        show["experiments"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["name"] == name)
            .map(|r| r["metrics"]["base.sum"].as_f64().unwrap())
            .unwrap()
    };
    // A member against the baseline: its point's overrides (the seed; scale 1 is what the
    // file writes), its metric as `exp show` reads it, its stage's params and output.
    let d = w.ok(&["--json", "exp", "diff", "baseline", one]).json();
    assert_eq!(
        (d["a"].as_str(), d["b"].as_str()),
        (Some("baseline"), Some(one))
    );
    assert_eq!(
        d["overrides"],
        serde_json::json!([{"key": "seed", "a": 7, "b": 1}]),
        "{d}"
    );
    let (base, member) = diffed(&d, "base.sum").expect("base.sum differs");
    assert_eq!(member, Some(sum_of(one)), "{d}");
    assert_ne!(base, member);
    assert_eq!(d["artifacts"]["first"][0], "base", "{d}");
    // Its stage `base` draws with the seed the member's pipeline seed derives.
    assert_eq!(d["params"].as_array().unwrap().len(), 1, "{d}");
    assert_eq!(d["params"][0]["stage"], "base", "{d}");
    assert!(
        d["params"][0]["changes"][0]
            .as_str()
            .is_some_and(|c| c.starts_with("seed ")),
        "{d}"
    );
    let text = w.ok(&["exp", "diff", "baseline", one]).stdout;
    assert!(text.starts_with(&format!("baseline → {one}\n")), "{text}");
    assert!(text.contains("  seed: 7 → 1\n"), "{text}");
    assert!(text.contains("  base.sum  "), "{text}");
    // Member against member: the same seed draws the same uniforms, the scale doubles them.
    let d = w.ok(&["--json", "exp", "diff", one, two]).json();
    assert_eq!(
        d["overrides"],
        serde_json::json!([{"key": "params.scale", "a": 1, "b": 2}]),
        "{d}"
    );
    let (a, b) = diffed(&d, "base.sum").expect("base.sum differs");
    let (a, b) = (a.unwrap(), b.unwrap());
    assert!((b - 2.0 * a).abs() < 1e-9, "{a} {b}");
    assert_eq!((a, b), (sum_of(one), sum_of(two)));
    assert!(
        d["artifacts"]["only_a"].as_array().unwrap().is_empty(),
        "{d}"
    );
    // A member against the experiment of the same overrides: the same base, computed once.
    w.ok(&["run", "--set", "params.scale=2", "--set", "seed=1"]);
    let d = w
        .ok(&["--json", "exp", "diff", "--all", two, "scale=2,seed=1"])
        .json();
    assert_eq!(d["overrides"], serde_json::json!([]), "{d}");
    assert_eq!(
        diffed(&d, "base.sum"),
        Some((Some(sum_of(two)), Some(sum_of(two))))
    );
    let artifacts = &d["artifacts"];
    assert!(
        artifacts["stages"].as_array().unwrap().is_empty()
            && artifacts["only_b"].to_string().contains("total"),
        "{d}"
    );
    let text = w.ok(&["exp", "diff", "scale=2,seed=1", two]).stdout;
    assert!(text.contains("overrides:\n  (the same)\n"), "{text}");
    // Names the workspace does not have: the closest one named; and a member of a sweep no
    // stage reads, which only `exp run` computes.
    let e = w
        .expect(&["exp", "diff", "baseline", "grid/scale=3,seed=1"], 2)
        .stderr;
    assert!(
        e.contains("no experiment `grid/scale=3,seed=1`")
            && e.contains("(did you mean `grid/scale=1,seed=1`?)")
            && !e.contains("not computed"),
        "{e}"
    );
    let e = w.expect(&["--json", "exp", "diff", "nope", one], 2).stderr;
    assert!(e.contains("no experiment `nope`"), "{e}");
    let e = w
        .expect(&["exp", "diff", "baseline", "unread/n=2"], 2)
        .stderr;
    assert!(
        e.contains("sweep member `unread/n=2` is not computed yet")
            && e.contains("`pipeline exp run unread` does"),
        "{e}"
    );
    w.ok(&["exp", "run", "unread"]);
    let d = w.ok(&["--json", "exp", "diff", "unread/n=2", one]).json();
    assert!(d["overrides"].to_string().contains("params.n"), "{d}");
}

/// [`crate::experiments::EXP`] where the sweep's stage `base` adds the vector of a stage
/// `fixed` (its own seed, no param the grid sets): every member shares `fixed` with the
/// baseline, and the member at the baseline's own point (scale 1, seed 7) shares `base` too,
/// so it has no block of its own.
pub(crate) fn with_shared_stage() -> String {
    crate::experiments::EXP
        .replace(
            "    params: {n: \"${params.n}\", scale: \"${params.scale}\"}\n",
            "    params: {n: \"${params.n}\", scale: \"${params.scale}\"}\n    inputs: {offset: fixed.vector}\n  fixed:\n    uses: random_vector\n    seed: 5\n    params: {n: \"${params.n}\"}\n",
        )
        .replace("seed: [1, 2, 3]", "seed: [7, 8]")
        .replace(
            "metrics: [base.sum, total.items]",
            "metrics: [base.sum, fixed.sum, total.items]",
        )
}

/// `metric` of row `name` in an `exp show --json` report.
fn shown(report: &serde_json::Value, name: &str, metric: &str) -> Option<f64> {
    report["experiments"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["name"] == name)
        .and_then(|r| r["metrics"][metric].as_f64())
}

#[test]
fn a_stage_a_member_shares_with_the_baseline_is_read_by_show_plot_and_diff_alike() {
    let w = workspace(&with_shared_stage());
    assert!(
        w.read("pipeline.yaml").contains("seed: 5"),
        "the edit applied"
    );
    w.ok(&["run"]);
    let all = w.ok(&["--json", "exp", "show"]).json();
    let names: Vec<&str> = all["experiments"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["name"].as_str().unwrap())
        .collect();
    // The member at the baseline's point is listed too, though every block it reads is the
    // baseline's.
    let (same, other) = ("grid/scale=1,seed=7", "grid/scale=2,seed=8");
    assert_eq!(
        names,
        [
            "baseline",
            same,
            "grid/scale=1,seed=8",
            "grid/scale=2,seed=7",
            other
        ],
        "{all}"
    );
    let fixed = shown(&all, "baseline", "fixed.sum").expect("the baseline's fixed.sum");
    for name in &names[1..] {
        assert_eq!(shown(&all, name, "fixed.sum"), Some(fixed), "{name}: {all}");
        assert!(shown(&all, name, "base.sum").is_some(), "{name}: {all}");
    }
    assert_eq!(
        shown(&all, same, "base.sum"),
        shown(&all, "baseline", "base.sum")
    );
    assert_ne!(
        shown(&all, other, "base.sum"),
        shown(&all, "baseline", "base.sum")
    );
    // `exp show SWEEP` reads the same values.
    let sweep = w.ok(&["--json", "exp", "show", "grid"]).json();
    assert_eq!(sweep["experiments"].as_array().unwrap().len(), 4, "{sweep}");
    assert_eq!(shown(&sweep, other, "fixed.sum"), Some(fixed), "{sweep}");
    // `exp diff` of a member reads the metrics `exp show` shows, the shared one included.
    for (a, b) in [("baseline", other), (same, other)] {
        let d = w.ok(&["--json", "exp", "diff", "--all", a, b]).json();
        assert_eq!(
            diffed(&d, "fixed.sum"),
            Some((Some(fixed), Some(fixed))),
            "{a} {b}: {d}"
        );
        assert_eq!(
            diffed(&d, "base.sum"),
            Some((shown(&all, a, "base.sum"), shown(&all, b, "base.sum"))),
            "{a} {b}: {d}"
        );
    }
    // `exp plot` draws every member's value of the shared stage.
    let p = w.ok(&["exp", "plot", "grid", "--metric", "fixed.sum"]);
    assert!(
        p.stdout.contains("(4 of 4 members have it)"),
        "{}",
        p.stdout
    );
}

#[test]
fn a_shared_params_mistakes_point_at_where_it_is_set() {
    let w = workspace(
        r#"version: 1
seed: 3
params:
  data: missing/file.csv
  n: three
stages:
  copy:
    uses: command
    run: cp {inputs.table} {outputs.copy}
    inputs: {table: "${params.data}"}
    outputs: {copy: copy.csv}
  v:
    uses: random_vector
    params: {n: "${params.n}"}
"#,
    );
    let e = w.expect(&["run"], 2).stderr;
    assert!(
        e.contains("pipeline.yaml:5:6:")
            && e.contains("param `n`")
            && e.contains("the value of shared param `n`, set here"),
        "{e}"
    );
    let text = w.read("pipeline.yaml").replace("n: three", "n: 3");
    w.write("pipeline.yaml", &text);
    let e = w.expect(&["run"], 2).stderr;
    assert!(
        e.contains("pipeline.yaml:4:9: params.data: cannot read file `missing/file.csv`")
            && e.contains("stage `copy` input `table` reads it"),
        "{e}"
    );
    // Set by --set, the value is not blamed on the file's line.
    let e = w
        .expect(
            &["run", "--set", "params.n=three", "--set", "params.data=x/y"],
            2,
        )
        .stderr;
    assert!(e.contains("set by --set") && !e.contains(":5:6:"), "{e}");
}

#[test]
fn birls_unknown_field_lists_every_accepted_field_with_its_position() {
    let w = workspace("version: 1\nseed: 1\nstages: {}\n");
    w.write("m.json", "{\"P\": [[[1]]],\n  \"gama\": 0.5}\n");
    w.write("d.json", "[[0, 0]]\n");
    let e = w
        .expect(&["birl", "--mdp", "m.json", "--demos", "d.json"], 2)
        .stderr;
    assert!(
        e.contains(
            "m.json:2:3: unknown field `gama`; the accepted fields are p, P, burn_in, gamma, eta, rmax, delta, steps, seed, refine_map, states, actions"
        ),
        "{e}"
    );
}

#[test]
fn learn_reads_the_csv_pandas_and_spreadsheets_write() {
    let w = workspace("version: 1\nseed: 1\nstages: {}\n");
    // A BOM, CRLF line ends, every field quoted (pandas' QUOTE_ALL, many spreadsheets).
    let mut text = String::from("\u{feff}\"Colour\",\"Shape\"\r\n");
    for i in 0..40 {
        let colour = if i % 2 == 0 { "red" } else { "green" };
        let shape = if i % 3 == 0 { "box" } else { "ball" };
        text.push_str(&format!("\"{colour}\",\"{shape}\"\r\n"));
    }
    w.write("pandas.csv", &text);
    let r = w.ok(&["learn", "--data", "pandas.csv", "-o", "o.bif"]);
    assert!(r.stdout.contains("wrote o.bif"), "{}", r.stdout);
    let bif = w.read("o.bif");
    assert!(
        bif.contains("variable Colour {") && bif.contains("{ ball, box }"),
        "names without the BOM and quotes, states whole: {bif}"
    );
    // A quoted state holding a comma is one field (BIF then cannot write it, and says so),
    // not a row with one field too many.
    w.write("comma.csv", "A,B\nx,\"u, v\"\ny,w\n");
    let e = w
        .expect(&["learn", "--data", "comma.csv", "-o", "o2.bif"], 2)
        .stderr;
    assert!(
        e.contains("'u, v'") && e.contains("cannot be written to BIF") && !e.contains("fields"),
        "{e}"
    );
    // A bad quote is named by file, line and column.
    w.write("bad.csv", "A,B\r\nx,u\r\ny,v\"w\r\n");
    let e = w
        .expect(&["learn", "--data", "bad.csv", "-o", "o3.bif"], 2)
        .stderr;
    assert!(
        e.contains("bad.csv, line 3: character 4: a quote inside an unquoted field"),
        "{e}"
    );
}
