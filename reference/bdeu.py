#!/usr/bin/env python3
"""BDeu log marginal likelihood (Heckerman, Geiger & Chickering 1995) of fixed structures on
a discrete data set, in plain Python: an independent check of the `bayesnet` crate's score
(Score::Bdeu) on the real Baltazar trials, written from the formula, not from the Rust code.

    python3 reference/bdeu.py affdata.tsv variables.tsv [--ess 1]

prints a JSON object {"S1": ..., "S2": ..., "empty": ...}: the natural-log BDeu score of the
structures S1 and S2 of docs/modelling.md section 1 and of the graph without arcs. The data
file is tab-separated with a header (the column `Exp` is skipped); the declaration file lists
each variable followed by its states, which fix the number of states r_i even where the data
does not show every state.

For node i with r_i states and parent configurations j (q_i of them), with counts N_ijk and
N_ij = sum_k N_ijk, and the equivalent sample size ess:
    score = sum_i sum_j [ lgamma(ess/q_i) - lgamma(ess/q_i + N_ij)
                          + sum_k ( lgamma(ess/(q_i r_i) + N_ijk) - lgamma(ess/(q_i r_i)) ) ]
"""

import argparse
import json
import math
from collections import Counter

# docs/modelling.md section 1, "Fixed structures": parents of each node.
STRUCTURES = {
    "S1": {
        "HandVel": ["Action"],
        "ObjHandVel": ["Action", "Shape", "Size"],
        "Contact": ["Action", "Shape", "ObjHandVel"],
        "ObjVel": ["HandVel", "ObjHandVel", "Contact"],
    },
    "S2": {
        "ObjVel": ["Action", "Shape", "Size"],
        "ObjHandVel": ["Action", "ObjVel"],
        "HandVel": ["Action"],
        "Contact": ["Action", "Shape", "ObjHandVel"],
    },
    "empty": {},
}


def read(data_path, decl_path):
    with open(data_path) as f:
        rows = [line.rstrip("\n").split("\t") for line in f if line.strip()]
    header, rows = rows[0], rows[1:]
    states = {}
    with open(decl_path) as f:
        for line in f:
            fields = line.split()
            if fields and fields[0] in header:
                states[fields[0]] = fields[1:]
    variables = [v for v in header if v != "Exp"]
    table = [{v: row[header.index(v)] for v in variables} for row in rows]
    for record in table:
        for v in variables:
            if record[v] not in states[v]:
                raise SystemExit(f"{data_path}: {v} = {record[v]!r} is not a declared state")
    return variables, states, table


def bdeu(variables, states, table, parents, ess):
    total = 0.0
    for v in variables:
        pa = parents.get(v, [])
        r = len(states[v])
        q = math.prod(len(states[p]) for p in pa)
        a_j, a_jk = ess / q, ess / (q * r)
        n_jk = Counter((tuple(rec[p] for p in pa), rec[v]) for rec in table)
        n_j = Counter(tuple(rec[p] for p in pa) for rec in table)
        # Parent configurations never observed contribute lgamma(a_j) - lgamma(a_j) = 0.
        for config, n in n_j.items():
            total += math.lgamma(a_j) - math.lgamma(a_j + n)
        for (config, state), n in n_jk.items():
            total += math.lgamma(a_jk + n) - math.lgamma(a_jk)
    return total


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("data")
    ap.add_argument("declarations")
    ap.add_argument("--ess", type=float, default=1.0)
    args = ap.parse_args()
    variables, states, table = read(args.data, args.declarations)
    out = {name: bdeu(variables, states, table, pa, args.ess) for name, pa in STRUCTURES.items()}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
