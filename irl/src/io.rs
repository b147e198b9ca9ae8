//! The `pipeline birl --mdp FILE.json --demos FILE.json` face: reads and validates the MDP
//! file and the demonstration file, runs PolicyWalk with `ChaCha8Rng::seed_from_u64(seed)`,
//! and renders the result as a serde report (for `--json`) or as text: the MAP reward and
//! its policy, and the posterior mean of the chain's rewards past `burn_in`; the chain's
//! samples on request ([`run_files_with_samples`], [`samples_csv`]). Every error names the
//! file and the field or pair at fault. Both formats are documented in `irl/README.md`.

use crate::birl::{BirlConfig, BirlError, Samples, policy_walk};
use crate::mdp::{Mdp, MdpError};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::Path;
use thiserror::Error;

/// Actions whose Q-value is within this of the best are listed as optimal in the report
/// (a tolerance for ties that are exact in exact arithmetic; docs/modelling.md).
pub const OPTIMAL_SET_TOL: f64 = 1e-6;

/// A problem with the input files; the message starts with the file name.
#[derive(Debug, Error)]
pub enum InputError {
    #[error("cannot read {file}: {source}")]
    Read {
        file: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{file}: {message}")]
    Json { file: String, message: String },
    #[error("{file}:{line}:{column}: unknown field `{field}`; the accepted fields are {}", ACCEPTED_FIELDS.join(", "))]
    UnknownField {
        file: String,
        line: usize,
        column: usize,
        field: String,
    },
    #[error("{file}: {field}: {message}")]
    Field {
        file: String,
        field: &'static str,
        message: String,
    },
    #[error("{file}: {field}: {source}")]
    Mdp {
        file: String,
        /// `p` or `P`, as the file spells the tensor.
        field: &'static str,
        #[source]
        source: MdpError,
    },
    #[error("{file}: {source}")]
    Birl {
        file: String,
        #[source]
        source: BirlError,
    },
}

/// The MDP file as written; every field but the tensor (`p`, or `P` as the paper writes
/// it) is optional.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct MdpFile {
    p: Vec<Vec<Vec<f64>>>,
    /// Proposals before the chain's rewards count towards the posterior mean and samples.
    #[serde(default)]
    burn_in: usize,
    #[serde(default = "default_gamma")]
    gamma: f64,
    eta: Option<f64>,
    rmax: Option<f64>,
    delta: Option<f64>,
    steps: Option<usize>,
    #[serde(default)]
    seed: u64,
    #[serde(default)]
    refine_map: bool,
    states: Option<Vec<String>>,
    actions: Option<Vec<String>>,
}

/// Every field an MDP file may have, as a message lists them (the tensor under either
/// spelling); kept beside [`MdpFile`], whose fields these are.
pub const ACCEPTED_FIELDS: [&str; 12] = [
    "p",
    "P",
    "burn_in",
    "gamma",
    "eta",
    "rmax",
    "delta",
    "steps",
    "seed",
    "refine_map",
    "states",
    "actions",
];

/// The first key of the MDP file's top-level object that is no field of [`MdpFile`], with
/// its line and column (serde's own message would list `p` but not `P`, and the value it
/// reads has lost the position). Text that is not a JSON object passes: the parse says why.
fn unknown_field(file: &str, text: &str) -> Result<(), InputError> {
    use serde::de::{Deserializer as _, Error as _, IgnoredAny, MapAccess, Visitor};
    use std::cell::RefCell;
    /// Reads the keys; the first unknown one is kept in the cell (serde_json's error then
    /// says where it stopped).
    struct Keys<'c>(&'c RefCell<Option<String>>);
    impl<'de> Visitor<'de> for Keys<'_> {
        type Value = ();
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("a JSON object")
        }
        fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
            while let Some(key) = map.next_key::<String>()? {
                if !ACCEPTED_FIELDS.contains(&key.as_str()) {
                    *self.0.borrow_mut() = Some(key);
                    return Err(A::Error::custom("unknown field"));
                }
                map.next_value::<IgnoredAny>()?;
            }
            Ok(())
        }
    }
    let unknown = RefCell::new(None);
    let Err(e) = serde_json::Deserializer::from_str(text).deserialize_map(Keys(&unknown)) else {
        return Ok(());
    };
    let Some(field) = unknown.into_inner() else {
        return Ok(());
    };
    // serde_json stands at the key's closing quote; point at its opening one.
    let column = e.column().saturating_sub(field.chars().count() + 1).max(1);
    Err(InputError::UnknownField {
        file: file.to_string(),
        line: e.line(),
        column,
        field,
    })
}

