//! Real servers for the remote-cache tests, started through `ci/remote-servers.sh` on
//! 127.0.0.1: nginx with WebDAV, and moto's S3-compatible server. Each test starts its own on
//! a free port and stops it when dropped (and the script's `timeout` stops it anyway).
//! The tests are `#[ignore]`d; run with `--ignored`, a server that is not installed is a
//! missing prerequisite (fails under `CI=true`, see [`crate::prerequisite`]), and one that is
//! installed but cannot start fails the test.

use crate::prerequisite::missing;
use crate::{Run, Ws};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const SCRIPT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../ci/remote-servers.sh");

/// The script's exit code for "this server is not installed".
const NOT_INSTALLED: i32 = 3;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// nginx with WebDAV PUT.
    WebDav,
    /// nginx without it: GET and HEAD work, PUT is answered 405.
    ReadOnly,
    /// moto's S3 server, bucket `cache`.
    S3,
}

pub struct Server {
    pub kind: Kind,
    pub dir: tempfile::TempDir,
    pub port: u16,
    child: Option<Child>,
}

/// Why a server did not start.
enum StartError {
    /// The script says it is not installed.
    NotInstalled(String),
    Failed(String),
}

impl From<String> for StartError {
    fn from(why: String) -> StartError {
        StartError::Failed(why)
    }
}

/// Starts `kind`. Not installed, it is [`missing`] (saying how to install it); installed but
/// unable to start, it fails the test saying why.
#[track_caller]
pub fn start(kind: Kind) -> Option<Server> {
    match Server::start(kind) {
        Ok(s) => Some(s),
        // The script's message names what is missing and `ci/remote-servers.sh install`.
        Err(StartError::NotInstalled(why)) => missing(format!("no {kind:?} server: {why}")),
        Err(StartError::Failed(why)) => panic!("{kind:?} server did not start: {why}"),
    }
}

fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    l.local_addr().unwrap().port()
}

impl Server {
    fn start(kind: Kind) -> Result<Server, StartError> {
        let dir = tempfile::tempdir().map_err(|e| e.to_string())?;
        let mut s = Server {
            kind,
            dir,
            port: 0,
            child: None,
        };
        let mut last = String::new();
        for _ in 0..3 {
            match s.spawn(free_port()) {
                Ok(()) => {
                    if kind == Kind::S3 {
                        s.create_bucket()?;
                    }
                    return Ok(s);
                }
                Err(StartError::Failed(e)) => last = e,
                Err(not_installed) => return Err(not_installed),
            }
        }
        Err(StartError::Failed(last))
    }

