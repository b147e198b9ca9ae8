// pipeline ui: sorting and filtering of tables, the live update of the graph from the run
// event stream (/events), and picking two experiments to diff. The pages work without it.
"use strict";

function cellValue(row, i) {
  const c = row.children[i];
  return c ? c.textContent.trim() : "";
}

// Click a header to sort by its column (numbers as numbers, empty cells last); again to
// reverse.
function makeSortable(table) {
  const heads = table.querySelectorAll("thead th");
  heads.forEach((th, i) => {
    th.classList.add("sort");
    th.addEventListener("click", () => {
      const desc = th.dataset.sorted === "asc";
      heads.forEach((h) => delete h.dataset.sorted);
      th.dataset.sorted = desc ? "desc" : "asc";
      const body = table.tBodies[0];
      const rows = Array.from(body.rows);
      rows.sort((a, b) => {
        const x = cellValue(a, i), y = cellValue(b, i);
        if (x === "" || y === "") return (x === "") - (y === "");
        const nx = Number(x), ny = Number(y);
        const r = !isNaN(nx) && !isNaN(ny) ? nx - ny : x.localeCompare(y);
        return desc ? -r : r;
      });
      rows.forEach((r) => body.appendChild(r));
    });
  });
}

// A filter box shows only the rows that contain its text.
function makeFilter(input) {
  const table = document.getElementById(input.dataset.table);
  if (!table) return;
  input.hidden = false;
  input.addEventListener("input", () => {
    const q = input.value.toLowerCase();
    Array.from(table.tBodies[0].rows).forEach((r) => {
      r.hidden = q !== "" && !r.textContent.toLowerCase().includes(q);
    });
  });
}

// Ticking two experiments fills the diff form with them.
function makePicks() {
  const a = document.getElementById("diff-a"), b = document.getElementById("diff-b");
  if (!a || !b) return;
  const picked = [];
  document.querySelectorAll("input.pick").forEach((box) => {
    box.addEventListener("change", () => {
      const i = picked.indexOf(box.value);
      if (box.checked && i < 0) picked.push(box.value);
      if (!box.checked && i >= 0) picked.splice(i, 1);
      while (picked.length > 2) {
        const old = picked.shift();
        document.querySelectorAll("input.pick").forEach((o) => {
          if (o.value === old) o.checked = false;
        });
      }
      if (picked.length > 0) a.value = picked[0];
      if (picked.length > 1) b.value = picked[1];
    });
  });
}

// A static site has no server to diff two experiments: the page embeds every row's
// overrides and metrics, and the diff of the two picked is drawn here (the same tables as a
// served diff page: what differs, the second minus the first).
function staticDiff() {
  const form = document.getElementById("diff-form");
  const data = document.getElementById("experiments-data");
  if (!form || !("static" in form.dataset) || !data) return;
  const rows = JSON.parse(data.textContent);
  const byName = {};
  rows.forEach((r) => { byName[r.name] = r; });
  form.hidden = false;
  const cell = (tr, text) => { const td = document.createElement("td"); td.textContent = text; tr.appendChild(td); };
  const tableOf = (id, heads, lines) => {
    const t = document.createElement("table");
    t.id = id;
    const hr = t.createTHead().insertRow();
    heads.forEach((h) => { const th = document.createElement("th"); th.textContent = h; hr.appendChild(th); });
    const body = t.createTBody();
    lines.forEach((l) => { const tr = body.insertRow(); l.forEach((c) => cell(tr, c)); });
    return t;
  };
  const num = (v) => (v === null || v === undefined ? "" : String(Number(v.toFixed(6))));
  form.addEventListener("submit", (ev) => {
    ev.preventDefault();
    const a = byName[document.getElementById("diff-a").value];
    const b = byName[document.getElementById("diff-b").value];
    const out = document.getElementById("diff-result");
    if (!a || !b || !out) return;
    const shown = (v) => (v === undefined ? "(not set)" : JSON.stringify(v));
    const keys = Array.from(new Set(Object.keys(a.params).concat(Object.keys(b.params)))).sort();
    const overrides = keys
      .filter((k) => JSON.stringify(a.params[k]) !== JSON.stringify(b.params[k]))
      .map((k) => [k, shown(a.params[k]), shown(b.params[k])]);
    const names = Array.from(new Set(Object.keys(a.metrics).concat(Object.keys(b.metrics)))).sort();
    const value = (r, m) => (r.metrics[m] === undefined ? null : r.metrics[m]);
    // A metric only one of them recorded is counted, not listed (as on the diff pages).
    const both = names.filter((m) => value(a, m) !== null && value(b, m) !== null);
    const onlyOne = names.filter((m) => (value(a, m) === null) !== (value(b, m) === null)).length;
    const metrics = both
      .filter((m) => value(a, m) !== value(b, m))
      .map((m) => [m, num(value(a, m)), num(value(b, m)), num(value(b, m) - value(a, m))]);
    const note = document.createElement("p");
    note.textContent = onlyOne > 0 ? onlyOne + " metrics are recorded by only one of them." : "";
    out.replaceChildren(
      tableOf("diff-overrides", ["param", a.name, b.name], overrides),
      tableOf("diff-metrics", ["metric", a.name, b.name, "delta"], metrics),
      note,
    );
  });
}

