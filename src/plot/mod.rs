//! SVG plots of plans and comparisons (paper Figures 7, 8, 10 and Table 5), drawn with plotters'
//! SVG backend. Text is written as `<text>` elements and laid out with plotters' built-in size
//! estimate, so no system fonts are needed.
//!
//! Every plot bounds its size: the trajectory is sampled at the plan's `sample_dt_s` but at most
//! [`MAX_SAMPLES`] times, each time series is decimated to a few thousand points keeping peaks, and
//! the polylines of the scene views are simplified to below a pixel.
//!
//! Serving (for the HTTP layer):
//! - `GET /v1/plans/{id}/plots/{kind}.svg`: `kind.parse::<PlotKind>()` (takes `scene` or
//!   `scene.svg`), then [`render_plan`] with the plan's scene; answer with [`SVG_CONTENT_TYPE`].
//!   [`PlotError::UnknownKind`] and [`PlotError::NotAvailable`] are the client's 404 (or 409 for
//!   `tracking` on an unsimulated plan), [`PlotError::Render`] is a 500. Rendering a
//!   2,000-segment plan takes well under a second: still, run it on a blocking thread.
//! - Comparisons the same way with [`ComparisonPlotKind`] and [`render_comparison`].
//! - The web page lives in `src/service/web/`: `index.html` at `/`, and next to it `app.js` and
//!   `style.css` (the page refers to them relatively, as `app.js` and `style.css`).

mod charts;
mod comparison;
pub(crate) mod data;
#[cfg(test)]
pub(crate) mod fixtures;
mod scene;
#[cfg(test)]
mod svgcheck;
#[cfg(test)]
mod tests;

use crate::pipeline::{ComparisonResult, PlanResult};
use crate::scene::Scene;
use plotters::style::RGBColor;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// The media type of every plot.
pub const SVG_CONTENT_TYPE: &str = "image/svg+xml";

/// Most trajectory samples a plan plot evaluates.
pub const MAX_SAMPLES: usize = 20_000;
/// Most points one time series is drawn with.
pub const MAX_SERIES_POINTS: usize = 3_000;

/// The plots of one plan, by their URL names (`GET /v1/plans/{id}/plots/{kind}.svg`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum PlotKind {
    /// Obstacles, route and trajectory (coloured by deviation) in top, side and front views.
    Scene,
    /// Deviation from the route per sample against time, with the mean dashed.
    Deviation,
    /// Share of samples per deviation bin.
    Histogram,
    /// Speed and acceleration magnitude against time, with the limits dashed.
    Speed,
    /// Tracking error per axis and yaw error of the simulated flight.
    Tracking,
}

impl PlotKind {
    pub const ALL: [PlotKind; 5] = [
        PlotKind::Scene,
        PlotKind::Deviation,
        PlotKind::Histogram,
        PlotKind::Speed,
        PlotKind::Tracking,
    ];

    /// Whether [`render_plan`] can draw this plot for `result` (false means NotAvailable), for
    /// listing plot links without rendering.
    pub fn available_for(&self, result: &PlanResult) -> bool {
        let d = result.trajectory.duration_s();
        let has_traj = !result.trajectory.is_empty() && d.is_finite() && d >= 0.0;
        match self {
            PlotKind::Scene => true,
            PlotKind::Deviation => has_traj && !result.route.waypoints.is_empty(),
            PlotKind::Speed => has_traj,
            PlotKind::Histogram => !result.metrics.deviation_histogram.is_empty(),
            PlotKind::Tracking => result
                .tracking
                .as_ref()
                .is_some_and(|t| !t.samples.is_empty()),
        }
    }

    pub fn as_str(&self) -> &'static str {
        match self {
            PlotKind::Scene => "scene",
            PlotKind::Deviation => "deviation",
            PlotKind::Histogram => "histogram",
            PlotKind::Speed => "speed",
            PlotKind::Tracking => "tracking",
        }
    }
}

/// The plots of a comparison, by their URL names.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum ComparisonPlotKind {
    /// Mean deviation, max deviation, length and collisions per method (average and maximum).
    Comparison,
}

impl ComparisonPlotKind {
    pub const ALL: [ComparisonPlotKind; 1] = [ComparisonPlotKind::Comparison];

    pub fn as_str(&self) -> &'static str {
        match self {
            ComparisonPlotKind::Comparison => "comparison",
        }
    }
}

