//! The warning `pipeline run` gives when a stage's `env:` lists a variable whose name looks
//! like a secret (`*TOKEN*`, `*SECRET*`, `*PASSWORD*`, `*KEY*`).
//!
//! `env:` is for values that change results: each value enters the cache key and the lock
//! as a digest, the same in every clone (a salt per workspace would re-key every clone). A
//! digest of a short or guessable value is no secret: anyone with the lock can try values
//! until one matches. So a secret belongs in a variable that never enters the key, not under
//! `env:`; the docs (docs/guide/limits.md) say what the digest does and does not protect.

use crate::plan::Plan;

/// Parts of a variable name that mark it as a secret.
const SECRET_MARKS: [&str; 4] = ["TOKEN", "SECRET", "PASSWORD", "KEY"];

/// Whether an environment variable's name looks like it holds a secret.
pub fn looks_secret(name: &str) -> bool {
    let upper = name.to_ascii_uppercase();
    SECRET_MARKS.iter().any(|m| upper.contains(m))
}

/// One warning per stage of `stages` whose `env:` param lists secret-looking names.
pub fn secret_env_warnings(plan: &Plan, stages: &[usize]) -> Vec<String> {
    let mut out = Vec::new();
    for &s in stages {
        let st = &plan.stages[s];
        let Some(inst) = plan.instances.get(st.instances.start) else {
            continue;
        };
        let Some(env) = inst.params.get("env").and_then(|e| e.as_object()) else {
            continue;
        };
        let secret: Vec<&str> = env
            .keys()
            .map(String::as_str)
            .filter(|n| looks_secret(n))
            .collect();
        if !secret.is_empty() {
            out.push(format!(
                "warning: stage `{}` lists {} under `env:`: a value there enters the lock as an \
                 unsalted digest, which anyone with the lock can test guesses against; pass \
                 secrets in a variable that is not part of the key (see docs/guide/limits.md)",
                st.name,
                secret.join(", ")
            ));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn secret_looking_names() {
        for s in [
            "GITHUB_TOKEN",
            "aws_secret_access_key",
            "DB_PASSWORD",
            "API_KEY",
            "KEYRING",
        ] {
            assert!(looks_secret(s), "{s}");
        }
        for s in ["MPLBACKEND", "LANG", "OMP_NUM_THREADS"] {
            assert!(!looks_secret(s), "{s}");
        }
    }
}
