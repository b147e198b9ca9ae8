//! What a reviewer checks by eye, asserted on the rendered SVG: state-diagram panels drawn
//! with fractional coordinates (no pixel-snapped curves), their legend once, text large
//! enough at the width a report shows it; a line chart's shaded-region note kept off the
//! plotted series, the first series drawn on top, and markers at the axis minimum not cut
//! by the plot's edge.

use figures::{
    Annotation, GraphDrawing, LineChart, LineStyle, Marker, Point, Series, SpreadStyle,
    TransitionPanels, palette,
};

/// Width of the report's text column in the HTML (60rem less 2 × 1.25rem padding at 16 px),
/// the widest a figure is shown without being scaled down.
const REPORT_COLUMN_PX: f64 = 920.0;

fn panel(slot: &str, object: &str) -> GraphDrawing {
    GraphDrawing::new(format!("{slot} slot: {object}"))
        .node("E", "empty", "empty slot")
        .node(object, object, "object")
        .node("INV", "INV", "invalid state")
        .edge_with(object, "E", Some("TpL .53".into()), Some(0.53))
        .edge_with(object, "INV", Some("TcL .01, GrL .83".into()), Some(0.83))
        .edge_with(object, object, Some("TcL .99".into()), Some(0.99))
        .edge_with("E", "E", Some("any 1".into()), Some(1.0))
        .edge_with("INV", "INV", Some("any 1".into()), Some(1.0))
}

fn fig6_like() -> TransitionPanels {
    let mut panels = Vec::new();
    for object in ["Large Ball", "Box", "small ball"] {
        for slot in ["Left", "Right"] {
            panels.push(panel(slot, object));
        }
    }
    TransitionPanels::new("Transition diagrams per slot and object", panels, 2)
}

fn numbers(s: &str) -> Vec<f64> {
    s.split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-'))
        .filter(|t| !t.is_empty() && *t != "-")
        .filter_map(|t| t.parse().ok())
        .collect()
}

#[test]
fn panels_are_drawn_with_fractional_coordinates_and_native_ellipses() {
    let svg = fig6_like().render_svg().unwrap();
    let doc = roxmltree::Document::parse(&svg).unwrap();
    assert_eq!(
        doc.descendants()
            .filter(|n| n.has_tag_name("polyline"))
            .count(),
        0,
        "no pixel-snapped polylines"
    );
    let coords: Vec<f64> = doc
        .descendants()
        .filter(|n| n.has_tag_name("path"))
        .flat_map(|n| numbers(n.attribute("d").unwrap_or("")))
        .collect();
    assert!(coords.len() > 500, "{} coordinates", coords.len());
    let whole = coords.iter().filter(|v| v.fract() == 0.0).count();
    assert!(
        (whole as f64) < 0.1 * coords.len() as f64,
        "{whole} of {} path coordinates are whole pixels",
        coords.len()
    );
    // Six panels of three states each, as smooth ellipses.
    assert_eq!(
        doc.descendants()
            .filter(|n| n.has_tag_name("ellipse"))
            .count(),
        18
    );
}

#[test]
fn the_legend_is_drawn_once_and_no_text_is_below_11_px_in_the_report() {
    let f = fig6_like();
    let svg = f.render_svg().unwrap();
    let doc = roxmltree::Document::parse(&svg).unwrap();
    let texts: Vec<roxmltree::Node> = doc
        .descendants()
        .filter(|n| n.has_tag_name("text"))
        .collect();
    for group in ["empty slot", "object", "invalid state"] {
        let n = texts.iter().filter(|t| t.text() == Some(group)).count();
        assert_eq!(n, 1, "legend entry `{group}` drawn {n} times");
    }
    let (w, _) = f.natural_size().unwrap();
    let shown = (REPORT_COLUMN_PX / f64::from(w)).min(1.0);
    for t in &texts {
        let size: f64 = t.attribute("font-size").unwrap().parse().unwrap();
        assert!(
            size * shown >= 11.0,
            "`{}` is {:.1} px in the report ({size} px at scale {shown:.2})",
            t.text().unwrap_or(""),
            size * shown
        );
    }
    let png = f.render_png(2 * w, 600).unwrap();
    assert_eq!(&png[1..4], b"PNG");
}

/// The Fig. 9 situation: this run, a reference close to it, a shaded region at the bottom
/// left with a note, and means of exactly 0.
fn fig9_like() -> LineChart {
    let run: Vec<Point> = [
        (0.0, 0.0),
        (5.0, 0.0),
        (10.0, 0.7),
        (15.0, 1.1),
        (20.0, 2.3),
    ]
    .iter()
    .map(|&(x, y)| Point::with_sd(x, y, 0.2))
    .collect();
    let reference = [
        (0.0, 0.1),
        (5.0, 0.5),
        (10.0, 0.7),
        (15.0, 1.7),
        (20.0, 2.3),
    ];
    LineChart::new("Fig. 9", "error rate (%)", "wrong actions (%)")
        .y_range(0.0, 4.0)
        .with_series(
            Series::new("this run", run)
                .spread(SpreadStyle::Band)
                .marker(Marker::Circle),
        )
        .with_annotation(Annotation::Region {
            x: (0.0, 15.0),
            y: (0.0, 1.0),
            label: "paper: ≈ 1 % wrong at ≤ 15 % errors".into(),
        })
        .with_series(
            Series::from_xy("reference", &reference)
                .marker(Marker::Square)
                .line(LineStyle::Dashed)
                .spread(SpreadStyle::None),
        )
}

