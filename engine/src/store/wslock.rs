//! The workspace lock: one `pipeline run` (or `gc`) at a time per workspace.
//!
//! `<ws>/artifacts/lock` is locked with `flock` (std `File::lock`), which the kernel releases
//! when the holder dies however it dies, so a stale lock can never block anyone: there is no
//! `--unlock` ritual. The holder writes its PID and command line into the file so that a
//! second run can say who it is waiting for.

use super::error::EngineError;
use super::workspace::Workspace;
use std::fs::File;
use std::io::{Read, Seek, SeekFrom, Write};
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
        // We hold it: record who we are (the previous holder's text may be stale).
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
        let me = format!("pid {} ({})\n", std::process::id(), args.join(" "));
        file.set_len(0)?;
        file.seek(SeekFrom::Start(0))?;
        file.write_all(me.as_bytes())?;
        Ok(WorkspaceLock { file })
    }
}

impl Drop for WorkspaceLock {
    fn drop(&mut self) {
        let _ = self.file.set_len(0);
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
    fn the_lock_makes_a_missing_store_folder_says_who_holds_it_and_empties_on_release() {
        let dir = tempfile::tempdir().unwrap();
        let store = dir.path().join("ws").join("artifacts");
        let lock = WorkspaceLock::acquire(&store, &mut |_| panic!("nobody holds it")).unwrap();
        let text = std::fs::read_to_string(store.join("lock")).unwrap();
        assert!(
            text.starts_with(&format!("pid {} (", std::process::id())),
            "{text:?}"
        );
        drop(lock);
        assert_eq!(std::fs::read_to_string(store.join("lock")).unwrap(), "");
        // Again, the folder there: the same.
        let lock = WorkspaceLock::acquire(&store, &mut |_| panic!("nobody holds it")).unwrap();
        assert!(
            std::fs::read_to_string(store.join("lock"))
                .unwrap()
                .starts_with("pid ")
        );
        drop(lock);
    }
}
