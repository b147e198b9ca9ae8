# From a ROS 2 bag to Table I and the end-to-end imitation (issue 24): a demonstration
# recorded as a robot's rosbag2 recorder would (`bag/`, written by `make_bag.py` with the
# reference Python writer from the simulated demonstrator's recording), imported with a
# declared topic/field mapping, recognised with the robot's own affordance network from the
# continuous effects the bag carries, and learnt from with BIRL on the transition model the
# network gives.
#
#   python3 examples/ros2/make_bag.py examples/ros2/bag    # optional: rewrite the bag
#   pipeline run -f examples/ros2/pipeline.yaml
#   pipeline inspect examples/ros2/bag                     # what the bag holds
#
# File inputs are relative to this file's directory.
version: 1
seed: 2007
allow_paths: [../../datasets]
params:
  world: ../../datasets/world.yaml
  task: ../../datasets/recycling/task.yaml
  demos: ../../datasets/recycling/demos.yaml
  paper: ../../datasets/paper/results.yaml
  eta: 3
  gamma: 0.9
  rmax: 1
  delta: 0.1
  steps: 3000
  refine_map: true
  seeds: 20
stages:
  # The robot's own trials and network (as in the top-level pipeline.yaml).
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
  # The bag: state and action as std_msgs/msg/String, the perceived effects and the object
  # as one lab_msgs/msg/Effects message per step; the robot recognises each action from the
  # continuous effects through its own clusters and network.
  imported:
    uses: import_demonstrations
    inputs:
      bag: [bag/metadata.yaml, bag/bag_0.mcap]
      task: ${params.task}
      network: affordances.network
      clusters: discretize.clusters
    params:
      action: recognise
      ros2:
        state: {topic: /demo/state}
        action: {topic: /demo/action}
        object:
          Shape: {topic: /demo/effects, field: shape}
          Size: {topic: /demo/effects, field: size}
        effects:
          ObjVel: {topic: /demo/effects, field: obj_vel}
          ObjHandVel: {topic: /demo/effects, field: obj_hand_vel}
          HandVel: {topic: /demo/effects, field: hand_vel}
          Contact: {topic: /demo/effects, field: contact}
  transitions:
    uses: extract_transitions
    inputs:
      network: affordances.network
      task: ${params.task}
      paper: ${params.paper}
    params:
      projection: qp
  table1:
    uses: table1
    inputs:
      tensor: transitions.tensor
      task: ${params.task}
      demos: ${params.demos}
    params:
      eta: ${params.eta}
      gamma: ${params.gamma}
      rmax: ${params.rmax}
      delta: ${params.delta}
      steps: ${params.steps}
      refine_map: ${params.refine_map}
      seeds: ${params.seeds}
  # BIRL from the bag's recognised pairs: what the robot imitates.
  imitate:
    uses: imitate
    inputs:
      pairs: imported.pairs
      tensor: transitions.tensor
      task: ${params.task}
      demos: ${params.demos}
    params:
      eta: ${params.eta}
      gamma: ${params.gamma}
      rmax: ${params.rmax}
      delta: ${params.delta}
      steps: ${params.steps}
      refine_map: ${params.refine_map}
      seeds: ${params.seeds}
