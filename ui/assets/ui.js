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

// The graph follows the runs: each event recolours its stage.
function followRuns() {
  const counts = {};
  let planned = 0, done = 0;
  const setState = (stage, state) => {
    const node = document.getElementById("node-" + stage);
    if (node) node.setAttribute("class", "node state-" + state);
    document.querySelectorAll("[data-state-of]").forEach((s) => {
      if (s.dataset.stateOf === stage) {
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
    const c = counts[e.stage] || (counts[e.stage] = { planned: 0, done: 0, running: 0, failed: 0 });
    switch (e.kind) {
      case "planned": c.planned++; planned++; setState(e.stage, "queued"); break;
      case "started": c.running++; setState(e.stage, "running"); break;
      case "failed": c.failed++; c.done++; done++; setState(e.stage, "failed"); break;
      case "skipped": c.done++; done++; if (!c.failed) setState(e.stage, "stopped"); break;
      default: // finished, cached
        if (e.kind === "finished") c.running--;
        c.done++; done++;
        if (c.failed) break;
        setState(e.stage, c.done >= c.planned ? "up-to-date" : c.running > 0 ? "running" : "queued");
    }
    text("run-progress", done + "/" + planned);
  };
}

document.querySelectorAll("table.sortable").forEach(makeSortable);
document.querySelectorAll("input.filter").forEach(makeFilter);
makePicks();
if (document.body.dataset.page === "graph" && "live" in document.body.dataset && window.EventSource) {
  followRuns();
}