    /// Starts the server on `port` and waits until it answers.
    fn spawn(&mut self, port: u16) -> Result<(), StartError> {
        let mode = match self.kind {
            Kind::WebDav | Kind::ReadOnly => "webdav",
            Kind::S3 => "s3",
        };
        let log =
            std::fs::File::create(self.dir.path().join("server.log")).map_err(|e| e.to_string())?;
        let mut cmd = Command::new("bash");
        cmd.arg(SCRIPT)
            .arg(mode)
            .arg(self.dir.path())
            .arg(port.to_string())
            // Long enough for the longest test that holds one (the paper's S3 round trip took
            // over 15 minutes on a loaded machine, where a 900 s limit stopped moto mid-test);
            // the server still stops by itself if the test dies without dropping it.
            .env("PIPELINE_SERVER_TTL", "3600")
            .stdin(Stdio::null())
            .stdout(log.try_clone().map_err(|e| e.to_string())?)
            .stderr(log);
        if self.kind == Kind::ReadOnly {
            cmd.arg("read-only");
        }
        let mut child = cmd
            .spawn()
            .map_err(|e| format!("cannot run {SCRIPT}: {e}"))?;
        let t0 = Instant::now();
        loop {
            if let Some(status) = child.try_wait().map_err(|e| e.to_string())? {
                let log =
                    std::fs::read_to_string(self.dir.path().join("server.log")).unwrap_or_default();
                if status.code() == Some(NOT_INSTALLED) {
                    return Err(StartError::NotInstalled(log.trim().to_string()));
                }
                return Err(StartError::Failed(format!(
                    "exited with {status}: {}",
                    log.trim()
                )));
            }
            if std::net::TcpStream::connect(("127.0.0.1", port)).is_ok() {
                break;
            }
            if t0.elapsed() > Duration::from_secs(60) {
                let _ = child.kill();
                return Err(StartError::Failed(
                    "did not start listening within 60 s".into(),
                ));
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        self.port = port;
        self.child = Some(child);
        Ok(())
    }

    fn create_bucket(&self) -> Result<(), String> {
        let (status, _) = http(self.port, "PUT", "/cache", b"");
        if status == 200 {
            Ok(())
        } else {
            Err(format!("creating the bucket: answered {status}"))
        }
    }

    /// The remote URL the binary is given.
    pub fn url(&self) -> String {
        match self.kind {
            Kind::WebDav | Kind::ReadOnly => format!("http://127.0.0.1:{}/cache", self.port),
            Kind::S3 => "s3://cache/paper".to_string(),
        }
    }

    /// Environment for the binary (the S3 endpoint and dummy credentials).
    pub fn env(&self) -> Vec<(String, String)> {
        match self.kind {
            Kind::S3 => vec![
                (
                    "AWS_ENDPOINT".into(),
                    format!("http://127.0.0.1:{}", self.port),
                ),
                ("AWS_ALLOW_HTTP".into(), "true".into()),
                ("AWS_ACCESS_KEY_ID".into(), "test".into()),
                ("AWS_SECRET_ACCESS_KEY".into(), "test".into()),
                ("AWS_REGION".into(), "us-east-1".into()),
            ],
            _ => Vec::new(),
        }
    }

    /// Where nginx keeps the remote's files (`cas/`, `ac/`).
    pub fn data(&self) -> PathBuf {
        self.dir.path().join("data").join("cache")
    }

    /// Stops the server (SIGTERM; nginx closes every connection at once).
    pub fn stop(&mut self) {
        let Some(mut child) = self.child.take() else {
            return;
        };
        let _ = Command::new("kill")
            .arg("-TERM")
            .arg(child.id().to_string())
            .status();
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_secs(10) {
            if let Ok(Some(_)) = child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = child.kill();
        let _ = child.wait();
    }

    /// Starts the same server again on the same port and data, as `kind`.
    pub fn restart_as(&mut self, kind: Kind) {
        self.stop();
        self.kind = kind;
        let port = self.port;
        if let Err(StartError::Failed(e) | StartError::NotInstalled(e)) = self.spawn(port) {
            panic!("restarting {kind:?}: {e}");
        }
    }

    /// Runs the binary in `ws` with this server's environment.
    pub fn run(&self, ws: &Ws, args: &[&str]) -> Run {
        let mut c = ws.cmd(args);
        for (k, v) in self.env() {
            c.env(k, v);
        }
        Run::of(&mut c)
    }

    /// Like `run`, asserting the exit code.
    pub fn expect(&self, ws: &Ws, args: &[&str], code: i32) -> Run {
        self.run(ws, args)
            .expect_code(code, format_args!("pipeline {args:?}"))
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.stop();
    }
}

/// The bytes of one HTTP response: up to the end of its body when it gives a
/// `Content-Length` (a server may keep the connection open despite `Connection: close`, as
/// chromedriver does), otherwise up to the end of the connection.
fn read_response(s: &mut std::net::TcpStream) -> Vec<u8> {
    use std::io::Read;
    let mut out = Vec::new();
    let mut buf = [0u8; 16 * 1024];
    loop {
        if let Some(end) = out.windows(4).position(|w| w == b"\r\n\r\n") {
            let head = String::from_utf8_lossy(&out[..end]).to_ascii_lowercase();
            let length = head.lines().find_map(|l| {
                l.strip_prefix("content-length:")
                    .and_then(|v| v.trim().parse::<usize>().ok())
            });
            if let Some(n) = length
                && out.len() >= end + 4 + n
            {
                out.truncate(end + 4 + n);
                return out;
            }
        }
        match s.read(&mut buf) {
            Ok(0) | Err(_) => return out,
            Ok(n) => out.extend_from_slice(&buf[..n]),
        }
    }
}

/// One plain HTTP/1.1 request to 127.0.0.1:`port` (no client library needed): status, body.
pub fn http(port: u16, method: &str, path: &str, body: &[u8]) -> (u16, Vec<u8>) {
    use std::io::Write;
    let mut s = std::net::TcpStream::connect(("127.0.0.1", port)).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    let head = format!(
        "{method} {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nContent-Length: {}\r\nConnection: close\r\n\r\n",
        body.len()
    );
    s.write_all(head.as_bytes()).unwrap();
    s.write_all(body).unwrap();
    let out = read_response(&mut s);
    let text = String::from_utf8_lossy(&out);
    let status = text
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    let body = match out.windows(4).position(|w| w == b"\r\n\r\n") {
        Some(i) => out[i + 4..].to_vec(),
        None => Vec::new(),
    };
    (status, body)
}
