//! The methods of a comparison side by side: small multiples of the paper's Table 3 columns,
//! each with the average and the maximum over the successful trials.

use super::{BLUE, DrawResult, FONT, ORANGE, fmt_num, fmt_tick, series_legend};
use crate::pipeline::{ComparisonResult, Summary};
use plotters::prelude::{
    ChartBuilder, Color, IntoDrawingArea, RGBColor, Rectangle, SVGBackend, SeriesLabelPosition,
    Text, TextStyle, WHITE,
};
use plotters::style::text_anchor::{HPos, Pos, VPos};

const W: u32 = 1200;
const H: u32 = 900;

struct Column {
    title: &'static str,
    y_desc: &'static str,
    get: fn(&Summary) -> f64,
}

const COLUMNS: [Column; 4] = [
    Column {
        title: "Mean deviation",
        y_desc: "mean deviation (m)",
        get: |s| s.mean_deviation_m,
    },
    Column {
        title: "Max deviation",
        y_desc: "max deviation (m)",
        get: |s| s.max_deviation_m,
    },
    Column {
        title: "Trajectory length",
        y_desc: "length (m)",
        get: |s| s.length_m,
    },
    Column {
        title: "Collisions detected",
        y_desc: "collisions (count)",
        get: |s| s.collisions_detected,
    },
];

fn clean(v: f64) -> f64 {
    if v.is_finite() { v.max(0.0) } else { 0.0 }
}

pub(super) fn draw(result: &ComparisonResult) -> DrawResult<String> {
    let n = result.methods.len();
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
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, (W, H)).into_drawing_area();
        root.fill(&WHITE)?;
        let title = format!(
            "Method comparison ({} trials per method, seeds {}..{})",
            result.trials,
            result.seed,
            result
                .seed
                .saturating_add(u64::from(result.trials.max(1)) - 1)
        );
        let inner = root.titled(&title, (FONT, 24))?;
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
            let top = avg.iter().chain(&max).copied().fold(0.0, f64::max);
            let top = if top > 0.0 { top * 1.2 } else { 1.0 };
            let mut chart = ChartBuilder::on(area)
                .margin(12)
                .caption(col.title, (FONT, 20))
                .x_label_area_size(50)
                .y_label_area_size(74)
                .build_cartesian_2d(-0.5..(n as f64 - 0.5), 0.0..top)?;
            chart
                .configure_mesh()
                .y_label_formatter(&fmt_tick)
                .disable_x_mesh()
                .x_labels(0)
                .x_desc("method")
                .y_desc(col.y_desc)
                .axis_desc_style((FONT, 17))
                .label_style((FONT, 14))
                .light_line_style(WHITE.mix(0.0))
                .bold_line_style(RGBColor(220, 220, 220))
                .y_labels(6)
                .draw()?;
            let bars = [
                (&avg, BLUE, -0.36, "average"),
                (&max, ORANGE, 0.02, "maximum"),
            ];
            for (vals, color, off, label) in bars {
                chart
                    .draw_series(vals.iter().enumerate().map(|(i, v)| {
                        let x = i as f64 + off;
                        Rectangle::new([(x, 0.0), (x + 0.34, *v)], color.filled())
                    }))?
                    .label(label)
                    .legend(move |(x, y)| {
                        Rectangle::new([(x, y - 6), (x + 14, y + 6)], color.filled())
                    });
                let above = TextStyle::from((FONT, 12)).pos(Pos::new(HPos::Center, VPos::Bottom));
                chart.draw_series(vals.iter().enumerate().map(|(i, v)| {
                    Text::new(fmt_num(*v), (i as f64 + off + 0.17, *v), above.clone())
                }))?;
            }
            let below = TextStyle::from((FONT, 14)).pos(Pos::new(HPos::Center, VPos::Top));
            for (i, name) in names.iter().enumerate() {
                let (px, py) = chart.backend_coord(&(i as f64, 0.0));
                let (bx, by) = area.get_base_pixel();
                let (px, py) = (px - bx, py - by);
                area.draw(&Text::new(name.clone(), (px, py + 6), below.clone()))?;
            }
            series_legend(&mut chart, SeriesLabelPosition::UpperLeft, 15)?;
        }
        root.present()?;
    }
    Ok(buf)
}
