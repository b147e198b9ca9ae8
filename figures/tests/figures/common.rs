//! Figures shared by the integration tests, and checks that do not trust the crate: an XML
//! parse of the SVG (roxmltree) and a PNG decode (png crate).

use figures::{
    Annotation, BarChart, BarGroup, GraphDrawing, Heatmap, LineChart, Marker, Point, Series,
    SpreadStyle,
};

pub fn line_chart() -> LineChart {
    let pts = |k: f64| -> Vec<Point> {
        (0..=10)
            .map(|i| {
                let x = i as f64 * 5.0;
                Point::with_sd(x, k * x * x / 100.0, 0.5 + x / 20.0)
            })
            .collect()
    };
    LineChart::new(
        "Wrong actions & <errors>",
        "recognition error (%)",
        "wrong actions (%)",
    )
    .with_series(Series::new("eta = 5", pts(0.4)).spread(SpreadStyle::Band))
    .with_series(Series::new("eta = 10", pts(0.7)).marker(Marker::Triangle))
    .with_annotation(Annotation::Region {
        x: (0.0, 15.0),
        y: (0.0, 2.0),
        label: "paper: ≈ 1 % at ≤ 15 %".into(),
    })
    .with_annotation(Annotation::HorizontalLine {
        y: 2.0,
        label: "2 % target".into(),
    })
    .with_annotation(Annotation::VerticalLine {
        x: 15.0,
        label: "15 %".into(),
    })
    .with_annotation(Annotation::Points {
        points: vec![(10.0, 1.0), (15.0, 1.0)],
        label: "published".into(),
    })
}

pub fn bar_chart() -> BarChart {
    let mut b = BarChart::new(
        "Recognition error",
        "action",
        "error (%)",
        vec!["grasp".into(), "tap".into(), "touch".into()],
    )
    .with_group(BarGroup::new("own view", vec![1.0, 2.0, 0.5]))
    .with_group(
        BarGroup::new("external view", vec![12.0, 14.0, 11.0]).with_errors(vec![1.0, 2.0, 1.5]),
    )
    .with_band(10.0, 15.0, "paper 10–15 %");
    b.value_decimals = Some(1);
    b
}

pub fn heatmap() -> Heatmap {
    let labels: Vec<String> = ["grasp", "tap", "touch"].map(String::from).to_vec();
    Heatmap::confusion(
        "Confusion",
        &labels,
        &[vec![40, 5, 1], vec![4, 38, 2], vec![0, 6, 44]],
    )
    .axis_titles("recognised action", "performed action")
}

pub fn affordance_network() -> GraphDrawing {
    let mut g = GraphDrawing::new("Affordances")
        .node("A", "Action", "action")
        .node("C", "Color", "object feature")
        .node("Sh", "Shape", "object feature")
        .node("S", "Size", "object feature")
        .node("V", "ObjVel", "effect")
        .node("HV", "ObjHandVel", "effect")
        .node("H", "HandVel", "effect")
        .node("Ct", "Contact", "effect");
    for (a, b) in [
        ("A", "V"),
        ("A", "HV"),
        ("A", "H"),
        ("A", "Ct"),
        ("Sh", "V"),
        ("Sh", "Ct"),
        ("S", "V"),
        ("V", "HV"),
        ("HV", "Ct"),
    ] {
        g = g.edge_with(a, b, Some(format!("{a}>{b}")), Some(0.8));
    }
    g
}

pub fn box_grasp() -> GraphDrawing {
    GraphDrawing::new("Box, Grasp")
        .node("box", "Box", "object")
        .node("empty", "Empty", "removed")
        .node("inv", "Invalid", "invalid")
        .edge_with("box", "empty", Some("0.51".into()), None)
        .edge_with("box", "box", Some("0.24".into()), None)
        .edge_with("box", "inv", Some("0.25".into()), None)
        .edge_with("empty", "empty", Some("1".into()), None)
        .edge_with("inv", "inv", Some("1".into()), None)
}

/// Parses the SVG as XML and returns the text of every `<text>` element, trimmed.
pub fn svg_texts(svg: &str) -> Vec<String> {
    let doc = roxmltree::Document::parse(svg).unwrap_or_else(|e| panic!("SVG is not XML: {e}"));
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    doc.descendants()
        .filter(|n| n.has_tag_name("text"))
        .map(|n| {
            let family = n.attribute("font-family").unwrap_or("");
            assert_eq!(family, "DejaVu Sans", "text element with another font");
            n.text().unwrap_or("").trim().to_string()
        })
        .collect()
}

/// Decodes a PNG and returns (width, height, RGB or RGBA bytes).
pub fn decode_png(bytes: &[u8]) -> (u32, u32, Vec<u8>) {
    let decoder = png::Decoder::new(bytes);
    let mut reader = decoder.read_info().expect("PNG header decodes");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("PNG frame decodes");
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}
