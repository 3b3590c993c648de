//! `eant-master plot`: a figure from run directories, one curve per run, against the
//! exploration generation or against the evaluations spent (`--x evaluations`, a log
//! axis), in the manner of the paper's Figure 3.
//!
//! What a curve draws is its task's measure (`TaskTools::measure`): servo3 runs draw the
//! error e of each generation's champion on the paper's 937 poses, with the classic
//! controllers (no movement, Image Jacobian) as horizontal reference lines; sp and dpv
//! runs the champion's balancing steps, dpnv runs its Gruau fitness; a task without tools
//! of its own (e.g. the mountain-car example's) its objective, best_error. A filled
//! circle on a curve marks a generation that solved the task (the line's `solved`).
//!
//! One figure holds one measure; any other mix is refused, naming both tasks.
//!
//! The vertical axis is set by the curves, with headroom: a reference line within reach
//! (half the curves' span on a linear axis, a decade on a log one) widens it, one further
//! off is written as a note at the plot's edge ("no movement (2721.77): off scale,
//! above"), so that a far line does not squeeze the curves into a corner. Log axes are
//! ticked at 1-2-5 steps (100, 200, 500, 1 k); the legend sits below the plot, where it
//! covers no curve. `--median` adds the runs' median curve.
//!
//! The figure is drawn as SVG with plotters; `--out FIG.png` renders that same SVG with
//! resvg, in a font of the system's.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use eant_common::config::Strategy;
use eant_common::genome::Recurrence;
use eant_common::registry::Registry;
use eant_common::tools::{Measure, RunRecord, TaskTools};
use plotters::coord::ranged1d::{KeyPointHint, Ranged};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::outputs::rundir::read_run;

/// One run's curve: (x, value) in x order, x the generation or the evaluations.
#[derive(Clone, Debug, PartialEq)]
pub struct Curve {
    /// The legend entry: the run's method and directory name, noting a fit on the 2000 poses.
    pub label: String,
    /// The (x, value) points, in x order.
    pub points: Vec<(f64, f64)>,
    /// The points of generations that solved the task (pole runs), marked on the curve.
    pub solved: Vec<(f64, f64)>,
}

/// What the horizontal axis counts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum XAxis {
    /// The exploration generation (the paper's Figure 3).
    #[default]
    Generations,
    /// The evaluations spent so far, on a log axis: runs of any method at equal cost.
    Evaluations,
    /// The environment steps spent so far, on a log axis, from each run's
    /// `env_trace.jsonl`: the best network so far's held-out return.
    EnvSteps,
}

impl XAxis {
    /// Whether the axis counts a cost, on a log scale (the curves are best so far).
    fn is_cost(self) -> bool {
        self != XAxis::Generations
    }
}

/// A point marked on the figure, with its legend entry: a published result, say.
#[derive(Clone, Debug, PartialEq)]
pub struct Mark {
    /// Its horizontal position.
    pub x: f64,
    /// Its value.
    pub y: f64,
    /// The legend's words for it.
    pub label: String,
}

/// How `plot` draws: the axes, the title and the median curve.
#[derive(Clone, Debug, Default)]
pub struct PlotOptions {
    /// A logarithmic vertical axis.
    pub log_scale: bool,
    /// What the horizontal axis counts.
    pub x_axis: XAxis,
    /// The figure's title; default: what is drawn, from the runs.
    pub title: Option<String>,
    /// Add the runs' median curve.
    pub median: bool,
    /// Points to mark (`--mark X,Y,LABEL`).
    pub marks: Vec<Mark>,
    /// Horizontal lines to draw (`--line Y,LABEL`), beside the task's own.
    pub lines: Vec<(String, f64)>,
    /// One colour per method, not per run.
    pub by_method: bool,
}

/// A figure, ready to draw.
#[derive(Clone, Debug)]
pub struct Figure {
    /// Its title.
    pub title: String,
    /// What the vertical axis shows.
    pub measure: Measure,
    /// One curve per run.
    pub curves: Vec<Curve>,
    /// The runs' median curve, when asked for.
    pub median: Option<Curve>,
    /// The horizontal reference lines (label, value) of the runs' task.
    pub references: Vec<(String, f64)>,
    /// A logarithmic vertical axis.
    pub log_scale: bool,
    /// What the horizontal axis counts.
    pub x_axis: XAxis,
    /// Points marked on it.
    pub marks: Vec<Mark>,
    /// One colour per method, not per run.
    pub by_method: bool,
}

/// The run's name in a curve's label, `METHOD (NAME)`: the words in its last brackets.
fn run_name(label: &str) -> &str {
    label
        .rsplit_once(" (")
        .map_or(label, |(_, name)| name.trim_end_matches(')'))
}

