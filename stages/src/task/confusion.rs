//! The recognition stage's confusion matrix (`recognition.confusion`, `confusion.csv`) lifted
//! to the task's actions, as the replacement weights of Fig. 9's `confusion` error model:
//! a demonstrated primitive is mistaken for the primitives the recogniser confuses it with,
//! in proportion to how often it did, on the slot where the demonstrator acted.

use figures::parse_csv;
use taskmodel::Task;

/// Counts `[true][recognised]` over the network's action states, from one condition and
/// evidence of `confusion.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct RecognitionConfusion {
    /// Network action names, in the CSV's column order.
    pub actions: Vec<String>,
    pub counts: Vec<Vec<f64>>,
}

impl RecognitionConfusion {
    /// Reads the rows of `condition` and `evidence` (e.g. `external_view`,
    /// `effects_and_object`) from the CSV `condition,evidence,true_action,
    /// recognised_<action>...,n,error`.
    pub fn from_csv(text: &str, condition: &str, evidence: &str) -> Result<Self, String> {
        let rows = parse_csv(text).map_err(|e| e.to_string())?;
        let header = rows.first().ok_or("the confusion table is empty")?;
        let col = |name: &str| {
            header
                .iter()
                .position(|h| h == name)
                .ok_or_else(|| format!("no column `{name}` (columns: {})", header.join(", ")))
        };
        let (c, e, t) = (col("condition")?, col("evidence")?, col("true_action")?);
        let recognised: Vec<(usize, String)> = header
            .iter()
            .enumerate()
            .filter_map(|(i, h)| Some((i, h.strip_prefix("recognised_")?.to_string())))
            .collect();
        if recognised.is_empty() {
            return Err("no `recognised_<action>` columns".into());
        }
        let actions: Vec<String> = recognised.iter().map(|(_, a)| a.clone()).collect();
        let mut counts = vec![None; actions.len()];
        for (line, r) in rows.iter().enumerate().skip(1) {
            if r.get(c).map(String::as_str) != Some(condition)
                || r.get(e).map(String::as_str) != Some(evidence)
            {
                continue;
            }
            let truth = r
                .get(t)
                .ok_or_else(|| format!("row {line}: no true action"))?;
            let k = actions.iter().position(|a| a == truth).ok_or_else(|| {
                format!("row {line}: true action `{truth}` has no `recognised_{truth}` column")
            })?;
            let row: Result<Vec<f64>, String> = recognised
                .iter()
                .map(|(i, a)| {
                    let cell = r.get(*i).map(String::as_str).unwrap_or("");
                    cell.parse::<f64>()
                        .ok()
                        .filter(|v| v.is_finite() && *v >= 0.0)
                        .ok_or_else(|| {
                            format!("row {line}: `recognised_{a}` = `{cell}` is not a count")
                        })
                })
                .collect();
            counts[k] = Some(row?);
        }
        let missing: Vec<&str> = actions
            .iter()
            .zip(&counts)
            .filter(|(_, c)| c.is_none())
            .map(|(a, _)| a.as_str())
            .collect();
        if !missing.is_empty() {
            return Err(format!(
                "no row for condition `{condition}`, evidence `{evidence}`, true action {}",
                missing.join(", ")
            ));
        }
        Ok(RecognitionConfusion {
            actions,
            counts: counts.into_iter().flatten().collect(),
        })
    }

    /// `weights[a][b]` over the task's actions: the count of `a`'s primitive recognised as
    /// `b`'s when both act on the same slot and the primitives differ, else 0.
    pub fn task_weights(&self, task: &Task) -> Result<Vec<Vec<f64>>, String> {
        let index: Vec<usize> = task
            .primitives()
            .iter()
            .map(|p| {
                self.actions
                    .iter()
                    .position(|a| *a == p.network_action)
                    .ok_or_else(|| {
                        format!(
                            "the confusion table has no action `{}` (task primitive {}); it has {}",
                            p.network_action,
                            p.name,
                            self.actions.join(", ")
                        )
                    })
            })
            .collect::<Result<_, _>>()?;
        let actions = task.actions();
        Ok(actions
            .iter()
            .map(|a| {
                actions
                    .iter()
                    .map(|b| {
                        if b.slot == a.slot && b.primitive != a.primitive {
                            self.counts[index[a.primitive]][index[b.primitive]]
                        } else {
                            0.0
                        }
                    })
                    .collect()
            })
            .collect())
    }
}
