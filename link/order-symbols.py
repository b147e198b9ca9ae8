#!/usr/bin/env python3
"""Writes link/startup-symbols.txt: the functions of the `pipeline` binary that the commands
which find nothing to do run, in the order the link should lay them out (link/mod.rs says why).

    python3 link/order-symbols.py [BINARY] [OUT]

BINARY defaults to target/release/pipeline, OUT to link/startup-symbols.txt. Needs valgrind
(callgrind counts every function executed, not a sample) and git. It makes, in a temporary
folder, the two `command`-stage shapes of `pipeline bench-engine` (6 and 200 stages, as
src/bench/shapes.rs writes them) and an export of this checkout for the paper's pipeline,
runs each once so that the next run is a replay, then profiles, in this order (the order of
the file, most common first): `--version`; the replayed no-op of 6 stages, of 200, of the
paper; `status` of each; a run of the 6-stage shape with one stage forced. A function is
listed once, where it is first seen. Rebuild after writing the file (`cargo build --release`)
and run the test `cargo test --release --test cli link::`.
"""
import os
import re
import shutil
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def run(binary, cwd, args):
    subprocess.run([binary] + args, cwd=cwd, check=True, stdout=subprocess.DEVNULL)


def profile(binary, cwd, args, out):
    subprocess.run(["valgrind", "--tool=callgrind", "--demangle=no", f"--callgrind-out-file={out}",
                    binary] + args, cwd=cwd, check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)


def functions(path, binary_name):
    """Mangled names of the functions of the binary that cost instructions in a callgrind
    file, in the order the file names them."""
    objects, names, cost = {}, {}, {}
    ob = fn = None
    for line in open(path, errors="replace"):
        line = line.rstrip("\n")
        m = re.match(r"^(c?ob)=\((\d+)\)(?: (.*))?$", line)
        if m:
            if m.group(3):
                objects[m.group(2)] = m.group(3)
            if m.group(1) == "ob":
                ob = objects.get(m.group(2))
            continue
        m = re.match(r"^(c?fn)=\((\d+)\)(?: (.*))?$", line)
        if m:
            if m.group(3):
                names[m.group(2)] = m.group(3)
            if m.group(1) == "fn":
                fn = names.get(m.group(2)) if ob and os.path.basename(ob) == binary_name else None
            continue
        if fn and line[:1] in "0123456789+-":
            parts = line.split()
            if len(parts) >= 2 and parts[1].isdigit() and not fn.startswith("0x"):
                cost.setdefault(fn, 0)
                cost[fn] += int(parts[1])
    return [f for f, c in cost.items() if c > 0]


def main():
    binary = os.path.abspath(sys.argv[1] if len(sys.argv) > 1 else
                             os.path.join(ROOT, "target", "release", "pipeline"))
    out = sys.argv[2] if len(sys.argv) > 2 else os.path.join(ROOT, "link", "startup-symbols.txt")
    if shutil.which("valgrind") is None:
        sys.exit("order-symbols: valgrind is needed (apt-get install valgrind)")
    tmp = tempfile.mkdtemp(prefix="order-symbols-")
    try:
        run(binary, tmp, ["bench-engine", "--write-shapes", os.path.join(tmp, "shapes")])
        ws = {n: os.path.join(tmp, "shapes", str(n), "pipeline") for n in (6, 200)}
        paper = os.path.join(tmp, "paper")
        os.makedirs(paper)
        archive = subprocess.run(["git", "-C", ROOT, "archive", "HEAD"], check=True,
                                 stdout=subprocess.PIPE).stdout
        subprocess.run(["tar", "-x", "-C", paper], input=archive, check=True)
        for d in (ws[6], ws[200], paper):
            run(binary, d, ["run", "-q", "-j", "2"])
            run(binary, d, ["run", "-q", "-j", "2"])
        steps = [
            (ws[6], ["--version"]),
            (ws[6], ["run", "-q", "-j1"]),
            (ws[200], ["run", "-q", "-j1"]),
            (paper, ["run", "-q"]),
            (ws[6], ["status", "-q"]),
            (ws[200], ["status", "-q"]),
            (paper, ["status", "-q"]),
            (ws[6], ["run", "-q", "-j1", "--force", "prep"]),
        ]
        order, seen = [], set()
        for i, (d, args) in enumerate(steps):
            cg = os.path.join(tmp, f"cg.{i}")
            profile(binary, d, args, cg)
            for name in functions(cg, os.path.basename(binary)):
                if name not in seen:
                    seen.add(name)
                    order.append(name)
        header = ("# The functions `pipeline` runs for --version, a replayed no-op, status and a forced\n"
                  "# stage, in the order lld lays them out (link/mod.rs). Written by\n"
                  "# `python3 link/order-symbols.py`; do not edit by hand.\n")
        tmp_out = out + ".tmp"
        with open(tmp_out, "w") as f:
            f.write(header + "".join(n + "\n" for n in order))
        os.replace(tmp_out, out)
        print(f"order-symbols: {len(order)} functions written to {out}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
