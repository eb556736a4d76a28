//! SVG charts: an error measure against time per frame, one series per method (its points are the
//! steps), the Pareto front marked.

use crate::Row;
use crate::scenes::Method;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;

/// Series colours, in [`Method::all`] order (the colour-blind-safe Okabe–Ito palette, then
/// two more), repeated if there are more methods.
const COLOURS: [RGBColor; 8] = [
    RGBColor(230, 159, 0),
    RGBColor(160, 110, 0),
    RGBColor(0, 114, 178),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(213, 94, 0),
    RGBColor(86, 180, 233),
    RGBColor(90, 90, 90),
];

/// What a chart plots on its y axis.
#[derive(Clone, Copy, Debug)]
pub struct Measure {
    pub label: &'static str,
    pub value: fn(&Row) -> f64,
    /// Larger is better (PSNR) rather than smaller (an angle).
    pub higher_is_better: bool,
}

pub const PSNR: Measure =
    Measure { label: "whole-frame PSNR against the reference (dB)", value: |r| r.psnr, higher_is_better: true };
pub const PSNR_MASKED: Measure = Measure {
    label: "foreground PSNR (pixels either image covers, dB)",
    value: |r| r.psnr_masked,
    higher_is_better: true,
};
pub const NORMAL_MEAN: Measure = Measure {
    label: "mean normal error at shaded samples (degrees)",
    value: |r| r.normals.mean,
    higher_is_better: false,
};

/// A point marked on top of the sweep (where `quality = auto` landed): frame seconds, the
/// measure's value, a label.
#[derive(Clone, Debug)]
pub struct Mark {
    pub frame_seconds: f64,
    pub value: f64,
    pub label: String,
}

/// Writes `measure` against frame time for `rows` to `path`; the Pareto front of (time, measure)
/// is drawn as a black line through ringed points, and `marks` as black crosses with labels.
///
/// # Errors
/// If drawing or writing fails (as text).
pub fn error_vs_time(path: &Path, title: &str, rows: &[Row], measure: Measure, marks: &[Mark]) -> Result<(), String> {
    draw(path, title, rows, measure, marks).map_err(|e| e.to_string())
}