/// Discount used when the MDP file gives none (docs/modelling.md, BIRL settings).
pub const DEFAULT_GAMMA: f64 = 0.9;

fn default_gamma() -> f64 {
    DEFAULT_GAMMA
}

/// A validated MDP file: the MDP, the sampler settings, the seed and optional names.
#[derive(Debug, Clone, PartialEq)]
pub struct BirlProblem {
    pub mdp: Mdp,
    pub config: BirlConfig,
    pub seed: u64,
    pub state_names: Option<Vec<String>>,
    pub action_names: Option<Vec<String>>,
    /// The name the file gave the tensor (`p` or `P`), for messages.
    pub tensor_field: &'static str,
}

/// What `pipeline birl` prints (`--json` serializes this struct, fields in this order).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BirlReport {
    /// The MAP reward, one value per state.
    pub map_reward: Vec<f64>,
    /// Its greedy optimal policy (first-index tie-break), one action index per state.
    pub policy: Vec<usize>,
    /// Every action within [`OPTIMAL_SET_TOL`] of the best, per state.
    pub optimal_actions: Vec<Vec<usize>>,
    /// Mean of the chain's rewards after each proposal past `burn_in` (absent when the
    /// chain has no step past it, e.g. `steps` 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub posterior_mean: Option<Vec<f64>>,
    pub acceptance_rate: f64,
    /// Log-likelihood of the demonstration under `map_reward`.
    pub log_likelihood: f64,
    pub steps: usize,
    #[serde(default)]
    pub burn_in: usize,
    pub seed: u64,
    pub gamma: f64,
    pub eta: f64,
    pub rmax: f64,
    pub delta: f64,
    pub refine_map: bool,
    pub n_pairs: usize,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub state_names: Option<Vec<String>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub action_names: Option<Vec<String>>,
}

fn read(path: &Path) -> Result<String, InputError> {
    std::fs::read_to_string(path).map_err(|source| InputError::Read {
        file: path.display().to_string(),
        source,
    })
}