fn method_label(tools: &dyn TaskTools, run: &RunRecord) -> String {
    let config = &run.config;
    let layers = |hidden: Option<usize>| match tools.shape(config) {
        Some((inputs, outputs)) => match hidden {
            Some(h) => format!("{inputs}-{h}-{outputs}"),
            None => format!("{inputs}-{outputs}"),
        },
        None => match hidden {
            Some(h) => format!("{h} hidden"),
            None => "no hidden".into(),
        },
    };
    let loops = match config.initial_recurrence {
        Recurrence::FeedForward => "",
        Recurrence::SelfLoops => ", self-loops",
        Recurrence::Full => ", fully recurrent",
    };
    // Structure kept, generations are restarts: a fixed topology, not EANT.
    if config.mutation.keep_structure {
        return match config.initial_hidden {
            None | Some(0) => format!("CMA-ES restarts, fixed linear {}{loops}", layers(None)),
            Some(h) => format!("CMA-ES restarts, fixed {}{loops}", layers(Some(h))),
        };
    }
    match (config.initial_hidden, config.generations, config.strategy) {
        (Some(0), 1, _) => format!("CMA-ES, fixed linear {}{loops}", layers(None)),
        (Some(h), 1, _) => format!("CMA-ES, fixed {}{loops}", layers(Some(h))),
        (_, _, Strategy::Cmaes) => "CMA-ES EANT".into(),
        (_, _, Strategy::Es) => "EANT (ES)".into(),
    }
}

/// A run's curve, labelled by its method and the directory's name. Against evaluations,
/// a run its task can draw from a finer record (a traced servo run of one optimisation,
/// whose evaluations are the run's) is drawn from it.
pub fn curve_of(tools: &dyn TaskTools, run: &RunRecord, x_axis: XAxis) -> Result<Curve> {
    let trace = match x_axis {
        XAxis::Evaluations => tools.trace_curve(run)?,
        XAxis::EnvSteps => Some(super::env_runs::curve(run)?),
        XAxis::Generations => None,
    };
    let (points, solved) = match trace {
        Some(points) => (points, Vec::new()),
        None => generation_points(tools, run, x_axis)?,
    };
    if points.is_empty() {
        bail!("{} has no finished generation", run.log_path.display());
    }
    Ok(Curve {
        label: format!(
            "{} ({}{})",
            method_label(tools, run),
            run.name,
            tools.curve_detail(&run.config)
        ),
        points,
        solved,
    })
}

type Points = Vec<(f64, f64)>;

fn generation_points(
    tools: &dyn TaskTools,
    run: &RunRecord,
    x_axis: XAxis,
) -> Result<(Points, Points)> {
    let x_key = match x_axis {
        XAxis::Generations => "generation",
        XAxis::Evaluations | XAxis::EnvSteps => "fevals",
    };
    let (mut points, mut solved) = (Vec::new(), Vec::new());
    for (n, value) in &run.lines {
        let Some(x) = value[x_key].as_u64() else {
            bail!("{}: needs a {x_key}", run.at(*n));
        };
        let y = tools.value(run, *n, value)?;
        points.push((x as f64, y));
        if value["solved"].as_bool() == Some(true) {
            solved.push((x as f64, y));
        }
    }
    Ok((points, solved))
}

/// The per-x median of `curves`, at the union of their x points from the first x every
/// curve has a value at: each curve is a step function that holds its last value past
/// its end, so a run that stopped (a pole run stops when solved) counts with what it
/// ended with. With `best_so_far` (against evaluations) a curve's value at x is the best
/// it has reached by then; otherwise its value at the last point at or before x.
pub fn median_curve(curves: &[Curve], best_so_far: bool, lower_is_better: bool) -> Option<Curve> {
    let start = curves
        .iter()
        .map(|c| c.points.first().map(|p| p.0))
        .collect::<Option<Vec<f64>>>()?
        .into_iter()
        .fold(f64::NEG_INFINITY, f64::max);
    let mut xs: Vec<f64> = curves
        .iter()
        .flat_map(|c| c.points.iter().map(|p| p.0))
        .filter(|x| *x >= start)
        .collect();
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    let better = |a: f64, b: f64| if lower_is_better { a.min(b) } else { a.max(b) };
    let value_at = |curve: &Curve, x: f64| {
        let mut reached = curve.points.iter().take_while(|p| p.0 <= x).map(|p| p.1);
        if best_so_far {
            let first = reached.next()?;
            Some(reached.fold(first, better))
        } else {
            reached.last()
        }
    };
    let points = xs
        .into_iter()
        .map(|x| {
            let mut values: Vec<f64> = curves.iter().filter_map(|c| value_at(c, x)).collect();
            values.sort_by(f64::total_cmp);
            let n = values.len();
            let median = if n % 2 == 1 {
                values[n / 2]
            } else {
                (values[n / 2 - 1] + values[n / 2]) / 2.0
            };
            (x, median)
        })
        .collect();
    let runs = if curves.len() == 1 { "run" } else { "runs" };
    Some(Curve {
        label: format!("median of {} {runs}", curves.len()),
        points,
        solved: Vec::new(),
    })
}

