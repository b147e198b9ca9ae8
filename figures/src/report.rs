//! Report rendering: Markdown to ONE self-contained HTML file. Images are looked up through
//! an [`AssetResolver`] (in-memory assets, or files under a base directory) and embedded as
//! base64 data URIs, so the file can be mailed or archived alone. Headings get stable ids
//! for linking. A small CSS is embedded; nothing is fetched when the page is opened.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use pulldown_cmark::{CowStr, Event, Options, Parser, Tag, TagEnd, html};

use crate::base64;

/// Bytes of an image with their media type (e.g. `image/svg+xml`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Asset {
    /// MIME type written into the data URI.
    pub media_type: String,
    /// Raw file contents.
    pub bytes: Vec<u8>,
}

/// Finds the bytes behind an image target of the Markdown (`![alt](target)`): first among
/// the assets inserted by name, then as a file relative to the base directory, if one is set.
#[derive(Debug, Clone, Default)]
pub struct AssetResolver {
    base_dir: Option<PathBuf>,
    assets: BTreeMap<String, Asset>,
}

impl AssetResolver {
    /// A resolver with no assets and no base directory: every image is reported missing.
    pub fn new() -> Self {
        AssetResolver::default()
    }

    /// A resolver that reads image files relative to `dir`.
    pub fn from_dir(dir: impl Into<PathBuf>) -> Self {
        AssetResolver {
            base_dir: Some(dir.into()),
            assets: BTreeMap::new(),
        }
    }

    /// Registers in-memory bytes under `target` (the exact string used in the Markdown).
    pub fn insert(
        &mut self,
        target: impl Into<String>,
        media_type: impl Into<String>,
        bytes: Vec<u8>,
    ) {
        self.assets.insert(
            target.into(),
            Asset {
                media_type: media_type.into(),
                bytes,
            },
        );
    }

    /// Builder form of [`AssetResolver::insert`].
    pub fn with(
        mut self,
        target: impl Into<String>,
        media_type: impl Into<String>,
        bytes: Vec<u8>,
    ) -> Self {
        self.insert(target, media_type, bytes);
        self
    }

    /// The asset for `target`, or why there is none.
    pub fn resolve(&self, target: &str) -> Result<Asset, String> {
        if let Some(a) = self.assets.get(target) {
            return Ok(a.clone());
        }
        let Some(dir) = &self.base_dir else {
            return Err("no asset registered under this name".to_string());
        };
        if target.contains("://") {
            return Err("remote images are not embedded; save the file next to the report".into());
        }
        let path = dir.join(target);
        let media_type = media_type_of(&path).ok_or_else(|| {
            format!(
                "{}: unsupported image type; use .svg, .png, .jpg, .gif or .webp",
                path.display()
            )
        })?;
        let bytes = std::fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(Asset {
            media_type: media_type.to_string(),
            bytes,
        })
    }
}

fn media_type_of(path: &Path) -> Option<&'static str> {
    let ext = path.extension()?.to_str()?.to_ascii_lowercase();
    Some(match ext.as_str() {
        "svg" => "image/svg+xml",
        "png" => "image/png",
        "jpg" | "jpeg" => "image/jpeg",
        "gif" => "image/gif",
        "webp" => "image/webp",
        _ => return None,
    })
}

