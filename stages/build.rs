//! Digests the code each stage kind runs (see `src/code.rs`): every science crate's `src/`
//! and `Cargo.toml`, and every adapter file of `src/`; for each kind, the crates it declares
//! and the adapter files its defining file reaches through `super::`/`crate::` paths. Written
//! to `$OUT_DIR/code_digests.rs` as `KIND_CODE` and `KIND_FILES`.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

const SCIENCE: &[&str] = &[
    "bayesnet",
    "irl",
    "robotworld",
    "taskmodel",
    "figures",
    "archive",
];

fn files_under(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    let mut entries: Vec<PathBuf> = rd.flatten().map(|e| e.path()).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            files_under(&p, out);
        } else {
            out.push(p);
        }
    }
}

/// BLAKE3 over (relative path, length, bytes) of each file, in path order.
fn digest_files(root: &Path, files: &[PathBuf]) -> String {
    let mut rel: Vec<(String, &PathBuf)> = files
        .iter()
        .map(|f| {
            (
                f.strip_prefix(root)
                    .unwrap_or(f)
                    .to_string_lossy()
                    .replace('\\', "/"),
                f,
            )
        })
        .collect();
    rel.sort();
    let mut h = blake3::Hasher::new();
    for (name, path) in rel {
        let bytes = std::fs::read(path).unwrap_or_default();
        h.update(name.as_bytes());
        h.update(&[0]);
        h.update(&(bytes.len() as u64).to_le_bytes());
        h.update(&bytes);
    }
    h.finalize().to_hex().to_string()
}

/// The identifier starting at `s` (lowercase, digits, `_`).
fn ident(s: &str) -> &str {
    let end = s
        .find(|c: char| !(c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_'))
        .unwrap_or(s.len());
    &s[..end]
}

/// The module paths a file reaches: `super::x`, `super::{x, y}`, `crate::x::y`, as lists of
/// segments relative to `src/` (super resolved against the file's directory).
fn references(text: &str, dir: &[String]) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    for (prefix, base) in [("super::", dir.to_vec()), ("crate::", Vec::new())] {
        let mut rest = text;
        while let Some(i) = rest.find(prefix) {
            let before = rest[..i].chars().last();
            rest = &rest[i + prefix.len()..];
            if before.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_') {
                continue;
            }
            let mut heads: Vec<Vec<String>> = Vec::new();
            if let Some(inner) = rest.strip_prefix('{') {
                let close = inner.find('}').unwrap_or(0);
                for part in inner[..close].split(',') {
                    let name = ident(part.trim());
                    if !name.is_empty() {
                        heads.push(vec![name.to_string()]);
                    }
                }
            } else {
                let first = ident(rest);
                if first.is_empty() {
                    continue;
                }
                let mut segs = vec![first.to_string()];
                let after = &rest[first.len()..];
                if let Some(a) = after.strip_prefix("::") {
                    let second = ident(a);
                    if !second.is_empty() {
                        segs.push(second.to_string());
                    }
                }
                heads.push(segs);
            }
            for h in heads {
                let mut full = base.clone();
                full.extend(h);
                out.push(full);
            }
        }
    }
    out
}

/// The file of `src/` that module path `segs` (relative to src/) names, trying the longest
/// prefix first.
fn resolve(src: &Path, segs: &[String]) -> Option<PathBuf> {
    for n in (1..=segs.len()).rev() {
        let mut p = src.to_path_buf();
        for s in &segs[..n - 1] {
            p.push(s);
        }
        let file = p.join(format!("{}.rs", segs[n - 1]));
        if file.is_file() {
            return Some(file);
        }
        let module = p.join(&segs[n - 1]).join("mod.rs");
        if module.is_file() {
            return Some(module);
        }
    }
    None
}

/// `KIND_CRATES` of src/code.rs: ("name", &["crate", ...]) entries.
fn declared(code_rs: &str) -> Vec<(String, Vec<String>)> {
    let start = code_rs.find("KIND_CRATES").unwrap_or(0);
    let body = &code_rs[start..];
    let end = body.find("];\n").unwrap_or(body.len());
    // Whitespace-free, so that rustfmt's line breaks inside an entry do not matter.
    let body: String = body[..end].chars().filter(|c| !c.is_whitespace()).collect();
    let mut out = Vec::new();
    let mut rest = body.as_str();
    while let Some(i) = rest.find("(\"") {
        rest = &rest[i + 2..];
        let Some(q) = rest.find('"') else { break };
        let name = rest[..q].to_string();
        let Some(open) = rest.find("&[") else { break };
        let close = rest[open..]
            .find(']')
            .map(|c| open + c)
            .unwrap_or(rest.len());
        let crates: Vec<String> = rest[open + 2..close]
            .split(',')
            .map(|c| c.trim().trim_matches('"').to_string())
            .filter(|c| !c.is_empty())
            .collect();
        out.push((name, crates));
        rest = &rest[close..];
    }
    out
}

