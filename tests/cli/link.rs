//! How the binary is linked (link/mod.rs): what `--version` says is what the file is, and
//! the startup order file still describes the binary. Read from the binary's own ELF
//! headers and symbol table (no tool needed). Under `CI=true` on x86-64 Linux the fast link
//! (static, startup code first) is required: CI's speed figures are made with it.

use crate::common::pipeline;
use std::collections::HashMap;
use testsupport::prerequisite::on_ci;

/// The `link:` line of `pipeline --version`.
fn link_text() -> String {
    let dir = tempfile::tempdir().unwrap();
    let long = pipeline().expect(dir.path(), &["--version"], 0).stdout;
    long.lines()
        .find_map(|l| l.strip_prefix("link: "))
        .unwrap_or_else(|| panic!("no link line in {long}"))
        .to_string()
}

fn binary() -> Vec<u8> {
    std::fs::read(env!("CARGO_BIN_EXE_pipeline")).unwrap()
}

fn u16_at(b: &[u8], at: usize) -> u16 {
    u16::from_le_bytes(b[at..at + 2].try_into().unwrap())
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().unwrap())
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().unwrap())
}

/// The program header types of a 64-bit little-endian ELF file.
fn segment_types(elf: &[u8]) -> Vec<u32> {
    let (off, size, n) = (
        u64_at(elf, 32) as usize,
        u16_at(elf, 54) as usize,
        u16_at(elf, 56),
    );
    (0..n as usize)
        .map(|i| u32_at(elf, off + i * size))
        .collect()
}

/// Every function symbol of the file's symbol table: name, address, size.
fn functions(elf: &[u8]) -> Vec<(String, u64, u64)> {
    let (off, size, n) = (
        u64_at(elf, 40) as usize,
        u16_at(elf, 58) as usize,
        u16_at(elf, 60),
    );
    let section = |i: usize| off + i * size;
    let mut out = Vec::new();
    for i in 0..n as usize {
        let s = section(i);
        if u32_at(elf, s + 4) != 2 {
            continue; // not SHT_SYMTAB
        }
        let (sym_off, sym_size) = (u64_at(elf, s + 24) as usize, u64_at(elf, s + 32) as usize);
        let strtab = section(u32_at(elf, s + 40) as usize);
        let str_off = u64_at(elf, strtab + 24) as usize;
        for e in (sym_off..sym_off + sym_size).step_by(24) {
            // STT_FUNC (2) or STT_GNU_IFUNC (10), defined (a section index).
            let kind = elf[e + 4] & 0xf;
            if (kind != 2 && kind != 10) || u16_at(elf, e + 6) == 0 {
                continue;
            }
            let name_at = str_off + u32_at(elf, e) as usize;
            let len = elf[name_at..].iter().position(|&c| c == 0).unwrap();
            let name = String::from_utf8_lossy(&elf[name_at..name_at + len]).into_owned();
            out.push((name, u64_at(elf, e + 8), u64_at(elf, e + 16)));
        }
    }
    out
}

fn fast_link_expected() -> bool {
    on_ci()
        && cfg!(all(
            target_os = "linux",
            target_env = "gnu",
            target_arch = "x86_64"
        ))
}

#[test]
fn the_binary_is_linked_as_its_version_says() {
    let text = link_text();
    if !cfg!(all(target_os = "linux", target_env = "gnu")) {
        assert_eq!(text, "default");
        return;
    }
    let elf = binary();
    // ET_EXEC (2) is position-dependent; a PIE is ET_DYN (3).
    assert_eq!(u16_at(&elf, 16), 2, "link: {text}");
    let types = segment_types(&elf);
    let (interp, dynamic) = (types.contains(&3), types.contains(&2));
    if text.contains("static") {
        assert!(!interp && !dynamic, "link: {text}, segments {types:?}");
    } else {
        assert!(interp && dynamic, "link: {text}, segments {types:?}");
    }
    if fast_link_expected() {
        assert!(
            text.contains("static") && text.contains("startup code first"),
            "under CI=true the binary must get the fast link (glibc's static archives, libc6-dev; rustc 1.90 or later), got: {text}"
        );
    }
}

#[test]
fn the_startup_functions_come_first_and_the_order_file_still_names_them() {
    let text = link_text();
    if !text.contains("startup code first") {
        assert!(!fast_link_expected(), "link: {text}");
        eprintln!("skipped: this build has no startup order (link: {text})");
        return;
    }
    let file = concat!(env!("CARGO_MANIFEST_DIR"), "/link/startup-symbols.txt");
    let listed: Vec<String> = std::fs::read_to_string(file)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        // A dynamic build has the C library's functions in the library, not the binary.
        .filter(|l| text.contains("static") || l.starts_with("_ZN") || l.starts_with("_R"))
        .map(str::to_string)
        .collect();
    let elf = binary();
    let funcs = functions(&elf);
    let by_name: HashMap<&str, (u64, u64)> = funcs
        .iter()
        .map(|(n, a, s)| (n.as_str(), (*a, *s)))
        .collect();
    let present: Vec<(u64, u64)> = listed
        .iter()
        .filter_map(|n| by_name.get(n.as_str()).copied())
        .collect();
    assert!(
        present.len() * 10 >= listed.len() * 9,
        "only {} of the {} functions {file} lists are in the binary: regenerate it with `python3 link/order-symbols.py` (valgrind), then rebuild",
        present.len(),
        listed.len()
    );
    // Laid out together at the start of the code: within the room they take (their sizes,
    // with slack for alignment and for whole sections moved with them) of the lowest
    // function address.
    let start = funcs.iter().map(|f| f.1).filter(|&a| a > 0).min().unwrap();
    let mut addrs: Vec<(u64, u64)> = present.clone();
    addrs.sort();
    addrs.dedup_by_key(|a| a.0);
    let room: u64 = addrs.iter().map(|a| a.1).sum::<u64>() * 5 / 4 + (1 << 16);
    let inside = addrs.iter().filter(|a| a.0 < start + room).count();
    assert!(
        inside * 100 >= addrs.len() * 95,
        "{inside} of {} listed functions lie in the first {room} bytes of the code",
        addrs.len()
    );
    // And the first one listed is where the code starts.
    assert_eq!(
        present[0].0, start,
        "the first listed function is not first"
    );
}
