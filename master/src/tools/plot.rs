//! `eant-master plot`: the paper's Figure 3 from run directories. The error e (the
//! negative fitness) of each generation's best individual against the exploration
//! generation, or against the evaluations spent (`--x evaluations`, a log axis), one
//! curve per run, with the no-movement and Image Jacobian errors as horizontal reference
//! lines. Every curve is on the paper's 937 poses: a run fitted to the 2000 training poses
//! is drawn with its champions' held-out errors, which are on the 937. SVG through
//! plotters, with text left to the viewer's fonts, so no font library is needed.

use std::path::{Path, PathBuf};

use anyhow::{Result, bail};
use eant_common::config::Strategy;
use eant_common::registry::Registry;
use eant_common::servo::PoseSet;
use plotters::prelude::*;

use crate::outputs::rundir::RunLog;

/// One run's curve: (x, best error) in x order, x the generation or the evaluations.
#[derive(Clone, Debug)]
pub struct Curve {
    /// The legend entry: the run's method and directory name, noting a fit on the 2000 poses.
    pub label: String,
    /// The (x, best error) points, in x order.
    pub points: Vec<(f64, f64)>,
}

/// What the horizontal axis counts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum XAxis {
    /// The exploration generation (the paper's Figure 3).
    Generations,
    /// The evaluations spent so far, on a log axis: runs of any method at equal cost.
    Evaluations,
}

fn method_label(run: &RunLog) -> String {
    let config = &run.config;
    match (config.initial_hidden, config.generations, config.strategy) {
        (Some(0), 1, _) => "CMA-ES, fixed linear 10-3".into(),
        (Some(h), 1, _) => format!("CMA-ES, fixed 10-{h}-3"),
        (_, _, Strategy::Cmaes) => "CMA-ES EANT".into(),
        (_, _, Strategy::Es) => "EANT (ES)".into(),
    }
}

/// A run directory's curve, labelled by its method and the directory's name. Against
/// evaluations, a traced run of one optimisation (one generation of one run, whose
/// evaluations are the run's) is drawn from its `trace.jsonl`, every budget a point.
pub fn read_run(registry: &Registry, dir: &Path, x_axis: XAxis) -> Result<Curve> {
    let run = RunLog::read(registry, dir)?;
    let fitted = match run.servo.fitness_set {
        PoseSet::Paper937 => "",
        PoseSet::Extra2000 => ", fitted on 2000 poses",
    };
    let trace = match x_axis {
        XAxis::Evaluations => run.trace()?,
        XAxis::Generations => None,
    };
    let points = match trace {
        Some(trace) => {
            if trace.iter().any(|p| p.fevals == 0 || p.test_error <= 0.0) {
                bail!("{}: a trace point needs fevals and a positive e", run.name);
            }
            trace
                .iter()
                .map(|p| (p.fevals as f64, p.test_error))
                .collect()
        }
        None => generation_points(&run, x_axis)?,
    };
    if points.is_empty() {
        bail!("{} has no finished generation", run.log_path.display());
    }
    let name = &run.name;
    Ok(Curve {
        label: format!("{} ({name}{fitted})", method_label(&run)),
        points,
    })
}

fn generation_points(run: &RunLog, x_axis: XAxis) -> Result<Vec<(f64, f64)>> {
    let x_key = match x_axis {
        XAxis::Generations => "generation",
        XAxis::Evaluations => "fevals",
    };
    let mut points = Vec::new();
    for (n, value) in &run.lines {
        let x = value[x_key].as_u64();
        let (column, _) = run.error_keys(value);
        let error = value[column].as_f64().filter(|e| e.is_finite() && *e > 0.0);
        match (x, error) {
            (Some(x), Some(e)) => points.push((x as f64, e)),
            _ => bail!(
                "{}: needs a {x_key} and a positive, finite {column}",
                run.at(*n)
            ),
        }
    }
    Ok(points)
}

const PALETTE: [RGBColor; 6] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(86, 180, 233),
    RGBColor(230, 159, 0),
];

