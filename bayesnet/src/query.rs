//! The command-line face of inference: `pipeline query --network FILE --target
//! VAR [--evidence VAR=state,...] [--json]` prints the posterior of the target
//! and the log probability of the evidence, as text or as the JSON object
//! `{"target", "states", "probabilities", "log_evidence"}`; `pipeline query
//! --batch FILE.json` answers a list of queries (see [`parse_batch`]) with one
//! such object per line. Both use [`PrunedInference`], which touches only the
//! part of the network a query needs.

use serde::{Deserialize, Serialize};

use crate::dataset::find_variable;
use crate::error::{Error, Result, join_names};
use crate::jtree::{Evidence, JunctionTree};
use crate::network::Network;
use crate::ve::PrunedInference;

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
    let t = crate::dataset::find_variable(net.variables(), target, " (query target)")?;
    report_pruned(&PrunedInference::new(net), t, evidence)
}

/// Answers one query by pruned variable elimination.
pub fn report_pruned(
    engine: &PrunedInference<'_>,
    target: usize,
    evidence: &Evidence,
) -> Result<QueryReport> {
    let vars = engine.network().variables();
    let answer = engine.query(target, evidence)?;
    Ok(QueryReport {
        target: vars[target].name.clone(),
        states: vars[target].states.clone(),
        probabilities: answer.posterior,
        log_evidence: answer.log_evidence,
        evidence: evidence
            .items()
            .iter()
            .map(|&(v, s)| (vars[v].name.clone(), vars[v].states[s].clone()))
            .collect(),
    })
}

/// One entry of a batch file, resolved against the network.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BatchQuery {
    pub target: usize,
    pub evidence: Evidence,
}

/// Parses a batch file: a JSON array of objects `{"target": "VAR",
/// "evidence": {"VAR": "state", ...}}` (`evidence` optional). Every entry is
/// checked before any is answered; an error names the origin, the 0-based
/// query index and the field.
pub fn parse_batch(net: &Network, text: &str, origin: &str) -> Result<Vec<BatchQuery>> {
    let bad = |message: String| Error::InvalidConfig(format!("{origin}: {message}"));
    let value: serde_json::Value = serde_json::from_str(text).map_err(|source| Error::Json {
        origin: origin.to_string(),
        source,
    })?;
    let serde_json::Value::Array(items) = value else {
        return Err(bad(
            "a batch must be a JSON array of {\"target\": \"VAR\", \"evidence\": {\"VAR\": \"state\"}} objects"
                .into(),
        ));
    };
    let vars = net.variables();
    let mut out = Vec::with_capacity(items.len());
    for (i, item) in items.iter().enumerate() {
        let serde_json::Value::Object(obj) = item else {
            return Err(bad(format!(
                "query {i}: must be an object with fields \"target\" and \"evidence\", got {item}"
            )));
        };
        if let Some(k) = obj.keys().find(|k| *k != "target" && *k != "evidence") {
            return Err(bad(format!(
                "query {i}: unknown field \"{k}\" (valid fields: target, evidence)"
            )));
        }
        let target = match obj.get("target") {
            Some(serde_json::Value::String(t)) => find_variable(vars, t, "")
                .map_err(|e| bad(format!("query {i}, field target: {e}")))?,
            Some(other) => {
                return Err(bad(format!(
                    "query {i}, field target: must be a variable name (a string), got {other}"
                )));
            }
            None => return Err(bad(format!("query {i}: missing field \"target\""))),
        };
        let mut evidence = Evidence::none();
        match obj.get("evidence") {
            None | Some(serde_json::Value::Null) => {}
            Some(serde_json::Value::Object(ev)) => {
                for (name, state) in ev {
                    let field = format!("query {i}, field evidence.{name}");
                    let v =
                        find_variable(vars, name, "").map_err(|e| bad(format!("{field}: {e}")))?;
                    let serde_json::Value::String(state) = state else {
                        return Err(bad(format!(
                            "{field}: must be a state name (a string), got {state}; valid states: {}",
                            join_names(&vars[v].states)
                        )));
                    };
                    let s = vars[v]
                        .require_state(state, "")
                        .map_err(|e| bad(format!("{field}: {e}")))?;
                    evidence
                        .insert(v, s)
                        .map_err(|_| bad(format!("{field}: the variable is given twice")))?;
                }
            }
            Some(other) => {
                return Err(bad(format!(
                    "query {i}, field evidence: must be an object {{\"VAR\": \"state\", ...}}, got {other}"
                )));
            }
        }
        out.push(BatchQuery { target, evidence });
    }
    Ok(out)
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
