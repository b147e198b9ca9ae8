# The default simulated robot world of the `robotworld` crate (see robotworld/README.md and
# the module doc of robotworld/src/dynamics.rs for the equations). Units: metres, seconds,
# kilograms, newtons. Unknown fields are rejected.
version: 1

physics:
  window_s: 1.0            # effect window after first contact; speeds are averaged over it
  gravity_m_s2: 9.81
  quadrature_steps: 200    # midpoint-rule steps of the window averages

hand:
  mass_kg: 0.6             # effective moving mass of hand and forearm in an impact
  radius_m: 0.03           # half-width of the striking face
  aperture_m: 0.1          # widest object the open hand can close around
  capture_fraction: 0.68   # closes if |positioning error| <= 0.68 * half the object width
  grip_force_n: 4.9
  finger_mass_kg: 0.05
  finger_speed_m_s: 0.33

grasp:
  reach_speed_m_s: 0.6     # the grasp reach is the only fast primitive
  lift_speed_m_s: 0.097
  hold_s: 2.0
  position_sd_m: 0.0106
  bump_speed_fraction: 0.77 # residual reach speed when the hand runs into a too-wide object
  bump_s: 0.08
  slip_min_s: 0.2
  slip_max_s: 0.6

tap:
  hand_speed_m_s: 0.22
  follow_through_s: 0.257
  aim_sd_m: 0.017
  impact_s: 0.03
  stall_s: 0.1

touch:
  hand_speed_m_s: 0.08
  dwell_s: 1.5

# Physical properties by (shape, size). The dynamics read only these, never an object's colour.
# friction: rolling resistance for balls, sliding friction for boxes.
kinds:
  - { shape: ball, size: small,  width_m: 0.050, mass_kg: 0.060, friction: 0.031, restitution: 0.67, grip_friction: 3.0, breakaway_m_s: 0.059 }
  - { shape: ball, size: medium, width_m: 0.092, mass_kg: 0.082, friction: 0.030, restitution: 0.70, grip_friction: 3.0, breakaway_m_s: 0.180 }
  - { shape: ball, size: big,    width_m: 0.335, mass_kg: 1.02,  friction: 0.051, restitution: 0.86, grip_friction: 3.0, breakaway_m_s: 0.126 }
  - { shape: box,  size: small,  width_m: 0.030, mass_kg: 0.104, friction: 0.117, restitution: 0.0,  grip_friction: 0.40, breakaway_m_s: 0.058 }
  - { shape: box,  size: medium, width_m: 0.075, mass_kg: 0.250, friction: 0.124, restitution: 0.0,  grip_friction: 0.38, breakaway_m_s: 0.128 }
  - { shape: box,  size: big,    width_m: 0.080, mass_kg: 0.384, friction: 0.668, restitution: 0.0,  grip_friction: 0.50, breakaway_m_s: 0.881 }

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
  grip_log_sd: 0.26
  breakaway_log_sd: 0.74
  restitution_sd: 0.3      # where the hand meets the object: bounce off or be carried
  velocity_sd_m_s: 0.008   # the robot's own tracking noise
  contact_sd_s: 0.05

design:
  trials: 254
  action_weights: { grasp: 105, tap: 107, touch: 42 }
  exclude:
    - { action: touch, size: big }   # the real data has no touch on big objects

# A human demonstrator seen from the robot's head (paper Sec. V; robotworld/src/viewpoint.rs).
viewpoint:
  demonstrator: { speed: 0.8, hold: 0.6 }
  perspective: { distance_ratio: 0.9, view_angle_deg: 25, angle_sd_deg: 10 }
  noise: { velocity_log_sd: 0.15, velocity_sd_m_s: 0.01, contact_log_sd: 0.25, contact_sd_s: 0.1 }