fn hex(c: figures::Rgb) -> String {
    format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2)
}

fn points_of(n: &roxmltree::Node) -> Vec<(f64, f64)> {
    let v = numbers(n.attribute("points").unwrap_or(""));
    v.chunks(2)
        .filter(|c| c.len() == 2)
        .map(|c| (c[0], c[1]))
        .collect()
}

fn segment_hits_box(a: (f64, f64), b: (f64, f64), lo: (f64, f64), hi: (f64, f64)) -> bool {
    (0..=50).any(|k| {
        let t = k as f64 / 50.0;
        let (x, y) = (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
        x >= lo.0 && x <= hi.0 && y >= lo.1 && y <= hi.1
    })
}

#[test]
fn the_region_note_does_not_run_through_the_series() {
    let svg = fig9_like().render_svg().unwrap();
    let doc = roxmltree::Document::parse(&svg).unwrap();
    let note = doc
        .descendants()
        .find(|n| n.has_tag_name("text") && n.text().is_some_and(|t| t.contains("paper: ≈ 1 %")))
        .expect("the note is drawn");
    let x: f64 = note.attribute("x").unwrap().parse().unwrap();
    let y: f64 = note.attribute("y").unwrap().parse().unwrap();
    let size: f64 = note.attribute("font-size").unwrap().parse().unwrap();
    let chars = note.text().unwrap().chars().count() as f64;
    // Generous box: DejaVu Sans glyphs are at most ~0.65 em wide on average.
    let (lo, hi) = (
        (x - 2.0, y - size),
        (x + 0.65 * size * chars + 2.0, y + size),
    );
    let colors = [hex(palette()[0]), hex(palette()[1])];
    let mut series_lines = 0;
    for line in doc.descendants().filter(|n| n.has_tag_name("polyline")) {
        let stroke = line.attribute("stroke").unwrap_or("").to_uppercase();
        if !colors.contains(&stroke) {
            continue;
        }
        series_lines += 1;
        for w in points_of(&line).windows(2) {
            assert!(
                !segment_hits_box(w[0], w[1], lo, hi),
                "series segment {:?}–{:?} crosses the note at {lo:?}–{hi:?}",
                w[0],
                w[1]
            );
        }
    }
    assert!(series_lines > 0, "found the series' lines");
}

#[test]
fn markers_at_zero_are_inside_the_plot_and_the_first_series_is_on_top() {
    let svg = fig9_like().render_svg().unwrap();
    let doc = roxmltree::Document::parse(&svg).unwrap();
    let blue = hex(palette()[0]);
    let circles: Vec<(f64, f64, f64)> = doc
        .descendants()
        .filter(|n| {
            n.has_tag_name("circle")
                && n.attribute("fill")
                    .is_some_and(|f| f.eq_ignore_ascii_case(&blue))
        })
        .map(|n| {
            let a = |k: &str| n.attribute(k).unwrap().parse::<f64>().unwrap();
            (a("cx"), a("cy"), a("r"))
        })
        .collect();
    // One marker per point, and one in the legend.
    assert_eq!(circles.len(), 6, "{circles:?}");
    // The x axis is the lowest horizontal line drawn across the plot (the mesh's bottom).
    let lowest_y = circles
        .iter()
        .map(|c| c.1)
        .fold(f64::NEG_INFINITY, f64::max);
    let axis_y = doc
        .descendants()
        .filter(|n| n.has_tag_name("line") || n.has_tag_name("polyline"))
        .filter_map(|n| {
            let p: Vec<(f64, f64)> = if n.has_tag_name("line") {
                let a = |k: &str| n.attribute(k).and_then(|v| v.parse::<f64>().ok());
                vec![(a("x1")?, a("y1")?), (a("x2")?, a("y2")?)]
            } else {
                points_of(&n)
            };
            (p.len() == 2 && p[0].1 == p[1].1 && (p[1].0 - p[0].0).abs() > 300.0).then_some(p[0].1)
        })
        .fold(f64::NEG_INFINITY, f64::max);
    for (cx, cy, r) in &circles {
        if *cy == lowest_y {
            assert!(
                cy + r < axis_y,
                "marker at ({cx}, {cy}) r {r} reaches the axis at y {axis_y}"
            );
        }
    }
    // The reference (second series) is drawn before this run's markers, so that it cannot
    // hide them.
    let orange = hex(palette()[1]);
    let first_orange = svg.find(&format!("fill=\"{orange}\"")).unwrap();
    let first_blue_marker = svg.find("<circle").expect("markers are circles");
    assert!(
        first_orange < first_blue_marker,
        "this run's markers come after the reference's"
    );
}
