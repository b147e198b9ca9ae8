# The recycling game with THREE slots (Left, Middle, Right): the shipped example that a task
# of another size needs no code, only this file (read by `taskmodel::Task::from_yaml`, like
# datasets/recycling/task.yaml, whose objects, network vocabulary, primitives and operator
# mapping it copies). The pipeline's limits section (report section 9) runs Table I and Fig. 9
# on it with the same affordance network; that is beyond the paper, which has two slots.
#
# States: x = 16*i_Left + 4*i_Middle + i_Right over objects [E, Ball, Box, ball]
# (state 0 = (E, E, E)); the invalid state comes last (x = 64). No quirk is declared: the
# two-slot task's blocked right tap has no agreed three-slot reading.

name: recycling-3
description: >-
  Three slots (Left, Middle, Right) hold a Large Ball, a small ball, a Box or nothing. Boxes
  are grasped and dropped in a container, small balls are tapped off the table, large balls
  are touched and a human then removes them.
source: "Lopes, Melo, Montesano, IROS 2007, Sec. V, extended to three slots (this project)"

slots: [Left, Middle, Right]

objects:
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

invalid_state: INV

network:
  action_variable: Action
  effects: [ObjVel, Contact]
  states:
    Action: [grasp, tap, touch]
    Shape: [circle, box]
    Size: [small, medium, big]
    ObjVel: [slow, medium, fast]
    Contact: [short, long]

primitives:
  - {name: Touch, network_action: touch}
  - {name: Tap, network_action: tap}
  - {name: Grasp, network_action: grasp}

actions:
  - {name: TcL, primitive: Touch, slot: Left}
  - {name: TcM, primitive: Touch, slot: Middle}
  - {name: TcR, primitive: Touch, slot: Right}
  - {name: TpL, primitive: Tap, slot: Left}
  - {name: TpM, primitive: Tap, slot: Middle}
  - {name: TpR, primitive: Tap, slot: Right}
  - {name: GrL, primitive: Grasp, slot: Left}
  - {name: GrM, primitive: Grasp, slot: Middle}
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
    note: a fast small ball rolls off the table; a medium one is only displaced
    cases:
      - {when: {ObjVel: fast}, then: removed}
      - {when: {ObjVel: medium}, then: invalid}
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

# Constraints for `projection: qp`.
equalities:
  - name: left-right mirror
    note: the affordances do not depend on the side; the middle slot maps to itself
    mirror: {Left: Right, Right: Left}