// The graph follows the runs: each event recolours its stage, or the sweep whose member it
// is (`SWEEP/MEMBER/STAGE`: one node, `sweep-SWEEP`, stands for all of them).
function followRuns() {
  const counts = {};
  let planned = 0, done = 0;
  const setState = (key, state) => {
    const sweep = key.startsWith("sweep:");
    const node = document.getElementById(sweep ? "sweep-" + key.slice(6) : "node-" + key);
    if (node) node.setAttribute("class", (sweep ? "node sweep" : "node") + " state-" + state);
    document.querySelectorAll("[data-state-of]").forEach((s) => {
      if (s.dataset.stateOf === key) {
        s.textContent = state;
        s.className = "state state-" + state;
      }
    });
  };
  const text = (id, t) => {
    const el = document.getElementById(id);
    if (el) el.textContent = t;
  };
  const source = new EventSource("/events");
  source.onmessage = (msg) => {
    const e = JSON.parse(msg.data);
    if (e.kind === "run_started") {
      planned = 0; done = 0;
      for (const k in counts) delete counts[k];
      let run = document.getElementById("run");
      if (run) run.innerHTML = 'Newest run: <code></code>, <span id="run-state"></span>: <span id="run-progress"></span> instances done.';
      text("run-state", "running");
      const code = run && run.querySelector("code");
      if (code) code.textContent = "pipeline " + e.command;
      text("run-progress", "0/0");
      return;
    }
    if (e.kind === "run_ended" || e.kind === "run_crashed") {
      const stopped = e.kind === "run_crashed" || e.interrupted;
      text("run-state", stopped ? "stopped" : e.ok ? "finished" : "finished with failures");
      if (stopped) {
        for (const s in counts) {
          const c = counts[s];
          if (c.done < c.planned && !c.failed) setState(s, "stopped");
        }
      }
      return;
    }
    if (!e.stage) return;
    const key = e.stage.includes("/") ? "sweep:" + e.stage.split("/")[0] : e.stage;
    const c = counts[key] || (counts[key] = { planned: 0, done: 0, running: 0, failed: 0 });
    switch (e.kind) {
      case "planned": c.planned++; planned++; setState(key, "queued"); break;
      case "started": c.running++; setState(key, "running"); break;
      case "failed": c.failed++; c.done++; done++; setState(key, "failed"); break;
      case "skipped": c.done++; done++; if (!c.failed) setState(key, "stopped"); break;
      default: // finished, cached
        if (e.kind === "finished") c.running--;
        c.done++; done++;
        if (c.failed) break;
        setState(key, c.done >= c.planned ? "up-to-date" : c.running > 0 ? "running" : "queued");
    }
    text("run-progress", done + "/" + planned);
  };
}

document.querySelectorAll("table.sortable").forEach(makeSortable);
document.querySelectorAll("input.filter").forEach(makeFilter);
makePicks();
staticDiff();
if (document.body.dataset.page === "graph" && "live" in document.body.dataset && window.EventSource) {
  followRuns();
}
