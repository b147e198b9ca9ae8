# ALTERNATIVE READING B of the operator's effect->outcome mapping (for the
# `mapping_sensitivity` sweep; the paper's pipeline uses task.yaml): a small ball tapped at
# medium speed is only displaced and stays in its slot (same), where task.yaml counts it as
# knocked out of place (invalid). Everything else is task.yaml's.
#
# The recycling game of Lopes, Melo & Montesano, "Affordance-based imitation learning in
# robots", IROS 2007, Sec. V (Fig. 5, Fig. 6, Table I), as rebuilt in
# docs/modelling.md §4. Tags: [S] stated in the paper, [I] inferred, [G] our choice.
#
# Read by `taskmodel::Task::from_yaml`. Unknown fields are rejected. The order of `objects`
# and `slots` fixes the state index: x = 4*i_Left + i_Right over objects [E, Ball, Box, ball]
# (state 0 = (E, E)), and the invalid state comes last (x = 16). The order of `actions` fixes
# the action index.

name: recycling
description: >-
  Two slots (Left, Right) hold a Large Ball, a small ball, a Box or nothing. Boxes are
  grasped and dropped in a container, small balls are tapped off the table, large balls are
  touched and a human then removes them.
source: "Lopes, Melo, Montesano, IROS 2007, Sec. V; docs/modelling.md §4"

slots: [Left, Right]                               # [S]

objects:                                           # [S] kinds; feature mapping [G] (docs/modelling.md §4)
  - name: E
    label: empty
    empty: true
  - name: Ball
    label: Large Ball
    features: {Shape: circle, Size: big}
  - name: Box
    label: Box
    features: {Shape: box, Size: medium}
  - name: ball
    label: small ball
    features: {Shape: circle, Size: small}

invalid_state: INV                                 # [S] "the robot's actions do not succeed"

# The affordance network's variables this task refers to (docs/modelling.md §1, S12 data).
network:
  action_variable: Action
  effects: [ObjVel, Contact]                       # queried jointly: P(ObjVel, Contact | Action, Shape, Size)
  states:
    Action: [grasp, tap, touch]
    Shape: [circle, box]
    Size: [small, medium, big]
    ObjVel: [slow, medium, fast]
    Contact: [short, long]

primitives:                                        # [S]
  - {name: Touch, network_action: touch}
  - {name: Tap, network_action: tap}
  - {name: Grasp, network_action: grasp}

actions:                                           # [S] names; index order [G] (docs/modelling.md §4)
  - {name: TcL, primitive: Touch, slot: Left}
  - {name: TcR, primitive: Touch, slot: Right}
  - {name: TpL, primitive: Tap, slot: Left}
  - {name: TpR, primitive: Tap, slot: Right}
  - {name: GrL, primitive: Grasp, slot: Left}
  - {name: GrR, primitive: Grasp, slot: Right}

# The human operator's mapping from predicted effects to the acted-on slot's outcome
# (docs/modelling.md §4, [G]). Within a rule the first matching case wins; together the cases must
# cover every combination of effect states. Outcomes: removed (slot becomes E), same,
# invalid (the task goes to INV).
outcomes:
  - primitive: Grasp
    objects: [Box]
    note: a held box is dropped in the container
    cases:
      - {when: {Contact: long}, then: removed}
      - {when: {ObjVel: slow}, then: same}
      - {otherwise: invalid}
  - primitive: Grasp
    objects: [Ball, ball]
    note: a lifted ball goes to the wrong bin
    cases:
      - {when: {Contact: long}, then: invalid}
      - {when: {ObjVel: slow}, then: same}
      - {otherwise: invalid}
  - primitive: Tap
    objects: [ball]
    note: a fast small ball rolls off the table; a medium one is only displaced and stays in its slot (this reading)
    cases:
      - {when: {ObjVel: fast}, then: removed}
      - {when: {ObjVel: medium}, then: same}
      - {when: {ObjVel: slow}, then: same}
  - primitive: Tap
    objects: [Box, Ball]
    cases:
      - {when: {ObjVel: slow}, then: same}
      - {otherwise: invalid}
  - primitive: Touch
    objects: [Ball]
    note: "[S] every time a large ball is touched, it is removed from the table by an external user"
    fixed: {removed: 1.0}
  - primitive: Touch
    objects: [Box, ball]
    cases:
      - {when: {ObjVel: slow}, then: same}
      - {otherwise: invalid}

# Constraints for `projection: qp` (ignored by `projection: normalize`).
equalities:
  - name: left-right mirror
    note: >-
      the affordances do not depend on the side, so P(TcL) on (o, x) mirrors P(TcR) on
      (x, o), and likewise for Tap and Grasp
    mirror: {Left: Right, Right: Left}

# Real-world behaviour the extracted model lacks; applied only by the simulated true world.
quirks:
  - name: right tap blocked by a left object
    source: >-
      [S] P Sec. V: "if the robot taps a ball on the right while an object is lying on the
      left, the ball will most likely remain in the same spot"; the probability 1 is [G]
    action: TpR
    objects: [ball]
    occupied: [Left]
    outcome: {same: 1.0}
