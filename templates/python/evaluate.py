"""Accuracy of a trained model (a directory from train.py) on held-out CSV files.

Usage: evaluate.py MODEL_DIR HOLDOUT_DIR REPORT_JSON. Standard library only. The holdout
input is a glob, so HOLDOUT_DIR holds just the files it matched.
"""
import csv, json, math, os, sys

model_dir, holdout_dir, report_path = sys.argv[1:4]
with open(os.path.join(model_dir, "weights.json")) as f:
    w = json.load(f)
rows = []
for name in sorted(os.listdir(holdout_dir)):
    with open(os.path.join(holdout_dir, name), newline="") as f:
        rows += [(float(r["x1"]), float(r["x2"]), int(r["label"])) for r in csv.DictReader(f)]
correct = 0
for x1, x2, y in rows:
    z = w["bias"] + w["x1"] * x1 + w["x2"] * x2
    p = 1.0 / (1.0 + math.exp(-max(-30.0, min(30.0, z))))
    correct += (p >= 0.5) == bool(y)
with open(report_path, "w") as f:
    json.dump({"holdout": {"accuracy": round(correct / len(rows), 6), "rows": len(rows)}}, f)