/// The default title: the runs' tasks, what is drawn, how many runs, and their methods.
fn title_of(
    registry: &Registry,
    runs: &[RunRecord],
    measure: &Measure,
    x_axis: XAxis,
) -> Result<String> {
    let distinct = |items: Vec<String>| {
        let mut seen: Vec<String> = Vec::new();
        for item in items {
            if !seen.contains(&item) {
                seen.push(item);
            }
        }
        seen.join(", ")
    };
    let tasks = distinct(runs.iter().map(|r| r.config.task.clone()).collect());
    let methods = runs
        .iter()
        .map(|r| Ok(method_label(registry.tools(&r.config.task)?, r)))
        .collect::<Result<Vec<_>>>()?;
    let methods = distinct(methods);
    let against = match x_axis {
        XAxis::Generations => "",
        XAxis::Evaluations => " against evaluations",
        XAxis::EnvSteps => " against env steps",
    };
    let n = runs.len();
    let noun = if n == 1 { "run" } else { "runs" };
    Ok(format!(
        "{tasks}: {}{against}, {n} {noun} ({methods})",
        measure.what
    ))
}

/// The figure of `runs`: their curves and title, and their task's reference lines.
pub fn figure(registry: &Registry, runs: &[RunRecord], options: &PlotOptions) -> Result<Figure> {
    let first = runs.first().context("nothing to plot")?;
    let measure = if options.x_axis == XAxis::EnvSteps {
        // Every task's runs draw the same thing against env steps: held-out returns.
        super::env_runs::measure()
    } else {
        registry.tools(&first.config.task)?.measure(&first.config)
    };
    for run in runs[1..]
        .iter()
        .filter(|_| options.x_axis != XAxis::EnvSteps)
    {
        let other = registry.tools(&run.config.task)?.measure(&run.config);
        if other.key != measure.key {
            bail!(
                "{} is a {} run and {} a {} run: a figure draws {} or {}, not both \
                 (each measure is a figure of its own)",
                first.name,
                first.config.task,
                run.name,
                run.config.task,
                measure.runs,
                other.runs
            );
        }
    }
    let curves = runs
        .iter()
        .map(|run| curve_of(registry.tools(&run.config.task)?, run, options.x_axis))
        .collect::<Result<Vec<_>>>()?;
    let median = if options.median {
        median_curve(&curves, options.x_axis.is_cost(), measure.lower_is_better)
    } else {
        None
    };
    // The reference lines of the first run's task (servo: the classic controllers).
    let mut references = registry
        .report(&first.config)?
        .figure_lines()
        .unwrap_or_default();
    references.extend(options.lines.iter().cloned());
    let title = match &options.title {
        Some(title) => title.clone(),
        None => title_of(registry, runs, &measure, options.x_axis)?,
    };
    Ok(Figure {
        title,
        measure,
        curves,
        median,
        references,
        log_scale: options.log_scale,
        x_axis: options.x_axis,
        marks: options.marks.clone(),
        by_method: options.by_method,
    })
}

/// A vertical axis: its range in axis units (the value, or its log10 on a log axis),
/// and the reference lines it leaves off, by index, each with whether it lies above.
#[derive(Clone, Debug, PartialEq)]
pub struct YRange {
    /// The bottom of the axis, in axis units.
    pub low: f64,
    /// The top of the axis, in axis units.
    pub high: f64,
    /// (index of the reference line, whether it is above the axis) for each left off.
    pub off_scale: Vec<(usize, bool)>,
}

/// The vertical axis for curves whose values are `values`, with `references` shown when
/// they are within half the curves' span (a decade, on a log axis) of them: the curves set
/// the scale, not a far reference line.
pub fn y_range(values: &[f64], references: &[f64], log_scale: bool) -> YRange {
    let axis = |v: f64| if log_scale { v.log10() } else { v };
    let (mut lo, mut hi) = values
        .iter()
        .map(|v| axis(*v))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    let span = hi - lo;
    let reach = if log_scale {
        (span / 2.0).max(1.0)
    } else {
        span / 2.0
    };
    let mut off_scale = Vec::new();
    for (i, r) in references.iter().enumerate() {
        let r = axis(*r);
        if r < lo - reach || r > hi + reach {
            off_scale.push((i, r > hi));
        }
    }
    for (i, r) in references.iter().enumerate() {
        if !off_scale.iter().any(|(j, _)| *j == i) {
            (lo, hi) = (lo.min(axis(*r)), hi.max(axis(*r)));
        }
    }
    let pad = match hi - lo {
        d if d > 0.0 => 0.08 * d,
        _ if log_scale => 0.1,
        _ if hi != 0.0 => 0.1 * hi.abs(),
        _ => 1.0,
    };
    let mut low = lo - pad;
    // A linear axis of values that cannot be negative need not show negative ones.
    if !log_scale && lo >= 0.0 && low < 0.0 {
        low = 0.0;
    }
    YRange {
        low,
        high: hi + pad,
        off_scale,
    }
}

/// Ticks for a linear axis over [lo, hi]: multiples of the smallest 1-2-5 step (1, 2, 5,
/// 10, 20, …, times a power of ten) that gives at most `max` of them.
pub fn linear_ticks(lo: f64, hi: f64, max: usize) -> Vec<f64> {
    if hi <= lo || !lo.is_finite() || !hi.is_finite() {
        return vec![lo];
    }
    let mut decade = 10f64.powi(((hi - lo) / max.max(1) as f64).log10().floor() as i32 - 1);
    loop {
        for m in [1.0, 2.0, 5.0] {
            let step = m * decade;
            // The tolerance keeps 0.35 / 0.05 = 6.999… a tick.
            let first = (lo / step - 1e-9).ceil() as i64;
            let last = (hi / step + 1e-9).floor() as i64;
            if last - first < max as i64 {
                // Built from integer multiples, so 0.1 + 0.2 never shows as 0.30000000000000004.
                return (first..=last)
                    .map(|k| round_tick(k as f64 * step))
                    .collect();
            }
        }
        decade *= 10.0;
    }
}

