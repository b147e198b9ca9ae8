//! HTML building blocks: escaping (the figures crate's), the page frame (navigation, the embedded stylesheet, the
//! one script), tables, and links that work both served and as static files.

use std::fmt::Write;

/// The stylesheet, inlined in every page.
pub const CSS: &str = include_str!("../assets/ui.css");
/// The one script (sorting, filtering, live updates, picking experiments), served as `ui.js`.
pub const JS: &str = include_str!("../assets/ui.js");

/// Escapes text for HTML content and attribute values: the report's escaping
/// (`figures::escape_html`), so that the view and the report it shows agree.
pub use figures::escape_html as esc;

/// How pages link to each other: served (absolute paths) or as files written by `--static`
/// (relative paths with `.html`, from a page `depth` folders below the root).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Site {
    Served,
    Static { depth: usize },
}

impl Site {
    /// The link to page `path` (`""` the graph, `"stages/fig9"`, `"experiments"`).
    pub fn page(&self, path: &str) -> String {
        match self {
            Site::Served => format!("/{}", crate::paths::percent_encode(path)),
            Site::Static { depth } => {
                let file = if path.is_empty() { "index" } else { path };
                format!(
                    "{}{}.html",
                    "../".repeat(*depth),
                    crate::paths::percent_encode(file)
                )
            }
        }
    }

    /// The link to a workspace file (`results/fig9/x.svg`), served by `/files/` or copied
    /// under `files/` by `--static`.
    pub fn file(&self, rel: &str) -> String {
        let rel = crate::paths::percent_encode(rel);
        match self {
            Site::Served => format!("/files/{rel}"),
            Site::Static { depth } => format!("{}files/{rel}", "../".repeat(*depth)),
        }
    }

    /// The link to an asset (`ui.js`).
    pub fn asset(&self, name: &str) -> String {
        match self {
            Site::Served => format!("/{name}"),
            Site::Static { depth } => format!("{}{name}", "../".repeat(*depth)),
        }
    }

    pub fn is_static(&self) -> bool {
        matches!(self, Site::Static { .. })
    }
}

/// The navigation bar's style: the pages' stylesheet starts with it, and the report (whose
/// own stylesheet knows nothing of the bar) gets it with the bar.
pub const NAV_CSS: &str = include_str!("../assets/nav.css");

/// The navigation bar every page starts with.
pub fn nav(site: Site) -> String {
    let links = [
        ("", "Graph"),
        ("experiments", "Experiments"),
        ("report", "Report"),
    ]
    .iter()
    .map(|(p, name)| format!("<a href=\"{}\">{name}</a>", site.page(p)))
    .collect::<Vec<_>>()
    .join(" ");
    format!("<nav class=\"site\">{links}</nav>")
}

/// A whole page: `title`, the navigation, `body`. `page` names it for the script
/// (`data-page`).
pub fn page(site: Site, page: &str, title: &str, body: &str) -> String {
    let live = if site.is_static() { "" } else { " data-live" };
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <meta name=\"viewport\" content=\"width=device-width\">\
         <title>{} · pipeline</title><style>{NAV_CSS}{CSS}</style></head>\
         <body data-page=\"{}\"{live}>{}<main>\n<h1>{}</h1>\n{body}\n</main>\
         <script src=\"{}\"></script></body></html>\n",
        esc(title),
        esc(page),
        nav(site),
        esc(title),
        site.asset("ui.js"),
    )
}

/// A whole HTML document someone else wrote (the report) with the navigation bar put first
/// in its body; the document is otherwise as it was.
pub fn with_nav(site: Site, document: &str) -> String {
    let bar = format!("<style>{NAV_CSS}</style>{}", nav(site));
    let lower = document.to_ascii_lowercase();
    let at = lower
        .find("<body")
        .and_then(|b| lower[b..].find('>').map(|e| b + e + 1));
    match at {
        Some(i) => format!("{}{bar}{}", &document[..i], &document[i..]),
        None => format!("{bar}{document}"),
    }
}

/// A table with a header row; cells are HTML already. `id` and the `sortable` class let the
/// script sort and filter it.
pub fn table(id: &str, headers: &[String], rows: &[Vec<String>]) -> String {
    let mut s = format!("<table id=\"{}\" class=\"sortable\"><thead><tr>", esc(id));
    for h in headers {
        let _ = write!(s, "<th>{h}</th>");
    }
    s.push_str("</tr></thead><tbody>\n");
    for r in rows {
        s.push_str("<tr>");
        for c in r {
            let _ = write!(s, "<td>{c}</td>");
        }
        s.push_str("</tr>\n");
    }
    s.push_str("</tbody></table>\n");
    s
}

/// A number for a table cell: up to 6 significant decimals, no trailing zeros.
pub fn number(v: f64) -> String {
    let s = format!("{v:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.into() }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_escaped_and_links_fit_the_site() {
        assert_eq!(
            esc("<a href=\"x\">&'"),
            "&lt;a href=&quot;x&quot;&gt;&amp;&#39;"
        );
        assert_eq!(Site::Served.page("stages/fig9"), "/stages/fig9");
        assert_eq!(Site::Static { depth: 1 }.page(""), "../index.html");
        assert_eq!(
            Site::Static { depth: 0 }.file("results/a b.csv"),
            "files/results/a%20b.csv"
        );
        assert_eq!(number(0.5), "0.5");
        let doc = "<html><head></head><BODY class=\"x\"><h1>R</h1></BODY></html>";
        let wrapped = with_nav(Site::Served, doc);
        assert!(
            wrapped.starts_with("<html><head></head><BODY class=\"x\"><style>"),
            "{wrapped}"
        );
        assert!(
            wrapped.ends_with("</nav><h1>R</h1></BODY></html>"),
            "{wrapped}"
        );
        assert_eq!(number(2.0), "2");
    }
}
