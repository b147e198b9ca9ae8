//! The external viewpoint (paper Sec. V, issue item 6b): how the robot perceives the effects
//! of a demonstrator's action that it watches from outside instead of from its own body.
//!
//! The robot learned its clusters looking at its own hand from its own head. Watching a
//! human across the table changes three things, each a declared knob:
//!
//! 1. **The demonstrator** ([`Actor`]): a human moves at `speed` times the robot's primitive
//!    speeds and rests on objects `hold` times as long. A slower demonstrator makes grasp
//!    reaches look less fast and taps last longer; a shorter hold makes touches brief.
//! 2. **Perspective**: image-plane velocities shrink with the distance ratio and the
//!    foreshortening of motion seen at an angle. Per demonstration the angle is
//!    `φ = view_angle_deg + N(0, angle_sd_deg)` and every perceived velocity is scaled by
//!    `s = distance_ratio · cos φ` (one `s` per demonstration, because hand and object move
//!    in the same scene).
//! 3. **Measurement noise** of watching someone else: each velocity becomes
//!    `max(0, s · v · exp(σ_v N) + N(0, sd_v))`, and contact, which an external camera sees
//!    with occlusions, becomes `max(0, c · exp(σ_c N) + N(0, sd_c))`.
//!
//! The recognition errors come from these distortions only: labels are never flipped.

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::dynamics::{Actor, Effects, log_normal, standard_normal};
use crate::vocab::Action;
use crate::world::{Object, World, WorldError};

/// Perspective of the external view.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Perspective {
    /// Robot-to-own-hand distance over robot-to-demonstrator distance.
    #[serde(deserialize_with = "crate::world::positive")]
    pub distance_ratio: f64,
    /// Mean angle between the demonstrator's motion and the image plane, degrees.
    #[serde(deserialize_with = "crate::world::non_negative")]
    pub view_angle_deg: f64,
    #[serde(deserialize_with = "crate::world::non_negative")]
    pub angle_sd_deg: f64,
}

/// Measurement noise of the external view.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ViewNoise {
    #[serde(deserialize_with = "crate::world::non_negative")]
    pub velocity_log_sd: f64,
    #[serde(deserialize_with = "crate::world::non_negative")]
    pub velocity_sd_m_s: f64,
    #[serde(deserialize_with = "crate::world::non_negative")]
    pub contact_log_sd: f64,
    #[serde(deserialize_with = "crate::world::non_negative")]
    pub contact_sd_s: f64,
}

/// A demonstrator watched from an external viewpoint (the `viewpoint:` section of
/// `world.yaml`; also usable on its own as typed stage parameters).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Viewpoint {
    pub demonstrator: Actor,
    pub perspective: Perspective,
    pub noise: ViewNoise,
}

impl Viewpoint {
    /// The robot watching itself: no distortion at all (useful as a baseline).
    pub const SELF: Viewpoint = Viewpoint {
        demonstrator: Actor::ROBOT,
        perspective: Perspective {
            distance_ratio: 1.0,
            view_angle_deg: 0.0,
            angle_sd_deg: 0.0,
        },
        noise: ViewNoise {
            velocity_log_sd: 0.0,
            velocity_sd_m_s: 0.0,
            contact_log_sd: 0.0,
            contact_sd_s: 0.0,
        },
    };

    /// The same viewpoint with every random term multiplied by `k`: the four measurement
    /// noise terms and the spread of the view angle. The systematic terms (distance ratio,
    /// mean view angle) and the demonstrator stay as they are. `k` = 0 removes the noise.
    pub fn with_noise_scaled(&self, k: f64) -> Viewpoint {
        let mut v = *self;
        v.perspective.angle_sd_deg *= k;
        v.noise = ViewNoise {
            velocity_log_sd: k * self.noise.velocity_log_sd,
            velocity_sd_m_s: k * self.noise.velocity_sd_m_s,
            contact_log_sd: k * self.noise.contact_log_sd,
            contact_sd_s: k * self.noise.contact_sd_s,
        };
        v
    }

    /// The same viewpoint watching a demonstrator `k` times as fast (every primitive; the
    /// per-primitive factors and the hold time stay as they are).
    pub fn with_speed_scaled(&self, k: f64) -> Viewpoint {
        let mut v = *self;
        v.demonstrator.speed *= k;
        v
    }

    /// Distorts effects that happened into effects the robot perceives from outside.
    pub fn perceive<R: Rng + ?Sized>(&self, effects: &Effects, rng: &mut R) -> Effects {
        let p = &self.perspective;
        let n = &self.noise;
        let angle = (p.view_angle_deg + p.angle_sd_deg * standard_normal(rng)).to_radians();
        let scale = p.distance_ratio * libm::cos(angle);
        let velocity = |v: f64, rng: &mut R| {
            (scale * v * log_normal(rng, n.velocity_log_sd)
                + n.velocity_sd_m_s * standard_normal(rng))
            .max(0.0)
        };
        let obj_vel = velocity(effects.obj_vel, rng);
        let obj_hand_vel = velocity(effects.obj_hand_vel, rng);
        let hand_vel = velocity(effects.hand_vel, rng);
        let contact = (effects.contact * log_normal(rng, n.contact_log_sd)
            + n.contact_sd_s * standard_normal(rng))
        .max(0.0);
        Effects {
            obj_vel,
            obj_hand_vel,
            hand_vel,
            contact,
        }
    }

    /// The demonstrator performs `action` on `object` in `world` and the robot perceives it.
    pub fn demonstrate<R: Rng + ?Sized>(
        &self,
        world: &World,
        action: Action,
        object: &Object,
        rng: &mut R,
    ) -> Result<Effects, WorldError> {
        let happened = world.perform(&self.demonstrator, action, object, rng)?;
        Ok(self.perceive(&happened, rng))
    }
}
