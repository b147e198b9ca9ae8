//! The affordance network as `taskmodel`'s effect model: a compiled junction tree answers
//! `P(effects | action, object features)` for transition extraction and for the simulated
//! true world of recorded demonstrations. For experimentation through the network
//! (`taskmodel::relearn`): [`LearningNetwork`], a network that owns its counts and takes
//! perceived trials (the online update, `bayesnet::Network::update`), and [`NetworkTrials`],
//! trials drawn from a network given the action and the object (the world's side).

use bayesnet::{Dataset, Evidence, JunctionTree, Network};
use rand::Rng;
use taskmodel::{EffectModel, LearningEffectModel, Trial, TrialSource};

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
        predict(self.network, &self.tree, evidence, effects)
    }
}

/// A learned network that takes trials: the online update, then its junction tree compiled
/// again.
pub struct LearningNetwork {
    network: Network,
    tree: JunctionTree,
}

impl LearningNetwork {
    /// The network must carry its counts (learned from data, not read from BIF).
    pub fn new(network: Network) -> Result<Self, bayesnet::Error> {
        let tree = JunctionTree::compile(&network)?;
        Ok(LearningNetwork { network, tree })
    }

    pub fn network(&self) -> &Network {
        &self.network
    }
}

impl EffectModel for LearningNetwork {
    fn predict(
        &self,
        evidence: &[(&str, &str)],
        effects: &[&str],
    ) -> Result<Vec<(Vec<String>, f64)>, String> {
        predict(&self.network, &self.tree, evidence, effects)
    }
}

impl LearningEffectModel for LearningNetwork {
    fn add_trials(&mut self, trials: &[Trial]) -> Result<(), String> {
        let vars = self.network.variables();
        let rows = trials
            .iter()
            .map(|trial| {
                vars.iter()
                    .map(|v| {
                        let state = trial
                            .iter()
                            .find(|(name, _)| *name == v.name)
                            .map(|(_, s)| s.as_str())
                            .ok_or_else(|| format!("a trial has no state for `{}`", v.name))?;
                        v.require_state(state, " in a perceived trial")
                            .map_err(|e| e.to_string())
                    })
                    .collect::<Result<Vec<usize>, String>>()
            })
            .collect::<Result<Vec<_>, String>>()?;
        let data = Dataset::from_rows(vars.to_vec(), &rows).map_err(|e| e.to_string())?;
        self.network.update(&data).map_err(|e| e.to_string())?;
        self.tree = JunctionTree::compile(&self.network).map_err(|e| e.to_string())?;
        Ok(())
    }
}

/// The world's trials: drawn from a network given the action and the object's features
/// (`bayesnet::Network::sample_given`).
pub struct NetworkTrials<'n> {
    pub network: &'n Network,
}

impl TrialSource for NetworkTrials<'_> {
    fn draw<R: Rng + ?Sized>(
        &self,
        evidence: &[(&str, &str)],
        rng: &mut R,
    ) -> Result<Trial, String> {
        let vars = self.network.variables();
        let fixed = evidence
            .iter()
            .map(|(name, state)| {
                let v = self.network.var_index(name).map_err(|e| e.to_string())?;
                let s = vars[v]
                    .require_state(state, " in the evidence")
                    .map_err(|e| e.to_string())?;
                Ok((v, s))
            })
            .collect::<Result<Vec<_>, String>>()?;
        let row = self
            .network
            .sample_given(&fixed, rng)
            .map_err(|e| e.to_string())?;
        Ok(vars
            .iter()
            .zip(row)
            .map(|(v, s)| (v.name.clone(), v.states[s].clone()))
            .collect())
    }
}

/// The joint posterior of `effects` given `evidence`, enumerated row-major (last effect
/// fastest), with the network's state names.
fn predict(
    network: &Network,
    tree: &JunctionTree,
    evidence: &[(&str, &str)],
    effects: &[&str],
) -> Result<Vec<(Vec<String>, f64)>, String> {
    let vars = network.variables();
    let e = Evidence::from_names(vars, evidence).map_err(|e| e.to_string())?;
    let joint = tree.joint(&e, effects).map_err(|e| e.to_string())?;
    let states: Vec<&[String]> = effects
        .iter()
        .map(|name| {
            network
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
