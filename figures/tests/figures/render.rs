//! Rendering contract: byte-identical output for identical input (also across threads),
//! SVG that parses as XML and carries the labels, PNG that decodes to the requested size,
//! and errors (not panics) for undrawable input.

use crate::common::*;
use figures::{BarChart, BarGroup, Figure, FigureError, LineChart, Point, Series};

/// Renders one figure to (SVG, PNG).
type Renderer = Box<dyn Fn() -> (String, Vec<u8>) + Send + Sync>;

fn all_figures() -> Vec<(&'static str, Renderer)> {
    vec![
        (
            "line",
            Box::new(|| {
                let c = line_chart();
                (c.render_svg().unwrap(), c.render_png(360, 240).unwrap())
            }),
        ),
        (
            "bar",
            Box::new(|| {
                let c = bar_chart();
                (c.render_svg().unwrap(), c.render_png(360, 240).unwrap())
            }),
        ),
        (
            "heatmap",
            Box::new(|| {
                let c = heatmap();
                (c.render_svg().unwrap(), c.render_png(280, 240).unwrap())
            }),
        ),
        (
            "dag",
            Box::new(|| {
                let g = affordance_network();
                (
                    g.render_dag_svg().unwrap(),
                    g.render_dag_png(300, 300).unwrap(),
                )
            }),
        ),
        (
            "transition",
            Box::new(|| {
                let g = box_grasp();
                (
                    g.render_transition_svg().unwrap(),
                    g.render_transition_png(200, 260).unwrap(),
                )
            }),
        ),
    ]
}

#[test]
fn same_input_same_bytes_sequentially_and_across_threads() {
    let figures = all_figures();
    let first: Vec<(String, Vec<u8>)> = figures.iter().map(|(_, f)| f()).collect();
    let second: Vec<(String, Vec<u8>)> = figures.iter().map(|(_, f)| f()).collect();
    for (((name, _), a), b) in figures.iter().zip(&first).zip(&second) {
        assert_eq!(a.0, b.0, "{name}: SVG differs between runs");
        assert_eq!(a.1, b.1, "{name}: PNG differs between runs");
    }
    // Four threads render everything at once, in different orders.
    std::thread::scope(|scope| {
        let handles: Vec<_> = (0..4)
            .map(|t| {
                let figures = &figures;
                scope.spawn(move || {
                    let mut out: Vec<(usize, (String, Vec<u8>))> = Vec::new();
                    for k in 0..figures.len() {
                        let i = (k + t) % figures.len();
                        out.push((i, (figures[i].1)()));
                    }
                    out
                })
            })
            .collect();
        for h in handles {
            for (i, got) in h.join().unwrap() {
                assert_eq!(
                    got, first[i],
                    "{}: differs when rendered in parallel",
                    figures[i].0
                );
            }
        }
    });
}

#[test]
fn svgs_are_xml_and_contain_their_labels() {
    let line = svg_texts(&line_chart().render_svg().unwrap());
    for want in [
        "Wrong actions & <errors>",
        "recognition error (%)",
        "wrong actions (%)",
        "eta = 5",
        "eta = 10",
        "paper: ≈ 1 % at ≤ 15 %",
        "2 % target",
        "15 %",
        "published",
    ] {
        assert!(
            line.iter().any(|t| t == want),
            "line chart lacks {want:?}: {line:?}"
        );
    }
    let bar = svg_texts(&bar_chart().render_svg().unwrap());
    for want in [
        "grasp",
        "tap",
        "touch",
        "own view",
        "external view",
        "paper 10–15 %",
        "14",
    ] {
        assert!(
            bar.iter().any(|t| t == want),
            "bar chart lacks {want:?}: {bar:?}"
        );
    }
    let heat = svg_texts(&heatmap().render_svg().unwrap());
    for want in [
        "40",
        "38",
        "44",
        "6",
        "recognised action",
        "performed action",
        "touch",
    ] {
        assert!(
            heat.iter().any(|t| t == want),
            "heatmap lacks {want:?}: {heat:?}"
        );
    }
    let dag = svg_texts(&affordance_network().render_dag_svg().unwrap());
    for want in [
        "Action",
        "Color",
        "ObjHandVel",
        "isolated",
        "A>Ct",
        "effect",
        "object feature",
    ] {
        assert!(dag.iter().any(|t| t == want), "DAG lacks {want:?}: {dag:?}");
    }
    let tr = svg_texts(&box_grasp().render_transition_svg().unwrap());
    for want in ["Box", "Empty", "Invalid", "0.51", "0.24", "0.25"] {
        assert!(
            tr.iter().any(|t| t == want),
            "transition diagram lacks {want:?}: {tr:?}"
        );
    }
}

