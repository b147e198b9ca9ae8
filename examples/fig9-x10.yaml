# Fig. 9 at ten times the paper's trials (1,000 BIRL trials per recognition-error rate, 11,000
# instances) with only the stages it needs: the benchmark of the SLURM executor against the
# local one (`bash ci/bench-slurm.sh`; numbers in docs/slurm.md).
#
#   pipeline run -f examples/fig9-x10.yaml                     # local, -j = CPUs
#   pipeline run -f examples/fig9-x10.yaml --executor slurm    # on a SLURM cluster
#
# The declarations are the top-level pipeline.yaml's (file inputs relative to this file's
# directory); only the matrix's `trial` range differs.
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
      trial: {range: [0, 1000]}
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
