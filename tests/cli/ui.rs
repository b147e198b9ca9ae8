//! `pipeline ui` and the run event stream: every page answers over real HTTP, paths that
//! leave the workspace are refused in every spelling, the event stream delivers a run's
//! events while it goes, a killed run shows as stopped, `--static` writes the same pages,
//! and no page names another host. The browser tests (headless Chromium over WebDriver) are
//! ignored without `chromium` and `chromium-driver`; `.ci/run` installs them.

use crate::common::{BASIC, basic, paper, workspace};
use std::time::Duration;
use testsupport::ui::UiServer;
use testsupport::webdriver::Browser;

/// BASIC and a `command` stage that takes a second, for a run to watch while it goes.
fn with_slow_stage() -> testsupport::Ws {
    let ws = workspace(&format!(
        "{BASIC}  slow:\n    uses: command\n    run: sh -c 'sleep 1; printf \"%s\" \"$0\" > outputs/o.txt' {{params.v}}\n    params: {{v: 1}}\n    outputs: {{o: o.txt}}\n"
    ));
    ws.write("data/offset.json", "[1, 2, 3]\n");
    ws
}

/// Whether `html` names any host (a URL with a scheme, or a scheme-relative one).
fn names_a_host(html: &str) -> bool {
    ["http://", "https://", "src=\"//", "href=\"//", "url(//"]
        .iter()
        .any(|p| html.contains(p))
}

#[test]
fn every_page_answers_and_names_no_other_host() {
    let ws = basic();
    ws.ok(&["run", "-j", "2"]);
    let ui = UiServer::start(&ws, &[]);
    for path in [
        "/",
        "/experiments",
        "/experiments/plot?metric=base.sum",
        "/experiments/diff?a=baseline&b=baseline",
        "/report",
        "/stages/base",
        "/stages/sweep",
        "/stages/report",
        "/ui.js",
        "/files/results/count/combined.json",
    ] {
        let (status, body) = ui.get(path);
        assert_eq!(status, 200, "{path}: {body}");
        assert!(!names_a_host(&body), "{path} names another host");
    }
    let (_, graph) = ui.get("/");
    for stage in ["base", "sweep", "total", "count", "report"] {
        assert!(graph.contains(&format!("id=\"node-{stage}\"")), "{stage}");
    }
    assert!(graph.contains("state-up-to-date"), "after a run: {graph}");
    let (_, sweep) = ui.get("/stages/sweep");
    assert!(sweep.contains("8 items"), "a matrix stage lists its items");
    assert_eq!(ui.get("/stages/nosuch").0, 404);
}

#[test]
fn paths_that_leave_the_workspace_are_refused_in_every_spelling() {
    let ws = basic();
    ws.ok(&["run", "-j", "2"]);
    ws.write("secret.txt", "not published");
    let ui = UiServer::start(&ws, &[]);
    for path in [
        "/stages/../../etc/passwd",
        "/stages/%2e%2e/%2e%2e/etc/passwd",
        "/stages/%2E%2E%2F%2E%2E%2Fetc%2Fpasswd",
        "/files/../../../etc/passwd",
        "/files/%2e%2e/%2e%2e/%2e%2e/etc/passwd",
        "/files/%252e%252e/%252e%252e/etc/passwd",
        "/files/..%5c..%5c..%5cetc%5cpasswd",
        "/files/results\\..\\..\\etc\\passwd",
        "/files//etc/passwd",
        "/files/%2Fetc%2Fpasswd",
        "/files/results/%2e%2e/secret.txt",
        "/files/secret.txt",
        "/files/artifacts/last-run/pipeline.json",
    ] {
        let (status, body) = ui.get(path);
        assert!(
            status == 403 || status == 404 || status == 400,
            "{path}: {status} {body}"
        );
        assert!(
            !body.contains("root:") && !body.contains("not published"),
            "{path}"
        );
    }
    assert_eq!(ui.get("/files/results/count/combined.json").0, 200);
    let (status, _) = testsupport::servers::http(ui.port, "POST", "/", b"x");
    assert_eq!(status, 405, "the view is read-only");
}

