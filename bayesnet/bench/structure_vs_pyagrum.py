#!/usr/bin/env python3
"""Structure learning, like with like: `pipeline learn` beside pyAgrum on the same rows.

One CSV file of rows sampled from ALARM (bayesnet/fixtures/alarm.bif, pyAgrum's sampler,
fixed seed) is given to both. Each search is matched with the same search and the same score
(BDeu, equivalent sample size 1, no extra prior):

  greedy hill climbing   pipeline learn --method hc     | pyAgrum useGreedyHillClimbing
  tabu search (10, 10)   pipeline learn --method tabu   | pyAgrum useLocalSearchWithTabuList(10, 10)

and, for the pipeline only, its library default (tabu plus 50 rounds of kicks). Every learned
graph is scored here, by one piece of code, against the true network: DAG SHD (node pairs
whose arc differs: missing, extra or reversed) and CPDAG SHD (the same on the essential
graphs, computed by pyAgrum's EssentialGraph for every method, so that only Markov
equivalent differences are forgiven). Times are wall-clock seconds, best of --repeat runs:
for the pipeline the whole process (reading the CSV, the search, fitting, writing BIF); for
pyAgrum the learner built from the CSV plus learnDAG.

One sample of rows says little about a search (the greedy searches' SHD moves by a factor of
two from one sample to the next), so everything runs on --samples independent samples
(sampler seeds seed, seed + 1, ...) and the table gives, per search and tool, the mean and
the range (min-max) of each column over the samples (seconds: median and range).

Usage (from the repository root, after `cargo build --release`):

    pip install pyagrum
    python3 bayesnet/bench/structure_vs_pyagrum.py [--rows 5000] [--seed 2] [--samples 5] [--repeat 3]
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time

import pyagrum as gum

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def arcs_of(bn):
    return {(bn.variable(a).name(), bn.variable(b).name()) for a, b in bn.arcs()}


def dag_shd(truth, learned):
    """Node pairs whose arc differs (missing, extra, or reversed: each counts 1)."""
    pairs = {frozenset(a) for a in truth} | {frozenset(a) for a in learned}
    return sum(
        1
        for p in pairs
        if {a for a in truth if frozenset(a) == p} != {a for a in learned if frozenset(a) == p}
    )


def cpdag_marks(bn):
    """The essential graph as {frozenset pair: mark}, mark = (a, b) for a -> b, or 'undirected'."""
    eg = gum.EssentialGraph(bn)
    marks = {}
    for a, b in eg.arcs():
        marks[frozenset((eg.nameFromId(a), eg.nameFromId(b)))] = (eg.nameFromId(a), eg.nameFromId(b))
    for a, b in eg.edges():
        marks[frozenset((eg.nameFromId(a), eg.nameFromId(b)))] = "undirected"
    return marks


def cpdag_shd(truth_bn, learned_bn):
    t, l = cpdag_marks(truth_bn), cpdag_marks(learned_bn)
    return sum(1 for p in set(t) | set(l) if t.get(p) != l.get(p))


def bn_from_arcs(template, arcs):
    """A network with the template's variables and the given arcs (for the essential graph)."""
    bn = gum.BayesNet()
    for name in template.names():
        bn.add(template.variableFromName(name))
    for a, b in sorted(arcs):
        bn.addArc(a, b)
    return bn