/// Ticks for a log axis over [lo, hi] (both positive): 1, 2 and 5 times each power of
/// ten (…, 100, 200, 500, 1000, …); the powers alone when that gives more than a dozen;
/// linear 1-2-5 ticks when the range is too narrow for two of them.
pub fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    if !(lo > 0.0 && hi > lo && hi.is_finite()) {
        return vec![lo];
    }
    let (first, last) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
    let within = |v: &f64| *v >= lo * (1.0 - 1e-9) && *v <= hi * (1.0 + 1e-9);
    let of = |mantissas: &[f64]| -> Vec<f64> {
        (first..=last)
            .flat_map(|d| mantissas.iter().map(move |m| round_tick(m * 10f64.powi(d))))
            .filter(within)
            .collect()
    };
    let ticks = of(&[1.0, 2.0, 5.0]);
    if ticks.len() > 12 {
        let powers = of(&[1.0]);
        // Over many decades, every k-th power.
        let k = powers.len().div_ceil(12);
        return powers.into_iter().step_by(k).collect();
    }
    if ticks.len() < 2 {
        return linear_ticks(lo, hi, 6);
    }
    ticks
}

/// A tick value with the float noise of its computation rounded off.
fn round_tick(v: f64) -> f64 {
    if v == 0.0 {
        return 0.0;
    }
    let digits = 12 - v.abs().log10().floor() as i32;
    let scale = 10f64.powi(digits.clamp(-300, 300));
    (v * scale).round() / scale
}

/// A tick's label: "250", "0.105", and from 10,000 on "20 k", "1.5 M".
pub fn tick_label(v: f64) -> String {
    let (value, unit) = if v.abs() >= 1e6 {
        (v / 1e6, " M")
    } else if v.abs() >= 1e4 {
        (v / 1e3, " k")
    } else {
        (v, "")
    };
    // Enough digits for 1-2-5 ticks, without trailing zeros.
    let text = format!("{:.4}", round_tick(value));
    let text = text.trim_end_matches('0').trim_end_matches('.');
    let text = if text == "-0" { "0" } else { text };
    format!("{text}{unit}")
}

/// An axis with its ticks where we put them: plotters' own key points on a log axis
/// are at even log10 steps (251, 398, 631), not at values a person reads.
#[derive(Clone)]
struct Ticked {
    range: std::ops::Range<f64>,
    ticks: Vec<f64>,
}

impl Ranged for Ticked {
    type FormatOption = plotters::coord::ranged1d::DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let (lo, hi) = (self.range.start, self.range.end);
        let share = (value - lo) / (hi - lo);
        limit.0 + (share * f64::from(limit.1 - limit.0)).round() as i32
    }

    fn key_points<H: KeyPointHint>(&self, _hint: H) -> Vec<f64> {
        self.ticks.clone()
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.range.clone()
    }
}

const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(86, 180, 233),
    RGBColor(230, 159, 0),
    RGBColor(117, 112, 179),
    RGBColor(153, 102, 51),
];

const WIDTH: u32 = 900;
const CHART_HEIGHT: u32 = 600;
const LEGEND_ROW: u32 = 22;

/// One entry of the legend below the plot: a line swatch, or a marker's.
enum Swatch {
    Line(ShapeStyle),
    Marker(ShapeStyle),
    Cross(ShapeStyle),
}

/// A marked point's cross: black, thick, above every curve.
fn mark_style() -> ShapeStyle {
    ShapeStyle::from(BLACK).stroke_width(3)
}

