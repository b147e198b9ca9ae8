//! The transition tensor `P[a][x][y]` as data: state and action names beside the numbers,
//! JSON (de)serialisation, row checks and sampling of a successor state.

use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// How far a row sum may be from 1 before [`TransitionTensor::validate`] rejects it.
pub const ROW_SUM_TOLERANCE: f64 = 1e-9;

/// A tensor that is not a well-formed set of row-stochastic matrices.
#[derive(Debug, Error, PartialEq)]
pub enum TensorError {
    #[error("transition tensor: {0}")]
    Shape(String),
    #[error("transition tensor: P[{action}][{state}] sums to {sum}, not 1")]
    RowSum {
        action: String,
        state: String,
        sum: f64,
    },
    #[error("transition tensor: P[{action}][{state}][{next}] = {value} is not a probability")]
    Entry {
        action: String,
        state: String,
        next: String,
        value: f64,
    },
    #[error("cannot parse transition tensor JSON: {0}")]
    Json(String),
}

/// `p[a][x][y]` = probability of moving from state `x` to `y` under action `a`.
/// JSON: `{"states": [...], "actions": [...], "p": [[[...]]]}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TransitionTensor {
    pub states: Vec<String>,
    pub actions: Vec<String>,
    pub p: Vec<Vec<Vec<f64>>>,
}

impl TransitionTensor {
    /// An all-zero tensor of the given shape.
    pub fn zeros(states: Vec<String>, actions: Vec<String>) -> Self {
        let n = states.len();
        let p = vec![vec![vec![0.0; n]; n]; actions.len()];
        TransitionTensor { states, actions, p }
    }

    pub fn num_states(&self) -> usize {
        self.states.len()
    }

    pub fn num_actions(&self) -> usize {
        self.actions.len()
    }

    /// The successor distribution of state `x` under action `a`.
    pub fn row(&self, a: usize, x: usize) -> &[f64] {
        &self.p[a][x]
    }

    /// Sum of one row, added left to right.
    pub fn row_sum(&self, a: usize, x: usize) -> f64 {
        self.p[a][x].iter().sum()
    }

    /// Largest |row sum - 1| over all rows.
    pub fn max_row_sum_error(&self) -> f64 {
        let mut worst: f64 = 0.0;
        for a in 0..self.p.len() {
            for x in 0..self.p[a].len() {
                worst = worst.max((self.row_sum(a, x) - 1.0).abs());
            }
        }
        worst
    }

    /// Checks the shape, that entries are probabilities and that rows sum to 1.
    pub fn validate(&self) -> Result<(), TensorError> {
        let n = self.states.len();
        if self.p.len() != self.actions.len() {
            return Err(TensorError::Shape(format!(
                "{} actions named but {} matrices given",
                self.actions.len(),
                self.p.len()
            )));
        }
        for (a, m) in self.p.iter().enumerate() {
            if m.len() != n {
                return Err(TensorError::Shape(format!(
                    "P[{}] has {} rows, expected {n}",
                    self.actions[a],
                    m.len()
                )));
            }
            for (x, row) in m.iter().enumerate() {
                if row.len() != n {
                    return Err(TensorError::Shape(format!(
                        "P[{}][{}] has {} entries, expected {n}",
                        self.actions[a],
                        self.states[x],
                        row.len()
                    )));
                }
                for (y, &v) in row.iter().enumerate() {
                    if !(v.is_finite() && (0.0..=1.0 + ROW_SUM_TOLERANCE).contains(&v)) {
                        return Err(TensorError::Entry {
                            action: self.actions[a].clone(),
                            state: self.states[x].clone(),
                            next: self.states[y].clone(),
                            value: v,
                        });
                    }
                }
                let sum = self.row_sum(a, x);
                if (sum - 1.0).abs() > ROW_SUM_TOLERANCE {
                    return Err(TensorError::RowSum {
                        action: self.actions[a].clone(),
                        state: self.states[x].clone(),
                        sum,
                    });
                }
            }
        }
        Ok(())
    }

    /// Pretty JSON with shortest round-trip floats (deterministic bytes).
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self)
            .expect("a tensor of strings and finite floats always serialises")
    }

    /// Parses and validates a tensor written by [`TransitionTensor::to_json`].
    pub fn from_json(text: &str) -> Result<Self, TensorError> {
        let t: TransitionTensor =
            serde_json::from_str(text).map_err(|e| TensorError::Json(e.to_string()))?;
        t.validate()?;
        Ok(t)
    }

    /// Draws a successor of `x` under `a` by inverse-CDF sampling of one uniform number.
    pub fn sample_next<R: Rng + ?Sized>(&self, a: usize, x: usize, rng: &mut R) -> usize {
        let row = &self.p[a][x];
        let u: f64 = rng.random::<f64>() * self.row_sum(a, x);
        let mut acc = 0.0;
        let mut last_positive = x;
        for (y, &v) in row.iter().enumerate() {
            if v > 0.0 {
                acc += v;
                last_positive = y;
                if u < acc {
                    return y;
                }
            }
        }
        // Rounding can leave u just above the accumulated sum.
        last_positive
    }
}
