//! The stat cache (`artifacts/statcache`): content digests remembered by stat identity
//! (dev, inode, size, mtime_ns), so that a no-op run costs a `stat` per file instead of a
//! read, and the stat identities no-op records pin down.

use crate::base::canonical::Digest;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::ffi::OsString;
use std::io::Write;
use std::os::unix::fs::MetadataExt;
use std::path::Path;

/// Identity of a file's current content as far as `stat` can tell. Stored (in no-op
/// records) as the array `[dev, ino, size, mtime_ns]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct StatKey {
    dev: u64,
    ino: u64,
    size: u64,
    mtime_ns: i128,
}

impl Serialize for StatKey {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        (self.dev, self.ino, self.size, self.mtime_ns).serialize(s)
    }
}

impl<'de> Deserialize<'de> for StatKey {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let (dev, ino, size, mtime_ns) = <(u64, u64, u64, i128)>::deserialize(d)?;
        Ok(StatKey {
            dev,
            ino,
            size,
            mtime_ns,
        })
    }
}

/// A directory held open, to stat the files under it by relative path: the kernel then
/// walks only the relative part (the store's thousands of objects share a long prefix).
pub(crate) struct StatDir(std::fs::File);

impl StatDir {
    pub(crate) fn open(dir: &Path) -> Option<StatDir> {
        std::fs::File::open(dir).ok().map(StatDir)
    }

    /// The stat identity of `dir/rel` (following symlinks), as [`StatKey::of_path`] gives it.
    #[cfg(test)]
    pub(crate) fn stat(&self, rel: &str) -> Option<StatKey> {
        self.stat_c(&std::ffi::CString::new(rel).ok()?)
    }

    /// The stat identity of `dir/ab/cdef…SUFFIX`, the store's fanned-out path of `d` (an
    /// object's with `""`, a run-cache entry's with `".json"`), following symlinks; the
    /// path is built on the stack: a no-op replay checks one per entry and per object, and
    /// their strings were most of its allocations.
    pub(crate) fn stat_fanned(&self, d: &Digest, suffix: &str) -> Option<StatKey> {
        let mut buf = [0u8; 96];
        let len = 64 + 1 + suffix.len();
        if len >= buf.len() || suffix.as_bytes().contains(&0) {
            return None;
        }
        let hex = d.hex_bytes();
        buf[..2].copy_from_slice(&hex[..2]);
        buf[2] = b'/';
        buf[3..65].copy_from_slice(&hex[2..]);
        buf[65..len].copy_from_slice(suffix.as_bytes());
        // SAFETY: `buf[..len]` is hex digits, `/` and `suffix`, which holds no NUL (checked
        // above), and `buf[len]` is 0: one NUL, at the end.
        let rel = unsafe { std::ffi::CStr::from_bytes_with_nul_unchecked(&buf[..=len]) };
        self.stat_c(rel)
    }

    fn stat_c(&self, rel: &std::ffi::CStr) -> Option<StatKey> {
        use std::os::fd::AsRawFd;
        let mut st = std::mem::MaybeUninit::<libc::stat>::uninit();
        // SAFETY: the descriptor is open for the life of `self`, `rel` is NUL-terminated,
        // and fstatat writes a whole `stat` into `st` when it returns 0.
        let st = unsafe {
            if libc::fstatat(self.0.as_raw_fd(), rel.as_ptr(), st.as_mut_ptr(), 0) != 0 {
                return None;
            }
            st.assume_init()
        };
        Some(StatKey {
            dev: st.st_dev,
            ino: st.st_ino,
            size: st.st_size as u64,
            mtime_ns: st.st_mtime as i128 * 1_000_000_000 + st.st_mtime_nsec as i128,
        })
    }
}

impl StatKey {
    /// The stat identity of the file at `path` (following symlinks), if it can be read.
    pub(crate) fn of_path(path: &Path) -> Option<StatKey> {
        std::fs::metadata(path).ok().map(|m| StatKey::of(&m))
    }

    /// The stat identity of the open file `f` (of the very file read from it).
    pub(crate) fn of_file(f: &std::fs::File) -> Option<StatKey> {
        f.metadata().ok().map(|m| StatKey::of(&m))
    }

    /// The file's size in bytes.
    pub(crate) fn size(&self) -> u64 {
        self.size
    }