fn draw(
    path: &Path,
    title: &str,
    rows: &[Row],
    measure: Measure,
    marks: &[Mark],
) -> Result<(), Box<dyn std::error::Error>> {
    // x is log10 of milliseconds on a linear axis, labelled by hand at 1-2-5 values: plotters'
    // own log axis labels a range of a few decades unevenly.
    let point = |r: &Row| ((r.timing.frame_seconds * 1e3).log10(), (measure.value)(r));
    let pts: Vec<(f64, f64)> = rows.iter().map(point).collect();
    let lows: Vec<f64> = rows.iter().map(|r| (r.timing.frame_min.max(1e-6) * 1e3).log10()).collect();
    let highs: Vec<f64> = rows.iter().map(|r| (r.timing.frame_max.max(1e-6) * 1e3).log10()).collect();
    let mark_pts: Vec<(f64, f64)> = marks.iter().map(|m| ((m.frame_seconds * 1e3).log10(), m.value)).collect();
    let (t_lo, t_hi) =
        pts.iter().chain(&mark_pts).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.0), b.max(p.0)));
    let (t_lo, t_hi) = (lows.iter().copied().fold(t_lo, f64::min), highs.iter().copied().fold(t_hi, f64::max));
    let (y_lo, y_hi) =
        pts.iter().chain(&mark_pts).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.1), b.max(p.1)));
    let pad = 0.08 * (y_hi - y_lo).max(1e-3);
    let (x_lo, x_hi) = (t_lo - 0.1, t_hi + 0.1);
    let root = SVGBackend::new(path, (960, 600)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(64)
        .build_cartesian_2d(x_lo..x_hi, (y_lo - pad)..(y_hi + pad))?;
    chart
        .configure_mesh()
        .x_labels(0)
        .disable_x_mesh()
        .x_desc(
            "time per frame (ms, one thread, log scale; median, bars min-max); points are steps, labelled in voxels",
        )
        .y_desc(measure.label)
        .label_style(("sans-serif", 14))
        .light_line_style(RGBColor(240, 240, 240))
        .draw()?;
    let ticks: Vec<f64> = (-2..6)
        .flat_map(|e| [1.0, 2.0, 5.0].map(|m| m * 10f64.powi(e)))
        .filter(|v| (x_lo..=x_hi).contains(&v.log10()))
        .collect();
    chart.draw_series(
        ticks
            .iter()
            .map(|v| PathElement::new(vec![(v.log10(), y_lo - pad), (v.log10(), y_hi + pad)], RGBColor(225, 225, 225))),
    )?;
    let tick_style = ("sans-serif", 14).into_font().into_text_style(&root).pos(Pos::new(HPos::Center, VPos::Top));
    for v in &ticks {
        let (px, py) = chart.backend_coord(&(v.log10(), y_lo - pad));
        root.draw(&Text::new(format!("{v}"), (px, py + 6), tick_style.clone()))?;
    }

    // The Pareto front first, under the series: better in the measure and faster.
    let sign = if measure.higher_is_better { -1.0 } else { 1.0 };
    let mut front: Vec<(f64, f64)> = crate::pareto(&pts.iter().map(|&(t, y)| (t, sign * y)).collect::<Vec<_>>())
        .into_iter()
        .zip(&pts)
        .filter_map(|(on, &p)| on.then_some(p))
        .collect();
    front.sort_by(|a, b| a.0.total_cmp(&b.0));
    chart
        .draw_series(LineSeries::new(front.clone(), BLACK.stroke_width(2)))?
        .label("Pareto front")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], BLACK.stroke_width(2)));
    chart.draw_series(front.iter().map(|&p| Circle::new(p, 9, BLACK.stroke_width(2))))?;

    for (method, colour) in Method::all().into_iter().zip(COLOURS.iter().copied().cycle()) {
        let mine: Vec<&Row> = rows.iter().filter(|r| r.method == method).collect();
        if mine.is_empty() {
            continue;
        }
        // Error bars: the range of the repeats' frame times.
        chart.draw_series(mine.iter().map(|r| {
            let y = (measure.value)(r);
            let (a, b) = ((r.timing.frame_min.max(1e-6) * 1e3).log10(), (r.timing.frame_max.max(1e-6) * 1e3).log10());
            PathElement::new(vec![(a, y), (b, y)], colour.stroke_width(1))
        }))?;
        let series: Vec<(f64, f64)> = mine.iter().map(|r| point(r)).collect();
        chart
            .draw_series(LineSeries::new(series.clone(), colour.stroke_width(2)))?
            .label(method.name())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], colour.stroke_width(3)));
        chart.draw_series(series.iter().map(|&p| Circle::new(p, 4, colour.filled())))?;
        chart.draw_series(
            mine.iter()
                .zip(&series)
                .map(|(r, &p)| Text::new(format!("{}", r.step), p, ("sans-serif", 11).into_font().color(&colour))),
        )?;
    }
    if !marks.is_empty() {
        chart
            .draw_series(mark_pts.iter().map(|&p| Cross::new(p, 8, BLACK.stroke_width(3))))?
            .label("quality = auto (budget in dB)")
            .legend(|(x, y)| Cross::new((x + 12, y), 6, BLACK.stroke_width(3)));
        // Labels right of the cross, or left of it in the right quarter of the chart.
        let right_edge = x_lo + 0.75 * (x_hi - x_lo);
        chart.draw_series(marks.iter().zip(&mark_pts).map(|(m, &p)| {
            let (h, dx) = if p.0 > right_edge { (HPos::Right, -10) } else { (HPos::Left, 10) };
            let style = ("sans-serif", 13).into_font().color(&BLACK).pos(Pos::new(h, VPos::Bottom));
            EmptyElement::at(p) + Text::new(m.label.clone(), (dx, -4), style)
        }))?;
    }
    chart
        .configure_series_labels()
        .position(if measure.higher_is_better {
            SeriesLabelPosition::LowerRight
        } else {
            SeriesLabelPosition::UpperRight
        })
        .label_font(("sans-serif", 14))
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}
