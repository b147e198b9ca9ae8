//! Collecting a `command` stage's outputs from `outputs/` ([`collect_outputs`]): each declared
//! file read, any other file there an error naming it.
//!
//! Nothing under `outputs/` is followed or trusted: a symlink (to `/etc/passwd`, `/dev/zero`
//! or `/`), a FIFO or a device is refused by name without being opened through; the walk of
//! `outputs/` is bounded in entries and by the stage's deadline, and an output is read only
//! up to [`MAX_OUTPUT_BYTES`].

use super::CommandParams;
use super::process::Ran;
use crate::kind::context::{StageContext, StageError};
use std::io::Read;
use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
use std::path::Path;
use std::time::Instant;

/// The largest output a `command` stage may write (outputs are held in memory).
pub const MAX_OUTPUT_BYTES: u64 = 4 << 30;

/// How much of an output is read between two looks at the deadline.
const READ_CHUNK: u64 = 1 << 20;

/// How many entries under `outputs/` are looked at before the stage fails.
const MAX_ENTRIES: usize = 10_000;

/// Reads each declared output from `outputs/`; any other file there fails the stage.
pub(super) fn collect_outputs(
    ctx: &mut StageContext<'_>,
    p: &CommandParams,
    root: &Path,
    program: &str,
    ran: &Ran,
    deadline: Instant,
) -> Result<(), StageError> {
    let declared: Vec<&String> = p.outputs.values().collect();
    let extra: Vec<String> = files_under(&root.join("outputs"), program, deadline)?
        .into_iter()
        .filter(|f| !super::tree::is_declared(f, &declared))
        .collect();
    if !extra.is_empty() {
        return Err(StageError::new(format!(
            "`{program}` wrote undeclared output{} under outputs/: {} (declared: {}); declare {} under `outputs:` or write elsewhere",
            if extra.len() > 1 { "s" } else { "" },
            extra.join(", "),
            declared
                .iter()
                .map(|d| d.as_str())
                .collect::<Vec<_>>()
                .join(", "),
            if extra.len() > 1 { "them" } else { "it" }
        )));
    }
    for (name, file) in &p.outputs {
        if super::tree::is_dir(file) {
            // A directory output, packed as one tree artifact (its own checks refuse links
            // and special files inside it).
            let path = root.join("outputs").join(super::tree::file_of(file));
            let bytes = super::tree::read_output(&path, file)?.ok_or_else(|| {
                StageError::new(format!(
                    "`{program}` did not write declared output `{name}` (outputs/{file}); {}",
                    ran.tail()
                ))
            })?;
            ctx.output(name, bytes)?;
            continue;
        }
        let path = root.join("outputs").join(file);
        let bytes = read_output(&path, deadline).map_err(|why| {
            StageError::new(match why {
                Unreadable::Missing => format!(
                    "`{program}` did not write declared output `{name}` (outputs/{file}); {}",
                    ran.tail()
                ),
                Unreadable::Refused(what) => format!(
                    "`{program}`'s output `{name}` (outputs/{file}) {what}; outputs must be regular files"
                ),
            })
        })?;
        ctx.output(name, bytes)?;
    }
    Ok(())
}

/// Why an output could not be read.
enum Unreadable {
    Missing,
    Refused(String),
}

/// What a directory entry is, in words (for the non-regular ones).
fn kind_of(t: std::fs::FileType) -> &'static str {
    if t.is_symlink() {
        "is a symbolic link (not followed)"
    } else if t.is_fifo() {
        "is a FIFO"
    } else if t.is_socket() {
        "is a socket"
    } else if t.is_block_device() || t.is_char_device() {
        "is a device"
    } else if t.is_dir() {
        "is a directory"
    } else {
        "is not a regular file"
    }
}

