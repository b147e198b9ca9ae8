//! The command-line face of inference: `pipeline query --network FILE --target
//! VAR [--evidence VAR=state,...] [--json]` prints the posterior of the target
//! and the log probability of the evidence, as text or as the JSON object
//! `{"target", "states", "probabilities", "log_evidence"}`.

use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::jtree::{Evidence, JunctionTree};
use crate::network::Network;

/// The answer to one query; serializes to exactly the four documented fields.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QueryReport {
    pub target: String,
    pub states: Vec<String>,
    pub probabilities: Vec<f64>,
    /// Natural log of P(evidence); 0 without evidence.
    pub log_evidence: f64,
    /// The evidence as `(variable, state)` names, for the text rendering only.
    #[serde(skip)]
    pub evidence: Vec<(String, String)>,
}

/// Posterior of `target` given `evidence` and log P(evidence).
pub fn query_report(net: &Network, target: &str, evidence: &Evidence) -> Result<QueryReport> {
    let tree = JunctionTree::compile(net)?;
    query_report_with(&tree, target, evidence)
}

/// Like [`query_report`] on a compiled tree (for many queries).
pub fn query_report_with(
    tree: &JunctionTree,
    target: &str,
    evidence: &Evidence,
) -> Result<QueryReport> {
    let vars = tree.variables();
    let t = crate::dataset::find_variable(vars, target, " (query target)")?;
    let probabilities = tree.posterior(evidence, t)?;
    let log_evidence = tree.log_evidence(evidence)?;
    Ok(QueryReport {
        target: vars[t].name.clone(),
        states: vars[t].states.clone(),
        probabilities,
        log_evidence,
        evidence: evidence
            .items()
            .iter()
            .map(|&(v, s)| (vars[v].name.clone(), vars[v].states[s].clone()))
            .collect(),
    })
}

/// Parses `VAR=state,...` against the network and answers the query.
pub fn query_report_from_text(net: &Network, target: &str, evidence: &str) -> Result<QueryReport> {
    let e = Evidence::parse(net.variables(), evidence)?;
    query_report(net, target, &e)
}

impl QueryReport {
    /// The compact JSON object (one line).
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("reports serialize")
    }

    /// Human-readable rendering, e.g.
    ///
    /// ```text
    /// P(Contact | Action=grasp, Shape=circle, Size=big)
    ///   short  0.990000
    ///   long   0.010000
    /// log P(evidence) = -3.912023
    /// ```
    pub fn to_text(&self) -> String {
        let given = if self.evidence.is_empty() {
            String::new()
        } else {
            let parts: Vec<String> = self
                .evidence
                .iter()
                .map(|(v, s)| format!("{v}={s}"))
                .collect();
            format!(" | {}", parts.join(", "))
        };
        let mut out = format!("P({}{given})\n", self.target);
        let width = self
            .states
            .iter()
            .map(|s| s.chars().count())
            .max()
            .unwrap_or(0);
        for (s, p) in self.states.iter().zip(&self.probabilities) {
            out.push_str(&format!("  {s:<width$}  {p:.6}\n"));
        }
        out.push_str(&format!("log P(evidence) = {:.6}\n", self.log_evidence));
        out
    }
}