/// The figure as SVG.
pub fn svg(figure: &Figure) -> Result<String> {
    let curves = &figure.curves;
    if curves.is_empty() {
        bail!("nothing to plot");
    }
    let log_scale = figure.log_scale;
    let all = || curves.iter().chain(&figure.median);
    let values: Vec<f64> = all()
        .flat_map(|c| c.points.iter().map(|p| p.1))
        .chain(figure.marks.iter().map(|m| m.y))
        .collect();
    if log_scale && let Some(bad) = values.iter().find(|v| **v <= 0.0) {
        bail!("--log: a log axis cannot show the value {bad}; draw this figure without --log");
    }
    let axis = |v: f64| if log_scale { v.log10() } else { v };
    let reference_values: Vec<f64> = figure.references.iter().map(|r| r.1).collect();
    let y = y_range(&values, &reference_values, log_scale);
    let y_ticks = if log_scale {
        log_ticks(10f64.powf(y.low), 10f64.powf(y.high))
            .into_iter()
            .map(f64::log10)
            .collect()
    } else {
        linear_ticks(y.low, y.high, 10)
    };

    let xs = || {
        all()
            .flat_map(|c| c.points.iter().map(|p| p.0))
            .chain(figure.marks.iter().map(|m| m.x))
    };
    let (x_of, x_range, x_ticks): (fn(f64) -> f64, _, Vec<f64>) = match figure.x_axis {
        XAxis::Generations => {
            let last = xs().fold(1.0, f64::max);
            // Whole generations only.
            let ticks = linear_ticks(0.0, last, 20)
                .into_iter()
                .filter(|g| g.fract() == 0.0)
                .collect();
            (|g| g, 0.0..last, ticks)
        }
        XAxis::Evaluations | XAxis::EnvSteps => {
            let (lo, hi) = xs().fold((f64::INFINITY, 0.0f64), |(lo, hi), x| {
                (lo.min(x), hi.max(x))
            });
            let (lo, hi) = (lo * 0.8, hi * 1.25);
            let ticks = log_ticks(lo, hi).into_iter().map(f64::log10).collect();
            (f64::log10, lo.log10()..hi.log10(), ticks)
        }
    };

    let on_scale: Vec<usize> = (0..figure.references.len())
        .filter(|i| !y.off_scale.iter().any(|(j, _)| j == i))
        .collect();
    let mut legend: Vec<(String, Swatch)> = Vec::new();
    let reference_style = |i: usize| {
        let color = if i == 0 {
            RGBColor(120, 120, 120)
        } else {
            BLACK
        };
        ShapeStyle::from(color).stroke_width(1)
    };
    // A curve's colour: its own, or with `by_method` its method's (the legend's words
    // before the run's name), so that many seeds of few methods stay readable.
    let mut methods: Vec<&str> = Vec::new();
    let colour_index: Vec<usize> = curves
        .iter()
        .enumerate()
        .map(|(i, c)| {
            if !figure.by_method {
                return i;
            }
            let method = c.label.split(" (").next().unwrap_or(&c.label);
            match methods.iter().position(|m| *m == method) {
                Some(k) => k,
                None => {
                    methods.push(method);
                    methods.len() - 1
                }
            }
        })
        .collect();
    let colour = |i: usize| PALETTE[colour_index[i] % PALETTE.len()];
    let curve_style = |i: usize| ShapeStyle::from(colour(i)).stroke_width(2);
    let median_style = ShapeStyle::from(BLACK).stroke_width(3);
    for &i in &on_scale {
        legend.push((
            figure.references[i].0.clone(),
            Swatch::Line(reference_style(i)),
        ));
    }
    if figure.by_method {
        // One entry a method, naming its runs: thirty seeds' entries would bury the chart.
        for (k, method) in methods.iter().enumerate() {
            let runs: Vec<&str> = curves
                .iter()
                .zip(&colour_index)
                .filter(|&(_, &c)| c == k)
                .map(|(curve, _)| run_name(&curve.label))
                .collect();
            let first = colour_index.iter().position(|&c| c == k).unwrap_or(0);
            let label = format!("{method} ({})", runs.join(", "));
            legend.push((label, Swatch::Line(curve_style(first))));
        }
    } else {
        for (i, curve) in curves.iter().enumerate() {
            legend.push((curve.label.clone(), Swatch::Line(curve_style(i))));
        }
    }
    if let Some(median) = &figure.median {
        legend.push((median.label.clone(), Swatch::Line(median_style)));
    }
    for mark in &figure.marks {
        legend.push((mark.label.clone(), Swatch::Cross(mark_style())));
    }
    if curves.iter().any(|c| !c.solved.is_empty()) {
        legend.push((
            "solved (the generation's success test passed)".into(),
            Swatch::Marker(ShapeStyle::from(RGBColor(90, 90, 90)).filled()),
        ));
    }
    let height = CHART_HEIGHT + 12 + LEGEND_ROW * legend.len() as u32;

    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, (WIDTH, height)).into_drawing_area();
        let failed = |e: &dyn std::fmt::Display| anyhow::anyhow!("drawing the figure: {e}");
        root.fill(&WHITE).map_err(|e| failed(&e))?;
        let (chart_area, legend_area) = root.split_vertically(CHART_HEIGHT);
        let mut chart = ChartBuilder::on(&chart_area)
            .caption(&figure.title, ("sans-serif", 22))
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(72)
            .build_cartesian_2d(
                Ticked {
                    range: x_range.clone(),
                    ticks: x_ticks,
                },
                Ticked {
                    range: y.low..y.high,
                    ticks: y_ticks,
                },
            )
            .map_err(|e| failed(&e))?;
        let y_label = |v: &f64| tick_label(if log_scale { 10f64.powf(*v) } else { *v });
        let x_label = |v: &f64| match figure.x_axis {
            XAxis::Generations => tick_label(*v),
            XAxis::Evaluations | XAxis::EnvSteps => tick_label(10f64.powf(*v)),
        };
        let scale = if log_scale { " (log scale)" } else { "" };
        chart
            .configure_mesh()
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 15))
            .y_desc(format!("{}{scale}", figure.measure.axis))
            .y_label_formatter(&y_label)
            .x_desc(match figure.x_axis {
                XAxis::Generations => "exploration generation",
                XAxis::Evaluations => "evaluations (log scale)",
                XAxis::EnvSteps => "env steps (log scale)",
            })
            .x_label_formatter(&x_label)
            .draw()
            .map_err(|e| failed(&e))?;
        let (x_min, x_max) = (x_range.start, x_range.end);
        for &i in &on_scale {
            let e = axis(figure.references[i].1);
            chart
                .draw_series(LineSeries::new(
                    [(x_min, e), (x_max, e)],
                    reference_style(i),
                ))
                .map_err(|e| failed(&e))?;
        }
        for (i, curve) in curves.iter().enumerate() {
            let points = curve.points.iter().map(|&(x, v)| (x_of(x), axis(v)));
            let color = colour(i);
            if curve.points.len() > 1 {
                chart
                    .draw_series(LineSeries::new(points, curve_style(i)))
                    .map_err(|e| failed(&e))?;
            } else {
                // One generation is no line: a dot shows it.
                chart
                    .draw_series(points.map(|p| Circle::new(p, 3, color.filled())))
                    .map_err(|e| failed(&e))?;
            }
        }
        if let Some(median) = &figure.median {
            let points = median.points.iter().map(|&(x, v)| (x_of(x), axis(v)));
            if median.points.len() > 1 {
                chart
                    .draw_series(LineSeries::new(points, median_style))
                    .map_err(|e| failed(&e))?;
            } else {
                chart
                    .draw_series(points.map(|p| Circle::new(p, 4, BLACK.filled())))
                    .map_err(|e| failed(&e))?;
            }
        }
        // The solved markers last, over every line.
        for (i, curve) in curves.iter().enumerate() {
            let marker = ShapeStyle::from(colour(i)).filled();
            chart
                .draw_series(
                    curve
                        .solved
                        .iter()
                        .map(|&(x, v)| Circle::new((x_of(x), axis(v)), 6, marker)),
                )
                .map_err(|e| failed(&e))?;
        }
        chart
            .draw_series(
                figure
                    .marks
                    .iter()
                    .map(|m| Cross::new((x_of(m.x), axis(m.y)), 8, mark_style())),
            )
            .map_err(|e| failed(&e))?;
        // Reference lines off the scale: a note inside the plot's edge, the lines above
        // at its top right, those below at its bottom left (servo curves fall, so both
        // corners are clear of them).
        let (px, py) = chart.plotting_area().get_pixel_range();
        let note_style = ("sans-serif", 14).into_font().color(&RGBColor(60, 60, 60));
        for above in [true, false] {
            let notes: Vec<String> = y
                .off_scale
                .iter()
                .filter(|(_, a)| *a == above)
                .map(|(i, _)| {
                    let side = if above { "above" } else { "below" };
                    format!("{}: off scale, {side}", figure.references[*i].0)
                })
                .collect();
            for (k, note) in notes.iter().enumerate() {
                let k = k as i32;
                let (position, anchor) = if above {
                    (
                        (px.end - 8, py.start + 8 + 18 * k),
                        Pos::new(HPos::Right, VPos::Top),
                    )
                } else {
                    (
                        (px.start + 8, py.end - 8 - 18 * k),
                        Pos::new(HPos::Left, VPos::Bottom),
                    )
                };
                root.draw(&Text::new(
                    note.clone(),
                    position,
                    note_style.clone().pos(anchor),
                ))
                .map_err(|e| failed(&e))?;
            }
        }
        let label_style = ("sans-serif", 15).into_font().color(&BLACK);
        for (k, (label, swatch)) in legend.iter().enumerate() {
            let y = 6 + (LEGEND_ROW as i32) * k as i32 + LEGEND_ROW as i32 / 2;
            let x = px.start;
            match swatch {
                Swatch::Line(style) => legend_area
                    .draw(&PathElement::new([(x, y), (x + 24, y)], *style))
                    .map_err(|e| failed(&e))?,
                Swatch::Marker(style) => legend_area
                    .draw(&Circle::new((x + 12, y), 6, *style))
                    .map_err(|e| failed(&e))?,
                Swatch::Cross(style) => legend_area
                    .draw(&Cross::new((x + 12, y), 7, *style))
                    .map_err(|e| failed(&e))?,
            }
            legend_area
                .draw(&Text::new(
                    label.clone(),
                    (x + 34, y),
                    label_style.clone().pos(Pos::new(HPos::Left, VPos::Center)),
                ))
                .map_err(|e| failed(&e))?;
        }
        root.present().map_err(|e| failed(&e))?;
    }
    Ok(text)
}

