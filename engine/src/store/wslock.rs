//! The workspace lock: one `pipeline run` (or `gc`) at a time per workspace.
//!
//! `<ws>/artifacts/lock` is locked with `flock` (std `File::lock`), which the kernel releases
//! when the holder dies however it dies, so a stale lock can never block anyone: there is no
//! `--unlock` ritual. The holder writes its PID and command line into the file so that a
//! second run can say who it is waiting for.
//!
//! The text is written over the old one in place, with one `pwrite` at offset 0, padded with
//! spaces to the file's length when it is shorter, and the file is never truncated: an
//! `ftruncate` is a journalled change of the inode on ext4, and taking and releasing the
//! lock with one at each end cost 21 µs of CPU against 5 µs for the open, `flock`, `pwrite`
//! and unlock alone (a C loop on this machine's ext4). So the file keeps the last holder's
//! text after it is gone: the text says who holds the lock only while `flock` says someone
//! does, which is the only time it is read ([`WorkspaceLock::acquire`], waiting). Readers
//! trim the padding.

use super::error::EngineError;
use super::workspace::Workspace;
use std::fs::File;
use std::io::Read;
use std::os::unix::fs::FileExt;
use std::path::Path;

/// Held until dropped.
pub struct WorkspaceLock {
    file: File,
}

impl WorkspaceLock {
    /// Takes the lock, waiting if another process holds it; `on_wait` is called once with a
    /// description of the holder before waiting.
    pub fn acquire(
        store_dir: &Path,
        on_wait: &mut dyn FnMut(&str),
    ) -> std::io::Result<WorkspaceLock> {
        let path = store_dir.join("lock");
        let open = || {
            File::options()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(&path)
        };
        // The folder is made only when missing (the usual command finds it: no `mkdir` that
        // fails and `stat` after it).
        let mut file = match open() {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                std::fs::create_dir_all(store_dir)?;
                open()?
            }
            r => r?,
        };
        match file.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                let mut holder = String::new();
                let _ = file.read_to_string(&mut holder);
                let holder = holder.trim();
                let who = if holder.is_empty() {
                    "another pipeline process".to_string()
                } else {
                    holder.to_string()
                };
                on_wait(&format!(
                    "workspace {} is locked by {who}; waiting for it to finish",
                    store_dir.parent().unwrap_or(store_dir).display()
                ));
                file.lock()?;
            }
            Err(std::fs::TryLockError::Error(e)) => return Err(e),
        }
        // We hold it: record who we are over the previous holder's text.
        // Others print this; a `--remote https://user:pw@...` must not reach them.
        let args: Vec<String> = std::env::args()
            .map(|a| {
                if a.contains("://") {
                    crate::base::url::redact_url(&a)
                } else {
                    a
                }
            })
            .collect();
        let me = format!("pid {} ({})", std::process::id(), args.join(" "));
        let mut old_len = file.metadata()?.len();
        if old_len > MAX_PADDED {
            // Not a text this lock wrote: start again rather than pad that much.
            file.set_len(0)?;
            old_len = 0;
        }
        file.write_all_at(&holder_text(&me, old_len), 0)?;
        Ok(WorkspaceLock { file })
    }
}

/// The longest lock file padded over rather than truncated (a holder's text is a command line).
const MAX_PADDED: u64 = 64 * 1024;

/// The bytes written at offset 0 of a lock file `old_len` bytes long: `me` and a newline,
/// padded with spaces before the newline to `old_len` when shorter, so that no tail of a
/// longer old text is left after it.
fn holder_text(me: &str, old_len: u64) -> Vec<u8> {
    let len = usize::try_from(old_len)
        .unwrap_or(usize::MAX)
        .max(me.len() + 1);
    let mut text = Vec::with_capacity(len);
    text.extend_from_slice(me.as_bytes());
    text.resize(len - 1, b' ');
    text.push(b'\n');
    text
}

impl Drop for WorkspaceLock {
    fn drop(&mut self) {
        // No truncation (see the module doc): the text stays, the lock goes.
        let _ = self.file.unlock();
    }
}

/// Takes the workspace lock of `ws` (see [`WorkspaceLock::acquire`]), as an engine error.
pub fn lock_workspace(
    ws: &Workspace,
    notice: &mut dyn FnMut(&str),
) -> Result<WorkspaceLock, EngineError> {
    WorkspaceLock::acquire(&ws.store_dir, notice).map_err(|e| {
        EngineError::Failed(format!(
            "cannot lock workspace {}: {e}",
            ws.store_dir.display()
        ))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lock_makes_a_missing_store_folder_and_says_who_holds_it() {
        let dir = tempfile::tempdir().unwrap();
        let store = dir.path().join("ws").join("artifacts");
        let lock = WorkspaceLock::acquire(&store, &mut |_| panic!("nobody holds it")).unwrap();
        let text = std::fs::read_to_string(store.join("lock")).unwrap();
        assert!(
            text.starts_with(&format!("pid {} (", std::process::id())),
            "{text:?}"
        );
        drop(lock);
        // Again, the folder there: the same.
        let lock = WorkspaceLock::acquire(&store, &mut |_| panic!("nobody holds it")).unwrap();
        assert!(
            std::fs::read_to_string(store.join("lock"))
                .unwrap()
                .starts_with("pid ")
        );
        drop(lock);
    }

    #[test]
    fn the_holders_text_is_written_over_a_longer_old_one_without_truncating_and_a_waiter_names_it()
    {
        let dir = tempfile::tempdir().unwrap();
        let store = dir.path().join("artifacts");
        std::fs::create_dir_all(&store).unwrap();
        let path = store.join("lock");
        let stale = format!("pid 4242424 ({})\n", "an old command line ".repeat(20));
        std::fs::write(&path, &stale).unwrap();
        let me = format!("pid {} (", std::process::id());
        let lock = WorkspaceLock::acquire(&store, &mut |_| panic!("nobody holds it")).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        // The same length (never truncated), this holder's text only (no old tail), one line.
        assert_eq!(text.len(), stale.len(), "{text:?}");
        let held = text.trim();
        assert!(held.starts_with(&me) && held.ends_with(')'), "{text:?}");
        assert!(!text.contains("4242424") && !text.contains("old command"));
        assert_eq!(text.matches('\n').count(), 1);
        assert!(text.ends_with('\n'));
        // A second taker (its own open file, so `flock` makes it wait) names this holder.
        let (tx, rx) = std::sync::mpsc::channel();
        let waiter = {
            let store = store.clone();
            std::thread::spawn(move || {
                WorkspaceLock::acquire(&store, &mut |msg| tx.send(msg.to_string()).unwrap())
                    .map(drop)
            })
        };
        let said = rx.recv_timeout(std::time::Duration::from_secs(30)).unwrap();
        assert!(
            said.contains(&format!("is locked by {held}; waiting")),
            "{said}"
        );
        drop(lock);
        waiter.join().unwrap().unwrap();
        // Released, the file keeps the last holder's text (readers go by `flock`).
        assert_eq!(std::fs::read_to_string(&path).unwrap().trim(), held);
    }

    #[test]
    fn the_holders_text_is_padded_to_the_old_length_and_grows_past_it() {
        assert_eq!(holder_text("pid 1 (x)", 0), b"pid 1 (x)\n");
        assert_eq!(holder_text("pid 1 (x)", 4), b"pid 1 (x)\n");
        assert_eq!(holder_text("pid 1 (x)", 13), b"pid 1 (x)   \n");
    }
}
