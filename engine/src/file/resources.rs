//! Resources of a stage: how many CPUs and GPUs it uses, its memory and time limit, and for
//! SLURM the partition, account, QOS, node constraint, further sbatch options, how many
//! instances one job runs and how a job killed for memory or time is retried (`resources:` in
//! the pipeline file, `--partition/--account/--time/--mem/--chunk` on the command line).
//!
//! They decide where and how work runs, never what it computes, so they are part of no cache
//! key and never appear in the lock. `cpus` is also what the local executor counts against
//! `-j`. Values are checked here, when the plan is built, so that a typo is reported with its
//! position before anything is submitted.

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
    /// CPUs one instance uses: slots of `-j` locally, `--cpus-per-task` on SLURM.
    pub cpus: Option<usize>,
    /// GPUs per job (`--gres=gpu:N`); ignored by the local executor.
    pub gpus: Option<usize>,
    /// SLURM quality of service (`--qos`).
    pub qos: Option<String>,
    /// SLURM node features (`--constraint`), e.g. `avx2&skylake`.
    pub constraint: Option<String>,
    /// Further sbatch options, each `--name` or `--name=value` (see [`parse_extra`]).
    pub extra: Vec<String>,
    /// Resubmission of a job that SLURM killed for its memory or time limit.
    pub retries: Option<Retries>,
}

/// `retries: {count: N, mem_factor: F, time_factor: F}`: a job that ended OUT_OF_MEMORY (or
/// TIMEOUT) is submitted again, at most `count` times, with its memory (or time limit)
/// multiplied by the factor each time; the instances it finished are kept.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Retries {
    pub count: u32,
    pub mem_factor: f64,
    pub time_factor: f64,
}

// The factors are checked finite (never NaN), so equality is an equivalence.
impl Eq for Retries {}

/// The keys of a `resources:` block.
pub const KEYS: &[&str] = &[
    "partition",
    "account",
    "time",
    "mem",
    "chunk",
    "cpus",
    "gpus",
    "qos",
    "constraint",
    "extra",
    "retries",
];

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
            cpus: self.cpus.or(defaults.cpus),
            gpus: self.gpus.or(defaults.gpus),
            qos: self.qos.clone().or_else(|| defaults.qos.clone()),
            constraint: self
                .constraint
                .clone()
                .or_else(|| defaults.constraint.clone()),
            extra: if self.extra.is_empty() {
                defaults.extra.clone()
            } else {
                self.extra.clone()
            },
            retries: self.retries.or(defaults.retries),
        }
    }

    /// CPUs one instance uses (1 unless `cpus:` says otherwise).
    pub fn cpus_or_one(&self) -> usize {
        self.cpus.unwrap_or(1).max(1)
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
            "chunk" => self.chunk = Some(positive("chunk", "instances per job", v)?),
            "cpus" => self.cpus = Some(positive("cpus", "CPUs per instance", v)?),
            "gpus" => {
                self.gpus = Some(
                    v.as_u64()
                        .filter(|&n| n <= 64)
                        .map(|n| n as usize)
                        .ok_or_else(|| {
                            format!("gpus: expected a whole number of GPUs (0-64), found {v}")
                        })?,
                )
            }
            "qos" => self.qos = Some(parse_name("qos", &text()?)?),
            "constraint" => self.constraint = Some(parse_constraint(&text()?)?),
            "extra" => self.extra = parse_extra(v)?,
            "retries" => self.retries = Some(parse_retries(v)?),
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

/// A positive integer (`what`: what it counts, for the message).
fn positive(key: &str, what: &str, v: &Value) -> Result<usize, String> {
    v.as_u64()
        .filter(|&n| (1..=100_000).contains(&n))
        .map(|n| n as usize)
        .ok_or_else(|| format!("{key}: expected a positive integer ({what}), found {v}"))
}

/// A SLURM node-feature expression: feature names joined by `&`, `|`, `,`, with `[`, `]`,
/// `(`, `)`, `*` and counts; nothing a shell or a batch script would read specially.
pub fn parse_constraint(s: &str) -> Result<String, String> {
    let ok = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "_-.&|,[]()*:".contains(c));
    if ok {
        Ok(s.to_string())
    } else {
        Err(format!(
            "constraint: `{s}` is not a SLURM feature expression (feature names joined by `&`, `|` or `,`)"
        ))
    }
}

/// sbatch options `extra:` may not set: the executor sets them itself (where the job's files
/// go, its name, its shape), or they would replace the batch script or make sbatch wait.
const RESERVED_SBATCH: &[&str] = &[
    "job-name",
    "output",
    "error",
    "chdir",
    "nodes",
    "ntasks",
    "cpus-per-task",
    "parsable",
    "wrap",
    "wait",
    "array",
    "export-file",
    "input",
    "test-only",
    "partition",
    "account",
    "time",
    "mem",
    "qos",
    "constraint",
    "gres",
    "gpus",
    "usage",
    "help",
    "version",
];

