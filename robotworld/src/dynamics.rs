//! The dynamics: what one action of an actor (the robot or a demonstrator) does to one object,
//! measured as the four continuous perceptions of the Baltazar robot.
//!
//! # Model
//!
//! The model is deliberately small: piecewise-constant or linearly decelerating velocities
//! of the hand `h(t)` and the object `o(t)`, 2-D vectors (x = along the table in the
//! direction of the push, z = up), over an effect window `t ∈ [0, T]` that starts at first
//! contact (`physics.window_s`). The perceptions are
//!
//! * `HandVel` = the peak hand speed of the primitive `v` (reach, sweep or approach);
//! * `ObjVel` = `(1/T) ∫ |o(t)| dt`, the mean object speed in the window;
//! * `ObjHandVel` = `(1/T) ∫ |o(t) − h(t)| dt`, the mean object–hand relative speed;
//! * `Contact` = the duration of hand–object contact,
//!
//! each plus clamped Gaussian measurement noise (`noise.velocity_sd_m_s`,
//! `noise.contact_sd_s`). The integrals use the midpoint rule with
//! `physics.quadrature_steps` steps, in a fixed order.
//!
//! An actor scales the speeds of primitive `a` by `speed · action_speed[a]` (written
//! `speed` below) and dwell times by `actor.hold`;
//! each trial multiplies the speeds by a log-normal actuation factor
//! `ε = exp(σ_act · N(0,1))`. A free object decelerates at `a = μ g` (a box sliding with
//! friction μ) or `a = (5/7) c_rr g` (a ball rolling with rolling-resistance coefficient
//! `c_rr`; 5/7 because a rolling ball's effective inertia is 7/5 of its mass). So boxes stop
//! within centimetres while balls keep rolling: this is what makes taps on balls fast.
//! An impact with object speed `u` moves the object only if `u` exceeds its breakaway speed
//! `b = breakaway_m_s · exp(σ_b · N(0,1))` (static friction or the dent it rests in, which
//! is why many taps move nothing). The restitution `e` of an impact varies from trial to
//! trial, `e = clamp(restitution + σ_e N(0,1), 0, 1)`, because where the hand meets the object
//! decides whether it bounces off or is carried along.
//!
//! **Grasp.** The hand reaches at `v = speed · reach · ε`, with lateral positioning error
//! `e ~ N(0, position_sd)`. The object's width across the closing fingers is `w` for a ball
//! and `w (|cos θ| + |sin θ|)` for a box at yaw `θ ~ U(0, π/2)`. The fingers close around it
//! iff `w_eff ≤ aperture` and `|e| ≤ capture · w_eff / 2`; so big balls never fit, and boxes
//! turned diagonally often do not.
//! * Closed: the grip holds iff `2 μ_grip F_grip · exp(σ_g N) ≥ m g`. Held: object and hand
//!   rise together at `v_lift = speed · lift · ε` for the whole window (ObjVel ≈ v_lift,
//!   ObjHandVel ≈ 0) and contact lasts `hold · hold_s`. Slipping: the object rises with the
//!   hand for `t_s ~ U(slip_min, slip_max)`, then falls freely from `h = v_lift t_s` and
//!   rests; contact lasts `t_s` (short).
//! * Not closed: the object is bumped along the table and then moves freely, subject to the
//!   breakaway test. Too wide to enclose: the reaching hand itself runs into it at the
//!   residual reach speed, `u = (1 + e) m_h / (m_h + m) · bump_speed_fraction · v · U(0,1)`
//!   (so big balls roll away); misplaced: the closing fingers brush it,
//!   `u = (1 + e) m_f / (m_f + m) · v_f · U(0,1)` (`v_f` = finger speed times `speed · ε`).
//!   The hand withdraws upward at `v_lift`, so ObjHandVel ≈ v_lift. Contact lasts
//!   `bump_s · ε⁻¹`.
//!
//! **Tap.** The hand sweeps at `v = speed · tap_speed · ε` and keeps sweeping for
//! `T_f = follow_through_s / (speed · ε)` (a fixed sweep length). Aim offset
//! `δ ~ N(0, aim_sd)` against the half-width `r = w/2 + hand_radius`: `|δ| ≥ r` misses
//! (nothing moves, contact 0). Otherwise the normal fraction of the hit is
//! `q = sqrt(1 − (δ/r)²)` and the object leaves at `u = q (1 + e) m_h / (m_h + m) · v`
//! (momentum exchange with restitution e). If `u ≤ b` the object does not give way and the
//! hand stalls (contact `hold · stall_s`). If `u > q v` the object outruns the hand (elastic
//! balls): free motion from `u`, contact `impact_s`. Otherwise (boxes, e ≈ 0) the hand pushes
//! it along at `q v` until `T_f`, after which it decelerates freely; contact `T_f`.
//!
//! **Touch.** The hand approaches at `v = speed · touch_speed · ε` and rests on the object
//! for `hold · dwell_s · ε'` (ε' an independent log-normal factor), then withdraws. The touch
//! force never exceeds any breakaway force, so nothing moves.
//!
//! Hand velocity is fast only for grasps because the grasp reach is the only fast
//! primitive. Colour never enters: [`World::perform_kind`] receives only the physical
//! [`Kind`], and [`World::perform`] looks the kind up from the object's shape and size.

