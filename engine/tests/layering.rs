//! The engine's layering: every file of `engine/src` lies in a phase folder, and a file
//! imports only from its own folder and the folders before it in the phase map. The phase
//! map is kept in one place, `src/lib.rs` (its `pub mod` lines, in order); this test reads it.
//!
//! An import is any `crate::` path in code (a `use crate::...` line, every item of a
//! `use crate::{...}` group however it is spread over lines, or a path inline such as
//! `crate::plan::Plan`) and any `super::` chain that climbs to the crate root. Comments,
//! doc comments, strings and character literals are not code. The checks:
//! - no import names a later phase (the message names the file, the line and the import);
//! - no import cycle between top-level folders;
//! - no file sits at the crate root but `lib.rs`, and every folder is in the phase map;
//! - inside the crate, paths go through the phase (`crate::kind::StageKind`), not the crate
//!   root's re-exports (`crate::StageKind`), so that each import's phase is plain;
//! - the engine's own kinds (`kinds/`) are plugged in through the registry like any other
//!   kind: no code outside `kinds/` names them, except tests.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// The phases, in order: the `pub mod NAME;` lines of lib.rs.
fn phases(lib: &str) -> Vec<String> {
    lib.lines()
        .filter_map(|l| l.trim().strip_prefix("pub mod "))
        .filter_map(|l| l.strip_suffix(';'))
        .map(str::to_string)
        .collect()
}

/// The source without comments, string literals and character literals (each replaced by
/// spaces, newlines kept, so that offsets and line numbers stay those of the source).
fn code_only(text: &str) -> String {
    let b: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(b.len());
    let mut i = 0;
    let blank = |out: &mut String, c: char| out.push(if c == '\n' { '\n' } else { ' ' });
    while i < b.len() {
        let c = b[i];
        let next = b.get(i + 1).copied();
        if c == '/' && next == Some('/') {
            while i < b.len() && b[i] != '\n' {
                blank(&mut out, b[i]);
                i += 1;
            }
        } else if c == '/' && next == Some('*') {
            let mut depth = 0;
            loop {
                if i >= b.len() {
                    break;
                }
                if b[i] == '/' && b.get(i + 1) == Some(&'*') {
                    depth += 1;
                    blank(&mut out, b[i]);
                    blank(&mut out, b[i + 1]);
                    i += 2;
                } else if b[i] == '*' && b.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    blank(&mut out, b[i]);
                    blank(&mut out, b[i + 1]);
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    blank(&mut out, b[i]);
                    i += 1;
                }
            }
        } else if c == 'r' && (next == Some('"') || next == Some('#')) && !ident_before(&b, i) {
            // A raw string: r"..." or r#"..."#.
            let mut j = i + 1;
            let mut hashes = 0;
            while b.get(j) == Some(&'#') {
                hashes += 1;
                j += 1;
            }
            if b.get(j) != Some(&'"') {
                out.push(c);
                i += 1;
                continue;
            }
            let end: Vec<char> = std::iter::once('"')
                .chain(std::iter::repeat_n('#', hashes))
                .collect();
            let mut k = j + 1;
            while k < b.len() && !b[k..].starts_with(&end) {
                k += 1;
            }
            let stop = (k + end.len()).min(b.len());
            for &ch in &b[i..stop] {
                blank(&mut out, ch);
            }
            i = stop;
        } else if c == '"' {
            blank(&mut out, c);
            i += 1;
            while i < b.len() && b[i] != '"' {
                if b[i] == '\\' && i + 1 < b.len() {
                    blank(&mut out, b[i]);
                    i += 1;
                }
                blank(&mut out, b[i]);
                i += 1;
            }
            if i < b.len() {
                blank(&mut out, b[i]);
                i += 1;
            }
        } else if c == '\'' && (next == Some('\\') || b.get(i + 2) == Some(&'\'')) {
            // A character literal ('"', '\'', '\\', 'x'); a lifetime ('a) is code.
            let mut j = i + 1;
            if b[j] == '\\' {
                j += 2;
            } else {
                j += 1;
            }
            while j < b.len() && b[j] != '\'' {
                j += 1;
            }
            let stop = (j + 1).min(b.len());
            for &ch in &b[i..stop] {
                blank(&mut out, ch);
            }
            i = stop;
        } else {
            out.push(c);
            i += 1;
        }
    }
    out
}

fn ident_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

fn ident_before(b: &[char], i: usize) -> bool {
    i > 0 && (ident_char(b[i - 1]) || b[i - 1] == '$')
}