impl fmt::Display for PlotKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl fmt::Display for ComparisonPlotKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Accepts the bare name or the name with `.svg` (`"scene"`, `"scene.svg"`).
fn parse_name<T: Copy>(
    s: &str,
    all: &[T],
    name: impl Fn(&T) -> &'static str,
) -> Result<T, PlotError> {
    let bare = s.strip_suffix(".svg").unwrap_or(s);
    all.iter()
        .find(|k| name(k) == bare)
        .copied()
        .ok_or_else(|| PlotError::UnknownKind {
            name: s.to_string(),
            expected: all.iter().map(&name).collect::<Vec<_>>().join(", "),
        })
}

impl FromStr for PlotKind {
    type Err = PlotError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        parse_name(s, &PlotKind::ALL, PlotKind::as_str)
    }
}

impl FromStr for ComparisonPlotKind {
    type Err = PlotError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        parse_name(s, &ComparisonPlotKind::ALL, ComparisonPlotKind::as_str)
    }
}

/// The bins of the histogram plot (`?bins=` of `GET /v1/plans/{id}/plots/histogram.svg`).
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize, utoipa::ToSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum HistogramBins {
    /// Equal bins of a round width (1, 2, 2.5 or 5 times a power of ten) fitted to the largest
    /// deviation of the flight, about eight of them: the plot says something at any scale.
    #[default]
    Fit,
    /// The plan's `histogram_edges_m` (the paper's 5 m bins by default), as in `metrics`.
    Edges,
}

impl HistogramBins {
    pub fn as_str(&self) -> &'static str {
        match self {
            HistogramBins::Fit => "fit",
            HistogramBins::Edges => "edges",
        }
    }
}

impl FromStr for HistogramBins {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "fit" => Ok(HistogramBins::Fit),
            "edges" => Ok(HistogramBins::Edges),
            other => Err(format!("expected fit or edges, got {other:?}")),
        }
    }
}

/// Choices a plot takes beyond its kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PlotOptions {
    pub bins: HistogramBins,
}

/// Why a plot could not be drawn.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlotError {
    /// The plot does not exist for this result (e.g. `tracking` without simulation): a 404/409.
    #[error("plot `{kind}` is not available: {reason}")]
    NotAvailable { kind: &'static str, reason: String },
    /// The name is not a plot (from `FromStr`).
    #[error("unknown plot `{name}`; expected one of: {expected}")]
    UnknownKind { name: String, expected: String },
    /// plotters failed while drawing (a bug, not the caller's fault).
    #[error("drawing the plot failed: {0}")]
    Render(String),
}

pub(crate) type DrawResult<T> = Result<T, Box<dyn std::error::Error>>;

/// The plots' legend box: translucent white with a grey border, at `pos`, in `font_px` text.
pub(crate) fn series_legend<'a, 'b: 'a>(
    chart: &mut plotters::prelude::ChartContext<
        'a,
        plotters::prelude::SVGBackend<'b>,
        plotters::prelude::Cartesian2d<
            plotters::coord::types::RangedCoordf64,
            plotters::coord::types::RangedCoordf64,
        >,
    >,
    pos: plotters::prelude::SeriesLabelPosition,
    font_px: u32,
) -> DrawResult<()> {
    use plotters::prelude::{Color, WHITE};
    chart
        .configure_series_labels()
        .position(pos)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(150, 150, 150))
        .label_font((FONT, font_px))
        .draw()?;
    Ok(())
}

fn render_error(e: Box<dyn std::error::Error>) -> PlotError {
    PlotError::Render(e.to_string())
}

/// One plot of a finished plan as an SVG document. `scene` is the scene the plan was made for
/// (only the `scene` plot uses it).
pub fn render_plan(
    kind: PlotKind,
    scene: &Scene,
    result: &PlanResult,
) -> Result<String, PlotError> {
    render_plan_with(kind, scene, result, PlotOptions::default())
}