const CSS: &str = "\
body{margin:0;background:#fff;color:#1b1b1b;font:16px/1.5 'DejaVu Sans',system-ui,sans-serif}
main{max-width:60rem;margin:0 auto;padding:1.5rem 1.25rem 4rem}
h1,h2,h3,h4{line-height:1.25;margin:1.6em 0 .5em}
h1{font-size:1.9rem;border-bottom:2px solid #ddd;padding-bottom:.3em}
h2{font-size:1.45rem;border-bottom:1px solid #e5e5e5;padding-bottom:.2em}
a{color:#0b5cad}
code{font:.9em/1.4 'DejaVu Sans Mono',ui-monospace,monospace;background:#f3f3f3;padding:.1em .3em;border-radius:3px}
pre{background:#f6f6f6;border:1px solid #e2e2e2;border-radius:4px;padding:.8em 1em;overflow-x:auto}
pre code{background:none;padding:0}
table{border-collapse:collapse;margin:1em 0;font-size:.95em;display:block;overflow-x:auto}
th,td{border:1px solid #d4d4d4;padding:.3em .65em}
th{background:#f2f2f2}
tr:nth-child(even) td{background:#fafafa}
img{max-width:100%;height:auto;display:block;margin:1em auto}
blockquote{margin:1em 0;padding:.2em 1em;border-left:4px solid #ccc;color:#444}
.missing-asset{display:inline-block;color:#8a1c1c;background:#fdecec;border:1px solid #e3a3a3;padding:.2em .5em;border-radius:3px}
";

/// Escapes text for HTML content and attribute values (`&`, `<`, `>`, `"`, `'`): the
/// report's and the browser view's (`ui`) one escaping.
pub fn escape_html(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

fn markdown_options() -> Options {
    Options::ENABLE_TABLES
        | Options::ENABLE_STRIKETHROUGH
        | Options::ENABLE_FOOTNOTES
        | Options::ENABLE_HEADING_ATTRIBUTES
}

/// GitHub-like slug: lower case, alphanumerics kept, runs of anything else become one '-'.
pub fn slug(text: &str) -> String {
    let mut out = String::new();
    for c in text.chars().flat_map(char::to_lowercase) {
        if c.is_alphanumeric() {
            out.push(c);
        } else if !out.ends_with('-') && !out.is_empty() {
            out.push('-');
        }
    }
    let trimmed = out.trim_end_matches('-').to_string();
    if trimmed.is_empty() {
        "section".to_string()
    } else {
        trimmed
    }
}

/// Every heading of `md` in document order as (level, text, id), with the ids that
/// [`markdown_to_html`] gives them (explicit `{#id}` attributes kept, repeats numbered), so
/// that a table of contents can link to them.
pub fn heading_ids(md: &str) -> Vec<(usize, String, String)> {
    let events: Vec<Event> = Parser::new_ext(md, markdown_options()).collect();
    let mut used_ids: BTreeSet<String> = BTreeSet::new();
    for e in &events {
        if let Event::Start(Tag::Heading { id: Some(id), .. }) = e {
            used_ids.insert(id.to_string());
        }
    }
    let mut out = Vec::new();
    for (i, e) in events.iter().enumerate() {
        if let Event::Start(Tag::Heading { level, id, .. }) = e {
            let text: String = events[i + 1..]
                .iter()
                .take_while(|e| !matches!(e, Event::End(TagEnd::Heading(_))))
                .filter_map(|e| match e {
                    Event::Text(t) | Event::Code(t) => Some(t.as_ref()),
                    _ => None,
                })
                .collect();
            let id = match id {
                Some(id) => id.to_string(),
                None => {
                    let base = slug(&text);
                    let mut id = base.clone();
                    let mut n = 1;
                    while used_ids.contains(&id) {
                        id = format!("{base}-{n}");
                        n += 1;
                    }
                    used_ids.insert(id.clone());
                    id
                }
            };
            out.push((*level as usize, text, id));
        }
    }
    out
}

/// Image targets of `md` that `assets` cannot resolve, each with the reason, in document
/// order. A caller that must not publish a report with holes checks this first.
pub fn unresolved_images(md: &str, assets: &AssetResolver) -> Vec<(String, String)> {
    Parser::new_ext(md, markdown_options())
        .filter_map(|e| match e {
            Event::Start(Tag::Image { dest_url, .. }) => assets
                .resolve(&dest_url)
                .err()
                .map(|why| (dest_url.to_string(), why)),
            _ => None,
        })
        .collect()
}

/// Renders Markdown (CommonMark plus GitHub tables, strikethrough, footnotes) to one
/// self-contained HTML document titled `title`. Images resolve through `assets` and are
/// embedded as base64 data URIs; an image that cannot be resolved becomes a visible
/// "missing image" box naming the target and the reason (see [`unresolved_images`]).
/// Headings without an explicit `{#id}` get a slug id, numbered on repeats.
pub fn markdown_to_html(md: &str, title: &str, assets: &AssetResolver) -> String {
    let events: Vec<Event> = Parser::new_ext(md, markdown_options()).collect();
    let mut out_events: Vec<Event> = Vec::with_capacity(events.len());
    let mut used_ids: BTreeSet<String> = BTreeSet::new();
    // Explicit ids are reserved first so that generated ones never collide with them.
    for e in &events {
        if let Event::Start(Tag::Heading { id: Some(id), .. }) = e {
            used_ids.insert(id.to_string());
        }
    }
    let mut skip_until_image_end = 0usize;
    for (i, e) in events.iter().enumerate() {
        if skip_until_image_end > 0 {
            match e {
                Event::Start(Tag::Image { .. }) => skip_until_image_end += 1,
                Event::End(TagEnd::Image) => skip_until_image_end -= 1,
                _ => {}
            }
            continue;
        }
        match e {
            Event::Start(Tag::Heading {
                level,
                id: None,
                classes,
                attrs,
            }) => {
                let text: String = events[i + 1..]
                    .iter()
                    .take_while(|e| !matches!(e, Event::End(TagEnd::Heading(_))))
                    .filter_map(|e| match e {
                        Event::Text(t) | Event::Code(t) => Some(t.as_ref()),
                        _ => None,
                    })
                    .collect();
                let base = slug(&text);
                let mut id = base.clone();
                let mut n = 1;
                while used_ids.contains(&id) {
                    id = format!("{base}-{n}");
                    n += 1;
                }
                used_ids.insert(id.clone());
                out_events.push(Event::Start(Tag::Heading {
                    level: *level,
                    id: Some(CowStr::from(id)),
                    classes: classes.clone(),
                    attrs: attrs.clone(),
                }));
            }
            Event::Start(Tag::Image {
                link_type,
                dest_url,
                title,
                id,
            }) => match assets.resolve(dest_url) {
                Ok(asset) => out_events.push(Event::Start(Tag::Image {
                    link_type: *link_type,
                    dest_url: CowStr::from(format!(
                        "data:{};base64,{}",
                        asset.media_type,
                        base64::encode(&asset.bytes)
                    )),
                    title: title.clone(),
                    id: id.clone(),
                })),
                Err(why) => {
                    out_events.push(Event::InlineHtml(CowStr::from(format!(
                        "<span class=\"missing-asset\">missing image: {} ({})</span>",
                        escape_html(dest_url),
                        escape_html(&why)
                    ))));
                    skip_until_image_end = 1;
                }
            },
            other => out_events.push(other.clone()),
        }
    }
    let mut body = String::new();
    html::push_html(&mut body, out_events.into_iter());
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <title>{}</title>\n<style>\n{CSS}</style>\n</head>\n<body>\n<main>\n{body}</main>\n</body>\n</html>\n",
        escape_html(title)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slugs_are_github_like() {
        assert_eq!(slug("Table I: Exp. 1"), "table-i-exp-1");
        assert_eq!(slug("  ≈ "), "section");
        assert_eq!(slug("Fig. 9 (η = 5)"), "fig-9-η-5");
    }

    #[test]
    fn repeated_headings_get_numbered_ids() {
        let html = markdown_to_html(
            "# Results\n\n## Results\n\n## Other {#results-1}\n",
            "t",
            &AssetResolver::new(),
        );
        assert!(html.contains("<h1 id=\"results\">"), "{html}");
        assert!(html.contains("<h2 id=\"results-2\">"), "{html}");
        assert!(html.contains("<h2 id=\"results-1\">"), "{html}");
    }

    #[test]
    fn title_is_escaped() {
        let html = markdown_to_html("x", "a <b> & c", &AssetResolver::new());
        assert!(html.contains("<title>a &lt;b&gt; &amp; c</title>"));
    }
}