#[test]
fn the_event_stream_delivers_a_runs_events_while_it_goes() {
    let ws = with_slow_stage();
    let ui = UiServer::start(&ws, &[]);
    let copy = ws.file("events-copy.jsonl");
    let mut run = None;
    let mut live_while_running = false;
    let lines = ui.events(
        Duration::from_secs(60),
        || {
            run = Some(
                ws.cmd(&["run", "-j", "2", "--events", copy.to_str().unwrap()])
                    .stdout(std::process::Stdio::null())
                    .stderr(std::process::Stdio::null())
                    .spawn()
                    .unwrap(),
            )
        },
        |lines| {
            let started = lines
                .iter()
                .any(|l| l.contains("\"kind\":\"started\"") && l.contains("\"stage\":\"slow\""));
            if started && !live_while_running {
                // The slow stage has started and the run has not ended: the stream is live.
                live_while_running = !lines.iter().any(|l| l.contains("run_ended"));
            }
            lines.iter().any(|l| l.contains("run_ended"))
        },
    );
    let status = run.unwrap().wait().unwrap();
    assert!(status.success());
    assert!(live_while_running, "{lines:#?}");
    let kinds: Vec<String> = lines
        .iter()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            assert!(v["pid"].as_u64().is_some() && v["run"].is_string(), "{l}");
            v["kind"].as_str().unwrap().to_string()
        })
        .collect();
    assert_eq!(kinds.first().map(String::as_str), Some("run_started"));
    assert_eq!(kinds.last().map(String::as_str), Some("run_ended"));
    assert!(lines.last().unwrap().contains("\"ok\":true"));
    // 4 plain stages, 8 items and the slow stage, each planned and then finished.
    assert_eq!(kinds.iter().filter(|k| *k == "planned").count(), 13);
    assert_eq!(kinds.iter().filter(|k| *k == "finished").count(), 13);
    // `--events FILE` holds the same lines as the store's log the stream was read from.
    let copied: Vec<String> = ws
        .read("events-copy.jsonl")
        .lines()
        .map(String::from)
        .collect();
    assert_eq!(copied, lines);
    // The page after the run: every stage up to date, the run finished.
    let (_, graph) = ui.get("/");
    assert!(
        graph.contains("finished</span>: <span id=\"run-progress\">13/13</span>"),
        "{graph}"
    );
    assert!(!graph.contains("class=\"node state-stale\""), "{graph}");
}

#[test]
fn a_run_whose_process_died_shows_as_stopped() {
    let ws = basic();
    // A log as a killed run leaves it: started, no end, its pid gone.
    let dead = 999_999_999u32;
    ws.write(
        "artifacts/events/1-999999999.jsonl",
        &format!(
            "{{\"run\":\"1-{dead}\",\"pid\":{dead},\"unix_ms\":1,\"kind\":\"run_started\",\"command\":\"run\"}}\n\
             {{\"run\":\"1-{dead}\",\"pid\":{dead},\"unix_ms\":2,\"kind\":\"planned\",\"seq\":0,\"stage\":\"base\",\"instance\":\"base\"}}\n\
             {{\"run\":\"1-{dead}\",\"pid\":{dead},\"unix_ms\":3,\"kind\":\"started\",\"seq\":1,\"stage\":\"base\",\"instance\":\"base\"}}\n"
        ),
    );
    let ui = UiServer::start(&ws, &[]);
    let (status, graph) = ui.get("/");
    assert_eq!(status, 200);
    assert!(graph.contains("stopped (its process is gone)"), "{graph}");
    assert!(
        graph.contains("class=\"node state-stopped\" id=\"node-base\""),
        "{graph}"
    );
    // A workspace that never ran shows what a run would do.
    let fresh = basic();
    let ui = UiServer::start(&fresh, &[]);
    let (_, graph) = ui.get("/");
    assert!(graph.contains("No run yet"), "{graph}");
    assert!(
        graph.contains("class=\"node state-stale\" id=\"node-base\""),
        "{graph}"
    );
}