/// `--mark X,Y,LABEL`: a point and its legend entry.
pub fn parse_mark(text: &str) -> std::result::Result<Mark, String> {
    let mut parts = text.splitn(3, ',');
    let number = |part: Option<&str>, what: &str| -> std::result::Result<f64, String> {
        let part = part.unwrap_or("").trim();
        part.parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("{what} {part:?} is not a number (expected X,Y,LABEL)"))
    };
    let x = number(parts.next(), "X")?;
    let y = number(parts.next(), "Y")?;
    let label = parts.next().unwrap_or("").trim().to_string();
    if label.is_empty() {
        return Err("a mark needs a label: X,Y,LABEL".into());
    }
    Ok(Mark { x, y, label })
}

/// `--line Y,LABEL`: a horizontal line and its legend entry.
pub fn parse_line(text: &str) -> std::result::Result<(String, f64), String> {
    let (y, label) = text
        .split_once(',')
        .ok_or_else(|| format!("{text:?}: expected Y,LABEL"))?;
    let y = y
        .trim()
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| format!("Y {y:?} is not a number (expected Y,LABEL)"))?;
    if label.trim().is_empty() {
        return Err("a line needs a label: Y,LABEL".into());
    }
    Ok((label.trim().to_string(), y))
}

/// The formats `--out` writes, by its extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Format {
    Svg,
    Png,
}

