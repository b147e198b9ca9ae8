//! Bounded downloads: what a remote sends is written, chunk by chunk, into the caller's sink
//! (the local store's hasher and temp file), never held whole; and every download is given
//! up when it grows past the size cap, falls below the minimum rate, or outlasts the
//! deadline ([`Settings`]). A server that drips one byte a second, or sends a gigabyte where
//! a kilobyte was due, costs the command seconds and no memory.

use crate::Settings;
use engine::remote::RemoteError;
use std::io::Write;
use std::time::{Duration, Instant};

/// The bounds one download is held to.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Bounds {
    /// Longest the whole request may take.
    pub deadline: Duration,
    /// After `grace`, the average rate must stay at or above this (bytes per second).
    pub min_rate: u64,
    pub grace: Duration,
    /// Most bytes accepted.
    pub cap: u64,
}

impl Bounds {
    /// The bounds for an entry of the given kind: objects up to `max_object`, run-cache
    /// entries (small JSON) up to [`MAX_ENTRY`].
    pub fn of(settings: &Settings, object: bool) -> Bounds {
        Bounds {
            deadline: settings.deadline,
            min_rate: settings.min_rate,
            grace: settings.timeout,
            cap: if object {
                settings.max_object
            } else {
                settings.max_object.min(MAX_ENTRY)
            },
        }
    }
}

/// The largest run-cache entry accepted: an entry names a handful of outputs and metrics.
pub(crate) const MAX_ENTRY: u64 = 1 << 20;

/// A download in progress: counts what arrived and checks the bounds on every chunk.
pub(crate) struct Download<'a> {
    bounds: Bounds,
    what: &'a str,
    started: Instant,
    pub bytes: u64,
}

impl<'a> Download<'a> {
    pub fn new(bounds: Bounds, what: &'a str) -> Download<'a> {
        Download {
            bounds,
            what,
            started: Instant::now(),
            bytes: 0,
        }
    }

    /// Refuses at once an answer that announces more than the cap.
    pub fn announce(&self, len: Option<u64>) -> Result<(), RemoteError> {
        match len {
            Some(n) if n > self.bounds.cap => Err(self.too_large(n)),
            _ => Ok(()),
        }
    }

    /// Writes one chunk to `sink`, after checking that it keeps the download within bounds.
    pub fn chunk(&mut self, sink: &mut dyn Write, bytes: &[u8]) -> Result<(), RemoteError> {
        let total = self.bytes + bytes.len() as u64;
        if total > self.bounds.cap {
            return Err(self.too_large(total));
        }
        self.bytes = total;
        self.check_rate()?;
        sink.write_all(bytes)
            .map_err(|e| RemoteError::Other(format!("{}: writing what arrived: {e}", self.what)))
    }

    /// Fails when the download, past its grace period, averages under the minimum rate.
    pub fn check_rate(&self) -> Result<(), RemoteError> {
        let elapsed = self.started.elapsed();
        if elapsed <= self.bounds.grace {
            return Ok(());
        }
        let rate = self.bytes as f64 / elapsed.as_secs_f64();
        if rate < self.bounds.min_rate as f64 {
            return Err(RemoteError::Unreachable(format!(
                "{}: {} bytes in {:.1} s, slower than the minimum rate of {} bytes/s \
                 (PIPELINE_REMOTE_MIN_RATE); given up",
                self.what,
                self.bytes,
                elapsed.as_secs_f64(),
                self.bounds.min_rate
            )));
        }
        Ok(())
    }

    /// How long until the next rate check could fail if nothing arrives: the wait for the
    /// next chunk is bounded by this (so a stalled answer is noticed without a byte).
    pub fn patience(&self) -> Duration {
        let elapsed = self.started.elapsed();
        let due = if self.bounds.min_rate == 0 {
            self.bounds.deadline
        } else {
            // The moment the average would fall below the rate with no more bytes.
            Duration::from_secs_f64(self.bytes as f64 / self.bounds.min_rate as f64)
                .max(self.bounds.grace)
        };
        due.saturating_sub(elapsed).max(Duration::from_millis(50))
    }

    /// The error for a download past the deadline.
    pub fn past_deadline(&self) -> RemoteError {
        RemoteError::Unreachable(format!(
            "{}: not finished within {:?} (PIPELINE_REMOTE_DEADLINE); given up",
            self.what, self.bounds.deadline
        ))
    }

    fn too_large(&self, n: u64) -> RemoteError {
        RemoteError::TooLarge(format!(
            "{}: {n} bytes or more, over the cap of {} bytes (PIPELINE_REMOTE_MAX_OBJECT); refused",
            self.what, self.bounds.cap
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bounds(cap: u64) -> Bounds {
        Bounds {
            deadline: Duration::from_secs(60),
            min_rate: 1000,
            grace: Duration::from_millis(20),
            cap,
        }
    }

    #[test]
    fn the_cap_refuses_an_announced_or_a_streamed_excess() {
        let d = Download::new(bounds(10), "GET x");
        assert!(matches!(
            d.announce(Some(11)),
            Err(RemoteError::TooLarge(_))
        ));
        assert!(d.announce(Some(10)).is_ok() && d.announce(None).is_ok());
        let mut d = Download::new(bounds(10), "GET x");
        let mut sink = Vec::new();
        d.chunk(&mut sink, b"0123456").unwrap();
        let e = d.chunk(&mut sink, b"7890").unwrap_err();
        assert!(e.to_string().contains("over the cap of 10 bytes"), "{e}");
        assert_eq!(sink, b"0123456");
    }

    #[test]
    fn a_slow_download_fails_after_its_grace() {
        let mut d = Download::new(bounds(1 << 20), "GET x");
        let mut sink = Vec::new();
        d.chunk(&mut sink, b"a").unwrap();
        std::thread::sleep(Duration::from_millis(40));
        let e = d.chunk(&mut sink, b"b").unwrap_err();
        assert!(matches!(e, RemoteError::Unreachable(_)), "{e:?}");
        assert!(e.to_string().contains("minimum rate"), "{e}");
    }
}
