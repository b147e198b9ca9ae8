//! Renders one example of every figure kind into a directory (default: a fresh temporary
//! directory; or the path given as the first argument) and prints the files written, so the
//! drawings can be looked at. `cargo run -p figures --example gallery [-- DIR]`.

use std::path::{Path, PathBuf};

use figures::{
    Align, Annotation, AssetResolver, BarChart, BarGroup, GraphDrawing, Heatmap, LineChart, Marker,
    Point, Series, SpreadStyle, Table, markdown_to_html,
};

fn write(dir: &Path, name: &str, bytes: &[u8]) -> std::io::Result<()> {
    let path = dir.join(name);
    std::fs::write(&path, bytes)?;
    println!("{} ({} bytes)", path.display(), bytes.len());
    Ok(())
}

fn fig9() -> LineChart {
    // Shape of the paper's Fig. 9 (values of the kind docs/modelling.md §8 reports, for display only).
    let eps = [
        0.0, 0.05, 0.10, 0.15, 0.20, 0.25, 0.30, 0.35, 0.40, 0.45, 0.50,
    ];
    let mean = [0.1, 0.5, 0.7, 1.7, 2.3, 4.3, 4.6, 7.0, 9.5, 13.0, 17.7];
    let sd = [0.5, 1.4, 1.8, 2.9, 3.1, 4.5, 4.9, 6.0, 7.2, 8.5, 9.9];
    let birl = Series::new(
        "BIRL, η = 5",
        eps.iter()
            .zip(mean.iter().zip(sd))
            .map(|(&e, (&m, s))| Point::with_sd(e * 100.0, m, s))
            .collect(),
    )
    .spread(SpreadStyle::Band);
    let other = Series::new(
        "BIRL, η = 10",
        eps.iter()
            .zip(mean)
            .map(|(&e, m)| Point::new(e * 100.0, m * 1.6))
            .collect(),
    )
    .marker(Marker::Square)
    .line(figures::LineStyle::Dashed);
    LineChart::new(
        "Fig. 9: wrong actions vs. recognition error",
        "action recognition error (%)",
        "wrong actions in learned policy (%)",
    )
    .with_series(birl)
    .with_series(other)
    .with_annotation(Annotation::Region {
        x: (0.0, 15.0),
        y: (0.0, 2.0),
        label: "paper: ≈ 1 % at ≤ 15 %".into(),
    })
    .with_annotation(Annotation::VerticalLine {
        x: 15.0,
        label: "15 %".into(),
    })
    .with_annotation(Annotation::HorizontalLine {
        y: 2.0,
        label: "target ≤ 2 %".into(),
    })
    .with_annotation(Annotation::Points {
        points: vec![(5.0, 1.0), (10.0, 1.0), (15.0, 1.0)],
        label: "paper".into(),
    })
    .x_range(0.0, 50.0)
    .y_range(0.0, 30.0)
}

fn recognition_bars() -> BarChart {
    let actions = ["grasp", "tap", "touch"].map(String::from).to_vec();
    let mut chart = BarChart::new(
        "Recognition error per action",
        "action",
        "error (%)",
        actions,
    )
    .with_group(BarGroup::new("own view", vec![1.2, 3.4, 0.0]))
    .with_group(
        BarGroup::new("external view", vec![12.5, 14.1, 10.8]).with_errors(vec![2.0, 2.5, 1.9]),
    )
    .with_group(BarGroup::new(
        "external, fast demonstrator",
        vec![16.0, 19.5, 11.0],
    ))
    .with_band(10.0, 15.0, "paper: 10–15 %");
    chart.value_decimals = Some(1);
    chart
}

fn confusion() -> Heatmap {
    let actions = ["grasp", "tap", "touch"].map(String::from).to_vec();
    Heatmap::confusion(
        "Action recognition (external view)",
        &actions,
        &[vec![88, 9, 3], vec![7, 86, 7], vec![2, 9, 89]],
    )
    .axis_titles("recognised action", "performed action")
}

