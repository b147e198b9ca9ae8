"""Reads a Fig. 9 table (the `fig9` stage's output `csv`, fig9.csv) and writes a
short Markdown check of the paper's statement: about 1 % wrong actions at recognition error
rates up to 15 %. Standard library only; run by the `command` stage in examples/command.yaml.

usage: fig9_check.py FIG9.CSV OUT.md THRESHOLD_PERCENT MAX_RATE
"""
import csv
import sys

table, out, threshold, max_rate = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4])
with open(table, newline="") as f:
    rows = [r for r in csv.DictReader(f)]
within = [r for r in rows if float(r["error_rate"]) <= max_rate + 1e-12]
worst = max(float(r["mean_percent"]) for r in within)
lines = [
    "# Fig. 9, checked by a Python script",
    "",
    "| error rate | trials | mean % wrong |",
    "| ---: | ---: | ---: |",
]
for r in rows:
    lines.append(f"| {float(r['error_rate']):.2f} | {r['trials']} | {float(r['mean_percent']):.2f} |")
lines += [
    "",
    f"Largest mean at error rates <= {max_rate:.2f}: {worst:.2f} %; "
    + ("within" if worst <= threshold else "above")
    + f" {threshold:g} %.",
    "",
]
with open(out, "w") as f:
    f.write("\n".join(lines))
print(f"{len(rows)} error rates read; worst mean within {max_rate}: {worst:.3f} %")