use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

use crate::vocab::{Action, Perception, Shape};
use crate::world::{Kind, Object, World, WorldError};

/// Who performs an action: the robot or a demonstrator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Actor {
    /// Multiplies every primitive speed (1 = the robot).
    #[serde(deserialize_with = "crate::world::positive")]
    pub speed: f64,
    /// Further per-primitive speed factors (a human's grasp reach and tap flick do not scale
    /// alike); all 1 when absent.
    #[serde(default)]
    pub action_speed: ActionSpeeds,
    /// Multiplies dwell, hold and stall times (1 = the robot).
    #[serde(deserialize_with = "crate::world::positive")]
    pub hold: f64,
}

/// Per-primitive speed factors of an actor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActionSpeeds {
    #[serde(deserialize_with = "crate::world::positive")]
    pub grasp: f64,
    #[serde(deserialize_with = "crate::world::positive")]
    pub tap: f64,
    #[serde(deserialize_with = "crate::world::positive")]
    pub touch: f64,
}

impl ActionSpeeds {
    /// All factors 1.
    pub const ONES: ActionSpeeds = ActionSpeeds {
        grasp: 1.0,
        tap: 1.0,
        touch: 1.0,
    };
}

impl Default for ActionSpeeds {
    fn default() -> Self {
        ActionSpeeds::ONES
    }
}

impl Actor {
    /// The robot itself.
    pub const ROBOT: Actor = Actor {
        speed: 1.0,
        action_speed: ActionSpeeds::ONES,
        hold: 1.0,
    };

    /// The speed factor of one primitive: `speed · action_speed[action]`.
    pub fn speed_for(&self, action: Action) -> f64 {
        self.speed
            * match action {
                Action::Grasp => self.action_speed.grasp,
                Action::Tap => self.action_speed.tap,
                Action::Touch => self.action_speed.touch,
            }
    }
}

/// The four continuous perceptions of one trial (m/s, m/s, m/s, s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Effects {
    pub obj_vel: f64,
    pub obj_hand_vel: f64,
    pub hand_vel: f64,
    pub contact: f64,
}

impl Effects {
    /// The value of one perception.
    pub fn get(&self, p: Perception) -> f64 {
        match p {
            Perception::ObjVel => self.obj_vel,
            Perception::ObjHandVel => self.obj_hand_vel,
            Perception::HandVel => self.hand_vel,
            Perception::Contact => self.contact,
        }
    }

    /// Sets the value of one perception.
    pub fn set(&mut self, p: Perception, value: f64) {
        match p {
            Perception::ObjVel => self.obj_vel = value,
            Perception::ObjHandVel => self.obj_hand_vel = value,
            Perception::HandVel => self.hand_vel = value,
            Perception::Contact => self.contact = value,
        }
    }
}

/// A standard normal draw (Box–Muller on `libm`, so the value is the same on every platform).
pub(crate) fn standard_normal<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    // 1 - u lies in (0, 1], so the log is finite.
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    libm::sqrt(-2.0 * libm::log(u1)) * libm::cos(2.0 * std::f64::consts::PI * u2)
}

/// A log-normal factor with median 1.
pub(crate) fn log_normal<R: Rng + ?Sized>(rng: &mut R, log_sd: f64) -> f64 {
    libm::exp(log_sd * standard_normal(rng))
}

type Vec2 = [f64; 2];

fn norm(v: Vec2) -> f64 {
    libm::sqrt(v[0] * v[0] + v[1] * v[1])
}

/// Speed of a freely decelerating object `t` seconds after it was left at `u`.
fn coast(u: f64, decel: f64, t: f64) -> f64 {
    (u - decel * t).max(0.0)
}

/// How an object of some kind responds to impacts in this trial.
#[derive(Clone, Copy)]
struct Impact {
    breakaway: f64,
    decel: f64,
    restitution: f64,
}

/// One attempt of a striking motion (grasp or tap): who acts, on what kind, with which
/// actuation factor and impact response.
#[derive(Clone, Copy)]
struct Attempt<'a> {
    actor: &'a Actor,
    kind: &'a Kind,
    eps: f64,
    impact: Impact,
}

/// What happened in the window, before measurement noise.
struct Motion<H: Fn(f64) -> Vec2, O: Fn(f64) -> Vec2> {
    hand: H,
    object: O,
    peak_hand_speed: f64,
    contact: f64,
}

