//! `eant-master plot`: the paper's Figure 3 from run directories. The error e (the
//! negative fitness) of each generation's best individual against the exploration
//! generation, one curve per run, with the no-movement and Image Jacobian errors as
//! horizontal reference lines. Every curve is on the paper's 937 poses: a run fitted to
//! the 2000 training poses is drawn with its champions' held-out errors, which are on the
//! 937. SVG through plotters, with text left to the viewer's fonts,
//! so no font library is needed.

use std::path::{Path, PathBuf};

use anyhow::{Result, bail};
use eant_common::config::Strategy;
use eant_common::servo::{PoseSet, ServoTask, baseline};
use plotters::prelude::*;

use crate::rundir::RunLog;

/// One run's curve: (generation, best error) in generation order.
#[derive(Clone, Debug)]
pub struct Curve {
    pub label: String,
    pub points: Vec<(u32, f64)>,
}

fn strategy_label(strategy: Strategy) -> &'static str {
    match strategy {
        Strategy::Cmaes => "CMA-ES EANT",
        Strategy::Es => "EANT (ES)",
    }
}

/// A run directory's curve, labelled by its strategy and the directory's name.
pub fn read_run(dir: &Path) -> Result<Curve> {
    let run = RunLog::read(dir)?;
    let fitted = match run.config.fitness_set {
        PoseSet::Test => "",
        PoseSet::Train => ", fitted on 2000 poses",
    };
    let mut points = Vec::new();
    for (n, value) in &run.lines {
        let generation = value["generation"]
            .as_u64()
            .and_then(|g| u32::try_from(g).ok());
        let (column, _) = run.error_keys(value);
        let error = value[column].as_f64().filter(|e| e.is_finite() && *e > 0.0);
        match (generation, error) {
            (Some(g), Some(e)) => points.push((g, e)),
            _ => bail!(
                "{}: needs a generation and a positive, finite {column}",
                run.at(*n)
            ),
        }
    }
    if points.is_empty() {
        bail!("{} has no finished generation", run.log_path.display());
    }
    let name = &run.name;
    Ok(Curve {
        label: format!("{} ({name}{fitted})", strategy_label(run.config.strategy)),
        points,
    })
}

/// The reference controllers' errors on the fitness poses: (label, e).
pub fn reference_lines() -> Vec<(String, f64)> {
    let task = ServoTask::new(PoseSet::Test);
    let ys = *task.y_star();
    let no_move = task.evaluate_normative(baseline::no_move).error;
    let jacobian = task
        .evaluate_normative(|o| baseline::jacobian(o, &ys))
        .error;
    vec![
        (format!("no movement ({no_move:.2})"), no_move),
        (format!("Image Jacobian ({jacobian:.2})"), jacobian),
    ]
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
) -> Result<()> {
    if curves.is_empty() {
        bail!("nothing to plot");
    }
    let axis = |e: f64| if log_scale { e.log10() } else { e };
    let last_generation = curves
        .iter()
        .flat_map(|c| c.points.iter().map(|p| p.0))
        .max()
        .unwrap_or(0)
        .max(1);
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
            "EANT vs CMA-ES EANT (after Siebel & Kassahun, Figure 3)",
            ("sans-serif", 22),
        )
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d(0f64..f64::from(last_generation), y_min..y_max)
        .map_err(|e| failed(&e))?;
    chart
        .configure_mesh()
        .x_desc("exploration generation")
        .y_desc(if log_scale {
            "error e = -fitness (log scale)"
        } else {
            "error e = -fitness"
        })
        .x_labels(last_generation as usize + 1)
        .x_label_formatter(&|g| format!("{g:.0}"))
        .y_label_formatter(&|v| {
            let e = if log_scale { 10f64.powf(*v) } else { *v };
            format!("{e:.0}")
        })
        .draw()
        .map_err(|e| failed(&e))?;
    for (i, (label, e)) in references.iter().enumerate() {
        let color = if i == 0 {
            RGBColor(120, 120, 120)
        } else {
            BLACK
        };
        let style = ShapeStyle::from(color).stroke_width(1);
        chart
            .draw_series(LineSeries::new(
                [(0.0, axis(*e)), (f64::from(last_generation), axis(*e))],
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
                curve.points.iter().map(|&(g, e)| (f64::from(g), axis(e))),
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

/// `eant-master plot DIR… --out FIG.svg [--log]`.
pub fn plot(dirs: &[PathBuf], out: &Path, log_scale: bool) -> Result<()> {
    let curves = dirs
        .iter()
        .map(|d| read_run(d))
        .collect::<Result<Vec<_>>>()?;
    render(&curves, &reference_lines(), out, log_scale)?;
    println!("{}: {} curves", out.display(), curves.len());
    Ok(())
}