/// Parses and validates an MDP file's text; `file` is the name used in messages.
pub fn parse_mdp(file: &str, text: &str) -> Result<BirlProblem, InputError> {
    let json_error = |message: String| InputError::Json {
        file: file.to_string(),
        message,
    };
    let mut value: serde_json::Value =
        serde_json::from_str(text).map_err(|e| json_error(e.to_string()))?;
    // The paper writes the tensor P; accept either spelling, never both.
    let tensor_field = match value.as_object_mut() {
        Some(object) => match (object.contains_key("p"), object.remove("P")) {
            (true, Some(_)) => {
                return Err(InputError::Field {
                    file: file.to_string(),
                    field: "P",
                    message: "the transition tensor is given twice, as `p` and as `P`; keep one"
                        .into(),
                });
            }
            (false, Some(tensor)) => {
                object.insert("p".into(), tensor);
                "P"
            }
            (true, None) => "p",
            (false, None) => {
                return Err(json_error(
                    "missing field `p`: the transition tensor [action][state][next state] (also accepted as `P`)"
                        .into(),
                ));
            }
        },
        None => {
            return Err(json_error(format!(
                "expected a JSON object with the transition tensor `p`, got {}",
                short(&value)
            )));
        }
    };
    unknown_field(file, text)?;
    let raw: MdpFile = serde_json::from_value(value).map_err(|e| json_error(e.to_string()))?;
    if !(0.0..1.0).contains(&raw.gamma) {
        return Err(InputError::Field {
            file: file.to_string(),
            field: "gamma",
            message: format!("expected a number in [0, 1), got {}", raw.gamma),
        });
    }
    let mdp = Mdp::new(raw.gamma, raw.p).map_err(|source| InputError::Mdp {
        file: file.to_string(),
        field: tensor_field,
        source,
    })?;
    let steps = raw.steps.unwrap_or(BirlConfig::default().steps);
    if raw.burn_in > 0 && raw.burn_in >= steps {
        return Err(InputError::Field {
            file: file.to_string(),
            field: "burn_in",
            message: format!(
                "{} proposals skipped of {steps}; expected burn_in < steps",
                raw.burn_in
            ),
        });
    }
    let defaults = BirlConfig::default();
    let config = BirlConfig {
        eta: raw.eta.unwrap_or(defaults.eta),
        rmax: raw.rmax.unwrap_or(defaults.rmax),
        delta: raw.delta.unwrap_or(defaults.delta),
        steps,
        refine_map: raw.refine_map,
        burn_in: raw.burn_in,
        posterior_mean: steps > raw.burn_in,
        ..defaults
    };
    config.validate().map_err(|source| InputError::Birl {
        file: file.to_string(),
        source,
    })?;
    let check_names = |names: &Option<Vec<String>>, field, expected: usize, what| match names {
        Some(names) if names.len() != expected => Err(InputError::Field {
            file: file.to_string(),
            field,
            message: format!(
                "{} names given, expected one per {what} ({expected})",
                names.len()
            ),
        }),
        _ => Ok(()),
    };
    check_names(&raw.states, "states", mdp.n_states(), "state")?;
    check_names(&raw.actions, "actions", mdp.n_actions(), "action")?;
    Ok(BirlProblem {
        mdp,
        config,
        seed: raw.seed,
        state_names: raw.states,
        action_names: raw.actions,
        tensor_field,
    })
}

/// Parses a demonstration file's text (`[[state, action], ...]`) and checks every index
/// against the MDP's sizes.
pub fn parse_demos(
    file: &str,
    text: &str,
    n_states: usize,
    n_actions: usize,
) -> Result<Vec<(usize, usize)>, InputError> {
    let json_error = |message: String| InputError::Json {
        file: file.to_string(),
        message,
    };
    let value: serde_json::Value =
        serde_json::from_str(text).map_err(|e| json_error(e.to_string()))?;
    let items = value.as_array().ok_or_else(|| {
        json_error(format!(
            "expected a JSON array of [state, action] pairs, got {}",
            short(&value)
        ))
    })?;
    let mut demos = Vec::with_capacity(items.len());
    for (pair, item) in items.iter().enumerate() {
        let indices = item
            .as_array()
            .filter(|a| a.len() == 2)
            .and_then(|a| Some((a[0].as_u64()?, a[1].as_u64()?)));
        let Some((state, action)) = indices else {
            return Err(json_error(format!(
                "pair {pair}: expected [state, action] with two non-negative integers, got {}",
                short(item)
            )));
        };
        let (state, action) = (state as usize, action as usize);
        let birl_error = |source| InputError::Birl {
            file: file.to_string(),
            source,
        };
        if state >= n_states {
            return Err(birl_error(BirlError::DemoState {
                pair,
                state,
                n_states,
            }));
        }
        if action >= n_actions {
            return Err(birl_error(BirlError::DemoAction {
                pair,
                action,
                n_actions,
            }));
        }
        demos.push((state, action));
    }
    Ok(demos)
}

/// A JSON value shortened for an error message.
fn short(value: &serde_json::Value) -> String {
    let text = value.to_string();
    if text.chars().count() <= 60 {
        text
    } else {
        format!("{}...", text.chars().take(57).collect::<String>())
    }
}