/// The end (one past the closing brace) of the block whose `{` is the first at or after
/// `from`; None if there is none.
fn block_end(code: &str, from: usize) -> Option<(usize, usize)> {
    let open = from + code[from..].find('{')?;
    let mut depth = 0;
    for (k, ch) in code[open..].char_indices() {
        match ch {
            '{' => depth += 1,
            '}' => {
                depth -= 1;
                if depth == 0 {
                    return Some((open, open + k + 1));
                }
            }
            _ => {}
        }
    }
    Some((open, code.len()))
}

/// The byte ranges of `#[cfg(test)]` items (a test module, or a test-only function).
fn test_ranges(code: &str) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut from = 0;
    while let Some(at) = code[from..].find("#[cfg(test)]") {
        let start = from + at;
        let Some((_, end)) = block_end(code, start) else {
            break;
        };
        out.push((start, end));
        from = end;
    }
    out
}

/// The byte ranges of the bodies of inline modules (`mod tests { ... }`): a `super::` inside
/// one climbs one module more.
fn inline_modules(code: &str) -> Vec<(usize, usize)> {
    let chars: Vec<char> = code.chars().collect();
    let mut out = Vec::new();
    for (at, _) in code.match_indices("mod ") {
        if ident_before(&chars, code[..at].chars().count()) {
            continue;
        }
        let rest = &code[at + 4..];
        let Some((len, _)) = leading_ident(rest).map(|(o, id)| (o + id.len(), id)) else {
            continue;
        };
        if !rest[len..].trim_start().starts_with('{') {
            continue; // `mod name;`: a file of its own
        }
        if let Some(range) = block_end(code, at + 4 + len) {
            out.push(range);
        }
    }
    out
}

/// One `crate::` path (or `super::` chain to the root) in a file.
#[derive(Debug, Clone)]
struct Import {
    line: usize,
    /// The first segment after the crate root: a phase, or a re-exported name.
    target: String,
    in_test: bool,
}

/// The identifier at the start of `s` (after spaces), with its offset in `s`, if any.
fn leading_ident(s: &str) -> Option<(usize, &str)> {
    let at = s.len() - s.trim_start().len();
    let rest = &s[at..];
    let end = rest.find(|c: char| !ident_char(c)).unwrap_or(rest.len());
    (end > 0).then(|| (at, &rest[..end]))
}

/// The first segment of each item of a `{...}` group, with its offset in `s` (`s` starts
/// after the `{`); top-level items only (`{a::{b, c}, d}` gives `a`, `d`).
fn group_heads(s: &str) -> Vec<(usize, &str)> {
    let mut heads = Vec::new();
    let mut depth = 0;
    let mut item_start = 0;
    let mut ends = Vec::new();
    for (k, ch) in s.char_indices() {
        match ch {
            '{' => depth += 1,
            '}' if depth == 0 => {
                ends.push((item_start, k));
                break;
            }
            '}' => depth -= 1,
            ',' if depth == 0 => {
                ends.push((item_start, k));
                item_start = k + 1;
            }
            _ => {}
        }
    }
    for (from, to) in ends {
        if let Some((at, h)) = leading_ident(&s[from..to]) {
            heads.push((from + at, h));
        }
    }
    heads
}

/// The targets of the path that starts at `rest` (just after `crate::` or the last
/// `super::`), each with its offset in `rest`: one segment, or every item of a group.
fn targets(rest: &str) -> Vec<(usize, &str)> {
    let at = rest.len() - rest.trim_start().len();
    match rest[at..].strip_prefix('{') {
        Some(group) => group_heads(group)
            .into_iter()
            .map(|(o, h)| (at + 1 + o, h))
            .collect(),
        None => leading_ident(rest).into_iter().collect(),
    }
}

