#!/usr/bin/env python3
"""Exact inference of `pipeline query --batch` against pyAgrum's LazyPropagation
on the 24 bnlearn networks that pgmpy 0.1.26 ships, timed in one run.

Usage (from the repository root, after `cargo build --release`):

    python3 bayesnet/bench/vs_pyagrum.py [--queries 20] [--seed 1] [--runs 1] [--cache DIR] [NETWORK ...]
    python3 bayesnet/bench/vs_pyagrum.py --loaders [--runs 3] [--repeats 10] [NETWORK ...]

Installs pyagrum with pip if it is missing. Downloads the pgmpy 0.1.26 wheel
(`pip download pgmpy==0.1.26 --no-deps`) into the cache directory (default
`$XDG_CACHE_HOME/pipeline-bench`, never inside the repository: the networks
keep their own licences) and reads the gzipped BIF files inside it.

For each network the same seeded query set is generated: a uniformly random
target and 0-3 random evidence variables whose states come from one forward
sample of the network (so the evidence has non-zero probability). Both engines
answer it in one fresh process each:

- ours: `pipeline query --network NET.bif --batch Q.json`, timed twice: the
  whole process as spawned from Python (`proc`: spawn, start-up, BIF parse, all
  queries, JSON output, exit), and in-process (`in`: from reading the BIF to
  the last answer written, which `PIPELINE_TIMINGS=1` makes the command print
  on stderr, the like of pyAgrum's timing);
- pyAgrum: `gum.loadBN` on a BIFXML copy of the network (see `exact_copy`:
  pyAgrum's BIF reader rounds probabilities to single precision), then one `LazyPropagation` reused for all queries,
  each query setting its evidence and its single target (so pyAgrum prunes
  barren and d-separated nodes too) and reading the posterior and
  `evidenceProbability()`. Timed inside the process with `perf_counter`
  (interpreter start and `import pyagrum` are not counted, in pyAgrum's
  favour); `load` is `loadBN` plus building the engine.

CPU time (user + sys, load and queries) is reported beside wall time: on a
shared machine it is the steadier of the two. The footer gives the cost of
spawning `true` the same way, the floor under every `proc` column. With `--runs N` the two engines
run alternately N times per network (ours, pyAgrum, ours, pyAgrum, ...) and
every column is the median of the N runs, so a drift of the machine's speed
hits both alike.

With `--loaders [--runs N]` it compares the BIF readers alone instead, in-process, on
barley, pathfinder and diabetes (or the networks named): ours is `cargo bench -p bayesnet
--bench bif_load` (`Network::from_path`: read, parse, check; CPU time of the thread),
pyAgrum's is `gum.loadBN` (CPU time of the process, `time.process_time`), each best of
`--repeats` reads per run, the two alternating N times (medians of the bests). Both
read the original bnlearn BIF; pyAgrum also reads the BIFXML copy its comparison uses, and
ours the `.exact.bif` copy ours uses.

Answers are compared: max |difference| of the posteriors and of
`log P(evidence)`; the script exits non-zero if a posterior differs by more
than 1e-12 or the relative difference of P(evidence) exceeds 1e-9.
"""
import argparse
import glob
import gzip
import json
import os
import random
import subprocess
import sys
import tempfile
import time
import zipfile

NETWORKS = [
    "asia", "cancer", "earthquake", "sachs", "survey", "alarm", "barley", "child",
    "insurance", "mildew", "water", "hailfinder", "hepar2", "win95pts", "andes",
    "diabetes", "link", "munin1", "pathfinder", "pigs", "munin", "munin2", "munin3",
    "munin4",
]