/// Reads a regular file without following a symlink or blocking on a FIFO, up to
/// [`MAX_OUTPUT_BYTES`] and the deadline.
fn read_output(path: &Path, deadline: Instant) -> Result<Vec<u8>, Unreadable> {
    let meta = std::fs::symlink_metadata(path).map_err(|_| Unreadable::Missing)?;
    if !meta.file_type().is_file() {
        return Err(Unreadable::Refused(kind_of(meta.file_type()).into()));
    }
    let mut f = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK)
        .open(path)
        .map_err(|e| Unreadable::Refused(format!("cannot be opened ({e})")))?;
    // What was opened, not what the name pointed to a moment ago.
    let meta = f
        .metadata()
        .map_err(|e| Unreadable::Refused(format!("cannot be read ({e})")))?;
    if !meta.file_type().is_file() {
        return Err(Unreadable::Refused(kind_of(meta.file_type()).into()));
    }
    if meta.len() > MAX_OUTPUT_BYTES {
        return Err(Unreadable::Refused(format!(
            "is {} bytes, over the limit of {MAX_OUTPUT_BYTES}",
            meta.len()
        )));
    }
    // Read straight into the vector, a chunk at a time so the deadline is checked between
    // chunks: no zeroed buffer to fill and copy (for the small outputs of most stages, its
    // pages were most of the cost of reading).
    let mut bytes = Vec::with_capacity(meta.len() as usize + 1);
    if meta.len() < READ_CHUNK {
        // A file smaller than a chunk, in one read of one byte more than its stat said:
        // short at exactly that size, it is the whole file; anything else (it grew or
        // shrank meanwhile) is read on below until a read finds its end.
        bytes.resize(meta.len() as usize + 1, 0);
        let n = read_full(&mut f, &mut bytes)
            .map_err(|e| Unreadable::Refused(format!("cannot be read ({e})")))?;
        bytes.truncate(n);
        if n as u64 == meta.len() {
            return Ok(bytes);
        }
    }
    loop {
        if Instant::now() >= deadline {
            return Err(Unreadable::Refused(
                "was still being read at the stage's timeout".into(),
            ));
        }
        match (&mut f).take(READ_CHUNK).read_to_end(&mut bytes) {
            Ok(0) => break,
            Ok(_) => {}
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(Unreadable::Refused(format!("cannot be read ({e})"))),
        }
        if bytes.len() as u64 > MAX_OUTPUT_BYTES {
            return Err(Unreadable::Refused(format!(
                "grew over the limit of {MAX_OUTPUT_BYTES} bytes"
            )));
        }
    }
    Ok(bytes)
}

/// Reads into `buf` until it is full or a read comes up short (a regular file's end);
/// returns how much was read.
fn read_full(f: &mut std::fs::File, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut filled = 0;
    while filled < buf.len() {
        match f.read(&mut buf[filled..]) {
            Ok(0) => break,
            Ok(n) => {
                filled += n;
                if filled < buf.len() {
                    break;
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(filled)
}

/// Every regular file under `dir`, as paths relative to it; a symlink, FIFO, socket or
/// device anywhere under it fails the stage (nothing is followed), and so do more than
/// [`MAX_ENTRIES`] entries or a walk still going at the deadline.
fn files_under(dir: &Path, program: &str, deadline: Instant) -> Result<Vec<String>, StageError> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    let mut seen = 0usize;
    while let Some(d) = stack.pop() {
        let entries = std::fs::read_dir(&d)
            .map_err(|e| StageError::new(format!("reading {}: {e}", d.display())))?;
        for e in entries.flatten() {
            seen += 1;
            if seen > MAX_ENTRIES || Instant::now() >= deadline {
                return Err(StageError::new(format!(
                    "`{program}` left more under outputs/ than can be checked ({MAX_ENTRIES} entries, or past the stage's timeout)"
                )));
            }
            let p = e.path();
            let rel = p.strip_prefix(dir).unwrap_or(&p).display().to_string();
            let t = e
                .file_type()
                .map_err(|err| StageError::new(format!("outputs/{rel}: {err}")))?;
            if t.is_dir() {
                stack.push(p);
            } else if t.is_file() {
                out.push(rel);
            } else {
                return Err(StageError::new(format!(
                    "`{program}` left outputs/{rel}, which {}; outputs must be regular files",
                    kind_of(t)
                )));
            }
        }
    }
    out.sort();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_output_is_read_whole_at_every_size_around_the_one_read_shortcut() {
        let dir = tempfile::tempdir().unwrap();
        let deadline = Instant::now() + std::time::Duration::from_secs(60);
        let chunk = READ_CHUNK as usize;
        for len in [0, 1, 9, chunk - 1, chunk, chunk + 1, 2 * chunk + 3] {
            let bytes: Vec<u8> = (0..len).map(|i| (i % 251) as u8).collect();
            let path = dir.path().join(format!("out{len}"));
            std::fs::write(&path, &bytes).unwrap();
            let read = read_output(&path, deadline).unwrap_or_else(|_| panic!("{len}"));
            assert!(read == bytes, "{len} bytes read as {}", read.len());
        }
        // A symlink is refused, not followed; a missing file is missing.
        std::os::unix::fs::symlink(dir.path().join("out9"), dir.path().join("link")).unwrap();
        assert!(matches!(
            read_output(&dir.path().join("link"), deadline),
            Err(Unreadable::Refused(_))
        ));
        assert!(matches!(
            read_output(&dir.path().join("none"), deadline),
            Err(Unreadable::Missing)
        ));
    }
}