/// The sbatch long options `extra:` may name (sbatch(1) of SLURM 21-24, less
/// [`RESERVED_SBATCH`]).
const SBATCH_OPTIONS: &[&str] = &[
    "acctg-freq",
    "batch",
    "bb",
    "bbf",
    "begin",
    "clusters",
    "cluster-constraint",
    "comment",
    "container",
    "contiguous",
    "core-spec",
    "cores-per-socket",
    "cpu-freq",
    "cpus-per-gpu",
    "deadline",
    "delay-boot",
    "dependency",
    "distribution",
    "exclude",
    "exclusive",
    "export",
    "extra",
    "get-user-env",
    "gid",
    "gpu-bind",
    "gpu-freq",
    "gpus-per-node",
    "gpus-per-socket",
    "gpus-per-task",
    "gres-flags",
    "hint",
    "hold",
    "ignore-pbs",
    "kill-on-invalid-dep",
    "licenses",
    "mail-type",
    "mail-user",
    "mcs-label",
    "mem-bind",
    "mem-per-cpu",
    "mem-per-gpu",
    "mincpus",
    "network",
    "nice",
    "no-kill",
    "no-requeue",
    "nodefile",
    "nodelist",
    "ntasks-per-core",
    "ntasks-per-gpu",
    "ntasks-per-node",
    "ntasks-per-socket",
    "open-mode",
    "overcommit",
    "oversubscribe",
    "power",
    "prefer",
    "priority",
    "profile",
    "propagate",
    "quiet",
    "reboot",
    "requeue",
    "reservation",
    "signal",
    "sockets-per-node",
    "spread-job",
    "switches",
    "thread-spec",
    "threads-per-core",
    "time-min",
    "tmp",
    "tres-bind",
    "tres-per-task",
    "uid",
    "use-min-nodes",
    "verbose",
    "wckey",
    "wait-all-nodes",
];

/// `extra:`: a list of sbatch long options, each `--name` or `--name=value`, whose name
/// sbatch knows and the executor does not set itself; a value holds no control characters.
pub fn parse_extra(v: &Value) -> Result<Vec<String>, String> {
    let Value::Array(items) = v else {
        return Err(format!(
            "extra: expected a list of sbatch options (`[\"--exclusive\", \"--nice=10\"]`), found {v}"
        ));
    };
    let mut out = Vec::new();
    for item in items {
        let Value::String(opt) = item else {
            return Err(format!(
                "extra: expected an sbatch option as a string, found {item}"
            ));
        };
        let Some(body) = opt.strip_prefix("--") else {
            return Err(format!(
                "extra: `{opt}` is not a long sbatch option; write it as `--name` or `--name=value`"
            ));
        };
        let (name, value) = match body.split_once('=') {
            Some((n, v)) => (n, Some(v)),
            None => (body, None),
        };
        if RESERVED_SBATCH.contains(&name) {
            return Err(format!(
                "extra: `--{name}` is set by the executor or by a key of `resources:` (cpus, gpus, mem, time, partition, account, qos, constraint); it cannot be given in `extra:`"
            ));
        }
        if !SBATCH_OPTIONS.contains(&name) {
            return Err(format!(
                "extra: unknown sbatch option `--{name}` (see `man sbatch`; the executor passes only options it knows)"
            ));
        }
        if value.is_some_and(|v| v.chars().any(char::is_control)) {
            return Err(format!(
                "extra: the value of `--{name}` holds a control character"
            ));
        }
        out.push(opt.clone());
    }
    Ok(out)
}

/// `retries: {count: N, mem_factor: F, time_factor: F}` (factors default to 2, and are at
/// least 1).
pub fn parse_retries(v: &Value) -> Result<Retries, String> {
    let Value::Object(map) = v else {
        return Err(format!(
            "retries: expected `{{count: N, mem_factor: F, time_factor: F}}`, found {v}"
        ));
    };
    let mut r = Retries {
        count: 1,
        mem_factor: 2.0,
        time_factor: 2.0,
    };
    for (k, x) in map {
        let factor = || {
            x.as_f64()
                .filter(|f| f.is_finite() && (1.0..=100.0).contains(f))
                .ok_or_else(|| format!("retries: {k}: expected a number from 1 to 100, found {x}"))
        };
        match k.as_str() {
            "count" => {
                r.count = x
                    .as_u64()
                    .filter(|&n| n <= 10)
                    .map(|n| n as u32)
                    .ok_or_else(|| {
                        format!("retries: count: expected 0 to 10 resubmissions, found {x}")
                    })?
            }
            "mem_factor" => r.mem_factor = factor()?,
            "time_factor" => r.time_factor = factor()?,
            other => {
                return Err(format!(
                    "retries: unknown key `{other}` (valid: count, mem_factor, time_factor)"
                ));
            }
        }
    }
    Ok(r)
}