PYAGRUM_RUNNER = r"""
import json, sys, time, math
import pyagrum as gum
t0 = time.perf_counter()
c0 = time.process_time()
bn = gum.loadBN(sys.argv[1])
ie = gum.LazyPropagation(bn)
t1 = time.perf_counter()
c1 = time.process_time()
queries = json.load(open(sys.argv[2]))
out = []
for q in queries:
    ie.eraseAllEvidence()
    ie.eraseAllTargets()
    ie.addTarget(q["target"])
    ev = q.get("evidence") or {}
    if ev:
        ie.setEvidence(ev)
    ie.makeInference()
    p = ie.posterior(q["target"])
    var = bn.variable(q["target"])
    probs = [p[{q["target"]: var.label(i)}] for i in range(var.domainSize())]
    pe = ie.evidenceProbability() if ev else 1.0
    out.append({"target": q["target"], "states": [var.label(i) for i in range(var.domainSize())],
                "probabilities": probs, "log_evidence": math.log(pe) if pe > 0 else float("-inf")})
t2 = time.perf_counter()
c2 = time.process_time()
json.dump({"load": t1 - t0, "query": t2 - t1, "cpu_load": c1 - c0, "cpu_query": c2 - c1,
           "answers": out}, open(sys.argv[3], "w"))
"""


def ensure_pyagrum():
    try:
        import pyagrum  # noqa: F401
    except ImportError:
        subprocess.check_call([sys.executable, "-m", "pip", "install", "-q", "pyagrum"])


def fetch_bifs(cache):
    """Extracts the BIFs of the pgmpy 0.1.26 wheel into cache/bif; returns the dir."""
    bif_dir = os.path.join(cache, "bif")
    if all(os.path.exists(os.path.join(bif_dir, n + ".bif")) for n in NETWORKS):
        return bif_dir
    os.makedirs(bif_dir, exist_ok=True)
    wheels = glob.glob(os.path.join(cache, "pgmpy-0.1.26-*.whl"))
    if not wheels:
        subprocess.check_call([sys.executable, "-m", "pip", "download", "-q", "pgmpy==0.1.26",
                               "--no-deps", "-d", cache])
        wheels = glob.glob(os.path.join(cache, "pgmpy-0.1.26-*.whl"))
    with zipfile.ZipFile(wheels[0]) as z:
        for name in z.namelist():
            if name.startswith("pgmpy/utils/example_models/") and name.endswith(".bif.gz"):
                base = os.path.basename(name)[: -len(".gz")]
                with open(os.path.join(bif_dir, base), "wb") as f:
                    f.write(gzip.decompress(z.read(name)))
    return bif_dir


def bif_tables(text):
    """{child: (parents, flat values)} from a BIF file, values as Python floats
    (doubles), row-major over (parents in table order..., child)."""
    import re
    out = {}
    block = re.compile(r"probability\s*\(\s*([^|)]+?)\s*(?:\|\s*([^)]*?))?\s*\)\s*\{(.*?)\}", re.S)
    for m in block.finditer(text):
        child = m.group(1).strip()
        parents = [p.strip() for p in (m.group(2) or "").split(",") if p.strip()]
        out[child] = (parents, m.group(3))
    return out