/// Runs BIRL on a parsed problem: `ChaCha8Rng::seed_from_u64(problem.seed)`.
pub fn run(problem: &BirlProblem, demos: &[(usize, usize)]) -> Result<BirlReport, BirlError> {
    run_with_samples(problem, demos, false).map(|(report, _)| report)
}

/// [`run`], also returning the chain's rewards after every proposal past `burn_in` when
/// `keep_samples` (the same chain: keeping samples draws no random number).
pub fn run_with_samples(
    problem: &BirlProblem,
    demos: &[(usize, usize)],
    keep_samples: bool,
) -> Result<(BirlReport, Option<Samples>), BirlError> {
    let mut rng = ChaCha8Rng::seed_from_u64(problem.seed);
    let config = BirlConfig {
        keep_samples: keep_samples && problem.config.steps > problem.config.burn_in,
        ..problem.config.clone()
    };
    let result = policy_walk(&problem.mdp, demos, &config, &mut rng)?;
    let report = BirlReport {
        optimal_actions: result.map_q.optimal_action_sets(OPTIMAL_SET_TOL),
        posterior_mean: result.posterior_mean,
        map_reward: result.map_reward,
        policy: result.map_policy,
        acceptance_rate: result.acceptance_rate,
        log_likelihood: result.map_log_likelihood,
        steps: config.steps,
        burn_in: config.burn_in,
        seed: problem.seed,
        gamma: problem.mdp.gamma(),
        eta: config.eta,
        rmax: config.rmax,
        delta: config.delta,
        refine_map: config.refine_map,
        n_pairs: demos.len(),
        state_names: problem.state_names.clone(),
        action_names: problem.action_names.clone(),
    };
    Ok((report, result.samples))
}

/// Reads both files, validates them, and runs BIRL: the whole `pipeline birl` command.
pub fn run_files(mdp_path: &Path, demos_path: &Path) -> Result<BirlReport, InputError> {
    run_files_with_samples(mdp_path, demos_path, false).map(|(report, _)| report)
}

/// [`run_files`], with the chain's samples when `keep_samples` (see [`run_with_samples`]).
pub fn run_files_with_samples(
    mdp_path: &Path,
    demos_path: &Path,
    keep_samples: bool,
) -> Result<(BirlReport, Option<Samples>), InputError> {
    let (problem, demos) = load_files(mdp_path, demos_path)?;
    run_with_samples(&problem, &demos, keep_samples).map_err(|source| InputError::Birl {
        file: mdp_path.display().to_string(),
        source,
    })
}

/// Reads and validates both files of [`run_files`] without running anything.
pub fn load_files(
    mdp_path: &Path,
    demos_path: &Path,
) -> Result<(BirlProblem, Vec<(usize, usize)>), InputError> {
    let mdp_file = mdp_path.display().to_string();
    let problem = parse_mdp(&mdp_file, &read(mdp_path)?)?;
    let demos = parse_demos(
        &demos_path.display().to_string(),
        &read(demos_path)?,
        problem.mdp.n_states(),
        problem.mdp.n_actions(),
    )?;
    Ok((problem, demos))
}

/// The chain's samples as CSV: a header `proposal,<state names or r0, r1, ...>`, then one
/// row per proposal past `burn_in` (numbered from `burn_in + 1`), shortest round-trip floats.
pub fn samples_csv(samples: &Samples, burn_in: usize, state_names: Option<&[String]>) -> String {
    let quote = |s: &str| {
        if s.contains([',', '"', '\n', '\r']) {
            format!("\"{}\"", s.replace('"', "\"\""))
        } else {
            s.to_string()
        }
    };
    let mut out = String::from("proposal");
    for x in 0..samples.n_states() {
        out.push(',');
        match state_names {
            Some(names) => out.push_str(&quote(&names[x])),
            None => {
                let _ = write!(out, "r{x}");
            }
        }
    }
    out.push('\n');
    for (i, reward) in samples.iter().enumerate() {
        let _ = write!(out, "{}", burn_in + i + 1);
        for v in reward {
            let _ = write!(out, ",{v}");
        }
        out.push('\n');
    }
    out
}

