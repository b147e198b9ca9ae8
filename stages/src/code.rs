//! Code identity: which code each stage kind runs, so that the engine puts a digest of it in
//! every cache key and a change of that code reruns exactly the stages that run it.
//!
//! A kind's code is two parts, both digested at build time by `build.rs`:
//! - its adapter: the file of `stages/src` that defines it and every file of `stages/src`
//!   that one reaches through `super::`/`crate::` paths (found by reading the sources);
//! - the science crates it runs, declared below (`src/` and `Cargo.toml` of each). The rule
//!   for the list: every crate whose functions the kind calls, directly or through adapter
//!   helpers. A crate only named for its types by a file the adapter reaches (the report reads
//!   Table I's summary type, not BIRL) does not count; a test checks that every crate the
//!   kind's own file names is declared.
//!
//! Dependency versions (`Cargo.lock`) are not part of it: after an upgrade that changes
//! results, bump the kinds' `VERSION` (or `pipeline run --force`).

/// Kind name → the science crates it runs.
pub const KIND_CRATES: &[(&str, &[&str])] = &[
    ("simulate_trials", &["robotworld", "bayesnet", "figures"]),
    ("discretize", &["robotworld", "bayesnet", "figures"]),
    (
        "import_trials",
        &["bayesnet", "robotworld", "figures", "archive"],
    ),
    ("learn_affordances", &["bayesnet", "robotworld", "figures"]),
    ("update_affordances", &["bayesnet", "robotworld", "figures"]),
    ("recognition", &["bayesnet", "robotworld", "figures"]),
    ("recognition_point", &["bayesnet", "robotworld", "figures"]),
    (
        "recognition_sensitivity",
        &["bayesnet", "robotworld", "figures"],
    ),
    (
        "record_demonstrations",
        &["bayesnet", "robotworld", "taskmodel", "figures", "archive"],
    ),
    (
        "import_demonstrations",
        &["bayesnet", "robotworld", "taskmodel", "figures", "archive"],
    ),
    ("extract_transitions", &["bayesnet", "taskmodel", "figures"]),
    ("table1", &["irl", "taskmodel", "figures"]),
    ("fig9_trial", &["irl", "taskmodel", "figures"]),
    ("fig9", &["figures"]),
    ("fig9_models", &["figures"]),
    ("imitate", &["irl", "taskmodel", "figures"]),
    ("undemonstrated", &["irl", "taskmodel", "figures"]),
    ("held_out", &["irl", "taskmodel", "figures"]),
    ("experimentation_run", &["irl", "taskmodel", "figures"]),
    ("experimentation", &["figures"]),
    (
        "experimentation_network_run",
        &["irl", "taskmodel", "bayesnet", "figures"],
    ),
    ("experimentation_compare", &["figures"]),
    ("fig7", &["taskmodel", "figures", "archive"]),
    ("report", &["figures"]),
    ("sweep_summary", &["figures"]),
    ("robustness", &["figures"]),
];

include!(concat!(env!("OUT_DIR"), "/code_digests.rs"));

/// The code of kind `name` as (component, hex digest) pairs, if `build.rs` knows it.
pub fn of(name: &str) -> Option<&'static [(&'static str, &'static str)]> {
    KIND_CODE.iter().find(|(k, _)| *k == name).map(|(_, c)| *c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_registered_kind_has_its_code() {
        let mut reg = engine::Registry::new();
        crate::register(&mut reg);
        for name in reg.names() {
            let code = of(name).unwrap_or_else(|| panic!("kind `{name}` is not in KIND_CRATES"));
            assert!(
                code.iter().any(|(c, _)| c.starts_with("stages/src/")),
                "{name}: {code:?}"
            );
            assert_eq!(reg.get(name).unwrap().code(), code, "{name}");
        }
        for (name, _) in KIND_CRATES {
            assert!(
                reg.get(name).is_some(),
                "`{name}` is declared but not registered"
            );
        }
    }

    #[test]
    fn the_crates_a_kind_file_names_are_declared() {
        // For every file that defines kinds: the science crates it names (`crate::` paths)
        // are declared by at least one of its kinds.
        for (file, kinds, named) in KIND_FILES {
            let declared: Vec<&str> = KIND_CRATES
                .iter()
                .filter(|(k, _)| kinds.contains(k))
                .flat_map(|(_, c)| c.iter().copied())
                .collect();
            for c in *named {
                assert!(
                    declared.contains(c),
                    "{file} names `{c}::` but none of its kinds {kinds:?} declares it in KIND_CRATES"
                );
            }
        }
    }

    #[test]
    fn digests_are_hex_and_distinct_per_component() {
        for (_, code) in KIND_CODE {
            for (c, d) in *code {
                assert_eq!(d.len(), 64, "{c}");
                assert!(d.bytes().all(|b| b.is_ascii_hexdigit()), "{c}");
            }
        }
        // table1 runs BIRL; the report does not.
        let t = of("table1").unwrap();
        assert!(t.iter().any(|(c, _)| *c == "irl"));
        assert!(!of("report").unwrap().iter().any(|(c, _)| *c == "irl"));
        assert!(
            of("report")
                .unwrap()
                .iter()
                .any(|(c, _)| *c == "stages/src/task/table1.rs")
        );
    }
}