impl World {
    /// Performs `action` with `actor` on `object` and returns the perceived effects.
    ///
    /// Fails only when no kind matches the object's shape and size (an object that is not
    /// from this world).
    pub fn perform<R: Rng + ?Sized>(
        &self,
        actor: &Actor,
        action: Action,
        object: &Object,
        rng: &mut R,
    ) -> Result<Effects, WorldError> {
        let kind = self
            .kind(object.shape, object.size)
            .ok_or_else(|| WorldError::Invalid {
                line: 0,
                field: "kinds".into(),
                message: format!(
                    "object `{}` is a {} {} but the world has no kind for it",
                    object.name,
                    object.size.name(),
                    object.shape.name()
                ),
            })?;
        Ok(self.perform_kind(actor, action, kind, rng))
    }

    /// Performs `action` on an object of physical kind `kind`. This is the whole dynamics;
    /// it has no access to colour.
    pub fn perform_kind<R: Rng + ?Sized>(
        &self,
        actor: &Actor,
        action: Action,
        kind: &Kind,
        rng: &mut R,
    ) -> Effects {
        let g = self.physics.gravity_m_s2;
        let decel = match kind.shape {
            Shape::Box => kind.friction * g,
            Shape::Ball => 5.0 / 7.0 * kind.friction * g,
        };
        let eps = log_normal(rng, self.noise.actuation_log_sd);
        let breakaway = kind.breakaway_m_s * log_normal(rng, self.noise.breakaway_log_sd);
        let restitution =
            (kind.restitution + self.noise.restitution_sd * standard_normal(rng)).clamp(0.0, 1.0);
        let object = Impact {
            breakaway,
            decel,
            restitution,
        };
        let attempt = Attempt {
            actor,
            kind,
            eps,
            impact: object,
        };
        let effects = match action {
            Action::Grasp => self.grasp_motion(&attempt, rng),
            Action::Tap => self.tap_motion(&attempt, rng),
            Action::Touch => self.touch_motion(actor, eps, rng),
        };
        self.measure(effects, rng)
    }

    fn grasp_motion<R: Rng + ?Sized>(&self, attempt: &Attempt, rng: &mut R) -> Effects {
        let Attempt {
            actor,
            kind,
            eps,
            impact,
        } = *attempt;
        let p = &self.grasp;
        let speed = actor.speed_for(Action::Grasp);
        let hand = &self.hand;
        let g = self.physics.gravity_m_s2;
        let v_reach = speed * p.reach_speed_m_s * eps;
        let v_lift = speed * p.lift_speed_m_s * eps;
        // Draw every random number in a fixed order, whatever branch is taken.
        let position_error = p.position_sd_m * standard_normal(rng);
        let yaw = std::f64::consts::FRAC_PI_2 * rng.random::<f64>();
        let grip_noise = log_normal(rng, self.noise.grip_log_sd);
        let slip_u: f64 = rng.random();
        let bump_u: f64 = rng.random();
        let width = match kind.shape {
            Shape::Ball => kind.width_m,
            Shape::Box => kind.width_m * (libm::fabs(libm::cos(yaw)) + libm::fabs(libm::sin(yaw))),
        };
        let closed = width <= hand.aperture_m
            && libm::fabs(position_error) <= hand.capture_fraction * width / 2.0;
        let lift = move |_t: f64| [0.0, v_lift];
        if closed {
            let grip = 2.0 * kind.grip_friction * hand.grip_force_n * grip_noise;
            if grip >= kind.mass_kg * g {
                return self.integrate(Motion {
                    hand: lift,
                    object: lift,
                    peak_hand_speed: v_reach,
                    contact: actor.hold * p.hold_s,
                });
            }
            let t_slip = p.slip_min_s + (p.slip_max_s - p.slip_min_s) * slip_u;
            let height = v_lift * t_slip;
            let fall = libm::sqrt(2.0 * height / g);
            return self.integrate(Motion {
                hand: lift,
                object: move |t: f64| {
                    if t < t_slip {
                        [0.0, v_lift]
                    } else if t < t_slip + fall {
                        [0.0, -g * (t - t_slip)]
                    } else {
                        [0.0, 0.0]
                    }
                },
                peak_hand_speed: v_reach,
                contact: t_slip,
            });
        }
        let u = if width > hand.aperture_m {
            // Too wide to enclose: the reaching hand itself runs into the object at the
            // residual speed of the reach.
            (1.0 + impact.restitution) * hand.mass_kg / (hand.mass_kg + kind.mass_kg)
                * p.bump_speed_fraction
                * v_reach
                * bump_u
        } else {
            // Misplaced: the closing fingers brush the object.
            let finger_speed = speed * hand.finger_speed_m_s * eps;
            (1.0 + impact.restitution) * hand.finger_mass_kg / (hand.finger_mass_kg + kind.mass_kg)
                * finger_speed
                * bump_u
        };
        let u = if u > impact.breakaway { u } else { 0.0 };
        self.integrate(Motion {
            hand: lift,
            object: move |t: f64| [coast(u, impact.decel, t), 0.0],
            peak_hand_speed: v_reach,
            contact: p.bump_s / eps,
        })
    }

