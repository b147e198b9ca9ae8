# yaml-language-server: $schema=pipeline.schema.json
# The whole paper: Lopes, Melo & Montesano, "Affordance-based imitation learning in robots",
# IROS 2007, as one reproducible pipeline. `pipeline run` (no arguments) runs it and writes
# results/report/report.md and report.html; `pipeline verify --rerun` recomputes everything
# and compares it bit for bit with pipeline.lock.
#
#   first half (Sec. II, IV): the robot's own trials in the simulated world, discretization,
#     the affordance network (Fig. 4), action recognition from its own and an external view,
#     the online update, demonstrations recorded from the simulated demonstrator;
#   second half (Sec. III-V): the task's transition model from the network (Fig. 6),
#     Table I (BIRL from Demo1 and Demo2), Fig. 9 (1,100 BIRL trials with recognition
#     errors), the end-to-end imitation, and the report.
#
# Change a setting everywhere at once with e.g. `pipeline run --set params.eta=10`.
version: 1
seed: 2007
params:
  # Declared inputs.
  world: datasets/world.yaml
  task: datasets/recycling/task.yaml
  demos: datasets/recycling/demos.yaml
  paper: datasets/paper/results.yaml
  # BIRL: confidence, discount, reward box, grid step, PolicyWalk length (docs/modelling.md §5).
  # eta is the user's confidence in the demonstrator; the paper gives no value, and 3 was
  # set by looking at Table I's Exp. 2, which makes Exp. 2 CALIBRATED (the library default
  # is 5). On the model the simulated world gives here, eta 5 lets the
  # MAP reward fit Demo2's wrong (Ball, Ball) -> GrR pair: Exp. 2 matches the paper's
  # Learned2 at 85/100 seeds with eta 5 and at 100/100 with eta 3. The report's section 4.2
  # (the Table I sweep) shows how Table I depends on eta and refine_map.
  eta: 3
  gamma: 0.9
  rmax: 1
  delta: 0.1
  steps: 3000
  # Climb from the best visited reward to the likelihood's local maximum (coordinate
  # ascent on the grid). 3,000 steps from a random start often stop short of it in the
  # directions no pair pins down, which makes Table I's Exp. 2 tie at (Ball, Ball)
  # seed-dependent; see stages/README-task.md.
  refine_map: true
  # Derived seeds over which Table I and the end-to-end result are counted.
  seeds: 20