/// `mem` (as [`parse_mem`] writes it) times `factor`, rounded up to whole megabytes.
pub fn scale_mem(mem: &str, factor: f64) -> String {
    let (num, unit) = match mem.char_indices().last() {
        Some((i, c)) if c.is_ascii_alphabetic() => (&mem[..i], c),
        _ => (mem, 'M'),
    };
    let per_unit = match unit {
        'K' => 1.0 / 1024.0,
        'G' => 1024.0,
        'T' => 1024.0 * 1024.0,
        _ => 1.0,
    };
    let mb = num.parse::<f64>().unwrap_or(0.0) * per_unit * factor;
    format!("{}M", mb.ceil().max(1.0) as u64)
}

/// A time limit (as [`parse_time`] accepts it) times `factor`, as whole minutes.
pub fn scale_time(time: &str, factor: f64) -> String {
    let (days, rest) = match time.split_once('-') {
        Some((d, r)) => (d.parse::<f64>().unwrap_or(0.0), r),
        None => (0.0, time),
    };
    let p: Vec<f64> = rest.split(':').map(|x| x.parse().unwrap_or(0.0)).collect();
    // Without days: minutes, MM:SS, HH:MM:SS; with days: D-HH, D-HH:MM, D-HH:MM:SS.
    let seconds = match (days > 0.0 || time.contains('-'), p.as_slice()) {
        (false, [m]) => m * 60.0,
        (false, [m, s]) => m * 60.0 + s,
        (false, [h, m, s]) | (true, [h, m, s]) => h * 3600.0 + m * 60.0 + s,
        (true, [h]) => h * 3600.0,
        (true, [h, m]) => h * 3600.0 + m * 60.0,
        _ => 0.0,
    } + days * 86400.0;
    format!("{}", (seconds * factor / 60.0).ceil().max(1.0) as u64)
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
            r.set("cpu", &json!(2))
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

    #[test]
    fn cpus_gpus_qos_constraint() {
        let mut r = Resources::default();
        assert_eq!(r.cpus_or_one(), 1);
        r.set("cpus", &json!(4)).unwrap();
        r.set("gpus", &json!(1)).unwrap();
        r.set("qos", &json!("normal")).unwrap();
        r.set("constraint", &json!("avx2&[rack1|rack2]")).unwrap();
        assert_eq!((r.cpus_or_one(), r.gpus), (4, Some(1)));
        assert!(r.set("cpus", &json!(0)).unwrap_err().contains("positive"));
        assert!(r.set("cpus", &json!(1.5)).unwrap_err().contains("positive"));
        assert!(r.set("gpus", &json!(-1)).unwrap_err().contains("GPUs"));
        assert!(r.set("constraint", &json!("a;b")).is_err());
        assert!(r.set("qos", &json!("a b")).is_err());
    }

    #[test]
    fn extra_sbatch_options_are_known_and_not_the_executors_own() {
        let ok = parse_extra(&json!(["--exclusive", "--nice=10", "--mail-type=END"])).unwrap();
        assert_eq!(ok.len(), 3);
        let e = parse_extra(&json!(["--frobnicate=1"])).unwrap_err();
        assert!(e.contains("unknown sbatch option `--frobnicate`"), "{e}");
        let e = parse_extra(&json!(["--output=/etc/x"])).unwrap_err();
        assert!(e.contains("set by the executor"), "{e}");
        let e = parse_extra(&json!(["--wrap=id"])).unwrap_err();
        assert!(e.contains("`--wrap`"), "{e}");
        assert!(
            parse_extra(&json!(["-N2"]))
                .unwrap_err()
                .contains("long sbatch option")
        );
        assert!(parse_extra(&json!("--exclusive")).is_err());
        assert!(
            parse_extra(&json!(["--comment=a\nb"]))
                .unwrap_err()
                .contains("control")
        );
    }

    #[test]
    fn retries_and_scaling() {
        let r = parse_retries(&json!({"count": 2, "mem_factor": 1.5})).unwrap();
        assert_eq!((r.count, r.mem_factor, r.time_factor), (2, 1.5, 2.0));
        assert!(parse_retries(&json!({"count": 11})).is_err());
        assert!(parse_retries(&json!({"mem_factor": 0.5})).is_err());
        assert!(
            parse_retries(&json!({"tries": 1}))
                .unwrap_err()
                .contains("valid: count")
        );
        assert!(parse_retries(&json!(3)).is_err());
        assert_eq!(scale_mem("100", 2.0), "200M");
        assert_eq!(scale_mem("1G", 1.5), "1536M");
        assert_eq!(scale_mem("500K", 1.0), "1M");
        assert_eq!(scale_time("30", 2.0), "60");
        assert_eq!(scale_time("1:30", 2.0), "3");
        assert_eq!(scale_time("1:00:00", 1.5), "90");
        assert_eq!(scale_time("1-0", 1.0), "1440");
        assert_eq!(scale_time("1-1:30", 1.0), "1530");
    }
}