#[test]
fn pngs_decode_to_the_requested_size_and_show_ink() {
    for (w, h) in [(720, 480), (333, 200), (1200, 900)] {
        let bytes = line_chart().render_png(w, h).unwrap();
        let (dw, dh, px) = decode_png(&bytes);
        assert_eq!((dw, dh), (w, h));
        assert_eq!(px.len(), (w * h * 3) as usize, "8-bit RGB expected");
        let dark = px.chunks(3).filter(|p| p.iter().all(|&c| c < 80)).count();
        assert!(
            dark > 200,
            "{w}x{h}: only {dark} dark pixels; text and axes missing?"
        );
    }
    let bytes = affordance_network().render_dag_png(640, 400).unwrap();
    assert_eq!(decode_png(&bytes).0, 640);
}

#[test]
fn svg_declares_the_natural_size() {
    let mut c = line_chart();
    c.size = (500, 300);
    let svg = c.render_svg().unwrap();
    let doc = roxmltree::Document::parse(&svg).unwrap();
    assert_eq!(doc.root_element().attribute("width"), Some("500"));
    assert_eq!(doc.root_element().attribute("height"), Some("300"));
}

#[test]
fn undrawable_input_is_an_error_naming_the_field() {
    let nan = LineChart::new("t", "x", "y")
        .with_series(Series::new("s", vec![Point::new(0.0, f64::NAN)]));
    let e = nan.render_svg().unwrap_err().to_string();
    assert!(e.contains("series \"s\" point 0 y"), "{e}");

    let empty = LineChart::new("t", "x", "y");
    assert!(matches!(
        empty.render_png(100, 100),
        Err(FigureError::InvalidData { .. })
    ));

    let bad_range = line_chart().x_range(5.0, 5.0);
    assert!(
        bad_range
            .render_svg()
            .unwrap_err()
            .to_string()
            .contains("x_range")
    );

    let short = BarChart::new("b", "x", "y", vec!["a".into(), "b".into()])
        .with_group(BarGroup::new("g", vec![1.0]));
    let e = short.render_svg().unwrap_err().to_string();
    assert!(e.contains("1 values but there are 2 categories"), "{e}");

    assert!(matches!(
        line_chart().render_png(0, 100),
        Err(FigureError::InvalidSize { .. })
    ));

    let mut ragged = heatmap();
    ragged.values[1].pop();
    assert!(
        ragged
            .render_svg()
            .unwrap_err()
            .to_string()
            .contains("values row 1")
    );

    let cyclic = figures::GraphDrawing::new("c")
        .node("a", "a", "g")
        .node("b", "b", "g")
        .edge("a", "b")
        .edge("b", "a");
    let e = cyclic.render_dag_svg().unwrap_err().to_string();
    assert!(e.contains("cycle through a, b"), "{e}");
}

#[test]
fn figure_trait_objects_render() {
    let (g, s) = (affordance_network(), box_grasp());
    let figs: Vec<Box<dyn Figure + '_>> = vec![
        Box::new(line_chart()),
        Box::new(bar_chart()),
        Box::new(heatmap()),
        Box::new(figures::DagView(&g)),
        Box::new(figures::TransitionView(&s)),
    ];
    for f in figs {
        assert!(f.render_svg().unwrap().starts_with("<svg"));
        assert_eq!(decode_png(&f.render_png(120, 90).unwrap()).0, 120);
    }
}

/// Tiny and lopsided sizes must give an image or an error, never a panic.
#[test]
fn extreme_sizes_do_not_panic() {
    let (g, s) = (affordance_network(), box_grasp());
    let figs: Vec<Box<dyn Figure + '_>> = vec![
        Box::new(line_chart()),
        Box::new(bar_chart()),
        Box::new(heatmap()),
        Box::new(figures::DagView(&g)),
        Box::new(figures::TransitionView(&s)),
    ];
    for f in &figs {
        for (w, h) in [(16, 16), (16, 2000), (2000, 16), (40, 30)] {
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f.render_png(w, h)));
            let r = r.unwrap_or_else(|_| panic!("render_png({w}, {h}) panicked"));
            if let Ok(bytes) = r {
                assert_eq!(decode_png(&bytes).0, w);
            }
        }
    }
}

/// Figure specs are plain serde data: a stage may store one as JSON and render it later to
/// the very same bytes.
#[test]
fn figure_specs_round_trip_through_json() {
    let line = line_chart();
    let back: figures::LineChart =
        serde_json::from_str(&serde_json::to_string(&line).unwrap()).unwrap();
    assert_eq!(back, line);
    assert_eq!(back.render_svg().unwrap(), line.render_svg().unwrap());
    let bar = bar_chart();
    let back: BarChart = serde_json::from_str(&serde_json::to_string(&bar).unwrap()).unwrap();
    assert_eq!(back, bar);
    let heat = heatmap();
    let back: figures::Heatmap =
        serde_json::from_str(&serde_json::to_string(&heat).unwrap()).unwrap();
    assert_eq!(back, heat);
    let g = affordance_network();
    let back: figures::GraphDrawing =
        serde_json::from_str(&serde_json::to_string(&g).unwrap()).unwrap();
    assert_eq!(back, g);
}
