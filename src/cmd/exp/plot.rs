//! `exp plot` for people: the data of `engine::ops::exp::plot` drawn with the figure code
//! of `stages::sweep` (an overlay of curves, or a sweep's heat map) and written as SVG, PNG
//! and a table.

use super::{PlotArgs, base_workspace, no_overrides, rel};
use crate::Global;
use crate::cmd::metrics::format_value;
use crate::cmd::{print_json, write_stdout};
use crate::error::{CliError, CmdResult, Outcome};
use engine::ops::exp::plot::{LeftOut, OverlayRequest};
use engine::{Registry, Workspace};
use std::path::PathBuf;

pub fn plot(g: &Global, reg: &Registry, a: PlotArgs) -> CmdResult {
    no_overrides(g, "plot")?;
    let ws = base_workspace(g)?;
    let (stage, metric) = a.metric.split_once('.').ok_or_else(|| {
        CliError::usage(format!(
            "--metric {}: write STAGE.METRIC, e.g. fig9_trial.wrong_fraction",
            a.metric
        ))
    })?;
    match &a.by {
        Some(axis) => plot_overlay(g, reg, &ws, &a, stage, metric, axis),
        None => plot_heatmap(g, reg, &ws, &a),
    }
}

/// One curve per experiment: the metric's mean over the instances at each value of the
/// axis, with its standard error.
fn plot_overlay(
    g: &Global,
    reg: &Registry,
    ws: &Workspace,
    a: &PlotArgs,
    stage: &str,
    metric: &str,
    axis: &str,
) -> CmdResult {
    let req = OverlayRequest {
        names: &a.names,
        stage,
        metric,
        axis,
        scale: a.scale,
    };
    let quiet = g.quiet;
    let left_out = &mut |name: &str, why| match why {
        LeftOut::NoStage if !quiet => eprintln!("note: {name} has no stage `{stage}`; left out"),
        LeftOut::NotComputed if !quiet => {
            eprintln!(
                "note: {name} is not computed yet (`pipeline exp run` runs a sweep's members); left out"
            )
        }
        LeftOut::NoStage | LeftOut::NotComputed => {}
        LeftOut::NotInStore => eprintln!(
            "note: {name}: the per-instance metrics of `{stage}` are not in the store (run it again); left out"
        ),
    };
    let data = engine::ops::exp::plot::overlay(ws, reg, &req, g.plan_options(), left_out)?;
    let title = format!("{stage}.{metric} against {axis}");
    let y_label = if a.scale == 1.0 {
        format!("{metric} (mean ± s.e.)")
    } else {
        format!("{metric} × {} (mean ± s.e.)", format_value(a.scale))
    };
    let dir = a
        .output
        .clone()
        .unwrap_or_else(|| ws.experiments_dir().join("plots"));
    let stem = format!("{stage}.{metric}-by-{axis}");
    let (svg, png) = stages::sweep::overlay(&title, axis, &y_label, &data.curves)
        .map_err(|e| CliError::failed(format!("plot: {e}")))?;
    let csv = stages::sweep::overlay_csv(&data.curves)
        .map_err(|e| CliError::failed(format!("plot: {e}")))?;
    let files = [
        (dir.join(format!("{stem}.svg")), svg),
        (dir.join(format!("{stem}.png")), png),
        (dir.join(format!("{stem}.csv")), csv.into_bytes()),
    ];
    let written = write_files(&files)?;
    report_files(g, ws, &written, data.curves.len());
    Ok(Outcome::Success)
}

/// Writes each file atomically; returns their paths.
fn write_files(files: &[(PathBuf, Vec<u8>)]) -> Result<Vec<PathBuf>, CliError> {
    for (p, b) in files {
        engine::base::atomic::write_beside(p, b).map_err(engine::EngineError::from)?;
    }
    Ok(files.iter().map(|(p, _)| p.clone()).collect())
}

fn report_files(g: &Global, ws: &Workspace, files: &[PathBuf], series: usize) {
    if g.json {
        print_json(&serde_json::json!({
            "files": files.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
            "series": series,
        }));
    } else if !g.quiet {
        let names: Vec<String> = files.iter().map(|p| rel(ws, p)).collect();
        eprintln!("wrote {} ({series} series)", names.join(", "));
    }
}

fn plot_heatmap(g: &Global, reg: &Registry, ws: &Workspace, a: &PlotArgs) -> CmdResult {
    let [sweep_name] = a.names.as_slice() else {
        return Err(CliError::usage(
            "name one sweep for a heat map (`pipeline exp plot SWEEP --metric STAGE.METRIC`), or give --by AXIS to overlay a matrix stage's metric across experiments",
        ));
    };
    let axes = engine::ops::exp::plot::heatmap_axes(
        ws,
        reg,
        sweep_name,
        a.x.as_deref(),
        a.y.as_deref(),
        g.plan_options(),
    )?;
    let agg = stages::sweep::Aggregate::parse(&a.aggregate).map_err(CliError::Usage)?;
    let values: Vec<stages::sweep::MemberValue> =
        engine::ops::exp::plot::member_values(ws, &axes, &a.metric)?
            .into_iter()
            .map(|m| stages::sweep::MemberValue {
                point: m.point,
                value: m.value,
            })
            .collect();
    let found = values.iter().filter(|v| v.value.is_some()).count();
    let grid = stages::sweep::aggregate(&values, &axes.x, axes.y.as_deref(), agg)
        .map_err(CliError::Usage)?;
    let title = format!("{sweep_name}: {}", grid.describe(&a.metric));
    let heat = grid.heatmap(&title, &a.metric, 2);
    let table = grid.table(2).map_err(CliError::Failed)?;
    let dir = a
        .output
        .clone()
        .unwrap_or_else(|| ws.experiments_dir().join(sweep_name));
    // One file set per aggregate, so that `--aggregate max` does not overwrite the mean's.
    let stem = match a.aggregate.as_str() {
        "mean" => format!("heatmap-{}", a.metric),
        other => format!("heatmap-{}-{}", a.metric, other.replace([':', '/'], "-")),
    };
    let drawing = |e: String| CliError::failed(format!("heat map: {e}"));
    let svg = heat.render_svg().map_err(|e| drawing(e.to_string()))?;
    let png = heat
        .render_png(heat.size.0, heat.size.1)
        .map_err(|e| drawing(e.to_string()))?;
    let md = format!(
        "{title} ({found} of {} members have it)\n\n{}",
        axes.sweep.members.len(),
        table.to_markdown()
    );
    let files = [
        (dir.join(format!("{stem}.svg")), svg.into_bytes()),
        (dir.join(format!("{stem}.png")), png),
        (dir.join(format!("{stem}.md")), md.clone().into_bytes()),
    ];
    let written = write_files(&files)?;
    if !g.json && !g.quiet {
        let _ = write_stdout(&md);
    }
    report_files(g, ws, &written, 1);
    Ok(Outcome::Success)
}
