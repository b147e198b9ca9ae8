# The affordance half of the paper (Lopes, Melo, Montesano, IROS 2007, Sec. II, IV, V) on the
# simulated robot world: the robot's own trials, their discretization, the learned affordance
# network (Fig. 4, Fig. 2 uses), action recognition from its own and an external view, the
# online update, and recorded demonstrations of the recycling task (issue 6, item 1).
#
#   pipeline run -f examples/affordances.yaml
#
# File inputs are relative to this file's directory. The stage declarations are written to be
# copied into the top-level pipeline.yaml (there, drop the leading `../`).
version: 1
seed: 2007
# Inputs outside this file's directory are read only from the places listed here.
allow_paths: [../datasets]
params:
  world: ../datasets/world.yaml
  task: ../datasets/recycling/task.yaml
  demos: ../datasets/recycling/demos.yaml
stages:
  trials:
    uses: simulate_trials
    inputs:
      world: ${params.world}
    params:
      trials: 254                  # the size of the real Baltazar set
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
      structure: mcmc              # or S1, S2, or a list of arcs [[Action, HandVel], ...]
      mcmc:
        steps: 20000
        burn_in: 2000
        thin: 1
        score: {kind: bdeu, ess: 1}
        constraints: {root_nodes: [Action, Color, Shape, Size]}
        select: map                # or most_frequent
      prior: {kind: bdeu, ess: 1}  # or {kind: k2}
  recognition:
    uses: recognition
    inputs:
      network: affordances.network
      trials: discretize.trials
      clusters: discretize.clusters
      world: ${params.world}
    params:
      demonstrations_per_action: 1000
      primary: effects             # the band check and heatmaps; both evidences are reported
  # Online update (item 7): a second batch of the robot's trials, discretized with the same
  # clusters, added to the learned network's counts.
  more_trials:
    uses: simulate_trials
    inputs:
      world: ${params.world}
    params:
      trials: 100
  updated:
    uses: update_affordances
    inputs:
      network: affordances.network
      trials: more_discrete.trials
  more_discrete:
    uses: discretize
    inputs:
      trials: more_trials.trials
      clusters: discretize.clusters   # the robot's own clusters, not new ones
  demonstrations:
    uses: record_demonstrations
    inputs:
      world: ${params.world}
      clusters: discretize.clusters
      network: affordances.network
      task: ${params.task}
      demos: ${params.demos}
    params:
      policy: Demo1
      passes: 1
      episodes: 0
  imported:
    uses: import_demonstrations
    inputs:
      demonstrations: demonstrations.demonstrations
      task: ${params.task}
