//! A small WebDriver client (JSON over HTTP on std's TcpStream, through
//! [`crate::servers::http`]) driving a headless Chromium through `chromedriver`, for the
//! browser tests of `pipeline ui`. Debian's `chromium` and `chromium-driver` are its
//! prerequisite: missing, [`Browser::start`] reports it (a failure under `CI=true`).

use serde_json::{Value, json};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The key of an element reference in WebDriver answers.
const ELEMENT: &str = "element-6066-11e4-a52e-4f735466cecf";

/// A chromedriver and one headless Chromium session; both end when dropped.
pub struct Browser {
    driver: Child,
    port: u16,
    session: String,
}

/// How to install what the browser tests need.
pub const INSTALL: &str =
    "needs chromium and chromium-driver: apt-get install chromium chromium-driver";

impl Browser {
    /// Starts chromedriver on a free port and a headless session; None (see
    /// [`crate::prerequisite::missing`]) if they are not installed.
    #[track_caller]
    pub fn start() -> Option<Browser> {
        let chromium = ["/usr/bin/chromium", "/usr/bin/chromium-browser"]
            .into_iter()
            .find(|p| Path::new(p).exists());
        let Some(chromium) = chromium else {
            return crate::prerequisite::missing(INSTALL);
        };
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .map(|a| a.port())
            .expect("a free port");
        let Ok(driver) = Command::new("chromedriver")
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
        else {
            return crate::prerequisite::missing(INSTALL);
        };
        let mut b = Browser {
            driver,
            port,
            session: String::new(),
        };
        let start = Instant::now();
        while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
            assert!(
                start.elapsed() < Duration::from_secs(20),
                "chromedriver did not start"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
        let caps = json!({"capabilities": {"alwaysMatch": {
            "browserName": "chrome",
            "goog:chromeOptions": {
                "binary": chromium,
                "args": ["--headless=new", "--no-sandbox", "--disable-gpu",
                         "--disable-dev-shm-usage", "--window-size=1280,1000",
                         "--no-first-run", "--disable-background-networking"]
            }
        }}});
        let v = b.call("POST", "/session", Some(caps));
        b.session = v["sessionId"]
            .as_str()
            .unwrap_or_else(|| panic!("no session: {v}"))
            .to_string();
        Some(b)
    }

    /// One WebDriver command; its `value`. Panics on an error answer.
    fn call(&self, method: &str, path: &str, body: Option<Value>) -> Value {
        let body = body.map(|b| b.to_string()).unwrap_or_default();
        let (status, out) = crate::servers::http(self.port, method, path, body.as_bytes());
        let v: Value = serde_json::from_slice(&out).unwrap_or(Value::Null);
        assert_eq!(status, 200, "{method} {path}: {v}");
        v["value"].clone()
    }

    fn session_call(&self, method: &str, path: &str, body: Option<Value>) -> Value {
        self.call(method, &format!("/session/{}{path}", self.session), body)
    }

    /// Loads `url` and waits for it.
    pub fn goto(&self, url: &str) {
        self.session_call("POST", "/url", Some(json!({ "url": url })));
    }

    /// Runs `script` (a function body; `return` gives its value) in the page.
    pub fn script(&self, script: &str) -> Value {
        self.session_call(
            "POST",
            "/execute/sync",
            Some(json!({"script": script, "args": []})),
        )
    }

    /// The elements matching CSS `selector`.
    fn find_all(&self, selector: &str) -> Vec<String> {
        let v = self.session_call(
            "POST",
            "/elements",
            Some(json!({"using": "css selector", "value": selector})),
        );
        v.as_array()
            .into_iter()
            .flatten()
            .filter_map(|e| e[ELEMENT].as_str().map(str::to_string))
            .collect()
    }

    /// The visible text of the first element matching `selector` (None: there is none).
    pub fn text(&self, selector: &str) -> Option<String> {
        let id = self.find_all(selector).into_iter().next()?;
        let v = self.session_call("GET", &format!("/element/{id}/text"), None);
        v.as_str().map(str::to_string)
    }

    /// How many elements match `selector`.
    pub fn count(&self, selector: &str) -> usize {
        self.find_all(selector).len()
    }

    /// Clicks the first element matching `selector`.
    pub fn click(&self, selector: &str) {
        let id = self
            .find_all(selector)
            .into_iter()
            .next()
            .unwrap_or_else(|| panic!("no element {selector}"));
        self.session_call("POST", &format!("/element/{id}/click"), Some(json!({})));
    }

    /// Waits until `script` returns true (polling), or panics after `limit` saying `what`.
    pub fn wait_until(&self, script: &str, limit: Duration, what: &str) {
        let start = Instant::now();
        while self.script(script) != Value::Bool(true) {
            assert!(start.elapsed() < limit, "waited {limit:?} for {what}");
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// Writes a screenshot of the page as PNG to `path`; returns its size in bytes.
    pub fn screenshot(&self, path: &Path) -> usize {
        let v = self.session_call("GET", "/screenshot", None);
        let png = base64_decode(v.as_str().expect("base64 PNG"));
        std::fs::write(path, &png).expect("writing the screenshot");
        png.len()
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        if !self.session.is_empty() {
            let _ = crate::servers::http(
                self.port,
                "DELETE",
                &format!("/session/{}", self.session),
                b"",
            );
        }
        let _ = self.driver.kill();
        let _ = self.driver.wait();
    }
}

/// Standard base64 (padding ignored) to bytes.
fn base64_decode(s: &str) -> Vec<u8> {
    let value = |c: u8| -> Option<u32> {
        Some(match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            _ => return None,
        } as u32)
    };
    let digits: Vec<u32> = s.bytes().filter_map(value).collect();
    let mut out = Vec::with_capacity(digits.len() * 3 / 4);
    for chunk in digits.chunks(4) {
        let n = chunk.iter().fold(0u32, |acc, d| (acc << 6) | d) << (6 * (4 - chunk.len()));
        let bytes = [(n >> 16) as u8, (n >> 8) as u8, n as u8];
        out.extend_from_slice(&bytes[..chunk.len().saturating_sub(1)]);
    }
    out
}

#[cfg(test)]
mod tests {
    #[test]
    fn base64_decodes_with_and_without_padding() {
        assert_eq!(super::base64_decode("aGVsbG8="), b"hello");
        assert_eq!(super::base64_decode("aGk"), b"hi");
        assert_eq!(super::base64_decode("YWJj"), b"abc");
    }
}
