//! `pipeline ui` under test: started in a workspace on a free port (`--port 0`, the URL read
//! from its first stdout line), asked with plain HTTP, its event stream read, and stopped
//! when dropped.

use crate::Ws;
use std::io::{BufRead, BufReader, Read, Write};
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

/// A running `pipeline ui`.
pub struct UiServer {
    child: Child,
    pub port: u16,
}

impl UiServer {
    /// Starts `pipeline ui --port 0 EXTRA...` in `ws` and waits for its URL.
    pub fn start(ws: &Ws, extra: &[&str]) -> UiServer {
        let mut args = vec!["ui", "--port", "0"];
        args.extend_from_slice(extra);
        let mut child = ws
            .cmd(&args)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("starting pipeline ui");
        let mut line = String::new();
        let stdout = child.stdout.take().expect("its stdout");
        BufReader::new(stdout)
            .read_line(&mut line)
            .expect("reading the URL pipeline ui prints");
        let port = line
            .trim()
            .strip_prefix("http://127.0.0.1:")
            .and_then(|r| r.trim_end_matches('/').parse().ok())
            .unwrap_or_else(|| panic!("pipeline ui printed {line:?}, not http://127.0.0.1:PORT/"));
        UiServer { child, port }
    }

    /// The URL of `path` (which starts with `/`).
    pub fn url(&self, path: &str) -> String {
        format!("http://127.0.0.1:{}{path}", self.port)
    }

    /// GET `path` exactly as written (no normalisation): status and body as text.
    pub fn get(&self, path: &str) -> (u16, String) {
        let (status, body) = crate::servers::http(self.port, "GET", path, b"");
        (status, String::from_utf8_lossy(&body).into_owned())
    }

    /// Reads `/events` until `done` says the data lines so far suffice, or `limit` passes;
    /// returns the data lines. `during` runs once the stream is open (e.g. starts a run).
    pub fn events(
        &self,
        limit: Duration,
        during: impl FnOnce(),
        mut done: impl FnMut(&[String]) -> bool,
    ) -> Vec<String> {
        let mut s = std::net::TcpStream::connect(("127.0.0.1", self.port)).unwrap();
        s.set_read_timeout(Some(Duration::from_millis(200)))
            .unwrap();
        s.write_all(b"GET /events HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
            .unwrap();
        let mut buf = Vec::new();
        let mut chunk = [0u8; 4096];
        // The stream's first comment says it is open.
        let start = Instant::now();
        while !String::from_utf8_lossy(&buf).contains(": pipeline ui events") {
            assert!(start.elapsed() < limit, "the event stream did not open");
            if let Ok(n) = s.read(&mut chunk) {
                buf.extend_from_slice(&chunk[..n]);
            }
        }
        during();
        let mut lines = Vec::new();
        while start.elapsed() < limit && !done(&lines) {
            if let Ok(n) = s.read(&mut chunk) {
                if n == 0 {
                    break;
                }
                buf.extend_from_slice(&chunk[..n]);
            }
            lines = String::from_utf8_lossy(&buf)
                .lines()
                .filter_map(|l| l.strip_prefix("data: ").map(str::to_string))
                .collect();
        }
        lines
    }
}

impl Drop for UiServer {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
