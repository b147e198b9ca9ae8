# The default simulated robot world of the `robotworld` crate (see robotworld/README.md and
# the module doc of robotworld/src/dynamics.rs for the equations). Units: metres, seconds,
# kilograms, newtons. Unknown fields are rejected.
version: 1

physics:
  window_s: 1.0            # effect window after first contact; speeds are averaged over it
  gravity_m_s2: 9.81
  quadrature_steps: 200    # midpoint-rule steps of the window averages

hand:
  mass_kg: 0.65            # effective moving mass of hand and forearm in an impact
  radius_m: 0.028          # half-width of the striking face
  aperture_m: 0.102        # widest object the open hand can close around
  capture_fraction: 0.69   # closes if |positioning error| <= 0.69 * half the object width
  grip_force_n: 2.75
  finger_mass_kg: 0.05
  finger_speed_m_s: 0.28

grasp:
  reach_speed_m_s: 0.6     # the grasp reach is the only fast primitive
  lift_speed_m_s: 0.091
  hold_s: 2.0
  position_sd_m: 0.010
  bump_speed_fraction: 0.61  # residual reach speed when the hand runs into a too-wide object
  bump_s: 0.08
  slip_min_s: 0.88         # a slipping object leaves the hand late in the lift (or after the window)
  slip_max_s: 1.05

tap:
  hand_speed_m_s: 0.22
  follow_through_s: 0.266
  aim_sd_m: 0.018
  impact_s: 0.03
  stall_s: 0.1

touch:
  hand_speed_m_s: 0.08
  dwell_s: 1.5

# Physical properties by (shape, size). The dynamics read only these, never an object's colour.
# friction: rolling resistance for balls, sliding friction for boxes.
kinds:
  - { shape: ball, size: small,  width_m: 0.041, mass_kg: 0.068, friction: 0.032, restitution: 0.60, grip_friction: 3.00, breakaway_m_s: 0.053 }
  - { shape: ball, size: medium, width_m: 0.088, mass_kg: 0.077, friction: 0.018, restitution: 0.68, grip_friction: 3.00, breakaway_m_s: 0.194 }
  - { shape: ball, size: big,    width_m: 0.420, mass_kg: 0.881, friction: 0.050, restitution: 0.99, grip_friction: 3.00, breakaway_m_s: 0.167 }
  - { shape: box,  size: small,  width_m: 0.030, mass_kg: 0.155, friction: 0.118, restitution: 0.00, grip_friction: 0.76, breakaway_m_s: 0.067 }
  - { shape: box,  size: medium, width_m: 0.075, mass_kg: 0.249, friction: 0.094, restitution: 0.00, grip_friction: 0.39, breakaway_m_s: 0.115 }
  - { shape: box,  size: big,    width_m: 0.076, mass_kg: 0.435, friction: 0.668, restitution: 0.00, grip_friction: 0.40, breakaway_m_s: 1.011 }

# The physical objects. Colour is a label tied to the object (as in the real data set, where
# e.g. every big ball is yellow); weight = how often the design picks the object (here the
# object counts of the real 254 trials).
objects:
  - { name: big-green2-box,       colour: green2, shape: box,  size: big,    weight: 5 }
  - { name: big-yellow-box,       colour: yellow, shape: box,  size: big,    weight: 10 }
  - { name: medium-green2-box,    colour: green2, shape: box,  size: medium, weight: 33 }
  - { name: medium-green1-box,    colour: green1, shape: box,  size: medium, weight: 21 }
  - { name: medium-yellow-box,    colour: yellow, shape: box,  size: medium, weight: 1 }
  - { name: small-green2-box,     colour: green2, shape: box,  size: small,  weight: 12 }
  - { name: small-green1-box,     colour: green1, shape: box,  size: small,  weight: 19 }
  - { name: big-yellow-ball,      colour: yellow, shape: ball, size: big,    weight: 19 }
  - { name: medium-green2-ball,   colour: green2, shape: ball, size: medium, weight: 33 }
  - { name: medium-blue-ball,     colour: blue,   shape: ball, size: medium, weight: 25 }
  - { name: medium-yellow-ball,   colour: yellow, shape: ball, size: medium, weight: 13 }
  - { name: medium-green1-ball,   colour: green1, shape: ball, size: medium, weight: 2 }
  - { name: small-green2-ball,    colour: green2, shape: ball, size: small,  weight: 38 }
  - { name: small-yellow-ball,    colour: yellow, shape: ball, size: small,  weight: 22 }
  - { name: small-green1-ball,    colour: green1, shape: ball, size: small,  weight: 1 }

noise:
  actuation_log_sd: 0.1    # trial-to-trial spread of the actor's speeds
  grip_log_sd: 0.43
  breakaway_log_sd: 0.71
  restitution_sd: 0.39      # where the hand meets the object: bounce off or be carried
  velocity_sd_m_s: 0.008   # the robot's own tracking noise
  contact_sd_s: 0.05

design:
  trials: 254
  action_weights: { grasp: 105, tap: 107, touch: 42 }
  exclude:
    - { action: touch, size: big }   # the real data has no touch on big objects

# A human demonstrator seen from the robot's head (paper Sec. V; robotworld/src/viewpoint.rs).
# The defaults put the error of every action in the paper's 10-15 % band when the robot
# recognises with its learned affordance network (stages `recognition`; tuned over 20 robots
# by a random search on these knobs, checked on 20 others: see stages/README-affordance.md).
viewpoint:
  # The human moves like the robot scaled by speed * action_speed and rests on objects
  # `hold` times as long.
  demonstrator: { speed: 0.924, action_speed: { grasp: 1.1, tap: 1.0, touch: 1.0 }, hold: 1.365 }
  # perceived velocities scale by distance_ratio * cos(view angle), angle ~ N(25, 10.734) degrees (values as the search left them)
  perspective: { distance_ratio: 0.9, view_angle_deg: 25, angle_sd_deg: 10.734 }
  # watching from outside: velocity jitter, and contact hard to see (occlusion)
  noise: { velocity_log_sd: 0.107, velocity_sd_m_s: 0.01, contact_log_sd: 0.44, contact_sd_s: 0.68 }
