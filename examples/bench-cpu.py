#!/usr/bin/env python3
"""Process CPU of commands, interleaved: the figure docs/speed.md gives for start-up-bound runs
(a replayed no-op, a status, make's), where one bench run's wall times are too noisy.

    python3 examples/bench-cpu.py ROUNDS N 'LABEL|DIR|COMMAND ...' ['LABEL|DIR|COMMAND ...' ...]

Each round runs every command N times in turn (A B C A B C ...), each in its own directory
DIR (relative to the current one), stdout to /dev/null. A run's CPU is the user + system time
`wait4` reports for the process and its children; a failed run is reported on stderr. Prints
per command the median, quartiles and minimum of its CPU and the median wall time, in ms,
then each command's median against the first's and the last's (e.g. make, listed last:
`make / X` above 1 means X is faster).

Example (two binaries, each in its own copy of a bench shape, and make):

    python3 examples/bench-cpu.py 5 30 'old|s6old|/tmp/pipeline-old run -q -j1' \\
        'new|s6new|target/release/pipeline run -q -j1' 'make|m6|make -r -s -j1'
"""
import os
import shlex
import statistics
import sys
import time


def main():
    if len(sys.argv) < 4:
        sys.exit(__doc__)
    rounds, n = int(sys.argv[1]), int(sys.argv[2])
    specs = []
    for spec in sys.argv[3:]:
        parts = spec.split("|", 2)
        if len(parts) != 3:
            sys.exit(f"bench-cpu: {spec!r} is not LABEL|DIR|COMMAND")
        label, d, cmd = parts
        specs.append((label, os.path.abspath(d), shlex.split(cmd)))
    cpu = {label: [] for label, _, _ in specs}
    wall = {label: [] for label, _, _ in specs}
    devnull = os.open(os.devnull, os.O_WRONLY)
    for _ in range(rounds):
        for _ in range(n):
            for label, d, argv in specs:
                os.chdir(d)
                t0 = time.perf_counter()
                pid = os.posix_spawnp(argv[0], argv, os.environ,
                                      file_actions=[(os.POSIX_SPAWN_DUP2, devnull, 1)])
                _, status, usage = os.wait4(pid, 0)
                wall[label].append((time.perf_counter() - t0) * 1000)
                if status != 0:
                    print(f"bench-cpu: {label} exited with status {status}", file=sys.stderr)
                cpu[label].append((usage.ru_utime + usage.ru_stime) * 1000)
    medians = {}
    for label, _, _ in specs:
        v = sorted(cpu[label])
        q = statistics.quantiles(v, n=4)
        medians[label] = statistics.median(v)
        print(f"{label:14s} CPU median {medians[label]:.3f} ms (p25 {q[0]:.3f}, p75 {q[2]:.3f}, "
              f"min {v[0]:.3f}, n {len(v)}); wall median {statistics.median(wall[label]):.3f} ms")
    first, last = specs[0][0], specs[-1][0]
    for label, _, _ in specs[1:]:
        print(f"{first} / {label}: {medians[first] / medians[label]:.2f}")
    for label, _, _ in specs[:-1]:
        print(f"{last} / {label}: {medians[last] / medians[label]:.2f}")


if __name__ == "__main__":
    main()