def best_of(repeat, f):
    best, out = None, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = f()
        dt = time.perf_counter() - t0
        best = dt if best is None else min(best, dt)
    return best, out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rows", type=int, default=5000)
    ap.add_argument("--seed", type=int, default=2)
    ap.add_argument("--samples", type=int, default=5,
                    help="independent samples of rows (seeds seed, seed + 1, ...)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--pipeline", default=os.path.join(ROOT, "target", "release", "pipeline"))
    a = ap.parse_args()
    if not os.path.exists(a.pipeline):
        sys.exit(f"error: {a.pipeline} does not exist; run `cargo build --release` first")

    truth = gum.loadBN(os.path.join(ROOT, "bayesnet", "fixtures", "alarm.bif"))
    true_arcs = arcs_of(truth)
    tmp = tempfile.mkdtemp(prefix="structure_bench_")
    # (search, tool) -> one (seconds, arcs, DAG SHD, CPDAG SHD) per sample, in first-seen order.
    results = {}

    def record(label, tool, secs, arcs):
        results.setdefault((label, tool), []).append(
            (secs, len(arcs), dag_shd(true_arcs, arcs), cpdag_shd(truth, bn_from_arcs(truth, arcs))))

    def pipeline(csv, label, method, extra):
        out = os.path.join(tmp, "learned.bif")

        def run():
            subprocess.run(
                [a.pipeline, "learn", "--data", csv, "--method", method, "--score", "bdeu",
                 "--ess", "1", "-o", out, "--force", *extra],
                check=True, stdout=subprocess.DEVNULL,
            )
        secs, _ = best_of(a.repeat, run)
        record(label, "pipeline", secs, arcs_of(gum.loadBN(out)))

    def pyagrum(csv, label, configure):
        def run():
            learner = gum.BNLearner(csv, truth)
            learner.useScoreBDeu()
            learner.useNoPrior()
            configure(learner)
            return learner, learner.learnDAG()
        secs, (learner, dag) = best_of(a.repeat, run)
        arcs = {(learner.nameFromId(x), learner.nameFromId(y)) for x, y in dag.arcs()}
        record(label, f"pyAgrum {gum.__version__}", secs, arcs)

    seeds = list(range(a.seed, a.seed + max(a.samples, 1)))
    for seed in seeds:
        csv = os.path.join(tmp, f"alarm-{seed}.csv")
        gum.initRandom(seed)
        gum.generateSample(truth, a.rows, csv, False)
        pipeline(csv, "greedy hill climbing", "hc", [])
        pyagrum(csv, "greedy hill climbing", lambda l: l.useGreedyHillClimbing())
        pipeline(csv, "tabu search (10, 10)", "tabu", [])
        pyagrum(csv, "tabu search (10, 10)", lambda l: l.useLocalSearchWithTabuList(10, 10))
        pipeline(csv, "tabu + 50 kick rounds (library default)", "tabu", ["--kicks", "50"])

    def mean_range(values, digits):
        return f"{sum(values) / len(values):.{digits}f} ({min(values):.{digits}f}-{max(values):.{digits}f})"

    def median_range(values):
        v = sorted(values)
        mid = (v[(len(v) - 1) // 2] + v[len(v) // 2]) / 2
        return f"{mid:.2f} ({v[0]:.2f}-{v[-1]:.2f})"

    print(f"ALARM ({truth.size()} variables, {len(true_arcs)} arcs), {len(seeds)} samples of "
          f"{a.rows} rows drawn by pyAgrum (seeds {seeds[0]}-{seeds[-1]}), score BDeu ESS 1; "
          f"wall seconds, best of {a.repeat} per sample; load average {os.getloadavg()[0]:.1f}")
    print()
    print("| search | tool | seconds: median (range) | arcs: mean (range) "
          "| DAG SHD: mean (range) | CPDAG SHD: mean (range) |")
    print("|---|---|---:|---:|---:|---:|")
    for (label, tool), runs in results.items():
        secs, n, d, c = zip(*runs)
        print(f"| {label} | {tool} | {median_range(secs)} | {mean_range(n, 1)} "
              f"| {mean_range(d, 1)} | {mean_range(c, 1)} |")
    print()
    print("per sample (DAG SHD / CPDAG SHD): " + "; ".join(
        f"{label} ({tool}): " + ", ".join(f"{r[2]}/{r[3]}" for r in runs)
        for (label, tool), runs in results.items()))


if __name__ == "__main__":
    main()
