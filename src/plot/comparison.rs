//! The methods of a comparison side by side: small multiples of the paper's Table 3 columns,
//! each with the average and the maximum over the successful trials (one bar for a single trial)
//! and the paper's Table 3 values as black reference lines for corridor and uqp.

use super::error::DrawResult;
use super::style::{BLUE, DARK, FONT, ORANGE, fmt_num, fmt_tick, series_legend};
use crate::paper::PAPER_TABLE3;
use crate::pipeline::{ComparisonResult, Method, Summary};
use plotters::prelude::{
    ChartBuilder, Color, DashedLineSeries, EmptyElement, IntoDrawingArea, PathElement, RGBColor,
    Rectangle, SVGBackend, SeriesLabelPosition, Text, TextStyle, WHITE,
};
use plotters::style::text_anchor::{HPos, Pos, VPos};

const W: u32 = 1200;
const H: u32 = 900;

struct Column {
    title: &'static str,
    y_desc: &'static str,
    get: fn(&Summary) -> f64,
    /// Index of this column in the paper's Table 3 rows ([`PAPER_TABLE3`]).
    paper: usize,
    /// Counts: integer ticks only.
    count: bool,
}

const COLUMNS: [Column; 4] = [
    Column {
        title: "Mean deviation",
        y_desc: "mean deviation (m)",
        get: |s| s.mean_deviation_m,
        paper: 1,
        count: false,
    },
    Column {
        title: "Max deviation",
        y_desc: "max deviation (m)",
        get: |s| s.max_deviation_m,
        paper: 2,
        count: false,
    },
    Column {
        title: "Trajectory length",
        y_desc: "length (m)",
        get: |s| s.length_m,
        paper: 3,
        count: false,
    },
    Column {
        title: "Collisions detected",
        y_desc: "collisions (count)",
        get: |s| s.collisions_detected,
        paper: 0,
        count: true,
    },
];

/// The paper's (average, maximum) rows of Table 3 for a method: corridor is the paper's proposed
/// method, uqp its baseline; ours has no counterpart.
fn paper_rows(m: Method) -> Option<([f64; 4], [f64; 4])> {
    let row = |label: &str| {
        PAPER_TABLE3
            .iter()
            .find(|(l, _)| *l == label)
            .map(|(_, v)| *v)
    };
    match m {
        Method::Corridor => Some((
            row("Paper proposed, average")?,
            row("Paper proposed, maximum")?,
        )),
        Method::Uqp => Some((row("Paper UQP, average")?, row("Paper UQP, maximum")?)),
        Method::Quayplan => None,
    }
}

fn clean(v: f64) -> f64 {
    if v.is_finite() { v.max(0.0) } else { 0.0 }
}

/// Integer tick labels for counts: "3" at whole numbers, nothing between them.
pub(crate) fn count_tick(v: &f64) -> String {
    let r = v.round();
    if (v - r).abs() < 1e-6 && r >= 0.0 {
        format!("{r:.0}")
    } else {
        String::new()
    }
}