fn format_of(out: &Path) -> Result<Format> {
    let extension = out
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match extension.as_deref() {
        Some("svg") => Ok(Format::Svg),
        Some("png") => Ok(Format::Png),
        _ => bail!(
            "--out {}: the figure's format comes from its extension, .svg or .png",
            out.display()
        ),
    }
}

const NO_FONT: &str = "no font found for the PNG's text: install one (e.g. Debian's \
                       fonts-dejavu-core), or write the figure as .svg";

/// The family the PNG's text is set in: a common sans-serif one of `fonts`, or any.
fn font_family(fonts: &resvg::usvg::fontdb::Database) -> Result<String> {
    let families: Vec<&str> = fonts
        .faces()
        .flat_map(|face| face.families.iter().map(|(name, _)| name.as_str()))
        .collect();
    [
        "DejaVu Sans",
        "Liberation Sans",
        "Noto Sans",
        "Arial",
        "Helvetica",
    ]
    .into_iter()
    .find(|f| families.contains(f))
    .or_else(|| families.first().copied())
    .map(String::from)
    .context(NO_FONT)
}

/// `svg` rendered as a PNG of the same size, on white.
pub fn png(svg: &str) -> Result<Vec<u8>> {
    use resvg::{tiny_skia, usvg};
    let mut fonts = usvg::fontdb::Database::new();
    fonts.load_system_fonts();
    let family = font_family(&fonts)?;
    // The SVG asks for the generic sans-serif; fontdb's defaults (Arial, Times New
    // Roman) are often not installed, and text in a missing font is not drawn at all.
    fonts.set_sans_serif_family(family.clone());
    fonts.set_serif_family(family);
    let resolver = usvg::FontdbResolver::new(move || fonts);
    let resolvers = usvg::Resolvers {
        font: &resolver,
        ..usvg::Resolvers::default()
    };
    let tree = usvg::Tree::from_str(svg, &usvg::Options::default(), &resolvers)
        .context("reading the figure's SVG")?;
    let size = tree.size().to_int_size();
    let mut pixmap =
        tiny_skia::Pixmap::new(size.width(), size.height()).context("the figure has no area")?;
    pixmap.fill(tiny_skia::Color::WHITE);
    resvg::render(&tree, tiny_skia::Transform::default(), &mut pixmap.as_mut());
    pixmap.encode_png().context("encoding the PNG")
}

/// Writes `figure` to `out`, as SVG or PNG by its extension.
pub fn write(figure: &Figure, out: &Path) -> Result<()> {
    let format = format_of(out)?;
    let svg = svg(figure)?;
    let bytes = match format {
        Format::Svg => svg.into_bytes(),
        Format::Png => png(&svg)?,
    };
    std::fs::write(out, bytes).with_context(|| format!("drawing {}", out.display()))
}

/// Reads each run directory once and writes their figure to `out`; the curves drawn.
pub fn draw(
    registry: &Registry,
    dirs: &[PathBuf],
    out: &Path,
    options: &PlotOptions,
) -> Result<usize> {
    // Refuse a format we cannot write before any reading.
    format_of(out)?;
    let runs = dirs
        .iter()
        .map(|d| read_run(registry, d))
        .collect::<Result<Vec<_>>>()?;
    let figure = figure(registry, &runs, options)?;
    write(&figure, out)?;
    Ok(figure.curves.len())
}