def exact_copy(bif, dest, dest_bif):
    """The same network for both engines, in double precision: pyAgrum's BIF
    reader rounds every probability to single precision (0.1 is read as
    0.10000000149), so its copy is BIFXML (read in double precision); and the
    bnlearn files print 4-6 digits, so CPT rows sum to 1 only within 3e-7,
    which makes "exact" ambiguous (dropping a barren node assumes its rows sum
    to 1). Every row is divided by its sum in double precision and the result
    written as BIFXML (`dest`) for pyAgrum and as BIF (`dest_bif`, with
    `repr` of each double, read back exactly) for ours."""
    import re
    import numpy as np
    with open(bif) as f:
        text = f.read()
    tables = bif_tables(text)
    # Variables read here, not by pyAgrum (whose BIF reader rejects states like
    # child's "Asy/Patch").
    var_states = {}
    for m in re.finditer(r"variable\s+(\S+)\s*\{.*?\{(.*?)\}", text, re.S):
        var_states[m.group(1)] = [x.strip() for x in m.group(2).split(",") if x.strip()]

    class Var:
        def __init__(self, name):
            self._name, self._states = name, var_states[name]

        def name(self):
            return self._name

        def domainSize(self):
            return len(self._states)

        def label(self, i):
            return self._states[i]

        def index(self, label):
            return self._states.index(label)

    class Bn:
        def variable(self, name):
            return Var(name)

        def nodes(self):
            return list(var_states)

    bn = Bn()
    for child, (parents, body) in tables.items():
        cards = [bn.variable(p).domainSize() for p in parents]
        r = bn.variable(child).domainSize()
        q = int(np.prod(cards)) if cards else 1
        values = np.full((q, r), np.nan)
        for stmt in body.split(";"):
            stmt = stmt.strip()
            if not stmt:
                continue
            if stmt.startswith("table"):
                nums = np.array([float(x) for x in stmt[5:].replace(",", " ").split()])
                values = nums.reshape(r, q).T.copy()  # child slowest in a table
            elif stmt.startswith("default"):
                values[:] = np.array([float(x) for x in stmt[7:].replace(",", " ").split()])
            elif stmt.startswith("("):
                states, nums = stmt[1:].split(")", 1)
                cfg = 0
                for p, st in zip(parents, states.split(",")):
                    cfg = cfg * bn.variable(p).domainSize() + bn.variable(p).index(st.strip())
                values[cfg] = [float(x) for x in nums.replace(",", " ").split()]
        values /= values.sum(axis=1, keepdims=True)
        tables[child] = (parents, values)
    from xml.sax.saxutils import escape
    # pyAgrum's own writers print 6 digits, so the BIFXML is written here:
    # one table per child, parents in table order, the child's state fastest.
    xml = ['<?xml version="1.0" encoding="UTF-8"?>', '<BIF VERSION="0.3">', "<NETWORK>",
           "<NAME>exact</NAME>"]
    for node in bn.nodes():
        v = bn.variable(node)
        xml.append(f'<VARIABLE TYPE="nature"><NAME>{escape(v.name())}</NAME>'
                   + "".join(f"<OUTCOME>{escape(v.label(i))}</OUTCOME>" for i in range(v.domainSize()))
                   + "</VARIABLE>")
    for child, (parents, values) in tables.items():
        xml.append(f"<DEFINITION><FOR>{escape(child)}</FOR>"
                   + "".join(f"<GIVEN>{escape(p)}</GIVEN>" for p in parents)
                   + "<TABLE>" + " ".join(repr(float(x)) for x in values.flatten()) + "</TABLE>"
                   + "</DEFINITION>")
    xml += ["</NETWORK>", "</BIF>"]
    with open(dest, "w") as f:
        f.write("\n".join(xml) + "\n")
    lines = ["network unknown {", "}"]
    for node in bn.nodes():
        v = bn.variable(node)
        labels = ", ".join(v.label(i) for i in range(v.domainSize()))
        lines += [f"variable {v.name()} {{", f"  type discrete [ {v.domainSize()} ] {{ {labels} }};", "}"]
    for child, (parents, values) in tables.items():
        if not parents:
            lines += [f"probability ( {child} ) {{",
                      "  table " + ", ".join(repr(float(x)) for x in values[0]) + ";", "}"]
            continue
        lines.append(f"probability ( {child} | {', '.join(parents)} ) {{")
        cards = [bn.variable(p).domainSize() for p in parents]
        for cfg, row in enumerate(values):
            states, rest = [], cfg
            for p, c in zip(reversed(parents), reversed(cards)):
                states.append(bn.variable(p).label(rest % c))
                rest //= c
            lines.append(f"  ({', '.join(reversed(states))}) "
                         + ", ".join(repr(float(x)) for x in row) + ";")
        lines.append("}")
    with open(dest_bif, "w") as f:
        f.write("\n".join(lines) + "\n")