#[test]
fn static_writes_the_same_pages_as_files() {
    let ws = basic();
    ws.ok(&["run", "-j", "2"]);
    ws.ok(&["run", "-j", "2", "--set", "seed=11"]);
    let out = ws.file("site");
    ws.ok(&["ui", "--static", out.to_str().unwrap()]);
    for rel in [
        "index.html",
        "experiments.html",
        "report.html",
        "stages/base.html",
        "stages/sweep.html",
        "diff/seed~3d11.html",
        "ui.js",
        "files/results/count/combined.json",
    ] {
        let p = out.join(rel);
        assert!(p.is_file(), "{rel}");
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(!names_a_host(&text), "{rel} names another host");
        // Relative links only: the site is opened from files.
        assert!(
            !text.contains("href=\"/") && !text.contains("src=\"/"),
            "{rel}"
        );
    }
    let index = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(index.contains("href=\"stages/base.html\""), "{index}");
    let stage = std::fs::read_to_string(out.join("stages/count.html")).unwrap();
    assert!(
        stage.contains("../files/results/count/combined.json"),
        "{stage}"
    );
    assert!(!out.join("index.html.tmp").exists());
    // Without scripts: the experiment's diff against the baseline, written ahead, shows
    // the changed param and a metric it changed.
    let diff = std::fs::read_to_string(out.join("diff/seed~3d11.html")).unwrap();
    assert!(
        diff.contains("<tr><td>seed</td><td>(not set)</td><td>11</td></tr>"),
        "{diff}"
    );
    let metrics = &diff[diff.find("id=\"diff-metrics\"").unwrap()..];
    assert!(metrics.contains("<td>base.sum</td>"), "{diff}");
    let exps = std::fs::read_to_string(out.join("experiments.html")).unwrap();
    assert!(exps.contains("href=\"diff/seed~3d11.html\""), "{exps}");
    // With scripts: every row's overrides and metrics, for the script to diff any two.
    let data = exps
        .split_once("<script type=\"application/json\" id=\"experiments-data\">")
        .and_then(|(_, rest)| rest.split_once("</script>"))
        .map(|(json, _)| json)
        .expect("the embedded rows");
    let rows: serde_json::Value = serde_json::from_str(data).unwrap();
    let seed = rows
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["name"] == "seed=11")
        .expect("the experiment's row");
    assert_eq!(seed["params"]["seed"], 11);
    assert!(seed["metrics"]["base.sum"].is_number(), "{seed}");
}

/// In a real headless Chromium: the graph shows every stage and follows a run (stale →
/// running → up to date) that another process starts; the experiments table lists the
/// baseline and a `--set` experiment, sorts by a metric, diffs the two and plots a metric
/// picked in its form (one bar per experiment); the paper's
/// `/stages/fig9` shows its CSV as a table and its SVG; no request leaves 127.0.0.1; a
/// screenshot of each page is written and has a plausible size.
#[test]
#[ignore = "needs chromium and chromium-driver: apt-get install chromium chromium-driver"]
fn in_chromium_the_pages_show_and_follow_the_workspace() {
    let Some(browser) = Browser::start() else {
        return;
    };
    let shots = tempfile::tempdir().unwrap();
    let shot = |name: &str| {
        let path = shots.path().join(format!("{name}.png"));
        let size = browser.screenshot(&path);
        assert!(size > 5_000, "{name}: a {size}-byte screenshot is blank");
    };
    let shot: &dyn Fn(&str) = &shot;
    let ws = with_slow_stage();
    ws.ok(&["run", "-j", "2", "--set", "seed=11"]);
    let ui = UiServer::start(&ws, &[]);
    graph_follows_a_run(&browser, &ws, &ui, shot);
    experiments_sort_filter_and_diff(&browser, &ui, shot);
    every_stage_shows_its_outputs(&browser, &ui);
    a_picked_metric_is_plotted(&browser, &ui, shot);
    no_request_left_127_0_0_1(&browser);

    // The static site: the script diffs two experiments from the rows the page embeds.
    let site = ws.file("site");
    ws.ok(&["ui", "--static", site.to_str().unwrap()]);
    browser.goto(&format!(
        "file://{}",
        site.join("experiments.html").display()
    ));
    browser.click("input.pick[value='baseline']");
    browser.click("input.pick[value='seed=11']");
    browser.click("#diff-go");
    let diff = browser
        .text("#diff-result #diff-overrides")
        .unwrap_or_default();
    assert!(diff.contains("seed") && diff.contains("11"), "{diff}");
    let metrics = browser
        .text("#diff-result #diff-metrics")
        .unwrap_or_default();
    assert!(metrics.contains("base.sum"), "{metrics}");
    shot("static-diff");

    let paper = paper();
    paper.ok(&["run", "-j", "2", "fig9"]);
    let ui = UiServer::start(&paper, &[]);
    browser.goto(&ui.url("/stages/fig9"));
    assert!(
        browser.count("table#csv tbody tr") > 0,
        "fig9's CSV as a table"
    );
    let svg_loaded = "return Array.from(document.images).some(i => i.src.endsWith('.svg') && i.complete && i.naturalWidth > 0)";
    browser.wait_until(svg_loaded, Duration::from_secs(10), "fig9's SVG");
    shot("fig9");
    browser.goto(&ui.url("/report"));
    shot("report");
    let kept = std::env::var("UI_SCREENSHOTS").ok();
    if let Some(dir) = kept {
        testsupport::files::copy_tree(shots.path(), std::path::Path::new(&dir), &[]);
    }
}