fn main() {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets it"));
    let workspace = manifest
        .parent()
        .expect("stages is in the workspace")
        .to_path_buf();
    let src = manifest.join("src");
    println!("cargo:rerun-if-changed=src");
    println!("cargo:rerun-if-changed=build.rs");
    let mut crate_digest = BTreeMap::new();
    for c in SCIENCE {
        let dir = workspace.join(c);
        println!("cargo:rerun-if-changed={}", dir.join("src").display());
        println!(
            "cargo:rerun-if-changed={}",
            dir.join("Cargo.toml").display()
        );
        let mut files = Vec::new();
        files_under(&dir.join("src"), &mut files);
        files.push(dir.join("Cargo.toml"));
        crate_digest.insert(c.to_string(), digest_files(&dir, &files));
    }
    let mut sources = Vec::new();
    files_under(&src, &mut sources);
    sources.retain(|p| p.extension().is_some_and(|e| e == "rs"));
    let rel = |p: &Path| {
        format!(
            "stages/{}",
            p.strip_prefix(&manifest)
                .unwrap_or(p)
                .to_string_lossy()
                .replace('\\', "/")
        )
    };
    // Per file: its digest, the files it reaches directly, the kinds it defines, the crates
    // it names.
    let mut digest = BTreeMap::new();
    let mut edges: BTreeMap<PathBuf, BTreeSet<PathBuf>> = BTreeMap::new();
    let mut kind_file: BTreeMap<String, PathBuf> = BTreeMap::new();
    let mut kind_files: Vec<(String, Vec<String>, Vec<String>)> = Vec::new();
    for f in &sources {
        let text = std::fs::read_to_string(f).unwrap_or_default();
        digest.insert(f.clone(), digest_files(&manifest, std::slice::from_ref(f)));
        let dir: Vec<String> = f
            .parent()
            .and_then(|d| d.strip_prefix(&src).ok())
            .map(|d| {
                d.components()
                    .map(|c| c.as_os_str().to_string_lossy().into_owned())
                    .collect()
            })
            .unwrap_or_default();
        // `super` of a mod.rs is the parent of its directory.
        let dir = if f.file_name().is_some_and(|n| n == "mod.rs") {
            dir[..dir.len().saturating_sub(1)].to_vec()
        } else {
            dir
        };
        let targets: BTreeSet<PathBuf> = references(&text, &dir)
            .iter()
            .filter_map(|segs| resolve(&src, segs))
            .filter(|t| t != f)
            .collect();
        edges.insert(f.clone(), targets);
        let mut kinds = Vec::new();
        let mut rest = text.as_str();
        while let Some(i) = rest.find("impl Stage for") {
            rest = &rest[i..];
            let Some(n) = rest.find("const NAME: &'static str = \"") else {
                break;
            };
            let after = &rest[n + "const NAME: &'static str = \"".len()..];
            let name = after[..after.find('"').unwrap_or(0)].to_string();
            kind_file.insert(name.clone(), f.clone());
            kinds.push(name);
            rest = after;
        }
        if !kinds.is_empty() {
            let named: Vec<String> = SCIENCE
                .iter()
                .filter(|c| {
                    let pat = format!("{c}::");
                    text.match_indices(&pat).any(|(i, _)| {
                        !text[..i]
                            .chars()
                            .last()
                            .is_some_and(|b| b.is_ascii_alphanumeric() || b == '_')
                    })
                })
                .map(|c| c.to_string())
                .collect();
            kind_files.push((rel(f), kinds, named));
        }
    }
    let code_rs = std::fs::read_to_string(src.join("code.rs")).unwrap_or_default();
    let mut out = String::new();
    out.push_str(
        "/// Kind name → (component, BLAKE3 hex) of the code it runs (written by build.rs).\n",
    );
    out.push_str("pub const KIND_CODE: &[(&str, &[(&str, &str)])] = &[\n");
    for (kind, crates) in declared(&code_rs) {
        let mut parts: Vec<(String, String)> = Vec::new();
        for c in &crates {
            match crate_digest.get(c) {
                Some(d) => parts.push((c.clone(), d.clone())),
                None => panic!(
                    "src/code.rs: kind `{kind}` declares unknown crate `{c}` (known: {SCIENCE:?})"
                ),
            }
        }
        if let Some(f) = kind_file.get(&kind) {
            let mut seen = BTreeSet::new();
            let mut stack = vec![f.clone()];
            while let Some(x) = stack.pop() {
                if seen.insert(x.clone()) {
                    stack.extend(edges.get(&x).into_iter().flatten().cloned());
                }
            }
            for x in seen {
                parts.push((rel(&x), digest[&x].clone()));
            }
        }
        let _ = write!(out, "    ({kind:?}, &[");
        for (c, d) in parts {
            let _ = write!(out, "({c:?}, {d:?}), ");
        }
        out.push_str("]),\n");
    }
    out.push_str("];\n\n");
    out.push_str("/// Files that define kinds: (file, its kinds, the science crates it names).\n");
    out.push_str("#[allow(dead_code)]\npub const KIND_FILES: &[(&str, &[&str], &[&str])] = &[\n");
    for (f, kinds, named) in kind_files {
        let _ = writeln!(out, "    ({f:?}, &{kinds:?}, &{named:?}),");
    }
    out.push_str("];\n");
    let dest =
        PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets it")).join("code_digests.rs");
    std::fs::write(dest, out).expect("writing code_digests.rs");
}