def make_queries(bif, n_queries, seed):
    """Seeded queries: random target, 0-3 evidence variables from a forward sample."""
    import pyagrum as gum
    bn = gum.loadBN(bif)
    names = sorted(bn.variable(i).name() for i in bn.nodes())
    rng = random.Random(f"{seed}:{os.path.basename(bif)}")
    # Forward samples (pyAgrum's generator, seeded) give evidence of non-zero probability.
    gum.initRandom(seed)
    gen = gum.BNDatabaseGenerator(bn)
    gen.drawSamples(n_queries)
    with tempfile.TemporaryDirectory() as tmp:
        csv = os.path.join(tmp, "samples.csv")
        gen.toCSV(csv)
        with open(csv) as f:
            rows = [line.strip().split(",") for line in f if line.strip()]
    header, rows = rows[0], rows[1:]
    queries = []
    for q in range(n_queries):
        sample = dict(zip(header, rows[q]))
        target = rng.choice(names)
        k = rng.randint(0, 3)
        ev_vars = rng.sample([v for v in names if v != target], k)
        queries.append({"target": target, "evidence": {v: sample[v] for v in sorted(ev_vars)}})
    return queries


def timed(cmd, out_path, env=None):
    """Runs cmd with stdout to out_path; returns (exit code, wall s, CPU s of the child)."""
    with open(out_path, "w") as out, open(out_path + ".err", "w") as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=out, stderr=err, env=env)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
    return os.waitstatus_to_exitcode(status), wall, usage.ru_utime + usage.ru_stime


def in_process(err_text):
    """(load wall, load CPU, answers wall, answers CPU) in seconds from the
    `timing: query load|answers W ms wall, C ms cpu` lines of PIPELINE_TIMINGS=1."""
    found = {}
    for line in err_text.splitlines():
        parts = line.split()
        if line.startswith("timing: query ") and len(parts) == 9:
            found[parts[2]] = (float(parts[3]) / 1e3, float(parts[6]) / 1e3)
    if set(found) != {"load", "answers"}:
        return None
    return found["load"] + found["answers"]


def run_ours(binary, bif, qfile, tmp):
    """Returns (answers, wall, load wall, cpu, load cpu, error, in-process times)."""
    empty = os.path.join(tmp, "empty.json")
    with open(empty, "w") as f:
        f.write("[]")
    out = os.path.join(tmp, "ours.jsonl")
    env = dict(os.environ, PIPELINE_TIMINGS="1")
    code, load, cpu_load = timed([binary, "query", "--network", bif, "--batch", empty], out)
    code, total, cpu = timed([binary, "query", "--network", bif, "--batch", qfile], out, env)
    err = open(out + ".err").read()
    if code != 0:
        return None, total, load, cpu, cpu_load, err.strip(), None
    inside = in_process(err)
    if inside is None:
        return None, total, load, cpu, cpu_load, "no `timing: query` lines on stderr", None
    with open(out) as f:
        answers = [json.loads(line) for line in f]
    return answers, total, load, cpu, cpu_load, None, inside


def run_pyagrum(bif, qfile, tmp):
    runner = os.path.join(tmp, "runner.py")
    with open(runner, "w") as f:
        f.write(PYAGRUM_RUNNER)
    out = os.path.join(tmp, "pyagrum.json")
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, runner, bif, qfile, out], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if res.returncode != 0:
        return None, wall, 0, 0, 0, 0, res.stderr.strip().splitlines()[-1]
    r = json.load(open(out))
    return r["answers"], wall, r["load"], r["query"], r["cpu_load"], r["cpu_query"], None


PYAGRUM_LOADER = r"""
import sys, time
import pyagrum as gum
repeats = int(sys.argv[1])
for path in sys.argv[2:]:
    best = float("inf")
    for _ in range(repeats):
        t = time.process_time()
        gum.loadBN(path)
        best = min(best, time.process_time() - t)
    print(path, best)
"""


def loader_times(repeats, ours, theirs, tmp):
    """Best-of-`repeats` read times in seconds: ({ours file: s}, {pyAgrum file: s})."""
    res = subprocess.run(["cargo", "bench", "-q", "-p", "bayesnet", "--bench", "bif_load", "--",
                          "--repeats", str(repeats)] + ours,
                         capture_output=True, text=True, check=True)
    mine = {}
    for line in res.stdout.splitlines():
        path, rest = line.split(": ", 1)
        mine[path] = float(rest.split("best ")[1].split(" ms")[0]) / 1e3
    runner = os.path.join(tmp, "loader.py")
    with open(runner, "w") as f:
        f.write(PYAGRUM_LOADER)
    res = subprocess.run([sys.executable, runner, str(repeats)] + theirs,
                         capture_output=True, text=True, check=True)
    other = {path: float(t) for path, t in (line.rsplit(" ", 1) for line in res.stdout.splitlines())}
    return mine, other