/// Structure S2 of docs/modelling.md §1 (the S12 "learned" network), with edge posteriors shown
/// as widths and labels. The posteriors are made-up display values.
fn affordance_network() -> GraphDrawing {
    let mut g = GraphDrawing::new("Affordance network (S2)")
        .node("A", "Action", "action")
        .node("C", "Color", "object feature")
        .node("Sh", "Shape", "object feature")
        .node("S", "Size", "object feature")
        .node("V", "ObjVel", "effect")
        .node("HV", "ObjHandVel", "effect")
        .node("H", "HandVel", "effect")
        .node("Ct", "Contact", "effect");
    for (from, to, p) in [
        ("A", "V", 1.0),
        ("A", "HV", 0.97),
        ("A", "H", 1.0),
        ("A", "Ct", 0.88),
        ("Sh", "V", 0.93),
        ("Sh", "Ct", 0.61),
        ("S", "V", 0.74),
        ("V", "HV", 0.82),
        ("HV", "Ct", 0.55),
    ] {
        g = g.edge_with(from, to, Some(format!("{p:.2}")), Some(p));
    }
    g
}

/// One slot/object diagram of the paper's Fig. 6: a Box under Grasp, with the outcome
/// probabilities of docs/modelling.md §4 (removed 0.51, same 0.24, invalid 0.25).
fn box_grasp() -> GraphDrawing {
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

/// A four-state chain with opposite arcs, to show bent arc pairs.
fn chain() -> GraphDrawing {
    GraphDrawing::new("Two-way arcs")
        .node("a", "Ball", "s")
        .node("b", "ball", "s")
        .node("c", "Box", "s")
        .node("d", "Empty", "s")
        .edge_with("a", "b", Some("0.3".into()), None)
        .edge_with("b", "a", Some("0.2".into()), None)
        .edge_with("b", "c", Some("0.5".into()), None)
        .edge_with("c", "d", Some("0.9".into()), None)
        .edge_with("d", "a", Some("0.1".into()), None)
        .edge_with("a", "a", Some("0.7".into()), None)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir: PathBuf = match std::env::args().nth(1) {
        Some(d) => PathBuf::from(d),
        None => std::env::temp_dir().join("figures-gallery"),
    };
    std::fs::create_dir_all(&dir)?;
    let line = fig9();
    write(&dir, "fig9.svg", line.render_svg()?.as_bytes())?;
    write(&dir, "fig9.png", &line.render_png(720, 480)?)?;
    write(&dir, "fig9_2x.png", &line.render_png(1440, 960)?)?;
    let bars = recognition_bars();
    write(&dir, "recognition_bars.svg", bars.render_svg()?.as_bytes())?;
    write(&dir, "recognition_bars.png", &bars.render_png(720, 480)?)?;
    let heat = confusion();
    write(&dir, "confusion.svg", heat.render_svg()?.as_bytes())?;
    write(&dir, "confusion.png", &heat.render_png(560, 480)?)?;
    let bn = affordance_network();
    write(&dir, "network.svg", bn.render_dag_svg()?.as_bytes())?;
    let lay = bn.layered_layout()?;
    let (w, h) = (lay.width.ceil() as u32, lay.height.ceil() as u32);
    write(&dir, "network.png", &bn.render_dag_png(w, h)?)?;
    write(&dir, "network.dot", bn.to_dot().as_bytes())?;
    write(&dir, "network_wide.png", &bn.render_dag_png(1200, 600)?)?;
    for (file, g) in [("box_grasp", box_grasp()), ("chain", chain())] {
        write(
            &dir,
            &format!("{file}.svg"),
            g.render_transition_svg()?.as_bytes(),
        )?;
        let lay = g.state_layout()?;
        let (w, h) = (lay.width.ceil() as u32, lay.height.ceil() as u32);
        write(
            &dir,
            &format!("{file}.png"),
            &g.render_transition_png(w, h)?,
        )?;
    }
    // A one-file report embedding some of the above.
    let mut table = Table::new(["action", "own view (%)", "external view (%)"]).with_align(&[
        Align::Left,
        Align::Right,
        Align::Right,
    ])?;
    for (a, own, ext) in [
        ("grasp", "1.2", "12.5"),
        ("tap", "3.4", "14.1"),
        ("touch", "0.0", "10.8"),
    ] {
        table.push_row([a, own, ext])?;
    }
    write(&dir, "recognition.csv", table.to_csv().as_bytes())?;
    let md = format!(
        "# Gallery report\n\nRecognition error per action:\n\n{}\n![bars](recognition_bars.png)\n\n\
         ## Fig. 9\n\n![fig 9](fig9.svg)\n\n## Network\n\n![network](network.svg)\n",
        table.to_markdown()
    );
    write(&dir, "report.md", md.as_bytes())?;
    let html = markdown_to_html(&md, "Gallery report", &AssetResolver::from_dir(&dir));
    write(&dir, "report.html", html.as_bytes())?;
    Ok(())
}