    fn tap_motion<R: Rng + ?Sized>(&self, attempt: &Attempt, rng: &mut R) -> Effects {
        let Attempt {
            actor,
            kind,
            eps,
            impact,
        } = *attempt;
        let p = &self.tap;
        let speed = actor.speed_for(Action::Tap);
        let hand = &self.hand;
        let v = speed * p.hand_speed_m_s * eps;
        let follow = p.follow_through_s / (speed * eps);
        let aim = p.aim_sd_m * standard_normal(rng);
        let sweep = move |t: f64| if t < follow { [v, 0.0] } else { [0.0, 0.0] };
        let half_width = kind.width_m / 2.0 + hand.radius_m;
        if libm::fabs(aim) >= half_width {
            return self.integrate(Motion {
                hand: sweep,
                object: |_t: f64| [0.0, 0.0],
                peak_hand_speed: v,
                contact: 0.0,
            });
        }
        let ratio = aim / half_width;
        let q = libm::sqrt(1.0 - ratio * ratio);
        let u = q * (1.0 + impact.restitution) * hand.mass_kg / (hand.mass_kg + kind.mass_kg) * v;
        if u <= impact.breakaway {
            // The object holds; the hand stalls against it.
            return self.integrate(Motion {
                hand: |_t: f64| [0.0, 0.0],
                object: |_t: f64| [0.0, 0.0],
                peak_hand_speed: v,
                contact: actor.hold * p.stall_s,
            });
        }
        if u > q * v {
            return self.integrate(Motion {
                hand: sweep,
                object: move |t: f64| [coast(u, impact.decel, t), 0.0],
                peak_hand_speed: v,
                contact: p.impact_s,
            });
        }
        let pushed = q * v;
        self.integrate(Motion {
            hand: sweep,
            object: move |t: f64| {
                if t < follow {
                    [pushed, 0.0]
                } else {
                    [coast(pushed, impact.decel, t - follow), 0.0]
                }
            },
            peak_hand_speed: v,
            contact: follow,
        })
    }

    fn touch_motion<R: Rng + ?Sized>(&self, actor: &Actor, eps: f64, rng: &mut R) -> Effects {
        let p = &self.touch;
        let v = actor.speed_for(Action::Touch) * p.hand_speed_m_s * eps;
        let dwell = actor.hold * p.dwell_s * log_normal(rng, self.noise.actuation_log_sd);
        self.integrate(Motion {
            hand: move |t: f64| if t < dwell { [0.0, 0.0] } else { [0.0, -v] },
            object: |_t: f64| [0.0, 0.0],
            peak_hand_speed: v,
            contact: dwell,
        })
    }

    /// Averages the speeds over the window (midpoint rule, fixed order).
    fn integrate<H: Fn(f64) -> Vec2, O: Fn(f64) -> Vec2>(&self, m: Motion<H, O>) -> Effects {
        let steps = self.physics.quadrature_steps;
        let dt = self.physics.window_s / steps as f64;
        let (mut obj, mut rel) = (0.0, 0.0);
        for i in 0..steps {
            let t = (i as f64 + 0.5) * dt;
            let h = (m.hand)(t);
            let o = (m.object)(t);
            obj += norm(o);
            rel += norm([o[0] - h[0], o[1] - h[1]]);
        }
        Effects {
            obj_vel: obj / steps as f64,
            obj_hand_vel: rel / steps as f64,
            hand_vel: m.peak_hand_speed,
            contact: m.contact,
        }
    }

    /// Adds the robot's own measurement noise.
    fn measure<R: Rng + ?Sized>(&self, e: Effects, rng: &mut R) -> Effects {
        let sv = self.noise.velocity_sd_m_s;
        let sc = self.noise.contact_sd_s;
        Effects {
            obj_vel: (e.obj_vel + sv * standard_normal(rng)).max(0.0),
            obj_hand_vel: (e.obj_hand_vel + sv * standard_normal(rng)).max(0.0),
            hand_vel: (e.hand_vel + sv * standard_normal(rng)).max(0.0),
            contact: (e.contact + sc * standard_normal(rng)).max(0.0),
        }
    }
}

/// A standard normal draw from `rng` (the generator the dynamics use), for tools and tests.
#[doc(hidden)]
pub fn standard_normal_for_tools<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    standard_normal(rng)
}