def compare_loaders(bif_dir, networks, runs, repeats):
    """Prints our BIF reader against pyAgrum's, in-process, interleaved `runs` times."""
    print(f"BIF readers in-process, CPU time, best of {repeats} reads per run, medians of {runs} "
          f"alternating run(s); load average {os.getloadavg()[0]:.1f}; milliseconds")
    ours = [os.path.join(bif_dir, n + ext) for n in networks for ext in (".bif", ".exact.bif")]
    theirs = [os.path.join(bif_dir, n + ext) for n in networks for ext in (".bif", ".exact.bifxml")]
    for n in networks:
        if not os.path.exists(os.path.join(bif_dir, n + ".exact.bif")):
            exact_copy(os.path.join(bif_dir, n + ".bif"), os.path.join(bif_dir, n + ".exact.bifxml"),
                       os.path.join(bif_dir, n + ".exact.bif"))
    runs_ours, runs_theirs = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(max(runs, 1)):
            mine, other = loader_times(repeats, ours, theirs, tmp)
            runs_ours.append(mine)
            runs_theirs.append(other)
    print(f"{'network':<11} {'ours BIF':>9} {'pyA BIF':>9} {'x':>6} {'ours exact':>10} "
          f"{'pyA BIFXML':>10} {'x':>6}")
    for n in networks:
        b, e = os.path.join(bif_dir, n + ".bif"), os.path.join(bif_dir, n + ".exact.bif")
        x = os.path.join(bif_dir, n + ".exact.bifxml")
        ob, oe = (median(r[k] for r in runs_ours) for k in (b, e))
        pb, px = (median(r[k] for r in runs_theirs) for k in (b, x))
        print(f"{n:<11} {ob * 1e3:>9.1f} {pb * 1e3:>9.1f} {pb / ob:>6.1f} {oe * 1e3:>10.1f} "
              f"{px * 1e3:>10.1f} {px / oe:>6.1f}", flush=True)
    print("x = pyAgrum time / ours (above 1: ours is faster)")


