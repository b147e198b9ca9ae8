//! A hostile HTTP remote on 127.0.0.1, for the trust tests: a plain object server in the
//! Bazel layout (`GET`/`HEAD`/`PUT` of files below a directory, like nginx with WebDAV) that
//! the test can turn against its client, path by path: drip an answer one byte at a time,
//! or announce and send an object far larger than any the client should accept.
//!
//! It needs nothing installed (std only), so the tests that use it run everywhere. Forged
//! entries are simply files the test writes into [`Hostile::data`]. Every connection is
//! answered on its own thread and closed after one answer; the server stops when dropped.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// How the server answers a `GET` of one path.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Trick {
    /// The file's bytes, one every `interval` (a 200 with the true length first).
    Drip { interval: Duration },
    /// A 200 announcing `len` bytes, then that many zero bytes as fast as the client reads.
    Huge { len: u64 },
}

/// The server; stops when dropped.
pub struct Hostile {
    dir: tempfile::TempDir,
    pub port: u16,
    tricks: Arc<Mutex<BTreeMap<String, Trick>>>,
    stop: Arc<AtomicBool>,
}

impl Hostile {
    /// Starts a server on a free port, serving an empty directory.
    pub fn start() -> Hostile {
        let dir = tempfile::tempdir().expect("a temporary directory");
        let listener = TcpListener::bind("127.0.0.1:0").expect("a free port on 127.0.0.1");
        let port = listener.local_addr().expect("the bound port").port();
        listener
            .set_nonblocking(true)
            .expect("a non-blocking listener");
        let tricks: Arc<Mutex<BTreeMap<String, Trick>>> = Arc::default();
        let stop = Arc::new(AtomicBool::new(false));
        let (root, t, s) = (dir.path().to_path_buf(), tricks.clone(), stop.clone());
        std::thread::spawn(move || serve(listener, root, t, s));
        Hostile {
            dir,
            port,
            tricks,
            stop,
        }
    }

    /// The remote's URL (`http://127.0.0.1:PORT/cache`).
    pub fn url(&self) -> String {
        format!("http://127.0.0.1:{}/cache", self.port)
    }

    /// The directory served as the URL's `/cache`: `cas/<hex>` and `ac/<hex>` files.
    pub fn data(&self) -> PathBuf {
        self.dir.path().join("cache")
    }

    /// Answers `GET`s of `path` (below the URL, e.g. `ac/<hex>`) with `trick` from now on.
    pub fn trick(&self, path: &str, trick: Trick) {
        self.tricks
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .insert(path.to_string(), trick);
    }

    /// Answers every `GET` with `trick` (`*` stands for any path).
    pub fn trick_all(&self, trick: Trick) {
        self.trick("*", trick);
    }
}

impl Drop for Hostile {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}

fn serve(
    listener: TcpListener,
    root: PathBuf,
    tricks: Arc<Mutex<BTreeMap<String, Trick>>>,
    stop: Arc<AtomicBool>,
) {
    while !stop.load(Ordering::Relaxed) {
        match listener.accept() {
            Ok((conn, _)) => {
                let (root, tricks, stop) = (root.clone(), tricks.clone(), stop.clone());
                std::thread::spawn(move || {
                    let _ = answer(conn, &root, &tricks, &stop);
                });
            }
            Err(_) => std::thread::sleep(Duration::from_millis(5)),
        }
    }
}

/// Reads one request and answers it.
fn answer(
    conn: TcpStream,
    root: &Path,
    tricks: &Mutex<BTreeMap<String, Trick>>,
    stop: &AtomicBool,
) -> std::io::Result<()> {
    conn.set_nonblocking(false)?;
    let mut reader = BufReader::new(conn.try_clone()?);
    let mut line = String::new();
    reader.read_line(&mut line)?;
    let mut words = line.split_whitespace();
    let (method, target) = (
        words.next().unwrap_or("").to_string(),
        words.next().unwrap_or("/").to_string(),
    );
    let mut length = 0usize;
    loop {
        let mut h = String::new();
        if reader.read_line(&mut h)? == 0 || h.trim().is_empty() {
            break;
        }
        if let Some((k, v)) = h.split_once(':')
            && k.trim().eq_ignore_ascii_case("content-length")
        {
            length = v.trim().parse().unwrap_or(0);
        }
    }
    let mut body = vec![0; length];
    reader.read_exact(&mut body)?;
    let rel = target.trim_start_matches('/');
    let path = root.join(rel);
    let below = rel.strip_prefix("cache/").unwrap_or(rel).to_string();
    let mut out = conn;
    match method.as_str() {
        "PUT" => {
            if let Some(parent) = path.parent() {
                std::fs::create_dir_all(parent)?;
            }
            std::fs::write(&path, &body)?;
            out.write_all(b"HTTP/1.1 201 Created\r\nContent-Length: 0\r\nConnection: close\r\n\r\n")
        }
        "GET" | "HEAD" => {
            let trick = {
                let t = tricks.lock().unwrap_or_else(|p| p.into_inner());
                t.get(&below).or_else(|| t.get("*")).cloned()
            };
            let head = method == "HEAD";
            match (std::fs::read(&path), trick) {
                (_, Some(Trick::Huge { len })) => {
                    write!(
                        out,
                        "HTTP/1.1 200 OK\r\nContent-Length: {len}\r\nConnection: close\r\n\r\n"
                    )?;
                    let chunk = vec![0u8; 64 * 1024];
                    let mut left = len;
                    while left > 0 && !head && !stop.load(Ordering::Relaxed) {
                        let n = left.min(chunk.len() as u64) as usize;
                        out.write_all(&chunk[..n])?;
                        left -= n as u64;
                    }
                    Ok(())
                }
                (Ok(bytes), trick) => {
                    write!(
                        out,
                        "HTTP/1.1 200 OK\r\nContent-Length: {}\r\nConnection: close\r\n\r\n",
                        bytes.len()
                    )?;
                    if head {
                        return Ok(());
                    }
                    match trick {
                        Some(Trick::Drip { interval }) => {
                            for b in bytes {
                                if stop.load(Ordering::Relaxed) {
                                    break;
                                }
                                out.write_all(&[b])?;
                                out.flush()?;
                                std::thread::sleep(interval);
                            }
                            Ok(())
                        }
                        _ => out.write_all(&bytes),
                    }
                }
                (Err(_), _) => out.write_all(
                    b"HTTP/1.1 404 Not Found\r\nContent-Length: 0\r\nConnection: close\r\n\r\n",
                ),
            }
        }
        _ => out.write_all(
            b"HTTP/1.1 405 Method Not Allowed\r\nContent-Length: 0\r\nConnection: close\r\n\r\n",
        ),
    }
}