/// The crate-root paths of `code` (already without comments and literals) of the file
/// `rel` (relative to `src/`, `/`-separated).
fn imports(rel: &str, code: &str) -> Vec<Import> {
    // How deep the file's module is below the crate root (`plan/mod.rs` is 1,
    // `plan/sweep.rs` 2), for `super::` chains.
    let parts: Vec<&str> = rel.trim_end_matches(".rs").split('/').collect();
    let depth = if parts.last() == Some(&"mod") {
        parts.len() - 1
    } else {
        parts.len()
    };
    let tests = test_ranges(code);
    let inline = inline_modules(code);
    let chars: Vec<char> = code.chars().collect();
    let mut out = Vec::new();
    let mut push = |offset: usize, targets: Vec<(usize, &str)>| {
        for (o, t) in targets {
            let at = offset + o;
            out.push(Import {
                line: code[..at].matches('\n').count() + 1,
                target: t.to_string(),
                in_test: tests.iter().any(|&(a, b)| (a..b).contains(&at)),
            });
        }
    };
    for (offset, _) in code.match_indices("crate::") {
        let ci = code[..offset].chars().count();
        if ident_before(&chars, ci) {
            continue;
        }
        let start = offset + "crate::".len();
        push(start, targets(&code[start..]));
    }
    for (offset, _) in code.match_indices("super::") {
        let ci = code[..offset].chars().count();
        if ident_before(&chars, ci) || code[..offset].ends_with("super::") {
            continue;
        }
        let mut start = offset;
        let mut ups = 0;
        while code[start..].starts_with("super::") {
            ups += 1;
            start += "super::".len();
        }
        let nested = inline
            .iter()
            .filter(|&&(a, b)| (a..b).contains(&offset))
            .count();
        if ups < depth + nested {
            continue; // stays inside the file's own folder
        }
        push(start, targets(&code[start..]));
    }
    out
}

/// Every problem with the layering of `files` (path relative to `src/`, text), given the
/// phase map `phases` and the crate root's re-exported names.
fn problems(phases: &[String], files: &[(String, String)]) -> (Vec<String>, Edges) {
    let rank: BTreeMap<&str, usize> = phases
        .iter()
        .enumerate()
        .map(|(i, p)| (p.as_str(), i))
        .collect();
    let mut out = Vec::new();
    let mut edges = Edges::new();
    for (rel, text) in files {
        if rel == "lib.rs" {
            continue;
        }
        let Some((phase, _)) = rel.split_once('/') else {
            out.push(format!(
                "{rel}: a file at the crate root; every module lives in a phase folder"
            ));
            continue;
        };
        let Some(&own) = rank.get(phase) else {
            out.push(format!(
                "{rel}: folder `{phase}` is not in lib.rs's phase map ({})",
                phases.join(", ")
            ));
            continue;
        };
        let lines: Vec<&str> = text.lines().collect();
        let shown = |line: usize| lines.get(line - 1).map_or("", |l| l.trim());
        for imp in imports(rel, &code_only(text)) {
            let at = format!("{rel}:{}: `{}`", imp.line, shown(imp.line));
            let Some(&r) = rank.get(imp.target.as_str()) else {
                out.push(format!(
                    "{at}: `crate::{}` is not a phase; import it through its phase (e.g. `crate::kind::StageKind`, not the crate root's re-export)",
                    imp.target
                ));
                continue;
            };
            if r > own {
                out.push(format!(
                    "{at} imports `{}` (phase {} of the map), a later phase than `{phase}` (phase {}): move what it needs down, or this code up",
                    imp.target,
                    r + 1,
                    own + 1
                ));
            }
            if imp.target == "kinds" && phase != "kinds" && !imp.in_test {
                out.push(format!(
                    "{at}: names the engine's own kinds outside `kinds/`; they are plugged in through the registry like any other kind"
                ));
            }
            if r != own {
                *edges
                    .entry((phase.to_string(), imp.target.clone()))
                    .or_default() += 1;
            }
        }
    }
    out.extend(cycles(&edges));
    (out, edges)
}

/// Imports between top-level folders: (from, to) → how many.
type Edges = BTreeMap<(String, String), usize>;

/// Every import cycle between folders, each named once (`a -> b -> a`).
fn cycles(edges: &Edges) -> Vec<String> {
    let mut next: BTreeMap<&str, Vec<&str>> = BTreeMap::new();
    for (a, b) in edges.keys() {
        next.entry(a).or_default().push(b);
    }
    let mut found = BTreeSet::new();
    for start in next.keys() {
        // Depth-first paths from `start` back to it, through folders after it (so each cycle
        // is found from its smallest folder only).
        let mut stack = vec![vec![*start]];
        while let Some(path) = stack.pop() {
            let last = *path.last().unwrap_or(start);
            for &n in next.get(last).into_iter().flatten() {
                if n == *start {
                    let mut c = path.clone();
                    c.push(n);
                    found.insert(c.join(" -> "));
                } else if n > *start && !path.contains(&n) {
                    let mut p = path.clone();
                    p.push(n);
                    stack.push(p);
                }
            }
        }
    }
    found
        .into_iter()
        .map(|c| format!("import cycle between folders: {c}"))
        .collect()
}

