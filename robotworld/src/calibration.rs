//! Calibration figures: how close a simulated discrete data set comes to a reference one
//! (the real Baltazar trials), as total-variation distances (TV = half the L1 distance of two
//! empirical distributions; 0 = identical, 1 = disjoint).
//!
//! Compared are: the distribution of the effect tuple (ObjVel, ObjHandVel, HandVel, Contact)
//! within every (action, shape, size) cell, the spread of trials over the cells, and the
//! marginal of every variable. The headline figure is the cell TV averaged with the
//! reference's cell counts as weights.

use std::collections::BTreeMap;

use crate::discretize::{DiscreteEffects, DiscreteTrial};
use crate::vocab::{Action, Perception, Shape, Size};

/// One (action, shape, size) cell.
#[derive(Debug, Clone, PartialEq)]
pub struct CellComparison {
    pub action: Action,
    pub shape: Shape,
    pub size: Size,
    pub n_sim: usize,
    pub n_ref: usize,
    /// TV between the effect-tuple distributions; 1 when one side has no trials there.
    pub tv: f64,
}

/// One variable's marginal.
#[derive(Debug, Clone, PartialEq)]
pub struct MarginalComparison {
    pub variable: &'static str,
    pub tv: f64,
}

/// All figures of one comparison.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    pub cells: Vec<CellComparison>,
    pub marginals: Vec<MarginalComparison>,
    /// TV between the distributions of trials over the cells.
    pub cell_mass_tv: f64,
    /// Mean cell TV weighted by the reference's cell counts.
    pub weighted_cell_tv: f64,
}

fn tv<K: Ord + Clone>(a: &BTreeMap<K, usize>, b: &BTreeMap<K, usize>) -> f64 {
    let na: usize = a.values().sum();
    let nb: usize = b.values().sum();
    if na == 0 || nb == 0 {
        return if na == nb { 0.0 } else { 1.0 };
    }
    let mut keys: Vec<&K> = a.keys().chain(b.keys()).collect();
    keys.sort();
    keys.dedup();
    let mut sum = 0.0;
    for k in keys {
        let pa = *a.get(k).unwrap_or(&0) as f64 / na as f64;
        let pb = *b.get(k).unwrap_or(&0) as f64 / nb as f64;
        sum += libm::fabs(pa - pb);
    }
    sum / 2.0
}

fn histogram<K: Ord>(keys: impl Iterator<Item = K>) -> BTreeMap<K, usize> {
    let mut h = BTreeMap::new();
    for k in keys {
        *h.entry(k).or_insert(0) += 1;
    }
    h
}

type Cell = (Action, Shape, Size);

fn cell(t: &DiscreteTrial) -> Cell {
    (t.action, t.shape, t.size)
}

/// The TV between the marginals of one variable, `value` of a trial.
fn marginal<K: Ord + Clone>(
    variable: &'static str,
    sim: &[DiscreteTrial],
    reference: &[DiscreteTrial],
    value: impl Fn(&DiscreteTrial) -> K,
) -> MarginalComparison {
    MarginalComparison {
        variable,
        tv: tv(
            &histogram(sim.iter().map(&value)),
            &histogram(reference.iter().map(&value)),
        ),
    }
}

/// Compares a simulated data set with a reference one.
pub fn compare(sim: &[DiscreteTrial], reference: &[DiscreteTrial]) -> Comparison {
    let mut cells = Vec::new();
    let mut weighted = 0.0;
    for action in Action::ALL {
        for shape in Shape::ALL {
            for size in Size::ALL {
                let key = (action, shape, size);
                let of = |data: &[DiscreteTrial]| -> BTreeMap<DiscreteEffects, usize> {
                    histogram(data.iter().filter(|t| cell(t) == key).map(|t| t.effects))
                };
                let (hs, hr) = (of(sim), of(reference));
                let (n_sim, n_ref) = (hs.values().sum(), hr.values().sum());
                if n_sim == 0 && n_ref == 0 {
                    continue;
                }
                let d = tv(&hs, &hr);
                weighted += d * n_ref as f64;
                cells.push(CellComparison {
                    action,
                    shape,
                    size,
                    n_sim,
                    n_ref,
                    tv: d,
                });
            }
        }
    }
    let n_ref_total = reference.len().max(1) as f64;
    let cell_mass_tv = tv(
        &histogram(sim.iter().map(cell)),
        &histogram(reference.iter().map(cell)),
    );
    let mut marginals = vec![
        marginal("Action", sim, reference, |t| t.action),
        marginal("Color", sim, reference, |t| t.colour),
        marginal("Shape", sim, reference, |t| t.shape),
        marginal("Size", sim, reference, |t| t.size),
    ];
    for p in Perception::ALL {
        marginals.push(marginal(p.name(), sim, reference, |t| t.effects.get(p)));
    }
    Comparison {
        cells,
        marginals,
        cell_mass_tv,
        weighted_cell_tv: weighted / n_ref_total,
    }
}

impl Comparison {
    /// The largest marginal TV.
    pub fn max_marginal_tv(&self) -> f64 {
        self.marginals.iter().map(|m| m.tv).fold(0.0, f64::max)
    }

    /// The figures as Markdown tables.
    pub fn to_markdown(&self) -> String {
        let mut s = String::from(
            "| action | shape | size | n sim | n ref | TV |\n|---|---|---|---|---|---|\n",
        );
        for c in &self.cells {
            s.push_str(&format!(
                "| {} | {} | {} | {} | {} | {:.3} |\n",
                c.action.name(),
                c.shape.name(),
                c.size.name(),
                c.n_sim,
                c.n_ref,
                c.tv
            ));
        }
        s.push_str(&format!(
            "\nweighted cell TV {:.3}; cell mass TV {:.3}\n\n| variable | marginal TV |\n|---|---|\n",
            self.weighted_cell_tv, self.cell_mass_tv
        ));
        for m in &self.marginals {
            s.push_str(&format!("| {} | {:.3} |\n", m.variable, m.tv));
        }
        s
    }
}

/// Compact code of discrete effects as in docs/modelling.md §1 (`msfL`), valid for the default
/// state names (first letter of each state, upper case for Contact).
pub fn effect_code(
    effects: &DiscreteEffects,
    spec: &crate::discretize::DiscretizationSpec,
) -> String {
    let mut s = String::new();
    for p in Perception::ALL {
        let name = spec
            .states(p)
            .get(effects.get(p))
            .map_or("?".to_string(), |n| n.clone());
        let c = name.chars().next().unwrap_or('?');
        if p == Perception::Contact {
            s.extend(c.to_uppercase());
        } else {
            s.push(c);
        }
    }
    s
}
