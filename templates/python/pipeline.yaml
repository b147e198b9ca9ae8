# yaml-language-server: $schema=pipeline.schema.json
# A small lab project: a Python training step on a data directory, with metrics and a sweep.
# Walk-through: the book's "Your own Python stages" page (docs/guide/lab.md).
#
#   python3 -m venv .venv          # the environment the stage runs in (its packages are in the key)
#   pipeline run                   # trains; results/train/model/ and results/train/metrics.json
#   pipeline exp run lr_sweep      # one member per learning rate
#   pipeline exp show lr_sweep     # their metrics side by side
version: 1
seed: 1
params:
  lr: 0.5
  epochs: 200
stages:
  train:
    uses: command
    run: python train.py {inputs.data} {outputs.model} {outputs.scores} {params.lr} {params.epochs}
    inputs: {script: train.py, data: data/}
    outputs: {model: model/, scores: scores.json}
    params:
      lr: ${params.lr}
      epochs: ${params.epochs}
      venv: .venv                  # bin/ first on PATH; its installed packages enter the key
      metrics: scores              # the output whose numbers become the stage's metrics
      pass_env: [OMP_NUM_THREADS]  # passed through, never part of the key
      timeout: 5m
  evaluate:
    uses: command
    run: python evaluate.py {inputs.model} {inputs.holdout} {outputs.report}
    inputs: {script: evaluate.py, model: train.model, holdout: data/holdout-*.csv}
    outputs: {report: report.json}
    params: {venv: .venv, metrics: report}
experiments:
  lr_sweep:
    doc: accuracy and loss for four learning rates
    grid: {params.lr: [0.05, 0.2, 0.5, 1.0]}
    metrics: [train.accuracy, train.loss, evaluate.holdout.accuracy]