/// The page in `browser` and everything it loaded came from 127.0.0.1.
fn no_request_left_127_0_0_1(browser: &Browser) {
    let hosts = browser.script(
        "return performance.getEntriesByType('resource').map(e => e.name).concat([location.href]).filter(u => !u.startsWith('http://127.0.0.1:'))",
    );
    assert_eq!(hosts, serde_json::json!([]), "requests to other hosts");
}

/// The graph shows every stage, and the slow stage turns from stale to running to up to date
/// while a run that another process started goes on.
fn graph_follows_a_run(
    browser: &Browser,
    ws: &testsupport::Ws,
    ui: &UiServer,
    shot: &dyn Fn(&str),
) {
    browser.goto(&ui.url("/"));
    for stage in ["base", "sweep", "total", "count", "report", "slow"] {
        assert_eq!(browser.count(&format!("#node-{stage}")), 1, "{stage}");
    }
    let state = |stage: &str| {
        format!("return document.getElementById('node-{stage}').getAttribute('class')")
    };
    assert_eq!(browser.script(&state("slow")), "node state-stale");
    shot("graph-stale");
    // Every class the slow stage's node takes, in order: the run may pass through `running`
    // faster than a WebDriver poll under load, so the page itself keeps the history.
    browser.script(
        "window.__states = []; const n = document.getElementById('node-slow'); \
         new MutationObserver(() => window.__states.push(n.getAttribute('class'))) \
         .observe(n, {attributes: true, attributeFilter: ['class']}); return true",
    );
    let mut run = ws
        .cmd(&["run", "-j", "2"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    browser.wait_until(
        "return window.__states.includes('node state-running')",
        Duration::from_secs(30),
        "slow running",
    );
    shot("graph-running");
    browser.wait_until(
        "return window.__states.includes('node state-up-to-date')",
        Duration::from_secs(30),
        "slow up to date",
    );
    let states = browser.script("return window.__states");
    let states: Vec<String> = serde_json::from_value(states).unwrap();
    let at = |s: &str| states.iter().position(|x| x == &format!("node state-{s}"));
    assert!(at("running") < at("up-to-date"), "{states:?}");
    assert!(run.wait().unwrap().success());
    shot("graph-done");
    no_request_left_127_0_0_1(browser);
}

/// The experiments table lists the baseline and the `--set` experiment, sorts by a metric,
/// filters, and diffs the two picked.
fn experiments_sort_filter_and_diff(browser: &Browser, ui: &UiServer, shot: &dyn Fn(&str)) {
    browser.goto(&ui.url("/experiments"));
    let rows = browser.script(
        "return Array.from(document.querySelectorAll('#experiments tbody tr')).map(r => r.children[1].textContent)",
    );
    assert_eq!(rows, serde_json::json!(["baseline", "seed=11"]));
    // Sort by a metric: click its header twice (descending), the larger value first (another
    // seed draws another vector: the sums differ).
    let col = browser.script(
        "return Array.from(document.querySelectorAll('#experiments thead th')).findIndex(h => h.textContent.startsWith('base.sum'))",
    );
    let col = col.as_i64().expect("a column index");
    assert!(col >= 0, "no base.sum metric column");
    let sel = format!("#experiments thead th:nth-child({})", col + 1);
    browser.click(&sel);
    browser.click(&sel);
    let values = browser.script(&format!(
        "return Array.from(document.querySelectorAll('#experiments tbody tr')).map(r => Number(r.children[{col}].textContent))"
    ));
    let v: Vec<f64> = serde_json::from_value(values).unwrap();
    assert!(v.len() == 2 && v[0] > v[1], "sorted descending: {v:?}");
    browser.click(&sel);
    let again: Vec<f64> = serde_json::from_value(browser.script(&format!(
        "return Array.from(document.querySelectorAll('#experiments tbody tr')).map(r => Number(r.children[{col}].textContent))"
    )))
    .unwrap();
    assert_eq!(again, [v[1], v[0]], "a third click sorts ascending");
    // The filter box shows only the rows with its text.
    let shown = "return Array.from(document.querySelectorAll('#experiments tbody tr')).filter(r => !r.hidden).map(r => r.children[1].textContent)";
    browser.script(
        "const f = document.querySelector('input.filter[data-table=experiments]'); \
         f.value = 'seed'; f.dispatchEvent(new Event('input')); return true",
    );
    assert_eq!(browser.script(shown), serde_json::json!(["seed=11"]));
    browser.script(
        "const f = document.querySelector('input.filter[data-table=experiments]'); \
         f.value = ''; f.dispatchEvent(new Event('input')); return true",
    );
    shot("experiments");
    browser.click("input.pick[value='baseline']");
    browser.click("input.pick[value='seed=11']");
    browser.click("#diff-go");
    browser.wait_until(
        "return document.querySelector('#diff-overrides') !== null",
        Duration::from_secs(20),
        "the diff page",
    );
    let diff = browser.text("#diff-overrides").unwrap();
    assert!(diff.contains("seed") && diff.contains("11"), "{diff}");
    shot("diff");
    no_request_left_127_0_0_1(browser);
}

/// Every stage's page shows each output the run published: nothing is left unshown.
fn every_stage_shows_its_outputs(browser: &Browser, ui: &UiServer) {
    for stage in ["base", "sweep", "total", "count", "report", "slow"] {
        browser.goto(&ui.url(&format!("/stages/{stage}")));
        assert_eq!(
            browser.text("h1").as_deref(),
            Some(format!("Stage {stage}").as_str())
        );
        let missing = browser.script(
            "return Array.from(document.querySelectorAll('main p')).some(p => p.textContent.startsWith('Not published yet'))",
        );
        assert_eq!(
            missing,
            serde_json::json!(false),
            "{stage}: an output not shown"
        );
        no_request_left_127_0_0_1(browser);
    }
}

/// A metric picked in the plot form is drawn as one bar per experiment, each labelled.
fn a_picked_metric_is_plotted(browser: &Browser, ui: &UiServer, shot: &dyn Fn(&str)) {
    browser.goto(&ui.url("/experiments"));
    browser.script("document.getElementById('plot-metric').value = 'base.sum'; return true");
    browser.click("#plot-go");
    browser.wait_until(
        "return document.querySelector('svg#plot') !== null",
        Duration::from_secs(20),
        "the plot page",
    );
    assert_eq!(browser.count("svg#plot rect.bar"), 2, "one bar per member");
    let labels = browser.script(
        "return Array.from(document.querySelectorAll('svg#plot text.bar-label')).map(t => t.textContent)",
    );
    assert_eq!(labels, serde_json::json!(["baseline", "seed=11"]));
    let widths: Vec<f64> = serde_json::from_value(browser.script(
        "return Array.from(document.querySelectorAll('svg#plot rect.bar')).map(r => r.getBBox().width)",
    ))
    .unwrap();
    assert!(
        widths.iter().all(|w| *w > 0.0) && widths[0] != widths[1],
        "the bars are drawn to their (different) sums: {widths:?}"
    );
    shot("plot");
    no_request_left_127_0_0_1(browser);
}

/// The experiments page lists a declared sweep's members that the baseline's run computed (a
/// stage reads the sweep), as `exp show SWEEP` does, beside the baseline; its diff page
/// compares such a member as `exp diff` does.
#[test]
fn the_experiments_page_lists_the_sweep_members_a_run_computed() {
    let ws = workspace(crate::experiments::EXP);
    ws.ok(&["run"]);
    let ui = UiServer::start(&ws, &[]);
    let (status, page) = ui.get("/experiments");
    assert_eq!(status, 200, "{page}");
    let members = ws.ok(&["--json", "exp", "show", "grid"]).json();
    let names: Vec<&str> = members["experiments"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["name"].as_str().unwrap())
        .collect();
    assert_eq!(names.len(), 6, "{members}");
    for name in &names {
        assert!(
            page.contains(&html_escaped(name)),
            "{name} missing from the page"
        );
    }
    // Such a member is compared as `exp diff` compares it: its point's override (the seed)
    // and its metric, as `exp show` reads it.
    let encoded = |name: &str| {
        name.replace('/', "%2F")
            .replace('=', "%3D")
            .replace(',', "%2C")
    };
    let (status, diff) = ui.get(&format!(
        "/experiments/diff?a=baseline&b={}",
        encoded(names[0])
    ));
    assert_eq!(status, 200, "{diff}");
    let sum = members["experiments"][0]["metrics"]["base.sum"]
        .as_f64()
        .unwrap();
    let report = ws
        .ok(&["--json", "exp", "diff", "baseline", names[0]])
        .json();
    assert_eq!(report["overrides"][0]["key"], "seed", "{report}");
    for shown in [
        html_escaped(names[0]),
        "<td>seed</td>".to_string(),
        "<td>base.sum</td>".to_string(),
    ] {
        assert!(diff.contains(&shown), "{shown} missing from {diff}");
    }
    let base_sum = report["metrics"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["metric"] == "base.sum")
        .unwrap();
    assert_eq!(base_sum["b"].as_f64(), Some(sum), "{report}");
    // A member the file does not declare is the request's error (404, the reason).
    let (status, diff) = ui.get(&format!(
        "/experiments/diff?a=baseline&b={}",
        encoded("grid/scale=9,seed=1")
    ));
    assert_eq!(status, 404, "{diff}");
    assert!(
        diff.contains("no experiment `grid/scale=9,seed=1`"),
        "{diff}"
    );
    assert!(page.contains("in baseline"), "the members' state is shown");
    assert!(page.contains(">baseline<"), "the baseline is a row");
    // The graph draws the sweep, with an edge to the stage that reads its members, and no
    // member stage as a node of its own.
    let (_, graph) = ui.get("/");
    assert!(
        graph.contains("class=\"node sweep state-up-to-date\" id=\"sweep-grid\""),
        "{graph}"
    );
    assert!(
        graph.contains("data-from=\"experiments.grid\" data-to=\"summary\""),
        "{graph}"
    );
    assert!(!graph.contains("id=\"node-grid/"), "{graph}");
}

/// A stage a sweep member shares with the baseline is in the member's row of the
/// experiments page, with the value `exp show` (and `exp diff`) reads for it.
#[test]
fn the_experiments_page_shows_the_metrics_of_a_stage_a_member_shares() {
    let ws = workspace(&crate::second_hour::with_shared_stage());
    ws.ok(&["run"]);
    let shown = ws.ok(&["--json", "exp", "show", "grid"]).json();
    let ui = UiServer::start(&ws, &[]);
    let (status, page) = ui.get("/experiments");
    assert_eq!(status, 200, "{page}");
    let cells = |line: &str| -> Vec<String> {
        line.split("<td>")
            .skip(1)
            .map(|c| c.split("</td>").next().unwrap_or("").to_string())
            .collect()
    };
    let header = page
        .lines()
        .find(|l| l.contains("<th>fixed.sum</th>"))
        .expect("a fixed.sum column");
    let heads: Vec<&str> = header
        .split("<th>")
        .skip(1)
        .map(|h| h.split("</th>").next().unwrap_or(""))
        .collect();
    let column = heads.iter().position(|h| *h == "fixed.sum").unwrap();
    let rows = shown["experiments"].as_array().unwrap();
    assert_eq!(rows.len(), 4, "{shown}");
    for r in rows {
        let name = html_escaped(r["name"].as_str().unwrap());
        let fixed = r["metrics"]["fixed.sum"].as_f64().expect("fixed.sum shown");
        let line = page
            .lines()
            .find(|l| l.contains(&format!("<td>{name}</td>")))
            .unwrap_or_else(|| panic!("{name} has no row: {page}"));
        let cell: f64 = cells(line)[column]
            .parse()
            .unwrap_or_else(|e| panic!("{name}: {e}: {line}"));
        assert!(
            (cell - fixed).abs() < 1e-6,
            "{name}: {cell} against {fixed}"
        );
    }
}

/// `text` as the pages escape it.
fn html_escaped(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// One raw request of `method` `path`: the status, the head's headers (lower-cased names)
/// and every byte the server sent after the head (it closes the connection after it).
fn raw(port: u16, method: &str, path: &str) -> (u16, Vec<(String, String)>, Vec<u8>) {
    use std::io::{Read, Write};
    let mut s = std::net::TcpStream::connect(("127.0.0.1", port)).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    write!(s, "{method} {path} HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n").unwrap();
    let mut out = Vec::new();
    let _ = s.read_to_end(&mut out);
    let end = out
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .expect("a response head");
    let head = String::from_utf8_lossy(&out[..end]).into_owned();
    let mut lines = head.lines();
    let status = lines
        .next()
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    let headers = lines
        .filter_map(|l| l.split_once(':'))
        .map(|(k, v)| (k.trim().to_ascii_lowercase(), v.trim().to_string()))
        .collect();
    (status, headers, out[end + 4..].to_vec())
}

#[test]
fn a_head_request_gets_the_get_head_and_no_body() {
    let ws = basic();
    ws.ok(&["run", "-j", "2"]);
    let ui = UiServer::start(&ws, &[]);
    for path in [
        "/",
        "/experiments",
        "/report",
        "/stages/base",
        "/ui.js",
        "/files/results/count/combined.json",
        "/stages/nosuch",
        "/files/../../etc/passwd",
    ] {
        let (get_status, get_headers, get_body) = raw(ui.port, "GET", path);
        let (status, headers, body) = raw(ui.port, "HEAD", path);
        assert_eq!(status, get_status, "{path}");
        assert!(
            body.is_empty(),
            "{path}: HEAD sent {} body bytes",
            body.len()
        );
        assert!(!get_body.is_empty(), "{path}: GET sent no body");
        assert_eq!(headers, get_headers, "{path}: the same head");
        let length = headers.iter().find(|(k, _)| k == "content-length");
        assert_eq!(
            length.map(|(_, v)| v.clone()),
            Some(get_body.len().to_string()),
            "{path}: the GET body's length"
        );
    }
    // The event stream's head, and no stream.
    let (status, headers, body) = raw(ui.port, "HEAD", "/events");
    assert_eq!(status, 200);
    assert!(headers.contains(&("content-type".into(), "text/event-stream".into())));
    assert!(body.is_empty(), "{}", String::from_utf8_lossy(&body));
}

/// `/report` is the report the run published with the view's navigation bar put first in
/// its body; the published file is left as it was.
#[test]
fn the_report_page_has_the_navigation_bar_and_the_report_file_does_not() {
    let ws = basic();
    ws.ok(&["run", "-j", "2"]);
    // A report as the report kind writes one: a whole document with its own style (the
    // paper's takes its whole pipeline to make).
    let file = "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><style>body{max-width:50em}</style></head>\n<body>\n<h1 id=\"r\">Report</h1>\n</body></html>\n";
    ws.write("results/report/report.html", file);
    let ui = UiServer::start(&ws, &[]);
    let (status, page) = ui.get("/report");
    assert_eq!(status, 200);
    let nav = page.find("<nav class=\"site\">").expect("a navigation bar");
    assert!(page[..nav].contains("<body"), "the bar is inside the body");
    for link in ["href=\"/\"", "href=\"/experiments\"", "href=\"/report\""] {
        assert!(page[nav..].contains(link), "{link}");
    }
    // Take the bar (and its style) out again: what is left is the file, byte for byte.
    let start = page[..nav].rfind("<style>").unwrap();
    let end = nav + page[nav..].find("</nav>").unwrap() + "</nav>".len();
    assert_eq!(format!("{}{}", &page[..start], &page[end..]), file);
    assert!(!file.contains("<nav class=\"site\">"));
}

/// Another address than loopback needs `--bind` and is warned about; the URL printed is the
/// address listened on.
#[test]
fn binding_another_address_prints_a_warning() {
    use std::io::{BufRead, BufReader};
    let ws = basic();
    let mut child = ws
        .cmd(&["ui", "--bind", "0.0.0.0", "--port", "0"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut url = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut url)
        .unwrap();
    let mut warning = String::new();
    BufReader::new(child.stderr.take().unwrap())
        .read_line(&mut warning)
        .unwrap();
    let _ = child.kill();
    let _ = child.wait();
    assert!(url.starts_with("http://0.0.0.0:"), "{url}");
    assert!(
        warning.starts_with("warning: listening on 0.0.0.0")
            && warning.contains("can read this workspace's results"),
        "{warning}"
    );
}

/// The graph page keeps its plan between requests, and plans again when what it read
/// changed: a run ended (lock and record rewritten), the pipeline file edited.
#[test]
fn the_graph_follows_runs_and_edits_across_reloads() {
    let ws = basic();
    let ui = UiServer::start(&ws, &[]);
    let node = |state: &str| format!("class=\"node state-{state}\" id=\"node-base\"");
    let (_, before) = ui.get("/");
    assert!(before.contains(&node("stale")), "{before}");
    assert_eq!(ui.get("/").1, before, "nothing changed: the same page");
    ws.ok(&["run", "-j", "2"]);
    let (_, after) = ui.get("/");
    assert!(after.contains(&node("up-to-date")), "{after}");
    let edited = ws.read("pipeline.yaml").replace("scale: 2}", "scale: 3}");
    ws.write("pipeline.yaml", &edited);
    let (_, graph) = ui.get("/");
    assert!(graph.contains(&node("stale")), "{graph}");
}

/// The experiments page keeps its rows between requests, and makes them again when what it
/// read changed: an experiment run after the first request is a row of the next one, and
/// its diff against the baseline answers.
#[test]
fn an_experiment_run_after_a_request_appears_on_the_next() {
    let ws = basic();
    ws.ok(&["run", "-j", "2"]);
    // Files written within two seconds of a request are not trusted to keep a stamp: wait,
    // so that the first rows are kept and only the stamp can tell the next request.
    std::thread::sleep(Duration::from_millis(2100));
    let ui = UiServer::start(&ws, &[]);
    let (status, before) = ui.get("/experiments");
    assert_eq!(status, 200, "{before}");
    assert!(before.contains(">baseline<"), "{before}");
    assert!(!before.contains("scale=3"), "no experiment yet: {before}");
    assert_eq!(ui.get("/experiments").1, before, "nothing changed");
    ws.ok(&["run", "--set", "base.scale=3"]);
    let (_, after) = ui.get("/experiments");
    assert!(
        after.contains("<td>base.scale=3</td>"),
        "the new experiment: {after}"
    );
    let (status, diff) = ui.get("/experiments/diff?a=baseline&b=base.scale%3D3");
    assert_eq!(status, 200, "{diff}");
    assert!(diff.contains("<td>base.scale</td>"), "{diff}");
}
