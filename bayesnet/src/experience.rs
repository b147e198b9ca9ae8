//! What a robot perceives when it acts, as data for the network's online update
//! ([`Network::update`]):
//!
//! - [`Network::sample_given`]: one full trial drawn from the network given the values of
//!   some variables (the action it chose and the object it acted on). Forward sampling with
//!   the evidence clamped is exact conditional sampling when every evidence variable's
//!   parents are evidence too (then `P(rest | evidence)` is the product of the other
//!   variables' CPTs); any other evidence is refused rather than sampled wrongly.
//! - [`Dataset::with_scrambled`]: the same trials with a fraction of their values of some
//!   variables replaced by uniformly random states: a network learned from them is one that
//!   misperceived that share of its own trials' effects (a deliberately inaccurate model).

use rand::{Rng, RngExt};

use crate::dataset::Dataset;
use crate::error::{Error, Result};
use crate::network::{Network, draw_state};

impl Network {
    /// One full assignment (a state index per variable) drawn from `P(· | evidence)`, where
    /// `evidence` gives (variable index, state index) pairs. Every evidence variable's
    /// parents must be evidence variables (module doc). Draws one uniform number per
    /// non-evidence variable, in topological order.
    pub fn sample_given<R: Rng + ?Sized>(
        &self,
        evidence: &[(usize, usize)],
        rng: &mut R,
    ) -> Result<Vec<usize>> {
        let n = self.n_vars();
        let mut row = vec![0usize; n];
        let mut fixed = vec![false; n];
        for &(v, s) in evidence {
            let var = self.variables().get(v).ok_or(Error::IndexOutOfRange {
                what: "variable",
                index: v,
                len: n,
            })?;
            if s >= var.cardinality() {
                return Err(Error::IndexOutOfRange {
                    what: "state",
                    index: s,
                    len: var.cardinality(),
                });
            }
            row[v] = s;
            fixed[v] = true;
        }
        for &(v, _) in evidence {
            if let Some(&p) = self.dag().parents(v).iter().find(|&&p| !fixed[p]) {
                return Err(Error::InvalidConfig(format!(
                    "evidence on '{}' whose parent '{}' is not evidence: clamped forward \
                     sampling would not draw from the conditional distribution",
                    self.variables()[v].name,
                    self.variables()[p].name
                )));
            }
        }
        for j in self.dag().topological_order() {
            if fixed[j] {
                continue;
            }
            let probs = self
                .cpt_row(j, self.config_index(j, &row))
                .expect("a full assignment indexes a CPT row");
            row[j] = draw_state(probs, rng);
        }
        Ok(row)
    }
}

impl Dataset {
    /// The rows with, in each row independently with probability `fraction`, the values of
    /// `variables` replaced by uniformly random states. Draws, per row, one uniform number
    /// and one state per named variable whatever `fraction` is (so that the same `rng` gives
    /// nested perturbations across fractions).
    pub fn with_scrambled<R: Rng + ?Sized>(
        &self,
        variables: &[&str],
        fraction: f64,
        rng: &mut R,
    ) -> Result<Dataset> {
        if !(0.0..=1.0).contains(&fraction) {
            return Err(Error::InvalidConfig(format!(
                "scrambled fraction {fraction}: expected a number in [0, 1]"
            )));
        }
        let targets: Vec<usize> = variables
            .iter()
            .map(|name| self.var_index(name))
            .collect::<Result<_>>()?;
        let mut rows: Vec<Vec<usize>> = (0..self.n_rows())
            .map(|r| (0..self.n_vars()).map(|v| self.value(r, v)).collect())
            .collect();
        let cards = self.cardinalities();
        for row in &mut rows {
            let scramble = rng.random::<f64>() < fraction;
            for &v in &targets {
                let s = rng.random_range(0..cards[v]);
                if scramble {
                    row[v] = s;
                }
            }
        }
        Dataset::from_rows(self.variables().to_vec(), &rows)
    }
}
