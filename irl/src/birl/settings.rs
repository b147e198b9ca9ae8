//! The sampler's settings ([`BirlConfig`], with their defaults and validation), the reward
//! grid they imply, and [`BirlError`], what the sampler refuses.

use crate::mdp::MdpError;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Settings of the sampler. Defaults are docs/modelling.md §5: eta 5, Rmax 1, delta 0.1,
/// 3,000 steps, no burn-in (the MAP needs none).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BirlConfig {
    /// Confidence in the demonstrator: the softmax inverse temperature on Q.
    pub eta: f64,
    /// Rewards live in `[-rmax, rmax]^|S|`.
    pub rmax: f64,
    /// Grid step; the grid is `{k * delta : |k * delta| <= rmax}` per coordinate.
    pub delta: f64,
    /// Number of proposals (the chain's length, not counting the random start).
    pub steps: usize,
    /// Proposals to skip before samples count towards `posterior_mean` and `samples`.
    /// The MAP is always taken over every visited reward.
    pub burn_in: usize,
    /// Return the chain's reward after every proposal past burn-in.
    pub keep_samples: bool,
    /// Return the mean of those rewards.
    pub posterior_mean: bool,
    /// After the chain, climb from the best visited reward to a local maximum of the
    /// likelihood over grid neighbours (coordinate ascent) and report that as the MAP.
    /// Off by default: the paper-style MAP is the best visited sample (docs/modelling.md §5).
    pub refine_map: bool,
}

impl Default for BirlConfig {
    fn default() -> Self {
        Self {
            eta: 5.0,
            rmax: 1.0,
            delta: 0.1,
            steps: 3000,
            burn_in: 0,
            keep_samples: false,
            posterior_mean: false,
            refine_map: false,
        }
    }
}

/// Invalid sampler input. Demonstration errors name the pair's index (0-based).
#[derive(Debug, Error, Clone, PartialEq)]
pub enum BirlError {
    #[error("BIRL setting `{field}` = {value}: {expected}")]
    Config {
        field: &'static str,
        value: String,
        expected: &'static str,
    },
    #[error("pair {pair}: state {state} out of range 0..{n_states}")]
    DemoState {
        pair: usize,
        state: usize,
        n_states: usize,
    },
    #[error("pair {pair}: action {action} out of range 0..{n_actions}")]
    DemoAction {
        pair: usize,
        action: usize,
        n_actions: usize,
    },
    #[error(transparent)]
    Mdp(#[from] MdpError),
    /// A result that is not a finite number (an overflow of the likelihood, e.g. by a huge
    /// `eta`): never reported as a result.
    #[error("BIRL result `{what}` is {value}, not a finite number (eta = {}); a smaller eta keeps the Boltzmann likelihood in range", short_number(*eta))]
    NonFinite {
        what: &'static str,
        value: f64,
        eta: f64,
    },
}

/// A number for messages: as written for ordinary sizes, in exponent form (`1e308`) beyond.
fn short_number(x: f64) -> String {
    if x != 0.0 && !(1e-4..1e6).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        x.to_string()
    }
}

/// The reward grid implied by a configuration: coordinates `k * delta`, `|k| <= k_max`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Grid {
    pub delta: f64,
    pub k_max: i32,
    /// `Some(rmax)` when rmax is a whole number of steps: values are then computed as
    /// `k * rmax / k_max`, which rounds to the nearest double of the decimal grid point
    /// (0.3, not 0.30000000000000004, for rmax 1 and delta 0.1).
    pub rmax_on_grid: Option<f64>,
}

impl Grid {
    pub fn value(&self, k: i32) -> f64 {
        match self.rmax_on_grid {
            Some(rmax) => f64::from(k) * rmax / f64::from(self.k_max),
            None => f64::from(k) * self.delta,
        }
    }
}

impl BirlConfig {
    /// Every problem of the settings, each as [`BirlError::Config`] (empty when they are
    /// valid): what `policy_walk` would refuse, found before it runs.
    pub fn problems(&self) -> Vec<BirlError> {
        let mut out = Vec::new();
        let fields = [
            (
                self.eta,
                "eta",
                self.eta >= 0.0,
                "expected a finite number >= 0",
            ),
            (
                self.rmax,
                "rmax",
                self.rmax > 0.0,
                "expected a finite number > 0",
            ),
            (
                self.delta,
                "delta",
                self.delta > 0.0,
                "expected a finite number > 0",
            ),
        ];
        for (value, field, ok, expected) in fields {
            if !(value.is_finite() && ok) {
                out.push(BirlError::Config {
                    field,
                    value: value.to_string(),
                    expected,
                });
            }
        }
        if out.is_empty()
            && let Err(e) = self.validate()
        {
            out.push(e);
        }
        out
    }

    pub(crate) fn validate(&self) -> Result<Grid, BirlError> {
        let bad = |field, value: f64, expected| {
            Err(BirlError::Config {
                field,
                value: value.to_string(),
                expected,
            })
        };
        if !(self.eta.is_finite() && self.eta >= 0.0) {
            return bad("eta", self.eta, "expected a finite number >= 0");
        }
        if !(self.rmax.is_finite() && self.rmax > 0.0) {
            return bad("rmax", self.rmax, "expected a finite number > 0");
        }
        if !(self.delta.is_finite() && self.delta > 0.0) {
            return bad("delta", self.delta, "expected a finite number > 0");
        }
        // The small slack keeps e.g. rmax 1, delta 0.1 at 10 steps despite 1/0.1 rounding.
        let steps_per_side = (self.rmax / self.delta + 1e-9).floor();
        if steps_per_side < 1.0 {
            return bad("delta", self.delta, "expected delta <= rmax");
        }
        if steps_per_side > 1e6 {
            return bad(
                "delta",
                self.delta,
                "expected at most 1e6 grid steps per side (rmax / delta)",
            );
        }
        if (self.keep_samples || self.posterior_mean) && self.burn_in >= self.steps {
            return Err(BirlError::Config {
                field: "burn_in",
                value: self.burn_in.to_string(),
                expected: "expected burn_in < steps when samples or the posterior mean are requested",
            });
        }
        let on_grid = (steps_per_side * self.delta - self.rmax).abs() <= 1e-9 * self.rmax;
        Ok(Grid {
            delta: self.delta,
            k_max: steps_per_side as i32,
            rmax_on_grid: on_grid.then_some(self.rmax),
        })
    }
}