    /// Whether a file of this identity may still change within its mtime tick (see
    /// [`RACY_NS`]): what is remembered of it by stat alone could be wrong.
    pub(crate) fn is_racy(&self) -> bool {
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos() as i128)
            .unwrap_or(0);
        now - self.mtime_ns < RACY_NS
    }

    /// The length of [`StatKey::to_bytes`].
    pub(crate) const BYTES: usize = 40;

    /// The identity as 40 bytes (dev, ino, size, mtime_ns; little-endian), for records that
    /// hold hundreds of them and read them back without parsing.
    pub(crate) fn to_bytes(self) -> [u8; StatKey::BYTES] {
        let mut b = [0u8; StatKey::BYTES];
        b[..8].copy_from_slice(&self.dev.to_le_bytes());
        b[8..16].copy_from_slice(&self.ino.to_le_bytes());
        b[16..24].copy_from_slice(&self.size.to_le_bytes());
        b[24..].copy_from_slice(&self.mtime_ns.to_le_bytes());
        b
    }

    /// The identity [`StatKey::to_bytes`] wrote.
    pub(crate) fn from_bytes(b: &[u8; StatKey::BYTES]) -> StatKey {
        let u = |i: usize| {
            let mut a = [0u8; 8];
            a.copy_from_slice(&b[i..i + 8]);
            u64::from_le_bytes(a)
        };
        let mut mtime = [0u8; 16];
        mtime.copy_from_slice(&b[24..]);
        StatKey {
            dev: u(0),
            ino: u(8),
            size: u(16),
            mtime_ns: i128::from_le_bytes(mtime),
        }
    }

    pub(super) fn of(m: &std::fs::Metadata) -> StatKey {
        StatKey {
            dev: m.dev(),
            ino: m.ino(),
            size: m.size(),
            mtime_ns: m.mtime() as i128 * 1_000_000_000 + m.mtime_nsec() as i128,
        }
    }
}

/// Content hashes remembered by stat identity.
#[derive(Debug, Default)]
pub struct StatCache {
    // Keyed by the raw path bytes: comparing `Path`s component-wise costs more than the stat.
    pub(super) entries: BTreeMap<OsString, (StatKey, Digest)>,
    pub(super) dirty: bool,
}

/// A file whose mtime is this close to "now" may still be written within the same
/// timestamp tick, so its hash is not remembered (the "racy git" rule).
const RACY_NS: i128 = 2_000_000_000;

impl StatCache {
    pub(super) fn load(path: &Path) -> StatCache {
        let Ok(text) = std::fs::read_to_string(path) else {
            return StatCache::default();
        };
        let mut parsed = Vec::with_capacity(text.len() / 160 + 1);
        for line in text.lines() {
            let mut it = line.splitn(6, ' ');
            let (Some(h), Some(dev), Some(ino), Some(size), Some(mt), Some(p)) = (
                it.next(),
                it.next(),
                it.next(),
                it.next(),
                it.next(),
                it.next(),
            ) else {
                continue;
            };
            // An mtime in nanoseconds fits an i64 until 2262: parsed as one, it is the same
            // value the i128 parse gives (which takes anything else, as before).
            let mtime_ns = mt
                .parse::<i64>()
                .map(i128::from)
                .or_else(|_| mt.parse::<i128>());
            let (Some(d), Ok(dev), Ok(ino), Ok(size), Ok(mtime_ns)) = (
                Digest::parse(h),
                dev.parse(),
                ino.parse(),
                size.parse(),
                mtime_ns,
            ) else {
                continue;
            };
            parsed.push((
                OsString::from(p),
                (
                    StatKey {
                        dev,
                        ino,
                        size,
                        mtime_ns,
                    },
                    d,
                ),
            ));
        }
        // The file is written in path order: built from the sorted list in one pass, not
        // one insert (and its comparisons of long paths) a line. A path given twice keeps
        // its last line, as inserting line by line did (the sort is stable).
        StatCache {
            entries: parsed.into_iter().collect(),
            dirty: false,
        }
    }