impl BirlReport {
    fn state_label(&self, x: usize) -> String {
        self.state_names
            .as_ref()
            .map_or_else(|| x.to_string(), |names| names[x].clone())
    }

    fn action_label(&self, a: usize) -> String {
        self.action_names
            .as_ref()
            .map_or_else(|| a.to_string(), |names| names[a].clone())
    }

    /// Pretty JSON with a trailing newline (deterministic: fixed field order).
    pub fn to_json(&self) -> String {
        let mut text = serde_json::to_string_pretty(self).unwrap_or_default();
        text.push('\n');
        text
    }

    /// A table of the MAP reward and policy per state, then the chain's summary.
    pub fn to_text(&self) -> String {
        let n = self.map_reward.len();
        let mut out = String::new();
        let _ = writeln!(
            out,
            "BIRL (PolicyWalk MAP): {n} states, {} pairs; gamma {}, eta {}, rmax {}, delta {}, {} steps, seed {}{}",
            self.n_pairs,
            self.gamma,
            self.eta,
            self.rmax,
            self.delta,
            self.steps,
            self.seed,
            if self.refine_map { ", refined MAP" } else { "" }
        );
        let labels: Vec<String> = (0..n).map(|x| self.state_label(x)).collect();
        let width = labels
            .iter()
            .map(|l| l.chars().count())
            .max()
            .unwrap_or(0)
            .max(5);
        let mean = self.posterior_mean.as_deref();
        let _ = writeln!(
            out,
            "{:<width$}  {:>7}  {}{:<8}  optimal actions (within {OPTIMAL_SET_TOL:e})",
            "state",
            "reward",
            if mean.is_some() { "   mean  " } else { "" },
            "policy"
        );
        for (x, label) in labels.iter().enumerate() {
            let set: Vec<String> = self.optimal_actions[x]
                .iter()
                .map(|&a| self.action_label(a))
                .collect();
            let mean_cell = mean.map_or(String::new(), |m| format!("{:>7.3}  ", m[x]));
            let _ = writeln!(
                out,
                "{label:<width$}  {:>7.3}  {mean_cell}{:<8}  {}",
                self.map_reward[x],
                self.action_label(self.policy[x]),
                set.join(", ")
            );
        }
        if mean.is_some() {
            let _ = writeln!(
                out,
                "reward: the MAP (best visited{}); mean: the posterior mean over the {} proposals past burn-in {}",
                if self.refine_map { ", refined" } else { "" },
                self.steps - self.burn_in,
                self.burn_in
            );
        }
        let _ = writeln!(
            out,
            "acceptance rate {:.3}; log-likelihood of the demonstration {:.4}",
            self.acceptance_rate, self.log_likelihood
        );
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TWO_STATES: &str =
        r#"{"p": [[[1, 0], [0, 1]], [[0, 1], [1, 0]]], "steps": 500, "seed": 7}"#;

    #[test]
    fn parses_minimal_file_with_defaults() {
        let problem = parse_mdp("m.json", r#"{"p": [[[1.0]]]}"#).unwrap();
        assert_eq!(problem.mdp.gamma(), 0.9);
        // The posterior mean is always reported; everything else is the library default.
        assert_eq!(
            problem.config,
            BirlConfig {
                posterior_mean: true,
                ..BirlConfig::default()
            }
        );
        assert_eq!(problem.seed, 0);
        let problem = parse_mdp("m.json", TWO_STATES).unwrap();
        assert_eq!((problem.config.steps, problem.seed), (500, 7));
    }

    #[test]
    fn mdp_errors_name_file_and_field() {
        let cases = [
            (
                r#"{"p": [[[0.5, 0.4], [0, 1]]]}"#,
                "m.json: p: P[action 0][state 0] sums to 0.9",
            ),
            (
                r#"{"p": [[[1]]], "gamma": 1.5}"#,
                "m.json: gamma: expected a number in [0, 1), got 1.5",
            ),
            (
                "{\"p\": [[[1]]],\n  \"gama\": 0.5}",
                "m.json:2:3: unknown field `gama`; the accepted fields are p, P, burn_in, gamma, \
                 eta, rmax, delta, steps, seed, refine_map, states, actions",
            ),
            (
                r#"{"p": [[[1]]], "eta": -1}"#,
                "m.json: BIRL setting `eta` = -1",
            ),
            (
                r#"{"p": [[[1]]], "states": ["a", "b"]}"#,
                "m.json: states: 2 names given, expected one per state (1)",
            ),
            (
                r#"{"p": [[[1, 0], [0, 1]], [[1, 0]]]}"#,
                "m.json: p: P[action 1] has 1 rows, expected 2",
            ),
            (r#"{"gamma": 0.5}"#, "m.json: missing field `p`"),
            ("{", "m.json: EOF while parsing"),
        ];
        for (text, expected) in cases {
            let message = parse_mdp("m.json", text).unwrap_err().to_string();
            assert!(
                message.starts_with(expected),
                "{message:?} should start with {expected:?}"
            );
        }
    }

    #[test]
    fn demo_errors_name_file_and_pair() {
        let ok = parse_demos("d.json", "[[0, 1], [1, 0]]", 2, 2).unwrap();
        assert_eq!(ok, vec![(0, 1), (1, 0)]);
        let cases = [
            (
                "[[0, 0], [1, 1], [0, 1], [1, 7]]",
                "d.json: pair 3: action 7 out of range 0..2",
            ),
            ("[[5, 0]]", "d.json: pair 0: state 5 out of range 0..2"),
            (
                "[[0, 0], [1]]",
                "d.json: pair 1: expected [state, action] with two non-negative integers, got [1]",
            ),
            ("[[0, -1]]", "d.json: pair 0: expected [state, action]"),
            ("[[0, 1.5]]", "d.json: pair 0: expected [state, action]"),
            (
                r#"{"pairs": []}"#,
                "d.json: expected a JSON array of [state, action] pairs",
            ),
        ];
        for (text, expected) in cases {
            let message = parse_demos("d.json", text, 2, 2).unwrap_err().to_string();
            assert!(
                message.starts_with(expected),
                "{message:?} should start with {expected:?}"
            );
        }
    }

    #[test]
    fn report_round_trips_and_renders() {
        let mut problem = parse_mdp("m.json", TWO_STATES).unwrap();
        problem.action_names = Some(vec!["stay".into(), "move".into()]);
        let demos = [(0, 1), (1, 0), (1, 0)];
        let report = run(&problem, &demos).unwrap();
        assert_eq!(
            report,
            run(&problem, &demos).unwrap(),
            "same seed, same report"
        );
        // Demonstrated: move from 0, stay in 1 -- the MAP policy reproduces it.
        assert_eq!(report.policy, vec![1, 0]);
        let json = report.to_json();
        let back: BirlReport = serde_json::from_str(&json).unwrap();
        assert_eq!(back, report);
        let keys: Vec<&str> = json
            .lines()
            .filter_map(|l| l.trim().strip_prefix('"')?.split('"').next())
            .filter(|k| {
                [
                    "map_reward",
                    "policy",
                    "acceptance_rate",
                    "log_likelihood",
                    "steps",
                    "seed",
                ]
                .contains(k)
            })
            .collect();
        assert_eq!(
            keys,
            [
                "map_reward",
                "policy",
                "acceptance_rate",
                "log_likelihood",
                "steps",
                "seed"
            ]
        );
        let text = report.to_text();
        assert!(text.contains("500 steps, seed 7"), "{text}");
        assert!(text.lines().nth(2).unwrap().contains("move"), "{text}");
    }

    #[test]
    fn the_tensor_may_be_called_p_or_capital_p_but_not_both() {
        let upper = parse_mdp("m.json", r#"{"P": [[[1, 0], [0, 1]], [[0, 1], [1, 0]]]}"#).unwrap();
        let lower = parse_mdp(
            "m.json",
            &TWO_STATES.replace(r#", "steps": 500, "seed": 7"#, ""),
        )
        .unwrap();
        assert_eq!(upper.mdp, lower.mdp);
        assert_eq!((upper.tensor_field, lower.tensor_field), ("P", "p"));
        let both = parse_mdp("m.json", r#"{"p": [[[1]]], "P": [[[1]]]}"#).unwrap_err();
        assert_eq!(
            both.to_string(),
            "m.json: P: the transition tensor is given twice, as `p` and as `P`; keep one"
        );
        // A bad tensor is reported under the name the file used.
        let bad = parse_mdp("m.json", r#"{"P": [[[0.5, 0.4], [0, 1]]]}"#).unwrap_err();
        assert!(
            bad.to_string()
                .starts_with("m.json: P: P[action 0][state 0] sums to 0.9"),
            "{bad}"
        );
        let none = parse_mdp("m.json", "[1, 2]").unwrap_err();
        assert!(
            none.to_string().contains("expected a JSON object"),
            "{none}"
        );
    }

    #[test]
    fn burn_in_must_leave_proposals() {
        let err = parse_mdp("m.json", r#"{"p": [[[1]]], "steps": 10, "burn_in": 10}"#)
            .unwrap_err()
            .to_string();
        assert_eq!(
            err,
            "m.json: burn_in: 10 proposals skipped of 10; expected burn_in < steps"
        );
    }

    #[test]
    fn posterior_mean_is_the_mean_of_the_samples_past_burn_in() {
        let text = TWO_STATES.replace(r#""seed": 7"#, r#""seed": 7, "burn_in": 100"#);
        let problem = parse_mdp("m.json", &text).unwrap();
        let demos = [(0, 1), (1, 0)];
        let (report, samples) = run_with_samples(&problem, &demos, true).unwrap();
        let samples = samples.expect("samples were requested");
        assert_eq!(samples.len(), 400, "500 steps, 100 of them burn-in");
        let mean = report.posterior_mean.clone().expect("a posterior mean");
        for x in 0..2 {
            let by_hand = samples.iter().map(|r| r[x]).sum::<f64>() / samples.len() as f64;
            assert!(
                (mean[x] - by_hand).abs() < 1e-12,
                "{} vs {by_hand}",
                mean[x]
            );
        }
        // Keeping samples changes nothing else: same chain, same report.
        assert_eq!(report, run(&problem, &demos).unwrap());
        let csv = samples_csv(&samples, 100, Some(&["a,b".to_string(), "c".to_string()]));
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines.len(), 401);
        assert_eq!(lines[0], r#"proposal,"a,b",c"#);
        assert!(lines[1].starts_with("101,"), "{}", lines[1]);
        let row: Vec<f64> = lines[400]
            .split(',')
            .skip(1)
            .map(|v| v.parse().unwrap())
            .collect();
        assert_eq!(row, samples.get(399));
        assert!(
            report
                .to_text()
                .contains("posterior mean over the 400 proposals")
        );
        // The JSON report carries the mean right after the optimal actions.
        let json = report.to_json();
        let at = |k: &str| json.find(&format!("\"{k}\"")).unwrap();
        assert!(
            at("optimal_actions") < at("posterior_mean")
                && at("posterior_mean") < at("acceptance_rate")
        );
    }

    #[test]
    fn run_files_reports_unreadable_file() {
        let err = run_files(Path::new("/nonexistent/m.json"), Path::new("d.json")).unwrap_err();
        assert!(
            err.to_string()
                .starts_with("cannot read /nonexistent/m.json")
        );
    }
}