/// Draws the figure to `out` (SVG); `log_scale` puts e on a logarithmic axis.
pub fn render(
    curves: &[Curve],
    references: &[(String, f64)],
    out: &Path,
    log_scale: bool,
    x_axis: XAxis,
) -> Result<()> {
    if curves.is_empty() {
        bail!("nothing to plot");
    }
    let axis = |e: f64| if log_scale { e.log10() } else { e };
    let xs = || curves.iter().flat_map(|c| c.points.iter().map(|p| p.0));
    let (x_of, x_min, x_max): (fn(f64) -> f64, f64, f64) = match x_axis {
        XAxis::Generations => (|g| g, 0.0, xs().fold(1.0, f64::max)),
        XAxis::Evaluations => {
            let (lo, hi) = xs().fold((f64::INFINITY, 0.0f64), |(lo, hi), x| {
                (lo.min(x), hi.max(x))
            });
            (f64::log10, (lo * 0.8).log10(), (hi * 1.25).log10())
        }
    };
    let values = curves
        .iter()
        .flat_map(|c| c.points.iter().map(|p| p.1))
        .chain(references.iter().map(|r| r.1));
    let (low, high) = values.fold((f64::INFINITY, 0.0f64), |(lo, hi), e| {
        (lo.min(e), hi.max(e))
    });
    // Headroom above the highest line for the legend.
    let (y_min, y_max) = if log_scale {
        (axis(low * 0.8), axis(high * 2.5))
    } else {
        (0.0, high * 1.3)
    };

    let root = SVGBackend::new(out, (900, 600)).into_drawing_area();
    let failed = |e: &dyn std::fmt::Display| anyhow::anyhow!("drawing {}: {e}", out.display());
    root.fill(&WHITE).map_err(|e| failed(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            match x_axis {
                XAxis::Generations => "EANT vs CMA-ES EANT (after Siebel & Kassahun, Figure 3)",
                XAxis::Evaluations => "Error on the 937 test poses against evaluations spent",
            },
            ("sans-serif", 22),
        )
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d(x_min..x_max, y_min..y_max)
        .map_err(|e| failed(&e))?;
    let y_label = |v: &f64| {
        let e = if log_scale { 10f64.powf(*v) } else { *v };
        format!("{e:.0}")
    };
    let generation_label = |g: &f64| format!("{g:.0}");
    let evaluation_label = |v: &f64| evaluations_label(10f64.powf(*v));
    let mut mesh = chart.configure_mesh();
    mesh.y_desc(if log_scale {
        "error e = -fitness (log scale)"
    } else {
        "error e = -fitness"
    })
    .y_label_formatter(&y_label);
    match x_axis {
        XAxis::Generations => mesh
            .x_desc("exploration generation")
            .x_labels(x_max as usize + 1)
            .x_label_formatter(&generation_label),
        XAxis::Evaluations => mesh
            .x_desc("evaluations (log scale)")
            .x_labels(12)
            .x_label_formatter(&evaluation_label),
    };
    mesh.draw().map_err(|e| failed(&e))?;
    for (i, (label, e)) in references.iter().enumerate() {
        let color = if i == 0 {
            RGBColor(120, 120, 120)
        } else {
            BLACK
        };
        let style = ShapeStyle::from(color).stroke_width(1);
        chart
            .draw_series(LineSeries::new(
                [(x_min, axis(*e)), (x_max, axis(*e))],
                style,
            ))
            .map_err(|e| failed(&e))?
            .label(label.clone())
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], style));
    }
    for (i, curve) in curves.iter().enumerate() {
        let style = ShapeStyle::from(PALETTE[i % PALETTE.len()]).stroke_width(2);
        chart
            .draw_series(LineSeries::new(
                curve.points.iter().map(|&(x, e)| (x_of(x), axis(e))),
                style,
            ))
            .map_err(|e| failed(&e))?
            .label(curve.label.clone())
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], style));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(|e| failed(&e))?;
    root.present().map_err(|e| failed(&e))?;
    Ok(())
}

/// "30 k", "1.5 M": an evaluation count for an axis label.
fn evaluations_label(n: f64) -> String {
    let (value, unit) = if n >= 1e6 {
        (n / 1e6, " M")
    } else if n >= 1e3 {
        (n / 1e3, " k")
    } else {
        (n, "")
    };
    let digits = if value < 10.0 { 1 } else { 0 };
    format!("{value:.digits$}{unit}")
}

/// `eant-master plot DIR… --out FIG.svg [--log] [--x generations|evaluations]`.
pub fn plot(
    registry: &Registry,
    dirs: &[PathBuf],
    out: &Path,
    log_scale: bool,
    x_axis: XAxis,
) -> Result<()> {
    let curves = dirs
        .iter()
        .map(|d| read_run(registry, d, x_axis))
        .collect::<Result<Vec<_>>>()?;
    // The reference lines of the first run's task (servo: the classic controllers).
    let first = RunLog::read(registry, &dirs[0])?;
    let references = registry
        .report(&first.config)?
        .figure_lines()
        .unwrap_or_default();
    render(&curves, &references, out, log_scale, x_axis)?;
    println!("{}: {} curves", out.display(), curves.len());
    Ok(())
}
