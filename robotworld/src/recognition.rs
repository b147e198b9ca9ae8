//! A small counting classifier for action recognition, used to check the viewpoint model
//! without the Bayesian-network crate: `argmax_a P(A = a | effects [, object])`.
//!
//! It is naive Bayes with Dirichlet-smoothed counts (posterior means, pseudo-count `alpha`
//! per cell): from effects only `P(a) Π_p P(E_p | a)`, from effects and object
//! `P(a | shape, size) Π_p P(E_p | a, shape, size)`. Ties go to the first action in
//! grasp, tap, touch order. The pipeline's own recognition uses the learned network; this is
//! an independent yardstick of how separable the perceived effects are.

use crate::discretize::{DiscreteEffects, DiscreteTrial, DiscretizationSpec};
use crate::vocab::{Action, Perception, Shape, Size};

/// What the recogniser may look at.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Evidence {
    Effects,
    EffectsAndObject,
}

/// Counts of a discrete training set.
#[derive(Debug, Clone, PartialEq)]
pub struct CountClassifier {
    alpha: f64,
    states: [usize; 4],
    /// [object cell][action] counts; object cell 0..6 = shape * 3 + size.
    action_counts: [[f64; 3]; 6],
    /// [object cell][action][perception][state] counts.
    effect_counts: Vec<Vec<Vec<Vec<f64>>>>,
}

fn object_cell(shape: Shape, size: Size) -> usize {
    shape.index() * 3 + size.index()
}

impl CountClassifier {
    /// Counts `trials`, whose effect states are those of `spec`, with pseudo-count `alpha`.
    pub fn fit(trials: &[DiscreteTrial], spec: &DiscretizationSpec, alpha: f64) -> CountClassifier {
        let states = Perception::ALL.map(|p| spec.states(p).len());
        let mut effect_counts: Vec<Vec<Vec<Vec<f64>>>> = (0..6)
            .map(|_| {
                (0..3)
                    .map(|_| states.iter().map(|&k| vec![0.0; k]).collect())
                    .collect()
            })
            .collect();
        let mut action_counts = [[0.0; 3]; 6];
        for t in trials {
            let o = object_cell(t.shape, t.size);
            let a = t.action.index();
            action_counts[o][a] += 1.0;
            for p in Perception::ALL {
                let s = t.effects.get(p);
                if let Some(c) = effect_counts[o][a][p.index()].get_mut(s) {
                    *c += 1.0;
                }
            }
        }
        CountClassifier {
            alpha,
            states,
            action_counts,
            effect_counts,
        }
    }

    /// Normalised `P(A | evidence)` in grasp, tap, touch order.
    pub fn posterior(
        &self,
        effects: &DiscreteEffects,
        shape: Shape,
        size: Size,
        evidence: Evidence,
    ) -> [f64; 3] {
        let cells: Vec<usize> = match evidence {
            Evidence::Effects => (0..6).collect(),
            Evidence::EffectsAndObject => vec![object_cell(shape, size)],
        };
        let mut log_post = [0.0; 3];
        for (a, slot) in log_post.iter_mut().enumerate() {
            let n_a: f64 = cells.iter().map(|&o| self.action_counts[o][a]).sum();
            let n: f64 = cells
                .iter()
                .map(|&o| self.action_counts[o].iter().sum::<f64>())
                .sum();
            let mut lp = libm::log((n_a + self.alpha) / (n + 3.0 * self.alpha));
            for p in Perception::ALL {
                let k = self.states[p.index()];
                let s = effects.get(p);
                let c: f64 = cells
                    .iter()
                    .map(|&o| {
                        self.effect_counts[o][a][p.index()]
                            .get(s)
                            .copied()
                            .unwrap_or(0.0)
                    })
                    .sum();
                lp += libm::log((c + self.alpha) / (n_a + k as f64 * self.alpha));
            }
            *slot = lp;
        }
        let max = log_post.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let w = log_post.map(|l| libm::exp(l - max));
        let z: f64 = w.iter().sum();
        w.map(|x| x / z)
    }

    /// The most probable action.
    pub fn classify(
        &self,
        effects: &DiscreteEffects,
        shape: Shape,
        size: Size,
        evidence: Evidence,
    ) -> Action {
        let post = self.posterior(effects, shape, size, evidence);
        let mut best = 0;
        for a in 1..3 {
            if post[a] > post[best] {
                best = a;
            }
        }
        Action::ALL[best]
    }
}

/// A confusion matrix: `counts[true action][recognised action]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Confusion {
    pub counts: [[usize; 3]; 3],
}

impl Confusion {
    /// Classifies every trial and tallies the outcome.
    pub fn of(
        classifier: &CountClassifier,
        trials: &[DiscreteTrial],
        evidence: Evidence,
    ) -> Confusion {
        let mut c = Confusion::default();
        for t in trials {
            let got = classifier.classify(&t.effects, t.shape, t.size, evidence);
            c.counts[t.action.index()][got.index()] += 1;
        }
        c
    }

    /// Fraction of the trials of `action` recognised as something else (0 when there are none).
    pub fn error(&self, action: Action) -> f64 {
        let row = &self.counts[action.index()];
        let n: usize = row.iter().sum();
        if n == 0 {
            0.0
        } else {
            (n - row[action.index()]) as f64 / n as f64
        }
    }

    /// Overall fraction misrecognised.
    pub fn total_error(&self) -> f64 {
        let n: usize = self.counts.iter().flatten().sum();
        let ok: usize = (0..3).map(|i| self.counts[i][i]).sum();
        if n == 0 {
            0.0
        } else {
            (n - ok) as f64 / n as f64
        }
    }

    /// The matrix and per-action errors as a Markdown table.
    pub fn to_markdown(&self) -> String {
        let mut s = String::from(
            "| true \\ recognised | grasp | tap | touch | error |\n|---|---|---|---|---|\n",
        );
        for a in Action::ALL {
            let r = &self.counts[a.index()];
            s.push_str(&format!(
                "| {} | {} | {} | {} | {:.1} % |\n",
                a.name(),
                r[0],
                r[1],
                r[2],
                100.0 * self.error(a)
            ));
        }
        s
    }
}
