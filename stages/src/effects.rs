//! The affordance network as `taskmodel`'s effect model: a compiled junction tree answers
//! `P(effects | action, object features)` for transition extraction and for the simulated
//! true world of recorded demonstrations.

use bayesnet::{Evidence, JunctionTree, Network};
use taskmodel::EffectModel;

/// Exact effect predictions from a Bayesian network (junction tree compiled once).
pub struct NetworkEffects<'n> {
    network: &'n Network,
    tree: JunctionTree,
}

impl<'n> NetworkEffects<'n> {
    pub fn new(network: &'n Network) -> Result<Self, bayesnet::Error> {
        Ok(NetworkEffects {
            network,
            tree: JunctionTree::compile(network)?,
        })
    }
}

impl EffectModel for NetworkEffects<'_> {
    /// The joint posterior of `effects`, enumerated row-major (last effect fastest), with
    /// the network's state names.
    fn predict(
        &self,
        evidence: &[(&str, &str)],
        effects: &[&str],
    ) -> Result<Vec<(Vec<String>, f64)>, String> {
        let vars = self.network.variables();
        let e = Evidence::from_names(vars, evidence).map_err(|e| e.to_string())?;
        let joint = self.tree.joint(&e, effects).map_err(|e| e.to_string())?;
        let states: Vec<&[String]> = effects
            .iter()
            .map(|name| {
                self.network
                    .var_index(name)
                    .map(|i| vars[i].states.as_slice())
                    .map_err(|e| e.to_string())
            })
            .collect::<Result<_, _>>()?;
        let mut out = Vec::with_capacity(joint.len());
        for (flat, &p) in joint.iter().enumerate() {
            let mut rest = flat;
            let mut tuple = vec![String::new(); effects.len()];
            for k in (0..effects.len()).rev() {
                let card = states[k].len();
                tuple[k] = states[k][rest % card].clone();
                rest /= card;
            }
            out.push((tuple, p));
        }
        Ok(out)
    }
}