/// `eant-master plot DIR… --out FIG.svg|FIG.png [--log] [--x generations|evaluations]
/// [--title TEXT] [--median]`.
pub fn plot(
    registry: &Registry,
    dirs: &[PathBuf],
    out: &Path,
    options: &PlotOptions,
) -> Result<()> {
    let curves = draw(registry, dirs, out, options)?;
    println!("{}: {curves} curves", out.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_ticks_are_at_1_2_5_steps() {
        assert_eq!(log_ticks(150.0, 3000.0), vec![200.0, 500.0, 1000.0, 2000.0]);
        assert_eq!(
            log_ticks(8_000.0, 1_250_000.0),
            vec![
                10_000.0,
                20_000.0,
                50_000.0,
                100_000.0,
                200_000.0,
                500_000.0,
                1_000_000.0
            ]
        );
        assert_eq!(log_ticks(0.08, 0.6), vec![0.1, 0.2, 0.5]);
        // Many decades: the powers of ten alone.
        assert_eq!(
            log_ticks(1.0, 1e6),
            vec![1.0, 10.0, 100.0, 1e3, 1e4, 1e5, 1e6]
        );
        // Too narrow for two 1-2-5 ticks: linear ones.
        assert_eq!(log_ticks(180.0, 320.0), vec![200.0, 250.0, 300.0]);
        assert_eq!(tick_label(20_000.0), "20 k");
        assert_eq!(tick_label(1_000_000.0), "1 M");
        assert_eq!(tick_label(1_500_000.0), "1.5 M");
        assert_eq!(tick_label(500.0), "500");
        assert_eq!(tick_label(0.105), "0.105");
    }

    #[test]
    fn linear_ticks_take_the_smallest_step_that_fits() {
        assert_eq!(
            linear_ticks(0.0, 9.0, 10),
            (0..=9).map(f64::from).collect::<Vec<_>>()
        );
        assert_eq!(
            linear_ticks(0.0, 300.0, 20),
            (0..=15).map(|k| f64::from(k) * 20.0).collect::<Vec<_>>()
        );
        assert_eq!(
            linear_ticks(0.1, 0.35, 6),
            vec![0.1, 0.15, 0.2, 0.25, 0.3, 0.35]
        );
        assert!(linear_ticks(-1.0, 250.0, 10).len() <= 10);
    }

    #[test]
    fn the_curves_set_the_y_range_and_far_reference_lines_are_left_off() {
        // Curves 190..310 under the servo lines at 1391 and 2722: both off, above.
        let y = y_range(&[310.0, 250.0, 190.0], &[2721.77, 1391.01], false);
        assert!(y.low > 170.0 && y.low < 190.0, "{y:?}");
        assert!(y.high > 310.0 && y.high < 330.0, "{y:?}");
        assert_eq!(y.off_scale, vec![(0, true), (1, true)]);
        // A line within half the curves' span widens the axis to show it.
        let y = y_range(&[1000.0, 1300.0], &[2721.77, 1391.01], false);
        assert_eq!(y.off_scale, vec![(0, true)]);
        assert!(y.high > 1391.01, "{y:?}");
        // On a log axis, a decade away is within reach.
        let y = y_range(&[190.0, 900.0], &[2721.77, 1391.01], true);
        assert!(
            y.off_scale.is_empty() && y.high > 2721.77f64.log10(),
            "{y:?}"
        );
        let y = y_range(&[1.0, 2.0], &[2721.77], true);
        assert_eq!(y.off_scale, vec![(0, true)]);
        // Below, too; and one value alone still gets a range.
        let y = y_range(&[6000.0, 5000.0], &[1391.01], false);
        assert_eq!(y.off_scale, vec![(0, false)]);
        let y = y_range(&[100_000.0], &[], false);
        assert!(y.low < 100_000.0 && y.high > 100_000.0, "{y:?}");
        let y = y_range(&[0.109], &[], false);
        assert!(y.low > 0.09 && y.high < 0.13, "{y:?}");
    }

    fn curve(points: &[(f64, f64)]) -> Curve {
        Curve {
            label: String::new(),
            points: points.to_vec(),
            solved: Vec::new(),
        }
    }

    #[test]
    fn the_median_holds_each_run_at_its_last_value() {
        let a = curve(&[(0.0, 300.0), (1.0, 200.0), (2.0, 100.0)]);
        let b = curve(&[(0.0, 500.0), (1.0, 400.0)]);
        let c = curve(&[(0.0, 100.0), (1.0, 50.0), (2.0, 40.0), (3.0, 30.0)]);
        let median = median_curve(&[a.clone(), b.clone(), c], false, true).unwrap();
        assert_eq!(median.label, "median of 3 runs");
        // Generation 2: b holds 400; 3: a holds 100, b 400.
        assert_eq!(
            median.points,
            vec![(0.0, 300.0), (1.0, 200.0), (2.0, 100.0), (3.0, 100.0)]
        );
        // Against evaluations: best so far, from where both runs have a value, even
        // counts averaging the middle two.
        let early = curve(&[(1_000.0, 900.0), (10_000.0, 950.0), (100_000.0, 300.0)]);
        let late = curve(&[(5_000.0, 700.0), (50_000.0, 500.0)]);
        let median = median_curve(&[early, late], true, true).unwrap();
        assert_eq!(
            median.points,
            vec![
                (5_000.0, 800.0),
                (10_000.0, 800.0),
                (50_000.0, 700.0),
                (100_000.0, 400.0)
            ]
        );
        // Higher is better for pole steps.
        let median = median_curve(&[curve(&[(10.0, 5.0), (20.0, 3.0)])], true, false).unwrap();
        assert_eq!(median.points, vec![(10.0, 5.0), (20.0, 5.0)]);
        assert_eq!(median.label, "median of 1 run");
    }

    #[test]
    fn without_a_font_the_png_names_one_to_install() {
        let err = font_family(&resvg::usvg::fontdb::Database::new()).unwrap_err();
        let text = err.to_string();
        assert!(
            text.contains("fonts-dejavu-core") && text.contains(".svg"),
            "{text}"
        );
    }

    #[test]
    fn the_extension_picks_the_format() {
        assert_eq!(format_of(Path::new("fig.svg")).unwrap(), Format::Svg);
        assert_eq!(format_of(Path::new("FIG.PNG")).unwrap(), Format::Png);
        for bad in ["fig.pdf", "fig"] {
            let err = format_of(Path::new(bad)).unwrap_err().to_string();
            assert!(err.contains(".svg or .png") && err.contains(bad), "{err}");
        }
    }
}
