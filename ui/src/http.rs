//! Just enough HTTP/1.1 for a read-only view: a GET or HEAD request line and its headers in,
//! one response (or an event stream) out, the connection closed after it. A HEAD answer is
//! the GET answer's head without its body.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;

/// A parsed request: its method, its path (still percent-encoded) and its query pairs.
#[derive(Debug, Clone, PartialEq)]
pub struct Request {
    pub method: String,
    pub path: String,
    pub query: Vec<(String, String)>,
}

impl Request {
    /// The decoded value of query parameter `name`.
    pub fn param(&self, name: &str) -> Option<&str> {
        self.query
            .iter()
            .find(|(k, _)| k == name)
            .map(|(_, v)| v.as_str())
    }
}

/// The largest request head read (a view's URLs are short).
const MAX_HEAD: u64 = 16 * 1024;

/// Reads the request head from `stream`; None if it is not a well-formed HTTP request.
pub fn read_request(stream: &TcpStream) -> Option<Request> {
    let mut reader = BufReader::new(stream.take(MAX_HEAD));
    let mut line = String::new();
    reader.read_line(&mut line).ok()?;
    let mut parts = line.split_whitespace();
    let method = parts.next()?.to_string();
    let target = parts.next()?;
    parts.next().filter(|v| v.starts_with("HTTP/"))?;
    // The headers are read and dropped: nothing in them changes a read-only answer.
    loop {
        let mut h = String::new();
        if reader.read_line(&mut h).ok()? == 0 || h.trim().is_empty() {
            break;
        }
    }
    let (path, query) = target.split_once('?').unwrap_or((target, ""));
    Some(Request {
        method,
        path: path.to_string(),
        query: parse_query(query),
    })
}

/// `a=1&b=x+y` as decoded pairs (`+` is a space in a form's query).
pub fn parse_query(q: &str) -> Vec<(String, String)> {
    q.split('&')
        .filter(|p| !p.is_empty())
        .filter_map(|p| {
            let (k, v) = p.split_once('=').unwrap_or((p, ""));
            let dec = |s: &str| crate::paths::percent_decode(&s.replace('+', " "));
            Some((dec(k)?, dec(v)?))
        })
        .collect()
}

/// One whole response.
pub struct Response {
    pub status: u16,
    pub content_type: &'static str,
    pub body: Vec<u8>,
}

impl Response {
    pub fn ok(content_type: &'static str, body: impl Into<Vec<u8>>) -> Response {
        Response {
            status: 200,
            content_type,
            body: body.into(),
        }
    }

    pub fn html(body: String) -> Response {
        Response::ok("text/html; charset=utf-8", body)
    }

    /// A plain-text error page with `status`.
    pub fn error(status: u16, text: &str) -> Response {
        Response {
            status,
            content_type: "text/plain; charset=utf-8",
            body: format!("{status} {}: {text}\n", reason(status)).into_bytes(),
        }
    }

    /// Writes the response; the connection closes after it.
    pub fn write_to(&self, w: impl Write) -> std::io::Result<()> {
        self.write(w, true)
    }

    /// Writes the answer to `method`: a HEAD request gets the same head (its
    /// Content-Length the body's) and no body.
    pub fn write_for(&self, method: &str, w: impl Write) -> std::io::Result<()> {
        self.write(w, method != "HEAD")
    }

    fn write(&self, mut w: impl Write, with_body: bool) -> std::io::Result<()> {
        write!(
            w,
            "HTTP/1.1 {} {}\r\nContent-Type: {}\r\nContent-Length: {}\r\n{}Connection: close\r\n\r\n",
            self.status,
            reason(self.status),
            self.content_type,
            self.body.len(),
            SECURITY_HEADERS,
        )?;
        if with_body {
            w.write_all(&self.body)?;
        }
        w.flush()
    }
}

/// What every answer says: nothing may be loaded from another origin, and nothing embeds it.
pub const SECURITY_HEADERS: &str = "Content-Security-Policy: default-src 'self'; img-src 'self' data:; style-src 'self' 'unsafe-inline'; frame-ancestors 'none'\r\nX-Content-Type-Options: nosniff\r\nCache-Control: no-store\r\n";

/// The head of a server-sent event stream.
const EVENT_STREAM_HEAD: &str = "HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\n";

/// Starts a server-sent event stream on `w`.
pub fn start_event_stream(mut w: impl Write) -> std::io::Result<()> {
    write!(
        w,
        "{EVENT_STREAM_HEAD}{SECURITY_HEADERS}Connection: close\r\n\r\n: pipeline ui events\n\n"
    )?;
    w.flush()
}

/// What a HEAD request of the event stream gets: its head, no events.
pub fn event_stream_head(mut w: impl Write) -> std::io::Result<()> {
    write!(
        w,
        "{EVENT_STREAM_HEAD}{SECURITY_HEADERS}Connection: close\r\n\r\n"
    )?;
    w.flush()
}

fn reason(status: u16) -> &'static str {
    match status {
        200 => "OK",
        400 => "Bad Request",
        403 => "Forbidden",
        404 => "Not Found",
        405 => "Method Not Allowed",
        _ => "Internal Server Error",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_head_answer_is_the_get_head_without_the_body() {
        let r = Response::html("<p>hello</p>".into());
        let (mut get, mut head) = (Vec::new(), Vec::new());
        r.write_for("GET", &mut get).unwrap();
        r.write_for("HEAD", &mut head).unwrap();
        let get = String::from_utf8(get).unwrap();
        let head = String::from_utf8(head).unwrap();
        assert!(get.ends_with("\r\n\r\n<p>hello</p>"), "{get}");
        assert!(head.ends_with("\r\n\r\n"), "{head}");
        assert_eq!(get.strip_suffix("<p>hello</p>"), Some(head.as_str()));
        assert!(head.contains("Content-Length: 12\r\n"), "{head}");
    }

    #[test]
    fn a_query_decodes_plus_and_percent() {
        assert_eq!(
            parse_query("a=x+y&b=%CE%B7&c"),
            [
                ("a".to_string(), "x y".to_string()),
                ("b".to_string(), "η".to_string()),
                ("c".to_string(), String::new())
            ]
        );
    }
}
