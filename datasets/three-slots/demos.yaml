# Demonstrations of the three-slot recycling game (datasets/three-slots/task.yaml), built
# as the two-slot Table I is read (datasets/recycling/demos.yaml): Demo1 lists every correct
# action on an occupied slot (touch a Large Ball, grasp a Box, tap a small ball); Demo2
# shows the action on the leftmost occupied slot, leaves out (E, E, Ball) and shows the wrong
# GrR at (Ball, Ball, Ball), as the paper's Demo2 does at (E, Ball) and (Ball, Ball);
# Learned2 is what a learner should recover from it (the leftmost action everywhere, TcR at
# (E, E, Ball), TcL at (Ball, Ball, Ball)). This project's construction, not the paper's.

task: recycling-3
source: "this project: the paper's Table I read for three slots"
ground_truth: Demo1

columns:
  - name: Demo1
    kind: demonstration
    description: "every correct action on an occupied slot"
  - name: Demo2
    kind: demonstration
    description: "incomplete and inaccurate: the leftmost action, (E, E, Ball) missing, (Ball, Ball, Ball) wrong"
  - name: Learned2
    kind: learned
    of: Demo2
    description: "what Exp. 2 should recover"

rows:
  - {state: "(E, E, Ball)", Demo1: [TcR], Demo2: [], Learned2: [TcR], note: "Demo2: not demonstrated"}
  - {state: "(E, E, Box)", Demo1: [GrR], Demo2: [GrR], Learned2: [GrR]}
  - {state: "(E, E, ball)", Demo1: [TpR], Demo2: [TpR], Learned2: [TpR]}
  - {state: "(E, Ball, E)", Demo1: [TcM], Demo2: [TcM], Learned2: [TcM]}
  - {state: "(E, Ball, Ball)", Demo1: [TcM, TcR], Demo2: [TcM], Learned2: [TcM]}
  - {state: "(E, Ball, Box)", Demo1: [TcM, GrR], Demo2: [TcM], Learned2: [TcM]}
  - {state: "(E, Ball, ball)", Demo1: [TcM, TpR], Demo2: [TcM], Learned2: [TcM]}
  - {state: "(E, Box, E)", Demo1: [GrM], Demo2: [GrM], Learned2: [GrM]}
  - {state: "(E, Box, Ball)", Demo1: [TcR, GrM], Demo2: [GrM], Learned2: [GrM]}
  - {state: "(E, Box, Box)", Demo1: [GrM, GrR], Demo2: [GrM], Learned2: [GrM]}
  - {state: "(E, Box, ball)", Demo1: [TpR, GrM], Demo2: [GrM], Learned2: [GrM]}
  - {state: "(E, ball, E)", Demo1: [TpM], Demo2: [TpM], Learned2: [TpM]}
  - {state: "(E, ball, Ball)", Demo1: [TcR, TpM], Demo2: [TpM], Learned2: [TpM]}
  - {state: "(E, ball, Box)", Demo1: [TpM, GrR], Demo2: [TpM], Learned2: [TpM]}
  - {state: "(E, ball, ball)", Demo1: [TpM, TpR], Demo2: [TpM], Learned2: [TpM]}
  - {state: "(Ball, E, E)", Demo1: [TcL], Demo2: [TcL], Learned2: [TcL]}
  - {state: "(Ball, E, Ball)", Demo1: [TcL, TcR], Demo2: [TcL], Learned2: [TcL]}
  - {state: "(Ball, E, Box)", Demo1: [TcL, GrR], Demo2: [TcL], Learned2: [TcL]}
  - {state: "(Ball, E, ball)", Demo1: [TcL, TpR], Demo2: [TcL], Learned2: [TcL]}
  - {state: "(Ball, Ball, E)", Demo1: [TcL, TcM], Demo2: [TcL], Learned2: [TcL]}
  - {state: "(Ball, Ball, Ball)", Demo1: [TcL, TcM, TcR], Demo2: [GrR], Learned2: [TcL], note: "Demo2: wrong action"}
  - {state: "(Ball, Ball, Box)", Demo1: [TcL, TcM, GrR], Demo2: [TcL], Learned2: [TcL]}
  - {state: "(Ball, Ball, ball)", Demo1: [TcL, TcM, TpR], Demo2: [TcL], Learned2: [TcL]}
  - {state: "(Ball, Box, E)", Demo1: [TcL, GrM], Demo2: [TcL], Learned2: [TcL]}
  - {state: "(Ball, Box, Ball)", Demo1: [TcL, TcR, GrM], Demo2: [TcL], Learned2: [TcL]}
  - {state: "(Ball, Box, Box)", Demo1: [TcL, GrM, GrR], Demo2: [TcL], Learned2: [TcL]}
  - {state: "(Ball, Box, ball)", Demo1: [TcL, TpR, GrM], Demo2: [TcL], Learned2: [TcL]}
  - {state: "(Ball, ball, E)", Demo1: [TcL, TpM], Demo2: [TcL], Learned2: [TcL]}
  - {state: "(Ball, ball, Ball)", Demo1: [TcL, TcR, TpM], Demo2: [TcL], Learned2: [TcL]}
  - {state: "(Ball, ball, Box)", Demo1: [TcL, TpM, GrR], Demo2: [TcL], Learned2: [TcL]}
  - {state: "(Ball, ball, ball)", Demo1: [TcL, TpM, TpR], Demo2: [TcL], Learned2: [TcL]}
  - {state: "(Box, E, E)", Demo1: [GrL], Demo2: [GrL], Learned2: [GrL]}
  - {state: "(Box, E, Ball)", Demo1: [TcR, GrL], Demo2: [GrL], Learned2: [GrL]}
  - {state: "(Box, E, Box)", Demo1: [GrL, GrR], Demo2: [GrL], Learned2: [GrL]}
  - {state: "(Box, E, ball)", Demo1: [TpR, GrL], Demo2: [GrL], Learned2: [GrL]}
  - {state: "(Box, Ball, E)", Demo1: [TcM, GrL], Demo2: [GrL], Learned2: [GrL]}
  - {state: "(Box, Ball, Ball)", Demo1: [TcM, TcR, GrL], Demo2: [GrL], Learned2: [GrL]}
  - {state: "(Box, Ball, Box)", Demo1: [TcM, GrL, GrR], Demo2: [GrL], Learned2: [GrL]}
  - {state: "(Box, Ball, ball)", Demo1: [TcM, TpR, GrL], Demo2: [GrL], Learned2: [GrL]}
  - {state: "(Box, Box, E)", Demo1: [GrL, GrM], Demo2: [GrL], Learned2: [GrL]}
  - {state: "(Box, Box, Ball)", Demo1: [TcR, GrL, GrM], Demo2: [GrL], Learned2: [GrL]}
  - {state: "(Box, Box, Box)", Demo1: [GrL, GrM, GrR], Demo2: [GrL], Learned2: [GrL]}
  - {state: "(Box, Box, ball)", Demo1: [TpR, GrL, GrM], Demo2: [GrL], Learned2: [GrL]}
  - {state: "(Box, ball, E)", Demo1: [TpM, GrL], Demo2: [GrL], Learned2: [GrL]}
  - {state: "(Box, ball, Ball)", Demo1: [TcR, TpM, GrL], Demo2: [GrL], Learned2: [GrL]}
  - {state: "(Box, ball, Box)", Demo1: [TpM, GrL, GrR], Demo2: [GrL], Learned2: [GrL]}
  - {state: "(Box, ball, ball)", Demo1: [TpM, TpR, GrL], Demo2: [GrL], Learned2: [GrL]}
  - {state: "(ball, E, E)", Demo1: [TpL], Demo2: [TpL], Learned2: [TpL]}
  - {state: "(ball, E, Ball)", Demo1: [TcR, TpL], Demo2: [TpL], Learned2: [TpL]}
  - {state: "(ball, E, Box)", Demo1: [TpL, GrR], Demo2: [TpL], Learned2: [TpL]}
  - {state: "(ball, E, ball)", Demo1: [TpL, TpR], Demo2: [TpL], Learned2: [TpL]}
  - {state: "(ball, Ball, E)", Demo1: [TcM, TpL], Demo2: [TpL], Learned2: [TpL]}
  - {state: "(ball, Ball, Ball)", Demo1: [TcM, TcR, TpL], Demo2: [TpL], Learned2: [TpL]}
  - {state: "(ball, Ball, Box)", Demo1: [TcM, TpL, GrR], Demo2: [TpL], Learned2: [TpL]}
  - {state: "(ball, Ball, ball)", Demo1: [TcM, TpL, TpR], Demo2: [TpL], Learned2: [TpL]}
  - {state: "(ball, Box, E)", Demo1: [TpL, GrM], Demo2: [TpL], Learned2: [TpL]}
  - {state: "(ball, Box, Ball)", Demo1: [TcR, TpL, GrM], Demo2: [TpL], Learned2: [TpL]}
  - {state: "(ball, Box, Box)", Demo1: [TpL, GrM, GrR], Demo2: [TpL], Learned2: [TpL]}
  - {state: "(ball, Box, ball)", Demo1: [TpL, TpR, GrM], Demo2: [TpL], Learned2: [TpL]}
  - {state: "(ball, ball, E)", Demo1: [TpL, TpM], Demo2: [TpL], Learned2: [TpL]}
  - {state: "(ball, ball, Ball)", Demo1: [TcR, TpL, TpM], Demo2: [TpL], Learned2: [TpL]}
  - {state: "(ball, ball, Box)", Demo1: [TpL, TpM, GrR], Demo2: [TpL], Learned2: [TpL]}
  - {state: "(ball, ball, ball)", Demo1: [TpL, TpM, TpR], Demo2: [TpL], Learned2: [TpL]}