pub(super) fn draw(result: &ComparisonResult) -> DrawResult<String> {
    let n = result.methods.len();
    let one = result.trials == 1;
    let names: Vec<String> = result
        .methods
        .iter()
        .map(|m| {
            let failed = m.trials.iter().filter(|t| t.metrics.is_none()).count();
            if failed > 0 {
                format!("{} ({failed}/{} failed)", m.method.as_str(), m.trials.len())
            } else {
                m.method.as_str().to_string()
            }
        })
        .collect();
    let paper: Vec<Option<([f64; 4], [f64; 4])>> = result
        .methods
        .iter()
        .map(|m| paper_rows(m.method))
        .collect();
    let any_paper = paper.iter().any(Option::is_some);
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, (W, H)).into_drawing_area();
        root.fill(&WHITE)?;
        let title = if one {
            format!(
                "Method comparison (one trial per method, seed {})",
                result.seed
            )
        } else {
            format!(
                "Method comparison ({} trials per method, seeds {}..{})",
                result.trials,
                result.seed,
                result
                    .seed
                    .saturating_add(u64::from(result.trials.max(1)) - 1)
            )
        };
        let inner = root.titled(&title, (FONT, 24))?;
        let (inner, foot) = inner.split_vertically(inner.dim_in_pixel().1.saturating_sub(30));
        if any_paper {
            foot.draw(&Text::new(
                "Black lines: the paper's Table 3 (average solid, maximum dashed, over 5 trials); corridor is the paper's method, uqp its baseline.",
                (20, 8),
                TextStyle::from((FONT, 17)).color(&DARK),
            ))?;
        }
        let cells = inner.split_evenly((2, 2));
        for (col, area) in COLUMNS.iter().zip(&cells) {
            let avg: Vec<f64> = result
                .methods
                .iter()
                .map(|m| clean((col.get)(&m.average)))
                .collect();
            let max: Vec<f64> = result
                .methods
                .iter()
                .map(|m| clean((col.get)(&m.maximum)))
                .collect();
            let paper_vals = paper
                .iter()
                .flatten()
                .flat_map(|(a, m)| [a[col.paper], m[col.paper]]);
            let top = avg
                .iter()
                .chain(&max)
                .copied()
                .chain(paper_vals)
                .fold(0.0, f64::max);
            let top = if col.count {
                (top * 1.25).ceil().max(top + 1.0).max(2.0)
            } else if top > 0.0 {
                top * 1.25
            } else {
                1.0
            };
            let mut chart = ChartBuilder::on(area)
                .margin(12)
                .caption(col.title, (FONT, 20))
                .x_label_area_size(50)
                .y_label_area_size(74)
                .build_cartesian_2d(-0.5..(n as f64 - 0.5), 0.0..top)?;
            let y_labels = if col.count {
                (top as usize + 1).min(7)
            } else {
                6
            };
            let formatter: &dyn Fn(&f64) -> String =
                if col.count { &count_tick } else { &fmt_tick };
            chart
                .configure_mesh()
                .y_label_formatter(formatter)
                .disable_x_mesh()
                .x_labels(0)
                .x_desc("method")
                .y_desc(col.y_desc)
                .axis_desc_style((FONT, 17))
                .label_style((FONT, 17))
                .light_line_style(WHITE.mix(0.0))
                .bold_line_style(RGBColor(220, 220, 220))
                .y_labels(y_labels)
                .draw()?;
            // One trial: its value, one bar per method. More: average and maximum side by side.
            let bars: Vec<(&Vec<f64>, RGBColor, f64, f64, &str)> = if one {
                vec![(&avg, BLUE, -0.25, 0.5, "this trial")]
            } else {
                vec![
                    (&avg, BLUE, -0.36, 0.34, "average"),
                    (&max, ORANGE, 0.02, 0.34, "maximum"),
                ]
            };
            let digits = |v: f64| {
                if col.count {
                    if (v - v.round()).abs() < 1e-9 {
                        format!("{v:.0}")
                    } else {
                        format!("{v:.1}")
                    }
                } else {
                    fmt_num(v)
                }
            };
            for (vals, color, off, width, label) in &bars {
                let (color, off, width) = (*color, *off, *width);
                chart
                    .draw_series(vals.iter().enumerate().map(|(i, v)| {
                        let x = i as f64 + off;
                        Rectangle::new([(x, 0.0), (x + width, *v)], color.filled())
                    }))?
                    .label(*label)
                    .legend(move |(x, y)| {
                        Rectangle::new([(x, y - 6), (x + 14, y + 6)], color.filled())
                    });
                let above = TextStyle::from((FONT, 16)).pos(Pos::new(HPos::Center, VPos::Bottom));
                chart.draw_series(vals.iter().enumerate().map(|(i, v)| {
                    Text::new(
                        digits(*v),
                        (i as f64 + off + width / 2.0, *v),
                        above.clone(),
                    )
                }))?;
            }
            // The paper's values: a black line across the method's bars at its average (solid)
            // and its maximum (dashed).
            let (lo, hi) = if one { (-0.3, 0.3) } else { (-0.4, 0.4) };
            let mut first = true;
            for (i, p) in paper.iter().enumerate() {
                let Some((pa, pm)) = p else { continue };
                let x = i as f64;
                let s = chart.draw_series(std::iter::once(PathElement::new(
                    vec![(x + lo, pa[col.paper]), (x + hi, pa[col.paper])],
                    DARK.stroke_width(3),
                )))?;
                if first {
                    s.label("paper average").legend(|(x, y)| {
                        PathElement::new(vec![(x, y), (x + 16, y)], DARK.stroke_width(3))
                    });
                }
                let s = chart.draw_series(DashedLineSeries::new(
                    vec![(x + lo, pm[col.paper]), (x + hi, pm[col.paper])],
                    6,
                    4,
                    DARK.stroke_width(2),
                ))?;
                if first {
                    s.label("paper maximum").legend(|(x, y)| {
                        EmptyElement::at((x, y))
                            + PathElement::new(vec![(0, 0), (6, 0)], DARK.stroke_width(2))
                            + PathElement::new(vec![(10, 0), (16, 0)], DARK.stroke_width(2))
                    });
                }
                first = false;
            }
            let below = TextStyle::from((FONT, 17)).pos(Pos::new(HPos::Center, VPos::Top));
            for (i, name) in names.iter().enumerate() {
                let (px, py) = chart.backend_coord(&(i as f64, 0.0));
                let (bx, by) = area.get_base_pixel();
                let (px, py) = (px - bx, py - by);
                area.draw(&Text::new(name.clone(), (px, py + 6), below.clone()))?;
            }
            series_legend(&mut chart, SeriesLabelPosition::UpperLeft, 17)?;
        }
        root.present()?;
    }
    Ok(buf)
}
