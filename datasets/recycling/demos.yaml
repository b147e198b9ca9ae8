# Table I of Lopes, Melo & Montesano, "Affordance-based imitation learning in robots",
# IROS 2007 (Sec. V), transcribed as in docs/modelling.md §6.
#
# Read by `taskmodel::DemoTable::from_yaml`, which checks every state and action name
# against datasets/recycling/task.yaml. States are (Left, Right) with E = empty (the paper's
# empty-set sign), Ball = Large Ball, ball = small ball. A cell lists actions; `[]` means
# the state was not demonstrated. A demonstration column yields one state-action pair per
# listed action, in row order: Demo1 gives 21 pairs, Demo2 gives 14.

task: recycling
source: "Lopes, Melo, Montesano, IROS 2007, Table I"
notes: >-
  Row 13 is printed "(ball, ball) TpL, TcR" in the paper; it must be (ball, Ball), because
  (ball, ball) appears again in row 15 and (ball, Ball) is otherwise missing (docs/modelling.md §6,
  [I]). The paper's Learned columns are the authors' results, kept for side-by-side
  comparison; ties such as "TcL, TcR" are listed as sets.
ground_truth: Demo1

columns:
  - name: Demo1
    kind: demonstration
    description: "Experiment 1: error-free demonstration of the optimal behaviour (every optimal action)"
  - name: Learned1
    kind: learned
    of: Demo1
    description: "Experiment 1: the policy the paper's robot learned"
  - name: Demo2
    kind: demonstration
    description: "Experiment 2: incomplete and inaccurate demonstration ((E, Ball) missing, (Ball, Ball) wrong)"
  - name: Learned2
    kind: learned
    of: Demo2
    description: "Experiment 2: the policy the paper's robot learned"

rows:
  - {state: "(E, Ball)",    Demo1: [TcR],      Learned1: [TcR],      Demo2: [],    Learned2: [TcR], note: "Demo2: not demonstrated"}
  - {state: "(E, Box)",     Demo1: [GrR],      Learned1: [GrR],      Demo2: [GrR], Learned2: [GrR]}
  - {state: "(E, ball)",    Demo1: [TpR],      Learned1: [TpR],      Demo2: [TpR], Learned2: [TpR]}
  - {state: "(Ball, E)",    Demo1: [TcL],      Learned1: [TcL],      Demo2: [TcL], Learned2: [TcL]}
  - {state: "(Ball, Ball)", Demo1: [TcL, TcR], Learned1: [TcL, TcR], Demo2: [GrR], Learned2: [TcL], note: "Demo2: wrong action (boxed in the paper)"}
  - {state: "(Ball, Box)",  Demo1: [TcL, GrR], Learned1: [GrR],      Demo2: [TcL], Learned2: [TcL]}
  - {state: "(Ball, ball)", Demo1: [TcL],      Learned1: [TcL],      Demo2: [TcL], Learned2: [TcL]}
  - {state: "(Box, E)",     Demo1: [GrL],      Learned1: [GrL],      Demo2: [GrL], Learned2: [GrL]}
  - {state: "(Box, Ball)",  Demo1: [GrL, TcR], Learned1: [GrL],      Demo2: [GrL], Learned2: [GrL]}
  - {state: "(Box, Box)",   Demo1: [GrL, GrR], Learned1: [GrR],      Demo2: [GrL], Learned2: [GrL]}
  - {state: "(Box, ball)",  Demo1: [GrL],      Learned1: [GrL],      Demo2: [GrL], Learned2: [GrL]}
  - {state: "(ball, E)",    Demo1: [TpL],      Learned1: [TpL],      Demo2: [TpL], Learned2: [TpL]}
  - {state: "(ball, Ball)", Demo1: [TpL, TcR], Learned1: [TpL],      Demo2: [TpL], Learned2: [TpL], note: "printed (ball, ball) in the paper; transcription fix"}
  - {state: "(ball, Box)",  Demo1: [TpL, GrR], Learned1: [GrR],      Demo2: [TpL], Learned2: [TpL]}
  - {state: "(ball, ball)", Demo1: [TpL],      Learned1: [TpL],      Demo2: [TpL], Learned2: [TpL]}
