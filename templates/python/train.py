"""Logistic regression by gradient descent on every CSV file of a data directory.

Usage: train.py DATA_DIR MODEL_DIR SCORES_JSON LR EPOCHS. Standard library only. Each CSV
has a header `x1,x2,label`; files named holdout-*.csv are left for evaluate.py. The initial
weights come from PIPELINE_SEED (set by the pipeline), so a run is reproducible.
"""
import csv, json, math, os, random, sys

data_dir, model_dir, scores_path = sys.argv[1], sys.argv[2], sys.argv[3]
lr, epochs = float(sys.argv[4]), int(sys.argv[5])

rows = []
for name in sorted(os.listdir(data_dir)):
    if name.endswith(".csv") and not name.startswith("holdout-"):
        with open(os.path.join(data_dir, name), newline="") as f:
            rows += [(float(r["x1"]), float(r["x2"]), int(r["label"])) for r in csv.DictReader(f)]

rng = random.Random(int(os.environ.get("PIPELINE_SEED", "0")))
w = [rng.uniform(-0.1, 0.1) for _ in range(3)]


def predict(w, x1, x2):
    z = w[0] + w[1] * x1 + w[2] * x2
    return 1.0 / (1.0 + math.exp(-max(-30.0, min(30.0, z))))


for _ in range(epochs):
    grad = [0.0, 0.0, 0.0]
    for x1, x2, y in rows:
        e = predict(w, x1, x2) - y
        grad[0] += e
        grad[1] += e * x1
        grad[2] += e * x2
    w = [wi - lr * g / len(rows) for wi, g in zip(w, grad)]

loss = -sum(math.log(max(1e-12, predict(w, a, b) if y else 1 - predict(w, a, b)))
            for a, b, y in rows) / len(rows)
accuracy = sum((predict(w, a, b) >= 0.5) == bool(y) for a, b, y in rows) / len(rows)

os.makedirs(model_dir, exist_ok=True)
with open(os.path.join(model_dir, "weights.json"), "w") as f:
    json.dump({"bias": w[0], "x1": w[1], "x2": w[2]}, f, indent=2, sort_keys=True)
with open(os.path.join(model_dir, "README.txt"), "w") as f:
    f.write(f"logistic regression, lr={lr}, epochs={epochs}, {len(rows)} rows\n")
with open(scores_path, "w") as f:
    json.dump({"accuracy": round(accuracy, 6), "loss": round(loss, 6), "rows": len(rows)}, f)
print(f"trained on {len(rows)} rows: accuracy {accuracy:.3f}, loss {loss:.4f}")
print("threads:", os.environ.get("OMP_NUM_THREADS", "not set"))
