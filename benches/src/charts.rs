//! SVG charts in the manner of the paper's Figures 14 and 15: time against `X*Y/SR` for both
//! pipelines, measured points and the fitted model's lines, with the paper's own lines for shape.

use crate::measure::Threads;
use crate::paper::TABLES;
use crate::reproduction::Results;
use plotters::prelude::*;
use voxcast_core::Pipeline;

const LEVOY: RGBColor = RGBColor(200, 40, 40);
const FUSED: RGBColor = RGBColor(30, 90, 200);
const PAPER: RGBColor = RGBColor(150, 150, 150);

fn colour(p: Pipeline) -> RGBColor {
    match p {
        Pipeline::Levoy => LEVOY,
        Pipeline::Fused => FUSED,
    }
}

fn label(p: Pipeline) -> &'static str {
    match p {
        Pipeline::Levoy => "Levoy",
        Pipeline::Fused => "new (fused)",
    }
}

/// The chart of table `ti` (0: Figure 14, SR = 0.2; 1: Figure 15, SR = 0.8) as an SVG document.
pub fn figure(r: &Results, ti: usize) -> anyhow::Result<String> {
    let table = &TABLES[ti];
    let points = |threads: Threads, p: Pipeline| -> Vec<(f64, f64)> {
        let mut v: Vec<(f64, f64)> = r
            .summaries
            .iter()
            .filter(|s| s.key.table == ti && s.key.threads == threads && s.key.pipeline == p)
            .map(|s| (s.units / 1e3, s.median_s * 1e3))
            .collect();
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        v
    };
    let model = |threads: Threads, p: Pipeline| -> Vec<(f64, f64)> {
        r.groups.iter().find(|g| g.table == ti && g.threads == threads).map_or_else(Vec::new, |g| {
            g.rows
                .iter()
                .map(|row| {
                    let y = if p == Pipeline::Levoy { row.levoy_predicted } else { row.fused_predicted };
                    (row.units / 1e3, y * 1e3)
                })
                .collect()
        })
    };
    let x_max = r.summaries.iter().map(|s| s.units / 1e3).fold(0.0, f64::max).max(1.0) * 1.05;
    // Medians and model lines set the range (a single slow repetition must not squash the chart).
    let ours = |f: &dyn Fn(&crate::measure::Summary) -> bool| {
        r.summaries.iter().filter(|s| s.key.table == ti && f(s)).map(|s| s.median_s * 1e3).fold(0.0, f64::max)
    };
    let predicted = r
        .groups
        .iter()
        .filter(|g| g.table == ti)
        .flat_map(|g| g.rows.iter().map(|p| p.levoy_predicted.max(p.fused_predicted) * 1e3))
        .fold(0.0, f64::max);
    let y_max = ours(&|_| true).max(predicted).max(1e-3) * 1.1;
    let paper_scale = r.plan.side_scale * r.plan.side_scale;
    // The right-hand axis puts the paper's largest T_Levoy level with our largest single-thread
    // one, so the two pairs of lines compare in shape.
    let our_levoy = ours(&|s| s.key.pipeline == Pipeline::Levoy && s.key.threads == Threads::Single).max(1e-3);
    let paper_levoy = table.rows.iter().map(|p| p.levoy_s).fold(0.0, f64::max);
    let paper_max = paper_levoy * y_max / our_levoy;

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (960, 620)).into_drawing_area();
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!(
                    "Figure {} reproduced: Table {}, SR = {} ({}; {})",
                    table.figure, table.number, table.sr, r.volume_short, r.machine.cpu
                ),
                ("sans-serif", 18),
            )
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(64)
            .right_y_label_area_size(64)
            .build_cartesian_2d(0.0..x_max, 0.0..y_max)?
            .set_secondary_coord(0.0..x_max, 0.0..paper_max);
        chart
            .configure_mesh()
            .x_desc(if paper_scale == 1.0 {
                "X·Y/SR (thousands)".to_owned()
            } else {
                format!("X·Y/SR (thousands; quick mode, sides x {})", r.plan.side_scale)
            })
            .y_desc("time on this machine (ms)")
            .light_line_style(RGBColor(242, 242, 242))
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| format!("{v:.0}"))
            .draw()?;
        chart
            .configure_secondary_axes()
            .y_desc("paper, SGI Indigo R4000 (s; scaled to end level with ours)")
            .y_label_formatter(&|v| format!("{v:.0}"))
            .draw()?;

        // The paper's lines, on the right-hand axis (their X*Y/SR scaled like ours in quick mode).
        for (p, dash) in [(Pipeline::Levoy, false), (Pipeline::Fused, true)] {
            let pts: Vec<(f64, f64)> = table
                .rows
                .iter()
                .map(|row| {
                    let y = if p == Pipeline::Levoy { row.levoy_s } else { row.new_s };
                    (f64::from(row.units_k) * paper_scale, y)
                })
                .collect();
            let style = PAPER.stroke_width(2);
            let anno = if dash {
                chart.draw_secondary_series(DashedLineSeries::new(pts, 8, 5, style))?
            } else {
                chart.draw_secondary_series(LineSeries::new(pts, style))?
            };
            // The legend's dashed line: two short strokes.
            let gap = if dash { 5 } else { 0 };
            anno.label(format!("paper: {} (right axis)", label(p))).legend(move |(x, y)| {
                EmptyElement::at((x, y))
                    + PathElement::new(vec![(0, 0), (8 - gap / 2, 0)], PAPER.stroke_width(2))
                    + PathElement::new(vec![(8 + gap, 0), (20, 0)], PAPER.stroke_width(2))
            });
        }

        for threads in Threads::BOTH {
            for p in Pipeline::ALL {
                let c = colour(p);
                let width = if threads == Threads::Single { 2 } else { 1 };
                let line = model(threads, p);
                if !line.is_empty() {
                    chart.draw_series(LineSeries::new(line, c.stroke_width(width)))?;
                }
                let pts = points(threads, p);
                let filled = threads == Threads::Single;
                let style = if filled { c.filled() } else { c.stroke_width(1) };
                let text = format!("{}, {}: measured, and model line", label(p), threads.label());
                let line_style = c.stroke_width(width);
                match p {
                    Pipeline::Levoy => {
                        chart.draw_series(pts.iter().map(|&xy| Circle::new(xy, 4, style)))?.label(text).legend(
                            move |(x, y)| {
                                EmptyElement::at((x, y))
                                    + PathElement::new(vec![(0, 0), (20, 0)], line_style)
                                    + Circle::new((10, 0), 4, style)
                            },
                        );
                    }
                    // Squares: plotters fills triangle markers whatever the style, and the
                    // all-threads points must be hollow.
                    Pipeline::Fused => {
                        let square = move |at| EmptyElement::at(at) + Rectangle::new([(-4, -4), (4, 4)], style);
                        chart.draw_series(pts.iter().map(|&xy| square(xy)))?.label(text).legend(move |(x, y)| {
                            EmptyElement::at((x, y))
                                + PathElement::new(vec![(0, 0), (20, 0)], line_style)
                                + Rectangle::new([(6, -4), (14, 4)], style)
                        });
                    }
                }
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(180, 180, 180))
            .label_font(("sans-serif", 13))
            .draw()?;
        root.present()?;
    }
    Ok(svg)
}