stages:
  # ---------------------------------------------------------------- affordances (Sec. II)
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
      demonstrations_per_action: 3000   # sampling sd of an error rate near 12.5 %: 0.6 points
      primary: effects_and_object
  # How much the external-view error depends on the calibrated viewpoint: the viewpoint's
  # random terms scaled 0.25x..2x, and the demonstrator's speed 0.5x..1.5x, one knob at a
  # time (the band is calibrated, not reproduced: see recognition_sensitivity's table).
  recognition_noise:
    uses: recognition_point
    matrix:
      noise_scale: [0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0]
    inputs:
      network: affordances.network
      clusters: discretize.clusters
      world: ${params.world}
    params:
      noise_scale: ${matrix.noise_scale}
  recognition_speed:
    uses: recognition_point
    matrix:
      speed_scale: [0.5, 0.75, 0.9, 1.0, 1.1, 1.25, 1.5]
    inputs:
      network: affordances.network
      clusters: discretize.clusters
      world: ${params.world}
    params:
      speed_scale: ${matrix.speed_scale}
  recognition_sensitivity:
    uses: recognition_sensitivity
    inputs:
      noise: recognition_noise.point
      speed: recognition_speed.point
  # Online update: a second batch of the robot's trials, discretized with the same clusters,
  # added to the learned network's counts.
  more_trials:
    uses: simulate_trials
    inputs:
      world: ${params.world}
    params:
      trials: 100
  more_discrete:
    uses: discretize
    inputs:
      trials: more_trials.trials
      clusters: discretize.clusters   # the robot's own clusters, not new ones
  updated:
    uses: update_affordances
    inputs:
      network: affordances.network
      trials: more_discrete.trials
  # The demonstrator performs Demo1 in the simulated world (which keeps the paper's quirk:
  # a right tap with the left slot occupied leaves the ball in place); the robot sees it
  # from outside and recognises each action with its network.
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

  # ------------------------------------------------------------ the task (Sec. III-V)
  transitions:
    uses: extract_transitions
    inputs:
      network: affordances.network
      task: ${params.task}
      paper: ${params.paper}
    params:
      projection: qp               # or normalize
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
  # What is learned in a state nobody demonstrated: each state of Demo1 left out in turn.
  undemonstrated:
    uses: undemonstrated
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
      seeds: 10
  # Experimentation (Sec. III, beyond what the paper reports): BIRL on a deliberately
  # inaccurate model, then acting in the simulated world with the learned reward and
  # replanning on the re-estimated model after every episode.
  experimentation_run:
    uses: experimentation_run
    matrix:
      level: [0.0, 0.25, 0.5, 1.0]
      repetition: {range: [0, 20]}
    inputs:
      tensor: transitions.tensor
      task: ${params.task}
      demos: ${params.demos}
    params:
      level: ${matrix.level}
      repetition: ${matrix.repetition}
      episodes: 200
      # Written out (the defaults) so that the sweep `experimentation_sensitivity` varies
      # them and its member at these values is this stage.
      epsilon: 0.1
      prior_strength: 5
      max_steps: 10
      eta: ${params.eta}
      gamma: ${params.gamma}
      rmax: ${params.rmax}
      delta: ${params.delta}
      steps: ${params.steps}
      refine_map: ${params.refine_map}
  experimentation:
    uses: experimentation
    inputs:
      runs: experimentation_run.result
  # The same through the affordance network (the paper's mechanism): the robot's network
  # misperceived a fraction (the level) of its trials; acting adds perceived trials to its
  # counts, the task model is extracted again and the policy replanned after every episode.
  experimentation_network_run:
    uses: experimentation_network_run
    matrix:
      level: [0.0, 0.25, 0.5, 1.0]
      repetition: {range: [0, 20]}
    inputs:
      tensor: transitions.tensor
      task: ${params.task}
      demos: ${params.demos}
      network: affordances.network
      trials: discretize.trials
    params:
      level: ${matrix.level}
      repetition: ${matrix.repetition}
      episodes: 200
      extract_every: 5             # 80 runs: 3.9 s of CPU; extracting after every episode, 16 s
      eta: ${params.eta}
      gamma: ${params.gamma}
      rmax: ${params.rmax}
      delta: ${params.delta}
      steps: ${params.steps}
      refine_map: ${params.refine_map}
  experimentation_compare:
    uses: experimentation_compare
    inputs:
      counts: experimentation_run.result
      network: experimentation_network_run.result
  # Fig. 7: Table I's Exp. 1 policy executed in the simulated world from (Box, ball).
  fig7:
    uses: fig7
    inputs:
      tensor: transitions.tensor
      task: ${params.task}
      table1: table1.summary
    params:
      start: "(Box, ball)"
      rollouts: 1000
  fig9_trial:
    uses: fig9_trial
    matrix:
      error_rate: [0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5]
      trial: {range: [0, 100]}
    inputs:
      tensor: transitions.tensor
      task: ${params.task}
      demos: ${params.demos}
    params:
      error_rate: ${matrix.error_rate}
      trial: ${matrix.trial}
      policies: 3                  # 3 optimal policies x 15 states = 45 pairs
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
  # Fig. 9 again with the other reading of "recognition error": the wrong primitive is one
  # the recognition stage's own external-view confusion matrix confuses it with, on the same
  # slot (the uniform model above may move an action to the other slot). Same rates, 50
  # trials per rate (to keep the whole run short); fig9_models draws both curves on one plot.
  fig9_confusion_trial:
    uses: fig9_trial
    matrix:
      error_rate: [0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5]
      trial: {range: [0, 50]}
    inputs:
      tensor: transitions.tensor
      task: ${params.task}
      demos: ${params.demos}
      confusion: recognition.confusion
    params:
      error_rate: ${matrix.error_rate}
      trial: ${matrix.trial}
      error_model: confusion
      policies: 3
      eta: ${params.eta}
      gamma: ${params.gamma}
      rmax: ${params.rmax}
      delta: ${params.delta}
      steps: ${params.steps}
      refine_map: ${params.refine_map}
  fig9_models:
    uses: fig9_models
    inputs:
      uniform: fig9_trial.result
      confusion: fig9_confusion_trial.result
      paper: ${params.paper}
  imitate:
    uses: imitate
    inputs:
      pairs: demonstrations.pairs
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
  # ---------------------------------------------------- sensitivity (beyond the paper)
  # Table I over the sweep `eta_sensitivity` below: the sweep's members are this pipeline
  # with those overrides; this stage reads Table I's metrics of every member.
  table1_sensitivity:
    uses: sweep_summary
    inputs:
      metrics: experiments.eta_sensitivity.table1.metrics
    params:
      sweep: eta_sensitivity
      points: ${experiments.eta_sensitivity.points}
      stage: table1
      about: >-
        The paper does not state the BIRL confidence eta; this pipeline uses eta = 3 with
        refine_map, a value chosen by looking at Exp. 2. Every member reruns the whole
        upstream pipeline (trials, network, transition model) at another pipeline seed and
        counts, over 20 derived BIRL seeds, how often Exp. 1 is optimal in all 15 states and
        Exp. 2 equals the paper's Learned2.
      columns: [exp1_seeds_passing, exp2_seeds_passing]
      heatmap:
        metric: exp2_seeds_passing
        x: params.eta
        y: params.refine_map
        aggregate: {at_least: 19}
        title: "Table I, Exp. 2: pipeline seeds (of 11) passing at >= 19/20 BIRL seeds"
  # Table I and Fig. 7 under three readings of the operator's effect->outcome mapping
  # (the sweep `mapping_sensitivity` below; the mapping is a value the paper does not give).
  mapping_table1:
    uses: sweep_summary
    inputs:
      metrics: experiments.mapping_sensitivity.table1.metrics
    params:
      sweep: mapping_sensitivity
      points: ${experiments.mapping_sensitivity.points}
      stage: table1
      about: >-
        The operator's mapping from predicted effects to slot outcomes is this project's
        reading of the paper (datasets/recycling/task.yaml). Two other readings, declared
        as datasets: task-displaced-stays.yaml (a small ball tapped at medium speed stays in
        its slot) and task-ball-put-back.yaml (a ball grasped and held is put back in
        its slot, not dropped in the wrong bin). Each member extracts its own world model from the same network and counts,
        over 20 derived BIRL seeds, how often Exp. 1 is optimal in all 15 states and Exp. 2
        equals the paper's Learned2.
      columns: [exp1_seeds_passing, exp2_seeds_passing]
      heatmap:
        metric: exp2_seeds_passing
        x: params.task
        aggregate: mean
        title: "Table I, Exp. 2: derived BIRL seeds (of 20) passing, per mapping"
  mapping_fig7:
    uses: sweep_summary
    inputs:
      metrics: experiments.mapping_sensitivity.fig7.metrics
    params:
      sweep: mapping_sensitivity
      points: ${experiments.mapping_sensitivity.points}
      stage: fig7
      about: >-
        Fig. 7 under the same three mappings: the learned policy's exact probability of
        reaching the goal from (Box, ball) in each mapping's simulated world, beside the
        best any policy reaches there (the rate's ceiling).
      columns: [exact_success, best_success]
      decimals: 3
      heatmap:
        metric: exact_success
        x: params.task
        aggregate: mean
        title: "Fig. 7: P(goal from (Box, ball)) of the learned policy, per mapping"
  # Table I and Fig. 7 against the BIRL settings the paper does not give: the discount
  # gamma, the reward grid's step delta and the chain length (the sweep `birl_sensitivity`).
  birl_table1:
    uses: sweep_summary
    inputs:
      metrics: experiments.birl_sensitivity.table1.metrics
    params:
      sweep: birl_sensitivity
      points: ${experiments.birl_sensitivity.points}
      stage: table1
      about: >-
        The paper gives no discount, reward grid or chain length; this pipeline uses
        gamma = 0.9, delta = 0.1 and 3,000 proposals (chosen, docs/modelling.md section 5).
        Each member runs Table I with one combination of the three on the same world model
        and counts, over 20 derived BIRL seeds, how often Exp. 1 is optimal in all 15 states
        and Exp. 2 equals the paper's Learned2.
      columns: [exp1_seeds_passing, exp2_seeds_passing]
      heatmap:
        metric: exp2_seeds_passing
        x: params.gamma
        y: params.steps
        aggregate: mean
        title: "Table I, Exp. 2: derived BIRL seeds (of 20) passing, mean over delta"
  birl_fig7:
    uses: sweep_summary
    inputs:
      metrics: experiments.birl_sensitivity.fig7.metrics
    params:
      sweep: birl_sensitivity
      points: ${experiments.birl_sensitivity.points}
      stage: fig7
      about: >-
        Fig. 7 under the same combinations: the exact probability that the learned policy
        (Table I's Exp. 1, seed of the stage) reaches the goal from (Box, ball), beside the
        best any policy reaches in that world.
      columns: [exact_success, best_success]
      decimals: 3
      heatmap:
        metric: exact_success
        x: params.gamma
        y: params.steps
        aggregate: mean
        title: "Fig. 7: P(goal from (Box, ball)) of the learned policy, mean over delta"
  # Fig. 9 under the three mappings and against gamma, delta and the chain length: the sweeps'
  # members run Fig. 9 with fewer trials (see the sweeps' `set` below).
  mapping_fig9:
    uses: sweep_summary
    inputs:
      metrics: experiments.mapping_sensitivity.fig9.metrics
    params:
      sweep: mapping_sensitivity
      points: ${experiments.mapping_sensitivity.points}
      stage: fig9
      about: >-
        Fig. 9 (uniform recognition errors) under the same three mappings: the worst mean
        percentage of wrong actions at the error rates 0, 5, 10 and 15 %, 20 trials per rate
        (the main Fig. 9 has 100; 20 keep the sweep's 240 trials at a fifth of it). The
        target is 2 %.
      columns: [worst_mean_within]
      heatmap:
        metric: worst_mean_within
        x: params.task
        aggregate: mean
        title: "Fig. 9: worst mean % wrong at rates <= 15 %, per mapping"
  birl_fig9:
    uses: sweep_summary
    inputs:
      metrics: experiments.birl_sensitivity.fig9.metrics
    params:
      sweep: birl_sensitivity
      points: ${experiments.birl_sensitivity.points}
      stage: fig9
      about: >-
        Fig. 9 (uniform recognition errors) under the same combinations: the worst mean
        percentage of wrong actions at the error rates 10 and 15 % (where the default run's
        means are largest; at 0 and 5 % they are 0.00), 20 trials per rate, so 40 trials
        per member and 720 in all (the main Fig. 9 has 1,100). The target is 2 %.
      columns: [worst_mean_within]
      heatmap:
        metric: worst_mean_within
        x: params.gamma
        y: params.steps
        aggregate: max
        title: "Fig. 9: worst mean % wrong at 10-15 %, max over delta"
  # ------------------------------------------------- robustness over robots (beyond the paper)
  # The recognition band and Fig. 9's target at 20 pipeline seeds: each seed is another
  # simulated robot (its own trials, network, recognition and model); the sweep `robots`.
  robots:
    uses: robustness
    inputs:
      metrics:
        - experiments.robots.recognition.metrics
        - experiments.robots.fig9.metrics
    params:
      sweep: robots
      points: ${experiments.robots.points}
      key: seed
      about: >-
        Seed 2007 is one simulated robot. Each member of the sweep `robots` reruns the
        pipeline at another pipeline seed (1 to 20): its own 254 trials, network, external-view
        recognition (3,000 demonstrations per action) and world model, and Fig. 9 under
        uniform errors at the rates 0, 5, 10 and 15 % with 20 trials per rate (the main
        Fig. 9 has 100; 20 keep the sweep's 1,600 trials near the main Fig. 9's cost).
      criteria:
        - label: "recognition: every action's external-view error in 10-15 % (effects and object)"
          metrics: [external_view.effects_and_object.grasp, external_view.effects_and_object.tap, external_view.effects_and_object.touch]
          at_least: 0.10
          at_most: 0.15
        - label: "recognition: the same from the effects alone"
          metrics: [external_view.effects.grasp, external_view.effects.tap, external_view.effects.touch]
          at_least: 0.10
          at_most: 0.15
        - label: "Fig. 9: mean wrong actions <= 2 % at every rate <= 15 % (uniform errors)"
          metrics: [worst_mean_within]
          at_most: 2
  # --------------------------------------------------------------- limits (beyond the paper)
  # Several states left out at once, on the extracted model and on a model with no knowledge
  # of the objects (the ablation of the affordances).
  held_out:
    uses: held_out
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
      sizes: [0, 1, 2, 3, 5]
      subsets: 8                   # per size (every one of 15 when k = 1 would be 15)
      seeds: 3
  # The shipped three-slot task (datasets/three-slots/): its world model from the same
  # network, Table I and Fig. 9 on it.
  transitions_3:
    uses: extract_transitions
    inputs:
      network: affordances.network
      task: datasets/three-slots/task.yaml
    params:
      projection: qp
  table1_3:
    uses: table1
    inputs:
      tensor: transitions_3.tensor
      task: datasets/three-slots/task.yaml
      demos: datasets/three-slots/demos.yaml
    params:
      eta: ${params.eta}
      gamma: ${params.gamma}
      rmax: ${params.rmax}
      delta: ${params.delta}
      steps: ${params.steps}
      refine_map: ${params.refine_map}
      seeds: 10                    # 20 on two slots; a 65-state model costs 10 times more
  fig9_trial_3:
    uses: fig9_trial
    matrix:
      error_rate: [0.0, 0.05, 0.1, 0.15]
      trial: {range: [0, 10]}
    inputs:
      tensor: transitions_3.tensor
      task: datasets/three-slots/task.yaml
      demos: datasets/three-slots/demos.yaml
    params:
      error_rate: ${matrix.error_rate}
      trial: ${matrix.trial}
      policies: 3                  # 3 policies x 63 states = 189 pairs
      eta: ${params.eta}
      gamma: ${params.gamma}
      rmax: ${params.rmax}
      delta: ${params.delta}
      steps: ${params.steps}
      refine_map: ${params.refine_map}
  fig9_3:
    uses: fig9
    inputs:
      trials: fig9_trial_3.result
    params:
      target_percent: 2
      target_max_rate: 0.15
  # The count model's experimentation against its settings the paper does not give (the
  # sweep `experimentation_sensitivity` below).
  experimentation_sweep:
    uses: sweep_summary
    inputs:
      metrics: experiments.experimentation_sensitivity.experimentation.metrics
    params:
      sweep: experimentation_sensitivity
      points: ${experiments.experimentation_sensitivity.points}
      stage: experimentation
      about: >-
        The count model's exploration rate epsilon (0.1), prior strength (5 pseudo-observations
        per state and action) and episode length (at most 10 actions) are this project's
        choices. Each member runs the 80 experimentation runs (4 levels x 20) with one
        combination and records, per level (l0 = level 0, l100 = level 1), the mean paired
        change in value loss after 200 episodes (negative: acting helped) and, at level 1, the
        value loss after acting and the share of runs with every state correct.
      columns: [l0_loss_change, l50_loss_change, l100_loss_change, l100_loss_after, l100_all_correct_after]
      decimals: 3
      heatmap:
        metric: l100_loss_change
        x: experimentation_run.epsilon
        y: experimentation_run.prior_strength
        aggregate: mean
        title: "Experimentation at level 1: change in value loss by acting, mean over episode length"
  report:
    uses: report
    inputs:
      paper: ${params.paper}
      network_summary: affordances.summary
      network_edges: affordances.edges
      network_svg: affordances.svg
      recognition: recognition.markdown
      recognition_errors: recognition.errors
      recognition_svg: recognition.error_svg
      outcomes: transitions.table_md
      outcomes_csv: transitions.table_csv
      projection: transitions.projection
      fig6_svg: transitions.svg
      table1: table1.markdown
      table1_summary: table1.summary
      fig9: fig9.markdown
      fig9_summary: fig9.summary
      fig9_svg: fig9.svg
      demonstrations: demonstrations.summary
      imitate: imitate.markdown
      imitate_summary: imitate.summary
      recognition_sensitivity: recognition_sensitivity.markdown
      recognition_sensitivity_summary: recognition_sensitivity.summary
      recognition_noise_svg: recognition_sensitivity.noise_svg
      recognition_speed_svg: recognition_sensitivity.speed_svg
      undemonstrated: undemonstrated.markdown
      undemonstrated_summary: undemonstrated.summary
      fig7: fig7.markdown
      fig7_summary: fig7.summary
      fig7_svg: fig7.svg
      fig9_models: fig9_models.markdown
      fig9_models_summary: fig9_models.summary
      fig9_models_svg: fig9_models.svg
      experimentation: experimentation.markdown
      experimentation_summary: experimentation.summary
      experimentation_correct_svg: experimentation.correct_svg
      experimentation_loss_svg: experimentation.loss_svg
      experimentation_compare: experimentation_compare.markdown
      experimentation_compare_loss_svg: experimentation_compare.loss_svg
      experimentation_compare_correct_svg: experimentation_compare.correct_svg
      experimentation_sweep: experimentation_sweep.markdown
      table1_sweep: table1_sensitivity.markdown
      table1_sweep_svg: table1_sensitivity.heatmap_svg
      mapping_table1: mapping_table1.markdown
      mapping_fig7: mapping_fig7.markdown
      birl_table1: birl_table1.markdown
      birl_fig7: birl_fig7.markdown
      mapping_fig9: mapping_fig9.markdown
      birl_fig9: birl_fig9.markdown
      robots: robots.markdown
      robots_summary: robots.summary
      held_out: held_out.markdown
      three_slots_table1: table1_3.markdown
      three_slots_table1_summary: table1_3.summary
      three_slots_fig9: fig9_3.markdown
      three_slots_fig9_summary: fig9_3.summary

# Sweeps (`pipeline exp run NAME`, `pipeline exp show NAME`): every combination of the grid
# is a member experiment, the pipeline run with those overrides, kept under
# experiments/NAME/MEMBER/ (never in pipeline.lock or results/). Members share the store and
# every stage they compute alike. A stage above may read a sweep
# (`experiments.NAME.STAGE.OUTPUT`): then the members' stages it needs run with the pipeline.
experiments:
  eta_sensitivity:
    doc: Table I against the BIRL confidence eta, refine_map and the pipeline seed
    grid:
      params.eta: [1, 2, 3, 4, 5, 10]
      params.refine_map: [true, false]
      seed: {range: [1, 12]}
    # Only what the members compute: Fig. 9 at every member would be 132 x 1,100 BIRL
    # trials (about 90 times the rest of the run).
    metrics: [table1.exp1_seeds_passing, table1.exp2_seeds_passing]
  mapping_sensitivity:
    doc: Table I and Fig. 7 under three readings of the operator's effect->outcome mapping
    grid:
      params.task:
        - datasets/recycling/task.yaml
        - datasets/recycling/task-displaced-stays.yaml
        - datasets/recycling/task-ball-put-back.yaml
    # Fig. 9 with 20 trials per rate <= 15 % (1,100 per member would double the run).
    set:
      fig9_trial.matrix.error_rate: [0.0, 0.05, 0.1, 0.15]
      fig9_trial.matrix.trial: {range: [0, 20]}
    metrics: [table1.exp1_seeds_passing, table1.exp2_seeds_passing, fig7.exact_success, fig7.best_success, fig9.worst_mean_within]
  birl_sensitivity:
    doc: Table I and Fig. 7 against the discount, the reward grid step and the chain length
    grid:
      params.gamma: [0.5, 0.9, 0.99]
      params.delta: [0.05, 0.1, 0.5]
      params.steps: [300, 3000]
    # Fig. 9 at the rates 10 and 15 % with 20 trials each (1,100 per member would be 18
    # times Fig. 9's cost).
    set:
      fig9_trial.matrix.error_rate: [0.1, 0.15]
      fig9_trial.matrix.trial: {range: [0, 20]}
    metrics: [table1.exp1_seeds_passing, table1.exp2_seeds_passing, fig7.exact_success, fig7.best_success, fig9.worst_mean_within]
  robots:
    doc: the recognition band and Fig. 9's target at 20 pipeline seeds (20 simulated robots)
    grid:
      seed: {range: [1, 21]}
    set:
      fig9_trial.matrix.error_rate: [0.0, 0.05, 0.1, 0.15]
      fig9_trial.matrix.trial: {range: [0, 20]}
      recognition.leave_one_out: false   # the own view is not judged here
    metrics:
      - recognition.external_view.effects_and_object.grasp
      - recognition.external_view.effects_and_object.tap
      - recognition.external_view.effects_and_object.touch
      - recognition.external_view.effects.grasp
      - recognition.external_view.effects.tap
      - recognition.external_view.effects.touch
      - fig9.worst_mean_within
  experimentation_sensitivity:
    doc: The count model's experimentation against epsilon, prior strength and episode length
    grid:
      experimentation_run.epsilon: [0.05, 0.1, 0.3]
      experimentation_run.prior_strength: [1, 5, 25]
      experimentation_run.max_steps: [5, 10, 20]
    # 26 new members x 80 runs of the count model (about 0.6 s of CPU per 80 runs).
    metrics:
      - experimentation.l0_loss_change
      - experimentation.l50_loss_change
      - experimentation.l100_loss_change
      - experimentation.l100_loss_after
      - experimentation.l100_all_correct_after
