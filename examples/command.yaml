# A stage in another language: a Python script (standard library only) reads the paper's
# Fig. 9 table as the paper pipeline published it and writes its own check. The `command`
# kind runs it in a scratch directory holding only the declared inputs; the script and the
# interpreter are part of the cache key, so editing the script reruns the stage.
#
#   pipeline run -f examples/command.yaml       # results: examples/command.results/fig9_check/
version: 1
seed: 1
# Inputs outside this file's directory are read only from the places listed here.
allow_paths: [../results]
params:
  threshold_percent: 2
  max_rate: 0.15
stages:
  fig9_check:
    uses: command
    run: python3 scripts/fig9_check.py {inputs.table} {outputs.check} {params.threshold_percent} {params.max_rate}
    inputs:
      table: ../results/fig9/fig9.csv
      script: scripts/fig9_check.py
    outputs:
      check: fig9_check.md
    params:
      threshold_percent: ${params.threshold_percent}
      max_rate: ${params.max_rate}
      timeout: 60s