/// Every `.rs` file under `dir`, as (path relative to `root` with `/`, text), sorted.
fn read_tree(root: &Path, dir: &Path, out: &mut Vec<(String, String)>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .expect("reading engine/src")
        .map(|e| e.expect("a directory entry").path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            read_tree(root, &p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            let rel = p
                .strip_prefix(root)
                .expect("under src")
                .components()
                .map(|c| c.as_os_str().to_string_lossy().into_owned())
                .collect::<Vec<_>>()
                .join("/");
            out.push((
                rel,
                std::fs::read_to_string(&p).expect("reading a source file"),
            ));
        }
    }
}

#[test]
fn every_import_points_to_an_earlier_phase() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let lib = std::fs::read_to_string(src.join("lib.rs")).expect("reading lib.rs");
    let phases = phases(&lib);
    assert!(phases.len() >= 8, "lib.rs declares the phases: {phases:?}");
    let mut files = Vec::new();
    read_tree(&src, &src, &mut files);
    let (problems, edges) = problems(&phases, &files);
    // The import graph between folders, for people (`cargo test -- --nocapture`).
    println!("imports between phase folders (from -> to: how many):");
    for ((a, b), n) in &edges {
        println!("  {a} -> {b}: {n}");
    }
    assert!(
        problems.is_empty(),
        "{} layering problem(s):\n{}",
        problems.len(),
        problems.join("\n")
    );
}

/// The checker on small made-up trees: what it must find and what it must not.
#[test]
fn the_checker_finds_upward_imports_cycles_and_strays() {
    let phases: Vec<String> = ["base", "kind", "kinds", "plan", "ops"]
        .map(String::from)
        .to_vec();
    let check = |files: &[(&str, &str)]| {
        let files: Vec<(String, String)> = files
            .iter()
            .map(|(p, t)| (p.to_string(), t.to_string()))
            .collect();
        problems(&phases, &files).0
    };
    // An upward import in a multi-line group, on its own line: named with file and line.
    let p = check(&[(
        "plan/x.rs",
        "use crate::{\n    base::a,\n    ops::run::Report,\n};\n",
    )]);
    assert_eq!(p.len(), 1, "{p:?}");
    assert!(
        p[0].starts_with("plan/x.rs:3: `ops::run::Report,` imports `ops`"),
        "{p:?}"
    );
    // Inline paths count, comments, doc comments and strings do not.
    let p = check(&[(
        "base/y.rs",
        "//! see crate::ops\n/// crate::plan::X\nfn f() { let s = \"crate::ops\"; let c = '\"'; crate::kind::g(); }\n",
    )]);
    assert_eq!(p.len(), 1, "{p:?}");
    assert!(p[0].starts_with("base/y.rs:3:"), "{p:?}");
    // Downward and same-folder imports are fine; super:: inside a folder is too.
    assert!(
        check(&[(
            "ops/run.rs",
            "use crate::base::x;\nuse crate::plan::{Plan, sweep::Sweep};\nuse super::status;\n"
        )])
        .is_empty()
    );
    // super:: inside an inline module of a folder's mod.rs stays in the folder.
    assert!(
        check(&[(
            "base/mod.rs",
            "pub fn f() {}\n#[cfg(test)]\nmod tests {\n    fn g() { super::f() }\n}\n"
        )])
        .is_empty()
    );
    // super:: that climbs to the crate root is an import like crate::.
    let p = check(&[("base/z.rs", "use super::super::ops::x;\n")]);
    assert!(p.iter().any(|m| m.contains("imports `ops`")), "{p:?}");
    // A cycle between folders is named (both edges are also reported on their own).
    let p = check(&[
        ("kind/a.rs", "use crate::plan::P;\n"),
        ("plan/b.rs", "use crate::kind::K;\n"),
    ]);
    assert!(
        p.iter()
            .any(|m| m == "import cycle between folders: kind -> plan -> kind"),
        "{p:?}"
    );
    // Root re-exports, stray root files and unknown folders.
    let p = check(&[
        ("plan/c.rs", "fn f(k: &dyn crate::StageKind) {}\n"),
        ("stray.rs", ""),
        ("misc/d.rs", ""),
    ]);
    assert_eq!(p.len(), 3, "{p:?}");
    // The engine's own kinds are named only by tests outside kinds/.
    let p = check(&[(
        "plan/e.rs",
        "use crate::kinds::command::NAME;\n#[cfg(test)]\nmod tests {\n    use crate::kinds::register;\n}\n",
    )]);
    assert_eq!(p.len(), 1, "{p:?}");
    assert!(
        p[0].starts_with("plan/e.rs:1:") && p[0].contains("own kinds"),
        "{p:?}"
    );
}
