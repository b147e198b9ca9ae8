//! The server: a blocking listener with a thread per connection (at most
//! [`MAX_CONNECTIONS`] at once), each answering one GET or HEAD and closing, or holding an
//! event stream open. Read-only: nothing a request says writes anything.

use crate::html::{JS, Site};
use crate::http::{Request, Response, event_stream_head, read_request, start_event_stream};
use crate::pages;
use crate::paths::{PathRefusal, percent_decode, resolve_under, safe_segments};
use crate::state::{Ctx, UiError};
use std::net::{TcpListener, TcpStream};
use std::sync::atomic::{AtomicUsize, Ordering};

/// Connections served at once (event streams included); more are answered 503.
pub const MAX_CONNECTIONS: usize = 64;

/// Serves `ctx` on `listener` until the process ends.
pub fn serve(ctx: &Ctx, listener: &TcpListener) {
    let open = AtomicUsize::new(0);
    std::thread::scope(|scope| {
        for stream in listener.incoming().flatten() {
            if open.fetch_add(1, Ordering::SeqCst) >= MAX_CONNECTIONS {
                open.fetch_sub(1, Ordering::SeqCst);
                let _ = Response::error(503, "too many connections").write_to(&stream);
                continue;
            }
            let open = &open;
            scope.spawn(move || {
                connection(ctx, stream);
                open.fetch_sub(1, Ordering::SeqCst);
            });
        }
    });
}

/// Answers one connection.
fn connection(ctx: &Ctx, stream: TcpStream) {
    let _ = stream.set_read_timeout(Some(std::time::Duration::from_secs(10)));
    let Some(req) = read_request(&stream) else {
        let _ = Response::error(400, "not an HTTP request").write_to(&stream);
        return;
    };
    if req.path == "/events" && req.method == "GET" {
        if start_event_stream(&stream).is_ok() {
            crate::live::stream(&ctx.events_dir(), &stream);
        }
        return;
    }
    if req.path == "/events" && req.method == "HEAD" {
        let _ = event_stream_head(&stream);
        return;
    }
    let _ = respond(ctx, &req).write_for(&req.method, &stream);
}

/// The answer to a request other than the event stream.
pub fn respond(ctx: &Ctx, req: &Request) -> Response {
    if req.method != "GET" && req.method != "HEAD" {
        return Response::error(405, "this view is read-only: GET only");
    }
    let Some(rel) = req.path.strip_prefix('/') else {
        return Response::error(400, "the path must start with /");
    };
    // Every path, not only /files/: a `..` in any spelling is refused before routing.
    let decoded = match percent_decode(rel) {
        Some(d) => d,
        None => return Response::error(400, "bad percent-encoding"),
    };
    if safe_segments(&decoded).is_err() {
        return Response::error(403, "the path leaves the workspace");
    }
    let result = match decoded.as_str() {
        "" => pages::graph::render(ctx, Site::Served).map(Some),
        "ui.js" => return Response::ok("text/javascript; charset=utf-8", JS),
        "experiments" => {
            let asked: Vec<String> = req
                .query
                .iter()
                .filter(|(k, _)| k == "metric")
                .map(|(_, v)| v.clone())
                .collect();
            pages::experiments::render(ctx, Site::Served, &asked).map(Some)
        }
        "experiments/diff" => match (req.param("a"), req.param("b")) {
            (Some(a), Some(b)) => {
                pages::experiments::render_diff(ctx, Site::Served, a, b).map(Some)
            }
            _ => return Response::error(400, "diff needs ?a=NAME&b=NAME"),
        },
        "experiments/plot" => match req.param("metric") {
            Some(m) => pages::experiments::render_plot(ctx, Site::Served, m).map(Some),
            None => return Response::error(400, "plot needs ?metric=STAGE.METRIC"),
        },
        "report" => pages::report::render(ctx, Site::Served).map(Some),
        p => {
            if let Some(name) = p.strip_prefix("stages/") {
                pages::stage::render(ctx, Site::Served, name)
            } else if let Some(file) = rel.strip_prefix("files/") {
                return serve_file(ctx, file);
            } else {
                Ok(None)
            }
        }
    };
    match result {
        Ok(Some(html)) => Response::html(html),
        Ok(None) => Response::error(404, "no such page"),
        // A name the request gave that the workspace does not have is the client's error.
        Err(UiError::Engine(engine::EngineError::Usage(msg))) => Response::error(404, &msg),
        Err(e) => Response::error(500, &e.to_string()),
    }
}

/// A published file (under the results or experiments directory), by its type.
fn serve_file(ctx: &Ctx, encoded: &str) -> Response {
    let path = match resolve_under(&ctx.ws.dir, encoded) {
        Ok(p) => p,
        Err(PathRefusal::Missing) => return Response::error(404, "no such file"),
        Err(PathRefusal::BadEncoding) => return Response::error(400, "bad percent-encoding"),
        Err(PathRefusal::Outside) => return Response::error(403, "the path leaves the workspace"),
    };
    let allowed = [ctx.ws.results_dir.clone(), ctx.ws.experiments_dir()]
        .iter()
        .filter_map(|d| d.canonicalize().ok())
        .any(|d| path.starts_with(d));
    if !allowed {
        return Response::error(403, "only published results are served");
    }
    match std::fs::read(&path) {
        Ok(bytes) => Response::ok(content_type(&path), bytes),
        Err(_) => Response::error(404, "no such file"),
    }
}

/// The content type of a file by its extension.
pub fn content_type(path: &std::path::Path) -> &'static str {
    match path.extension().and_then(|e| e.to_str()).unwrap_or("") {
        "svg" => "image/svg+xml",
        "png" => "image/png",
        "html" => "text/html; charset=utf-8",
        "csv" => "text/csv; charset=utf-8",
        "json" => "application/json",
        "md" | "txt" | "yaml" | "yml" | "log" | "dot" => "text/plain; charset=utf-8",
        _ => "application/octet-stream",
    }
}

/// What starting the server can fail with.
pub fn bind(addr: std::net::SocketAddr) -> Result<TcpListener, UiError> {
    TcpListener::bind(addr).map_err(|e| UiError::Io(format!("cannot listen on {addr}: {e}")))
}
