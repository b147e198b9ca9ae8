# A stage in another language: a Python script (standard library only) checks the paper's
# Fig. 9 table. The `command` kind runs it in a scratch directory holding only the declared
# inputs; the script and the interpreter are part of the cache key, so editing the script
# reruns the stage.
#
#   pipeline run -f examples/command.yaml       # results: examples/command.results/fig9_check/
#
# The script reads the table as the output of the stage that computes it, `fig9.csv`
# (STAGE.OUTPUT: stage `fig9`, output `csv`), never as the published copy
# `results/fig9/fig9.csv`: a copy under results/ or experiments/ is written after the run,
# so reading it as a file would read a stale value, and an experiment (`--set ...`) would
# read the baseline's. The engine refuses such an input and names the STAGE.OUTPUT to write.
# So this file declares the stages Fig. 9 needs (the top-level pipeline.yaml's declarations,
# as in examples/fig9-x10.yaml), with 10 trials per error rate instead of 100 to keep it short;
# `pipeline run -f examples/command.yaml --set fig9_trial.matrix.trial='{range: [0, 20]}'` is
# an experiment whose check reads its own table.
version: 1
seed: 2007
# Inputs outside this file's directory are read only from the places listed here.
allow_paths: [../datasets]
params:
  world: ../datasets/world.yaml
  task: ../datasets/recycling/task.yaml
  demos: ../datasets/recycling/demos.yaml
  paper: ../datasets/paper/results.yaml
  eta: 3
  gamma: 0.9
  rmax: 1
  delta: 0.1
  steps: 3000
  refine_map: true
  # The check of the table.
  threshold_percent: 2
  max_rate: 0.15
stages:
  trials:
    uses: simulate_trials
    inputs:
      world: ${params.world}
    params:
      trials: 254
  discretize:
    uses: discretize
    inputs:
      trials: trials.trials
    params:
      k: {ObjVel: 3, ObjHandVel: 3, HandVel: 2, Contact: 2}
  affordances:
    uses: learn_affordances
    inputs:
      trials: discretize.trials
      clusters: discretize.clusters
    params:
      structure: mcmc
      mcmc:
        steps: 20000
        burn_in: 2000
        thin: 1
        score: {kind: bdeu, ess: 1}
        constraints: {root_nodes: [Action, Color, Shape, Size]}
        select: map
      prior: {kind: bdeu, ess: 1}
  transitions:
    uses: extract_transitions
    inputs:
      network: affordances.network
      task: ${params.task}
      paper: ${params.paper}
    params:
      projection: qp
  fig9_trial:
    uses: fig9_trial
    matrix:
      error_rate: [0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5]
      trial: {range: [0, 10]}
    inputs:
      tensor: transitions.tensor
      task: ${params.task}
      demos: ${params.demos}
    params:
      error_rate: ${matrix.error_rate}
      trial: ${matrix.trial}
      policies: 3
      eta: ${params.eta}
      gamma: ${params.gamma}
      rmax: ${params.rmax}
      delta: ${params.delta}
      steps: ${params.steps}
      refine_map: ${params.refine_map}
  fig9:
    uses: fig9
    inputs:
      trials: fig9_trial.result
      paper: ${params.paper}
    params:
      target_percent: 2
      target_max_rate: 0.15
  fig9_check:
    uses: command
    run: python3 scripts/fig9_check.py {inputs.table} {outputs.check} {params.threshold_percent} {params.max_rate}
    inputs:
      table: fig9.csv
      script: scripts/fig9_check.py
    outputs:
      check: fig9_check.md
    params:
      threshold_percent: ${params.threshold_percent}
      max_rate: ${params.max_rate}
      timeout: 60s