    pub(super) fn render(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.entries.len() * 180);
        let mut num = itoa::Buffer::new();
        for (p, (k, d)) in &self.entries {
            // "{digest} {dev} {ino} {size} {mtime_ns} {path}\n", without `fmt`.
            out.extend_from_slice(&d.hex_bytes());
            for n in [k.dev, k.ino, k.size] {
                out.push(b' ');
                out.extend_from_slice(num.format(n).as_bytes());
            }
            out.push(b' ');
            out.extend_from_slice(num.format(k.mtime_ns).as_bytes());
            out.push(b' ');
            match p.to_str() {
                Some(text) => out.extend_from_slice(text.as_bytes()),
                // What `display` writes (invalid UTF-8 replaced), as before.
                None => {
                    let _ = write!(out, "{}", p.display());
                }
            }
            out.push(b'\n');
        }
        out
    }

    pub(super) fn lookup(&self, path: &Path, m: &std::fs::Metadata) -> Option<Digest> {
        let (k, d) = self.entries.get(path.as_os_str())?;
        (*k == StatKey::of(m)).then_some(*d)
    }

    pub(super) fn remember(
        &mut self,
        path: &Path,
        m: &std::fs::Metadata,
        d: Digest,
        racy_check: bool,
    ) {
        let key = StatKey::of(m);
        if racy_check && key.is_racy() {
            if self.entries.remove(path.as_os_str()).is_some() {
                self.dirty = true;
            }
            return;
        }
        if self.entries.get(path.as_os_str()) != Some(&(key, d)) {
            self.entries
                .insert(path.as_os_str().to_os_string(), (key, d));
            self.dirty = true;
        }
    }

    pub(super) fn forget(&mut self, path: &Path) {
        if self.entries.remove(path.as_os_str()).is_some() {
            self.dirty = true;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::ffi::OsStringExt;

    /// The stat cache's lines as they were written with `fmt` before.
    fn render_reference(c: &StatCache) -> Vec<u8> {
        let mut out = Vec::new();
        for (p, (k, d)) in &c.entries {
            let _ = writeln!(
                out,
                "{} {} {} {} {} {}",
                d,
                k.dev,
                k.ino,
                k.size,
                k.mtime_ns,
                p.display()
            );
        }
        out
    }

    fn key(dev: u64, ino: u64, size: u64, mtime_ns: i128) -> StatKey {
        StatKey {
            dev,
            ino,
            size,
            mtime_ns,
        }
    }

    #[test]
    fn render_is_the_formatted_lines_and_load_reads_them_back() {
        let mut c = StatCache::default();
        let entries = [
            (OsString::from("/a/objects/00/ff"), key(0, 0, 0, 0)),
            (OsString::from("/a b/é/x y"), key(u64::MAX, 1, 2, -5)),
            (OsString::from("/t/i64-max"), key(3, 4, 5, i64::MAX as i128)),
            (
                OsString::from("/t/past-i64"),
                key(3, 4, 5, i64::MAX as i128 + 1),
            ),
            (OsString::from("/t/i128-min"), key(9, 8, 7, i128::MIN)),
            (OsString::from("/t/i128-max"), key(9, 8, 7, i128::MAX)),
            (
                OsString::from_vec(b"/bad/\xff\xfe/name".to_vec()),
                key(1, 2, 3, 4),
            ),
        ];
        for (i, (p, k)) in entries.iter().enumerate() {
            c.entries.insert(p.clone(), (*k, Digest::of(&[i as u8])));
        }
        let bytes = c.render();
        assert_eq!(bytes, render_reference(&c));
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("statcache");
        std::fs::write(&path, &bytes).unwrap();
        let back = StatCache::load(&path);
        // Every UTF-8 path comes back as it was (the other was written with U+FFFD).
        for (p, v) in &c.entries {
            if p.to_str().is_some() {
                assert_eq!(back.entries.get(p), Some(v), "{p:?}");
            }
        }
        assert_eq!(back.entries.len(), c.entries.len());
    }

    #[test]
    fn load_keeps_the_last_line_of_a_path_and_skips_bad_lines() {
        let d1 = Digest::of(b"1");
        let d2 = Digest::of(b"2");
        let text = format!(
            "{d1} 1 2 3 4 /p\n{d2} 5 6 7 8 /p\nnot a line\n{d1} x 2 3 4 /q\n{d1} 1 2 3 +4 /r\n\
             {d2} 1 2 3 -04 /s\r\n{d1} 1 2 3 99999999999999999999 /a path/with spaces\n"
        );
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("statcache");
        std::fs::write(&path, text).unwrap();
        let c = StatCache::load(&path);
        let get = |p: &str| c.entries.get(std::ffi::OsStr::new(p)).copied();
        assert_eq!(get("/p"), Some((key(5, 6, 7, 8), d2)));
        assert_eq!(get("/q"), None);
        assert_eq!(get("/r"), Some((key(1, 2, 3, 4), d1)));
        assert_eq!(get("/s"), Some((key(1, 2, 3, -4), d2)));
        assert_eq!(
            get("/a path/with spaces"),
            Some((key(1, 2, 3, 99_999_999_999_999_999_999), d1))
        );
        assert_eq!(c.entries.len(), 4);
    }
}
