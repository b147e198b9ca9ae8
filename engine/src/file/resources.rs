//! Cluster resources of a stage: the SLURM partition and account its jobs use, their time
//! limit and memory, and how many instances one job runs (`resources:` in the pipeline file,
//! `--partition/--account/--time/--mem/--chunk` on the command line).
//!
//! They decide where and how work runs, never what it computes, so they are part of no cache
//! key and never appear in the lock. Values are checked here, when the plan is built, so that
//! a typo is reported with its position before anything is submitted.

use serde_json::Value;

/// Where and how a stage's jobs run; unset fields fall back to the command line's defaults,
/// and then to the cluster's.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Resources {
    pub partition: Option<String>,
    pub account: Option<String>,
    /// A SLURM time limit: "30" (minutes), "MM:SS", "HH:MM:SS", "D-HH", "D-HH:MM", "D-HH:MM:SS".
    pub time: Option<String>,
    /// Memory per job: a number of megabytes, or with a unit: "500M", "4G".
    pub mem: Option<String>,
    /// Instances per job (a matrix stage is split into jobs of this many).
    pub chunk: Option<usize>,
}

/// The keys of a `resources:` block.
pub const KEYS: &[&str] = &["partition", "account", "time", "mem", "chunk"];

impl Resources {
    /// `self`, with every unset field taken from `defaults`.
    pub fn or(&self, defaults: &Resources) -> Resources {
        Resources {
            partition: self
                .partition
                .clone()
                .or_else(|| defaults.partition.clone()),
            account: self.account.clone().or_else(|| defaults.account.clone()),
            time: self.time.clone().or_else(|| defaults.time.clone()),
            mem: self.mem.clone().or_else(|| defaults.mem.clone()),
            chunk: self.chunk.or(defaults.chunk),
        }
    }

    /// Sets one field from a pipeline-file value; the error says what would be valid.
    pub fn set(&mut self, key: &str, v: &Value) -> Result<(), String> {
        let text = || match v {
            Value::String(s) => Ok(s.clone()),
            Value::Number(n) => Ok(n.to_string()),
            other => Err(format!("expected a string, found {other}")),
        };
        match key {
            "partition" => self.partition = Some(parse_name("partition", &text()?)?),
            "account" => self.account = Some(parse_name("account", &text()?)?),
            "time" => self.time = Some(parse_time(&text()?)?),
            "mem" => self.mem = Some(parse_mem(&text()?)?),
            "chunk" => {
                self.chunk = Some(
                    v.as_u64()
                        .filter(|&n| n >= 1)
                        .map(|n| n as usize)
                        .ok_or_else(|| {
                            format!(
                                "chunk: expected a positive integer (instances per job), found {v}"
                            )
                        })?,
                )
            }
            other => {
                return Err(format!(
                    "unknown resource `{other}` (valid: {})",
                    KEYS.join(", ")
                ));
            }
        }
        Ok(())
    }
}

/// A partition or account name (several partitions separated by commas are allowed).
pub fn parse_name(what: &str, s: &str) -> Result<String, String> {
    let ok = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.' | ','));
    if ok {
        Ok(s.to_string())
    } else {
        Err(format!(
            "{what}: `{s}` is not a SLURM {what} name (letters, digits, `_`, `-`, `.`; several separated by `,`)"
        ))
    }
}

/// A SLURM time limit (see [`Resources::time`]).
pub fn parse_time(s: &str) -> Result<String, String> {
    let bad = || {
        format!(
            "time: `{s}` is not a SLURM time limit; write minutes (`30`), `MM:SS`, `HH:MM:SS`, `D-HH`, `D-HH:MM` or `D-HH:MM:SS`"
        )
    };
    let digits = |p: &str| !p.is_empty() && p.len() <= 6 && p.bytes().all(|b| b.is_ascii_digit());
    let (days, rest) = match s.split_once('-') {
        Some((d, r)) => (Some(d), r),
        None => (None, s),
    };
    let parts: Vec<&str> = rest.split(':').collect();
    // Without days: minutes, MM:SS or HH:MM:SS; with days: D-HH, D-HH:MM or D-HH:MM:SS.
    let ok = days.is_none_or(digits)
        && (1..=3).contains(&parts.len())
        && parts.iter().all(|p| digits(p));
    if ok { Ok(s.to_string()) } else { Err(bad()) }
}

/// Memory per job (see [`Resources::mem`]).
pub fn parse_mem(s: &str) -> Result<String, String> {
    let (num, unit) = match s.char_indices().last() {
        Some((i, c)) if c.is_ascii_alphabetic() => (&s[..i], Some(c.to_ascii_uppercase())),
        _ => (s, None),
    };
    let ok = !num.is_empty()
        && num.len() <= 12
        && num.bytes().all(|b| b.is_ascii_digit())
        && unit.is_none_or(|u| matches!(u, 'K' | 'M' | 'G' | 'T'));
    if ok {
        Ok(format!(
            "{num}{}",
            unit.map(String::from).unwrap_or_default()
        ))
    } else {
        Err(format!(
            "mem: `{s}` is not a memory size; write megabytes (`2048`) or a number with K, M, G or T (`500M`, `4G`)"
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn time_limits_in_every_slurm_form_and_nothing_else() {
        for ok in [
            "1",
            "30",
            "10:00",
            "1:00:00",
            "2-0",
            "2-12",
            "2-12:30",
            "2-12:30:00",
        ] {
            assert_eq!(parse_time(ok).as_deref(), Ok(ok), "{ok}");
        }
        for bad in [
            "",
            "1h",
            "1:2:3:4",
            "-1",
            "1-",
            "a-1",
            "1-2:3:4:5",
            "1.5",
            " 1",
            "1:",
        ] {
            let e = parse_time(bad).unwrap_err();
            assert!(e.contains("HH:MM:SS"), "{bad}: {e}");
        }
    }

    #[test]
    fn memory_sizes() {
        assert_eq!(parse_mem("2048").unwrap(), "2048");
        assert_eq!(parse_mem("500m").unwrap(), "500M");
        assert_eq!(parse_mem("4G").unwrap(), "4G");
        for bad in ["", "G", "4GB", "4.5G", "-1", "4X", "1 G"] {
            assert!(parse_mem(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn names_cannot_carry_shell_or_script_syntax() {
        assert!(parse_name("partition", "gpu,cpu-long").is_ok());
        for bad in ["", "a b", "a;b", "a\nb", "$(x)", "'a'"] {
            assert!(parse_name("partition", bad).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn set_and_fallback() {
        let mut r = Resources::default();
        r.set("time", &json!(5)).unwrap();
        r.set("mem", &json!("1G")).unwrap();
        r.set("chunk", &json!(10)).unwrap();
        assert!(r.set("chunk", &json!(0)).unwrap_err().contains("positive"));
        assert!(
            r.set("cpus", &json!(2))
                .unwrap_err()
                .contains("valid: partition")
        );
        assert!(
            r.set("partition", &json!([1]))
                .unwrap_err()
                .contains("expected a string")
        );
        let d = Resources {
            partition: Some("debug".into()),
            time: Some("60".into()),
            ..Default::default()
        };
        let m = r.or(&d);
        assert_eq!(m.partition.as_deref(), Some("debug"));
        assert_eq!(m.time.as_deref(), Some("5"), "the stage's own value wins");
        assert_eq!(m.chunk, Some(10));
    }
}
