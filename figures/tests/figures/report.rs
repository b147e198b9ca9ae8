//! The HTML report: one file, tables rendered, images embedded as data URIs whose base64
//! decodes back to the very bytes given, missing images flagged, output deterministic.

use figures::{AssetResolver, Table, base64_encode, markdown_to_html, unresolved_images};

/// Independent base64 decoder (RFC 4648 alphabet), to check what the report embedded.
fn b64_decode(s: &str) -> Vec<u8> {
    let val = |c: u8| -> u32 {
        match c {
            b'A'..=b'Z' => (c - b'A') as u32,
            b'a'..=b'z' => (c - b'a' + 26) as u32,
            b'0'..=b'9' => (c - b'0' + 52) as u32,
            b'+' => 62,
            b'/' => 63,
            _ => panic!("bad base64 byte {c}"),
        }
    };
    let mut out = Vec::new();
    for chunk in s.as_bytes().chunks(4) {
        let pad = chunk.iter().filter(|&&c| c == b'=').count();
        let n = chunk
            .iter()
            .map(|&c| if c == b'=' { 0 } else { val(c) })
            .fold(0u32, |acc, v| (acc << 6) | v);
        let bytes = [(n >> 16) as u8, (n >> 8) as u8, n as u8];
        out.extend_from_slice(&bytes[..3 - pad]);
    }
    out
}

fn data_uri_payload<'a>(html: &'a str, media: &str) -> &'a str {
    let prefix = format!("src=\"data:{media};base64,");
    let start = html
        .find(&prefix)
        .unwrap_or_else(|| panic!("no {media} data URI"))
        + prefix.len();
    let end = start + html[start..].find('"').unwrap();
    &html[start..end]
}

#[test]
fn report_embeds_images_and_renders_tables() {
    let png = crate::common::bar_chart().render_png(300, 200).unwrap();
    let svg = crate::common::line_chart().render_svg().unwrap();
    let mut table = Table::new(["action", "error (%)"]);
    table.push_row(["grasp", "12.0"]).unwrap();
    table.push_row(["tap", "14.5"]).unwrap();
    let md = format!(
        "# Results\n\nSome *emphasis*, `code` and a [link](https://example.org).\n\n{}\n\
         ![bars](bars.png)\n\n![fig 9](fig9.svg \"Fig. 9\")\n\n- one\n- two\n\n```\nlet x = 1;\n```\n",
        table.to_markdown()
    );
    let assets = AssetResolver::new()
        .with("bars.png", "image/png", png.clone())
        .with("fig9.svg", "image/svg+xml", svg.clone().into_bytes());
    assert!(unresolved_images(&md, &assets).is_empty());
    let html = markdown_to_html(&md, "Report", &assets);

    assert!(html.starts_with("<!DOCTYPE html>"));
    assert_eq!(html.matches("<html").count(), 1);
    assert!(html.contains("<style>"));
    assert!(html.contains("<h1 id=\"results\">Results</h1>"));
    assert!(html.contains("<em>emphasis</em>") && html.contains("<code>code</code>"));
    assert!(html.contains("<a href=\"https://example.org\">link</a>"));
    assert!(html.contains("<li>one</li>") && html.contains("<pre><code>let x = 1;"));
    // GitHub table: header cells and both data rows.
    assert!(html.contains("<table>"));
    assert!(html.contains(">action</th>"), "{html}");
    assert!(html.contains(">tap</td>"));
    assert!(html.contains(">14.5</td>"));
    // Images are inline: no reference to the file names remains.
    assert!(!html.contains("src=\"bars.png\"") && !html.contains("src=\"fig9.svg\""));
    assert_eq!(b64_decode(data_uri_payload(&html, "image/png")), png);
    assert_eq!(
        b64_decode(data_uri_payload(&html, "image/svg+xml")),
        svg.as_bytes()
    );
    assert!(html.contains("alt=\"bars\""));
    assert!(html.contains("title=\"Fig. 9\""));
    // Deterministic.
    assert_eq!(markdown_to_html(&md, "Report", &assets), html);
}

#[test]
fn images_resolve_from_a_directory() {
    let dir = tempfile::tempdir().unwrap();
    let png = crate::common::heatmap().render_png(200, 160).unwrap();
    std::fs::write(dir.path().join("confusion.png"), &png).unwrap();
    let assets = AssetResolver::from_dir(dir.path());
    let md = "![c](confusion.png) ![gone](nothing.png) ![doc](notes.txt)";
    let missing = unresolved_images(md, &assets);
    assert_eq!(missing.len(), 2, "{missing:?}");
    assert_eq!(missing[0].0, "nothing.png");
    assert!(
        missing[1].1.contains("unsupported image type"),
        "{missing:?}"
    );
    let html = markdown_to_html(md, "t", &assets);
    assert_eq!(b64_decode(data_uri_payload(&html, "image/png")), png);
    assert!(html.contains("class=\"missing-asset\">missing image: nothing.png"));
    // The alt text of a missing image is not left dangling.
    assert!(!html.contains(">gone<"));
}

#[test]
fn our_base64_matches_the_independent_decoder() {
    for len in 0..40u8 {
        let bytes: Vec<u8> = (0..len)
            .map(|i| i.wrapping_mul(37).wrapping_add(200))
            .collect();
        assert_eq!(b64_decode(&base64_encode(&bytes)), bytes);
    }
}
