# What Lopes, Melo & Montesano, "Affordance-based imitation learning in robots", IROS 2007
# (DOI 10.1109/IROS.2007.4399517) report, for side-by-side comparison with the pipeline's
# results. Read by the `extract_transitions` and `report` stage kinds
# (stages/src/task/paper.rs); unknown fields are rejected.
#
# Tags as in docs/modelling.md: [S] stated in the paper, [I] inferred or computed from public
# data or by an independent implementation (the computation is named), [G] chosen. Only [S]
# entries are the paper's own numbers; the others are reference values where the paper
# prints none.

paper: "Lopes, Melo, Montesano, Affordance-based imitation learning in robots, IROS 2007, pp. 1015-1021"
task: recycling

recognition:
  source: "[S] Sec. V, Fig. 8: a human demonstrator's actions classified by the robot from their effects"
  statement: "for all actions the recognition was successful with an error rate between 10% and 15%"
  error_rate_min: 0.10
  error_rate_max: 0.15

# The paper's Fig. 6 (per-slot transition diagrams) is not available; these are the numbers
# that exact queries of structure S1 (BDeu ESS 1) fitted to the 254 public Baltazar trials
# give through the operator mapping of datasets/recycling/task.yaml (docs/modelling.md §4;
# stages/tests/stages/task_extract.rs recomputes them).
outcome_table:
  source: "[I] S1 (BDeu ESS 1) fitted to the 254 public Baltazar trials, through this task's operator mapping (Fig. 6 of the paper is not available)"
  rows:
    - {object: Box, primitive: Grasp, removed: 0.51, same: 0.24, invalid: 0.25}
    - {object: Box, primitive: Tap, removed: 0.0, same: 0.51, invalid: 0.49}
    - {object: Box, primitive: Touch, removed: 0.0, same: 0.99, invalid: 0.01}
    - {object: ball, primitive: Grasp, removed: 0.0, same: 0.11, invalid: 0.89}
    - {object: ball, primitive: Tap, removed: 0.48, same: 0.05, invalid: 0.47}
    - {object: ball, primitive: Touch, removed: 0.0, same: 0.99, invalid: 0.01}
    - {object: Ball, primitive: Grasp, removed: 0.0, same: 0.71, invalid: 0.29}
    - {object: Ball, primitive: Tap, removed: 0.0, same: 0.27, invalid: 0.73}
    - {object: Ball, primitive: Touch, removed: 1.0, same: 0.0, invalid: 0.0}

# The Learned1 / Learned2 columns themselves are in datasets/recycling/demos.yaml.
table1:
  source: "[S] Sec. V, Table I"
  exp1: "error-free demonstration: the robot reconstructed an optimal policy, choosing one of the demonstrated actions where several were observed"
  exp2: "incomplete and inaccurate demonstration ((E, Ball) not demonstrated, (Ball, Ball) wrong): the robot recovered the correct policy"
  exp1_states_optimal: 15
  exp2_states_matching: 15

fig9:
  source: "[S] Sec. V, Fig. 9"
  statement: "for small error rates (<= 15%) the robot is still able to recover the demonstrated policy with an error of only 1%"
  trials_per_rate: 100
  pairs_per_trial: 45
  policies_per_trial: 3
  max_error_rate: 0.15
  wrong_actions_percent: 1.0
  # The figure's curve is not available. These points are not the paper's: an independent
  # numpy implementation of the same reconstructed protocol (eta 5, gamma 0.9, 3,000 steps,
  # 100 trials per rate, on the model of S1 and the real trials; its code is not part of this
  # repository, docs/modelling.md §8) gave them; kept as a reference shape: flat near 0 up
  # to about 15 %, then a steep rise.
  prototype:
    source: "[I] an independent numpy implementation of the reconstructed protocol (not the paper's data): eta 5, gamma 0.9, 3,000 steps, 100 trials per rate"
    points:
      - {error_rate: 0.0, wrong_actions_percent: 0.1}
      - {error_rate: 0.05, wrong_actions_percent: 0.5}
      - {error_rate: 0.10, wrong_actions_percent: 0.7}
      - {error_rate: 0.15, wrong_actions_percent: 1.7}
      - {error_rate: 0.20, wrong_actions_percent: 2.3}
      - {error_rate: 0.25, wrong_actions_percent: 4.3}
      - {error_rate: 0.30, wrong_actions_percent: 4.6}
      - {error_rate: 0.40, wrong_actions_percent: 9.5}
      - {error_rate: 0.50, wrong_actions_percent: 17.7}

# Peers on the same kind of machine.
speed:
  source: "[I] an independent numpy PolicyWalk and the numpy Fig. 9 protocol, timed on the project's machine"
  numpy_policy_walk_steps_per_s: 11500
  numpy_protocol_seconds: 360
