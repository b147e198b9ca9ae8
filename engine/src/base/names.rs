//! Names: what may name a stage, a kind, a file or an experiment, and the nearest valid name
//! to suggest when one is mistyped.

use std::path::{Component, Path};

/// Whether `s` matches `[a-z][a-z0-9_]*` (stage names, kind names, param and matrix keys).
pub fn is_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some('a'..='z'))
        && chars.all(|c| matches!(c, 'a'..='z' | '0'..='9' | '_'))
}

/// Whether `s` can name a metric: `.`-separated parts of `[A-Za-z0-9_-]`, at most 200
/// characters (`steps`, `fig9.worst_mean_within`; a matrix stage's summaries add `.mean`).
/// Metric names reach the run record, `exp show` and archives, so nothing that could break a
/// line or a table enters.
pub fn is_metric_name(s: &str) -> bool {
    s.len() <= 200
        && s.split('.').all(|p| {
            !p.is_empty()
                && p.chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        })
}

/// Whether `s` can name a block of a lock: a stage name, or a sweep group
/// `experiments.NAME` (see [`is_experiment_name`]).
pub fn is_lock_block_name(s: &str) -> bool {
    is_identifier(s)
        || s.strip_prefix("experiments.")
            .is_some_and(|n| is_experiment_name(n) && !n.contains('/'))
}

/// Whether `s` is a plain file name that cannot leave its directory.
pub fn is_plain_file_name(s: &str) -> bool {
    !s.is_empty()
        && s != "."
        && s != ".."
        && !s.contains(['/', '\\', '\0'])
        && (cfg!(unix) || plain_components(s))
}

/// Whether `s` is one normal path component (on Unix, a name without `/` other than `.` and
/// `..` always is: only another platform's prefixes need the walk; a stage kind's outputs are
/// checked at every start, so the walk is skipped where it cannot say no).
fn plain_components(s: &str) -> bool {
    Path::new(s).components().count() == 1
        && matches!(Path::new(s).components().next(), Some(Component::Normal(_)))
}

/// Whether `name` can name an experiment: one or two `/`-separated parts (a sweep member is
/// `SWEEP/MEMBER`), each of `[A-Za-z0-9._=,+~-]`, not starting with `.` and at most 100
/// characters, and not `baseline` (which names the pipeline as written).
pub fn is_experiment_name(name: &str) -> bool {
    let parts: Vec<&str> = name.split('/').collect();
    name != "baseline"
        && parts.len() <= 2
        && parts.iter().all(|p| {
            !p.is_empty()
                && p.len() <= 100
                && !p.starts_with('.')
                && p.chars().all(|c| {
                    c.is_ascii_alphanumeric()
                        || matches!(c, '.' | '_' | '=' | ',' | '+' | '~' | '-')
                })
        })
}

/// The candidate closest to `name` by edit distance, if within a third of its length (at
/// least 2 edits) or if one is a prefix of the other.
pub fn nearest<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    let mut best: Option<(usize, &'a str)> = None;
    for c in candidates {
        let d = edit_distance(name, c);
        if best.is_none_or(|(bd, _)| d < bd) {
            best = Some((d, c));
        }
    }
    let (d, c) = best?;
    let limit = (name.chars().count().max(c.chars().count()) / 3).max(2);
    (d <= limit || c.starts_with(name) || name.starts_with(c)).then_some(c)
}

/// ` (did you mean `NAME`?)` for the candidate [`nearest`] to `name`, or nothing: the hint
/// every "no such name" message ends with.
pub fn did_you_mean<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> String {
    nearest(name, candidates)
        .map(|c| format!(" (did you mean `{c}`?)"))
        .unwrap_or_default()
}

/// Levenshtein distance over chars.
pub fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut cur = vec![0; b.len() + 1];
    for (i, ca) in a.chars().enumerate() {
        cur[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != *cb);
            cur[j + 1] = sub.min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_file_names_without_the_component_walk_are_the_walks() {
        let parts = [
            "", ".", "..", "a", "b.txt", "/", "\\", "\0", " ", "C:", "~", "é", "-",
        ];
        for a in parts {
            for b in parts {
                for c in parts {
                    let s = format!("{a}{b}{c}");
                    let walk = !s.is_empty()
                        && s != "."
                        && s != ".."
                        && !s.contains(['/', '\\', '\0'])
                        && plain_components(&s);
                    assert_eq!(is_plain_file_name(&s), walk, "{s:?}");
                }
            }
        }
    }

    #[test]
    fn identifiers() {
        assert!(is_identifier("fig9_trial"));
        assert!(is_identifier("a"));
        for bad in ["", "9a", "A", "a-b", "a.b", "_a", "a b", "é"] {
            assert!(!is_identifier(bad), "{bad}");
        }
    }

    #[test]
    fn metric_and_lock_block_names() {
        for good in ["steps", "fig9.worst_mean_within", "exp1-a.n", "A_b"] {
            assert!(is_metric_name(good), "{good}");
        }
        for bad in ["", "a..b", ".a", "a.", "a b", "a\nb", "a:b", "é"] {
            assert!(!is_metric_name(bad), "{bad}");
        }
        assert!(is_lock_block_name("fig9_trial"));
        assert!(is_lock_block_name("experiments.eta_sensitivity"));
        for bad in [
            "",
            "experiments.",
            "a\nb",
            "experiments.a b",
            "table1:",
            "experiments.a/b",
        ] {
            assert!(!is_lock_block_name(bad), "{bad}");
        }
    }

    #[test]
    fn file_names_cannot_escape() {
        assert!(is_plain_file_name("table1.md"));
        for bad in ["", ".", "..", "../x", "a/b", "/etc/passwd", "a\\b"] {
            assert!(!is_plain_file_name(bad), "{bad}");
        }
    }

    #[test]
    fn edit_distance_by_hand() {
        assert_eq!(edit_distance("", ""), 0);
        assert_eq!(edit_distance("lern", "learn"), 1);
        assert_eq!(edit_distance("kitten", "sitting"), 3);
        assert_eq!(edit_distance("abc", ""), 3);
    }

    #[test]
    fn nearest_suggests_typos_only() {
        let names = ["learn", "combine", "random_vector"];
        assert_eq!(nearest("lern", names), Some("learn"));
        assert_eq!(nearest("random_vec", names), Some("random_vector"));
        assert_eq!(nearest("zzzzzzzz", names), None);
        assert_eq!(did_you_mean("lern", names), " (did you mean `learn`?)");
        assert_eq!(did_you_mean("zzzzzzzz", names), "");
    }
}