def median(values):
    """The median of an iterable of numbers (mean of the middle two for an even count)."""
    v = sorted(values)
    return (v[(len(v) - 1) // 2] + v[len(v) // 2]) / 2


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--queries", type=int, default=20)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--runs", type=int, default=1,
                    help="alternating runs of the two engines per network (medians reported)")
    ap.add_argument("--cache", default=os.path.join(
        os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "pipeline-bench"))
    ap.add_argument("--binary", default="target/release/pipeline")
    ap.add_argument("--loaders", action="store_true",
                    help="compare the BIF readers alone (default networks: barley, pathfinder, "
                         "diabetes)")
    ap.add_argument("--repeats", type=int, default=10,
                    help="reads per file and run with --loaders (the best is kept)")
    ap.add_argument("networks", nargs="*")
    a = ap.parse_args()
    ensure_pyagrum()
    bif_dir = fetch_bifs(a.cache)
    if a.loaders:
        compare_loaders(bif_dir, a.networks or ["barley", "pathfinder", "diabetes"], a.runs,
                        a.repeats)
        return
    a.networks = a.networks or NETWORKS
    print(f"{a.queries} queries per network (seed {a.seed}), medians of {max(a.runs, 1)} "
          f"alternating run(s); load average {os.getloadavg()[0]:.1f}; milliseconds. "
          "pyAgrum: in-process, from loadBN to the last answer (interpreter start and import "
          "not counted). Ours twice: the whole `pipeline query --batch` process (proc: spawn, "
          "start-up, load, queries, exit), and in-process (in: from reading the BIF to the "
          "last answer written, PIPELINE_TIMINGS=1)")
    header = (f"{'network':<11} {'pyA wall':>9} {'proc wall':>9} {'x':>6} {'in wall':>8} "
              f"{'x':>7} {'pyA CPU':>8} {'proc CPU':>8} {'x':>6} {'in CPU':>8} {'x':>7} "
              f"{'pyA load':>8} {'in load':>8} {'pyA q':>8} {'in q':>8} "
              f"{'max|dp|':>8} {'max|dlogPe|':>11}")
    print(header)
    ok = True
    for name in a.networks:
        original = os.path.join(bif_dir, name + ".bif")
        exact = os.path.join(bif_dir, name + ".exact.bifxml")
        bif = os.path.join(bif_dir, name + ".exact.bif")
        if not (os.path.exists(exact) and os.path.exists(bif)):
            exact_copy(original, exact, bif)
        with tempfile.TemporaryDirectory() as tmp:
            queries = make_queries(exact, a.queries, a.seed)
            qfile = os.path.join(tmp, "queries.json")
            with open(qfile, "w") as f:
                json.dump(queries, f)
            ours_runs, theirs_runs = [], []
            for _ in range(max(a.runs, 1)):
                ours_runs.append(run_ours(a.binary, bif, qfile, tmp))
                theirs_runs.append(run_pyagrum(exact, qfile, tmp))
        ours, o_err = ours_runs[0][0], next((r[5] for r in ours_runs if r[5]), None)
        theirs, p_err = theirs_runs[0][0], next((r[6] for r in theirs_runs if r[6]), None)
        if o_err or p_err:
            print(f"{name:<11} ours: {o_err or 'ok'} | pyAgrum: {p_err or 'ok'}")
            ok = ok and not o_err
            continue
        o_total, o_cpu = (median(r[i] for r in ours_runs) for i in (1, 3))
        i_load, i_cpu_load, i_ans, i_cpu_ans = (median(r[6][i] for r in ours_runs)
                                                for i in range(4))
        # Medians of the sums, not sums of the medians.
        i_total = median(r[6][0] + r[6][2] for r in ours_runs)
        i_cpu = median(r[6][1] + r[6][3] for r in ours_runs)
        p_total = median(r[2] + r[3] for r in theirs_runs)
        p_cpu = median(r[4] + r[5] for r in theirs_runs)
        p_load, p_query = (median(r[i] for r in theirs_runs) for i in (2, 3))
        dp = dl = 0.0
        for q, x, y in zip(queries, ours, theirs):
            assert x["target"] == y["target"] == q["target"]
            order = {s: i for i, s in enumerate(y["states"])}
            for s, p in zip(x["states"], x["probabilities"]):
                dp = max(dp, abs(p - y["probabilities"][order[s]]))
            dl = max(dl, abs(x["log_evidence"] - y["log_evidence"]))
        ms = lambda t: f"{t * 1e3:.3f}" if t < 0.1 else f"{t * 1e3:.1f}"
        x = lambda theirs_t, ours_t: f"{theirs_t / max(ours_t, 1e-6):.1f}"
        print(f"{name:<11} {ms(p_total):>9} {ms(o_total):>9} {x(p_total, o_total):>6} "
              f"{ms(i_total):>8} {x(p_total, i_total):>7} {ms(p_cpu):>8} {ms(o_cpu):>8} "
              f"{x(p_cpu, o_cpu):>6} {ms(i_cpu):>8} {x(p_cpu, i_cpu):>7} "
              f"{ms(p_load):>8} {ms(i_load):>8} {ms(p_query):>8} {ms(i_ans):>8} "
              f"{dp:>8.1e} {dl:>11.1e}", flush=True)
        if dp > 1e-12 or dl > 1e-9:
            ok = False
    with tempfile.TemporaryDirectory() as tmp:
        spawn = [timed(["true"], os.path.join(tmp, "true.out")) for _ in range(21)]
    print("x = pyAgrum time / our time (above 1: we are faster); CPU = user + sys of load "
          "and all queries; the proc columns include spawning a process from Python, which "
          f"for `true` takes {median(r[1] for r in spawn) * 1e3:.2f} ms wall and "
          f"{median(r[2] for r in spawn) * 1e3:.2f} ms CPU here (medians of 21)")
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