/// [`render_plan`] with options (the histogram's bins).
pub fn render_plan_with(
    kind: PlotKind,
    scene: &Scene,
    result: &PlanResult,
    opts: PlotOptions,
) -> Result<String, PlotError> {
    let not_available = |reason: &str| PlotError::NotAvailable {
        kind: kind.as_str(),
        reason: reason.to_string(),
    };
    match kind {
        PlotKind::Tracking => {
            let tracking = result.tracking.as_ref().ok_or_else(|| {
                not_available("the plan was not simulated (set \"simulate\": true)")
            })?;
            if tracking.samples.is_empty() {
                return Err(not_available("the simulation returned no samples"));
            }
            charts::tracking(result, tracking).map_err(render_error)
        }
        PlotKind::Histogram => {
            if result.metrics.deviation_histogram.is_empty() {
                return Err(not_available("the plan has no deviation histogram"));
            }
            let samples = match opts.bins {
                HistogramBins::Fit => {
                    data::sample_plan(result, result.params.sample_dt_s, MAX_SAMPLES)
                }
                HistogramBins::Edges => data::PlanSamples::default(),
            };
            charts::histogram(result, &samples, opts.bins).map_err(render_error)
        }
        PlotKind::Scene | PlotKind::Deviation | PlotKind::Speed => {
            let samples = data::sample_plan(result, result.params.sample_dt_s, MAX_SAMPLES);
            match kind {
                PlotKind::Scene => scene::draw(scene, result, &samples).map_err(render_error),
                _ if samples.is_empty() => Err(not_available("the plan has no trajectory")),
                PlotKind::Deviation => {
                    if result.route.waypoints.is_empty() {
                        return Err(not_available("the plan has no route to deviate from"));
                    }
                    charts::deviation(result, &samples).map_err(render_error)
                }
                _ => charts::speed(result, &samples).map_err(render_error),
            }
        }
    }
}

/// One plot of a comparison as an SVG document.
pub fn render_comparison(
    kind: ComparisonPlotKind,
    result: &ComparisonResult,
) -> Result<String, PlotError> {
    match kind {
        ComparisonPlotKind::Comparison => {
            if result.methods.is_empty() {
                return Err(PlotError::NotAvailable {
                    kind: kind.as_str(),
                    reason: "the comparison holds no methods".to_string(),
                });
            }
            comparison::draw(result).map_err(render_error)
        }
    }
}

// Shared look.
pub(crate) const FONT: &str = "sans-serif";
pub(crate) const BLUE: RGBColor = RGBColor(31, 119, 180);
pub(crate) const ORANGE: RGBColor = RGBColor(255, 127, 14);
pub(crate) const GREEN: RGBColor = RGBColor(44, 160, 44);
pub(crate) const RED: RGBColor = RGBColor(214, 39, 40);
pub(crate) const PURPLE: RGBColor = RGBColor(148, 103, 189);
pub(crate) const DARK: RGBColor = RGBColor(34, 34, 34);
pub(crate) const GREY: RGBColor = RGBColor(96, 96, 96);

/// A range padded by `frac` on both sides and at least `min_span` wide.
pub(crate) fn padded(range: Option<(f64, f64)>, frac: f64, min_span: f64) -> (f64, f64) {
    let (lo, hi) = range.unwrap_or((0.0, 1.0));
    let span = (hi - lo).max(0.0);
    if span < min_span {
        let c = 0.5 * (lo + hi);
        return (c - 0.5 * min_span, c + 0.5 * min_span);
    }
    (lo - frac * span, hi + frac * span)
}

/// Numbers for labels: few digits, no noise.
pub(crate) fn fmt_num(v: f64) -> String {
    if !v.is_finite() {
        return "n/a".to_string();
    }
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e5).contains(&a) {
        format!("{v:.2e}")
    } else if a >= 100.0 {
        format!("{v:.0}")
    } else if a >= 10.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    }
}

/// The smallest `font-size` any plot writes, in px at the plot's own size (plotters writes a
/// requested size s as s / 1.24, so 14 is written as 11.3). At 1400 px the page draws every SVG
/// at least at its own width, so this bounds the text a reader sees there; on narrower screens
/// the page shrinks a plot to its column (`app.js` fitText) rather than scroll it sideways.
pub const MIN_FONT_PX: f64 = 11.0;

/// Short numbers for category labels: "5", "2.5", "0.25" (no trailing zeros).
pub(crate) fn fmt_short(v: f64) -> String {
    let s = fmt_num(v);
    if s.contains('.') && !s.contains('e') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// A tick formatter for an axis spanning `span`: values within a billionth of the span of zero
/// (float noise of the tick arithmetic) read "0".
pub(crate) fn ticks(span: f64) -> impl Fn(&f64) -> String {
    let eps = if span.is_finite() {
        span.abs() * 1e-9
    } else {
        0.0
    };
    move |v: &f64| {
        if v.abs() <= eps {
            "0".to_string()
        } else {
            fmt_tick(v)
        }
    }
}

/// Axis tick labels: six significant digits, shortest form ("20000", "0.005", "2.5").
pub(crate) fn fmt_tick(v: &f64) -> String {
    if !v.is_finite() {
        return String::new();
    }
    let r: f64 = format!("{v:.5e}").parse().unwrap_or(*v);
    if r == 0.0 {
        "0".to_string()
    } else if r.abs() >= 1e6 || r.abs() < 1e-4 {
        format!("{r:e}")
    } else {
        format!("{r}")
    }
}
