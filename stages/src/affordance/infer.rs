//! The three uses of the affordance network (paper Fig. 2) as junction-tree queries on one
//! compiled network: effect prediction `P(E | O, A)`, action recognition `P(A | O, E)` and
//! object selection `P(O | A, E)`, with the variable indices of the Baltazar layout resolved
//! once. Also the adapter that lets `taskmodel` read effect predictions from the network.

use bayesnet::{Evidence, JunctionTree, Network};
use engine::StageError;

use super::common::{ACTION, EFFECTS, OBJECT_FEATURES, var_index};

/// What the recogniser may look at besides the effects.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RecognitionEvidence {
    /// The four effects only (the paper: "given the observed effects").
    Effects,
    /// Effects plus the object's colour, shape and size (the robot sees the object).
    EffectsAndObject,
}

impl RecognitionEvidence {
    pub const ALL: [RecognitionEvidence; 2] = [
        RecognitionEvidence::Effects,
        RecognitionEvidence::EffectsAndObject,
    ];

    pub fn name(self) -> &'static str {
        match self {
            RecognitionEvidence::Effects => "effects",
            RecognitionEvidence::EffectsAndObject => "effects_and_object",
        }
    }

    pub fn label(self) -> &'static str {
        match self {
            RecognitionEvidence::Effects => "effects",
            RecognitionEvidence::EffectsAndObject => "effects + object",
        }
    }
}

/// A compiled affordance network with its variable indices.
pub struct Affordances<'a> {
    pub net: &'a Network,
    pub tree: JunctionTree,
    pub action: usize,
    /// Color, Shape, Size.
    pub features: [usize; 3],
    /// ObjVel, ObjHandVel, HandVel, Contact.
    pub effects: [usize; 4],
}

fn bn(what: &str) -> impl Fn(bayesnet::Error) -> StageError + '_ {
    move |e| StageError::new(format!("{what}: {e}"))
}

impl<'a> Affordances<'a> {
    /// Compiles `net`; it must have the eight Baltazar variables.
    pub fn new(net: &'a Network) -> Result<Self, StageError> {
        let what = "the affordance network";
        let action = var_index(net, ACTION, what)?;
        let features = [
            var_index(net, OBJECT_FEATURES[0], what)?,
            var_index(net, OBJECT_FEATURES[1], what)?,
            var_index(net, OBJECT_FEATURES[2], what)?,
        ];
        let effects = [
            var_index(net, EFFECTS[0], what)?,
            var_index(net, EFFECTS[1], what)?,
            var_index(net, EFFECTS[2], what)?,
            var_index(net, EFFECTS[3], what)?,
        ];
        let tree = JunctionTree::compile(net).map_err(bn("compiling the junction tree"))?;
        Ok(Affordances {
            net,
            tree,
            action,
            features,
            effects,
        })
    }

    /// Number of states of variable `v`.
    pub fn card(&self, v: usize) -> usize {
        self.net.variables()[v].cardinality()
    }

    /// State names of variable `v`.
    pub fn states(&self, v: usize) -> &[String] {
        &self.net.variables()[v].states
    }

    /// State index of `state` of variable `v`, or an error naming the valid states.
    pub fn state(&self, v: usize, state: &str, context: &str) -> Result<usize, StageError> {
        self.net.variables()[v]
            .require_state(state, context)
            .map_err(|e| StageError::new(e.to_string()))
    }

    /// `P(A | effects [, object])`; `object` = (Color, Shape, Size) state indices, each
    /// optional (an unseen feature is marginalised).
    pub fn action_posterior(
        &self,
        effects: &[usize; 4],
        object: Option<[Option<usize>; 3]>,
    ) -> Result<Vec<f64>, StageError> {
        let mut ev = Vec::with_capacity(7);
        for (v, s) in self.effects.iter().zip(effects) {
            ev.push((*v, *s));
        }
        if let Some(obj) = object {
            for (v, s) in self.features.iter().zip(obj) {
                if let Some(s) = s {
                    ev.push((*v, s));
                }
            }
        }
        let ev = Evidence::from_indices(&ev).map_err(bn("evidence"))?;
        self.tree
            .posterior(&ev, self.action)
            .map_err(bn("action recognition"))
    }

    /// Joint `P(E | evidence)` over the four effects, row-major (ObjVel slowest).
    pub fn effect_joint(&self, evidence: &[(usize, usize)]) -> Result<Vec<f64>, StageError> {
        let ev = Evidence::from_indices(evidence).map_err(bn("evidence"))?;
        self.tree
            .joint(&ev, &self.effects)
            .map_err(bn("effect prediction"))
    }

    /// Marginal `P(var | evidence)`.
    pub fn marginal(
        &self,
        evidence: &[(usize, usize)],
        var: usize,
    ) -> Result<Vec<f64>, StageError> {
        let ev = Evidence::from_indices(evidence).map_err(bn("evidence"))?;
        self.tree.posterior(&ev, var).map_err(bn("query"))
    }

    /// Joint posterior of a few variables, row-major in the given order.
    pub fn joint(
        &self,
        evidence: &[(usize, usize)],
        vars: &[usize],
    ) -> Result<Vec<f64>, StageError> {
        let ev = Evidence::from_indices(evidence).map_err(bn("evidence"))?;
        self.tree.joint(&ev, vars).map_err(bn("query"))
    }

    /// Splits a row-major index over the four effects into state indices.
    pub fn effect_tuple(&self, mut flat: usize) -> [usize; 4] {
        let mut t = [0; 4];
        for k in (0..4).rev() {
            let c = self.card(self.effects[k]);
            t[k] = flat % c;
            flat /= c;
        }
        t
    }

    /// `ObjVel=slow, ObjHandVel=..` for an effect tuple.
    pub fn describe_effects(&self, t: &[usize; 4]) -> String {
        self.effects
            .iter()
            .zip(t)
            .map(|(&v, &s)| format!("{}={}", self.net.variables()[v].name, self.states(v)[s]))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// Index of the largest value (ties: the first).
pub fn argmax(p: &[f64]) -> usize {
    let mut best = 0;
    for (i, &v) in p.iter().enumerate() {
        if v > p[best] {
            best = i;
        }
    }
    best
}
