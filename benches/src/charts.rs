//! SVG charts in the manner of the paper's Figures 14 and 15, in three panels that never put one
//! set of numbers on the other's scale: (a) our times against `X*Y/SR` in milliseconds, both
//! runs on one thread, medians with bars from the fastest to the slowest repetition and the
//! fitted model's lines; (b) the paper's own seconds on the SGI Indigo R4000 (grey, its own axis);
//! (c) `T_Levoy / T_New`, which has no unit, for the paper and both runs (bars: bootstrap 95 %
//! intervals), with the line where the pipelines are equal.

use crate::config::{Run, Threads};
use crate::paper::TABLES;
use crate::reproduction::Results;
use plotters::coord::Shift;
use plotters::prelude::*;
use voxcast_core::Pipeline;

const LEVOY: RGBColor = RGBColor(200, 40, 40);
const FUSED: RGBColor = RGBColor(30, 90, 200);
const PAPER: RGBColor = RGBColor(120, 120, 120);
const RUN_B: RGBColor = RGBColor(20, 140, 60);
/// Tick labels and legends: at least 11 px (the floor); 13 here.
const TICK: u32 = 13;

fn colour(p: Pipeline) -> RGBColor {
    match p {
        Pipeline::Levoy => LEVOY,
        Pipeline::Fused => FUSED,
    }
}

fn label(p: Pipeline) -> &'static str {
    match p {
        Pipeline::Levoy => "Levoy",
        Pipeline::Fused => "fused (new)",
    }
}

type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;

fn x_desc(r: &Results) -> String {
    if r.plan.side_scale == 1.0 {
        "X·Y/SR (thousands)".to_owned()
    } else {
        format!("X·Y/SR (thousands; quick mode, sides x {})", r.plan.side_scale)
    }
}

fn ours_panel(area: &Area<'_>, r: &Results, ti: usize) -> anyhow::Result<()> {
    let runs: Vec<Run> = r.plan.runs.clone();
    let pts = |run: Run, p: Pipeline| -> Vec<(f64, f64, f64, f64)> {
        let mut v: Vec<_> = r
            .summaries
            .iter()
            .filter(|s| {
                s.key.run == run && s.key.table == ti && s.key.threads == Threads::Single && s.key.pipeline == p
            })
            .map(|s| (s.units / 1e3, s.median_s * 1e3, s.min_s * 1e3, s.max_s * 1e3))
            .collect();
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        v
    };
    let x_max = r.summaries.iter().map(|s| s.units / 1e3).fold(0.0, f64::max).max(1.0) * 1.05;
    // Medians set the range (a single slow repetition's bar may be clipped rather than squash it).
    let y_max = r
        .summaries
        .iter()
        .filter(|s| s.key.table == ti && s.key.threads == Threads::Single)
        .map(|s| s.median_s * 1e3)
        .fold(0.0, f64::max)
        .max(1e-3)
        * 1.15;
    let mut chart = ChartBuilder::on(area)
        .caption("(a) this machine, 1 thread (ms)", ("sans-serif", 16))
        .margin(10)
        .x_label_area_size(44)
        .y_label_area_size(56)
        .build_cartesian_2d(0.0..x_max, 0.0..y_max)?;
    chart
        .configure_mesh()
        .x_desc(x_desc(r))
        .y_desc("time (ms)")
        .label_style(("sans-serif", TICK))
        .axis_desc_style(("sans-serif", TICK))
        .light_line_style(RGBColor(242, 242, 242))
        .x_labels(6)
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| format!("{v:.0}"))
        .draw()?;
    for &run in &runs {
        for p in Pipeline::ALL {
            let c = colour(p);
            let filled = run == Run::Paper;
            let style = if filled { c.filled() } else { c.stroke_width(2) };
            let v = pts(run, p);
            // Bars from the fastest to the slowest repetition, with caps.
            let bar = c.mix(0.6).stroke_width(1);
            for cap in [2, 3] {
                chart.draw_series(v.iter().map(move |&p| {
                    let y = if cap == 2 { p.2 } else { p.3 };
                    EmptyElement::at((p.0, y.min(y_max))) + PathElement::new(vec![(-3, 0), (3, 0)], bar)
                }))?;
            }
            chart.draw_series(
                v.iter().map(|&(x, _, lo, hi)| PathElement::new(vec![(x, lo), (x, hi.min(y_max))], bar)),
            )?;
            if let Some(g) = r.groups.iter().find(|g| g.run == run && g.table == ti && g.threads == Threads::Single) {
                let line: Vec<(f64, f64)> = g
                    .rows
                    .iter()
                    .map(|row| {
                        let y = if p == Pipeline::Levoy { row.levoy_predicted } else { row.fused_predicted };
                        (row.units / 1e3, y * 1e3)
                    })
                    .collect();
                let dash = run == Run::Today;
                if dash {
                    chart.draw_series(DashedLineSeries::new(line, 6, 4, c.stroke_width(1)))?;
                } else {
                    chart.draw_series(LineSeries::new(line, c.stroke_width(1)))?;
                }
            }
            let text = format!(
                "{}, {}",
                label(p),
                if run == Run::Paper { "run A (paper's setting)" } else { "run B (today's default)" }
            );
            let line_style = c.stroke_width(1);
            match p {
                Pipeline::Levoy => {
                    chart.draw_series(v.iter().map(|&(x, y, _, _)| Circle::new((x, y), 4, style)))?.label(text).legend(
                        move |(x, y)| {
                            EmptyElement::at((x, y))
                                + PathElement::new(vec![(0, 0), (18, 0)], line_style)
                                + Circle::new((9, 0), 4, style)
                        },
                    );
                }
                Pipeline::Fused => {
                    let square = move |at| EmptyElement::at(at) + Rectangle::new([(-4, -4), (4, 4)], style);
                    chart.draw_series(v.iter().map(|&(x, y, _, _)| square((x, y))))?.label(text).legend(
                        move |(x, y)| {
                            EmptyElement::at((x, y))
                                + PathElement::new(vec![(0, 0), (18, 0)], line_style)
                                + Rectangle::new([(5, -4), (13, 4)], style)
                        },
                    );
                }
            }
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(180, 180, 180))
        .label_font(("sans-serif", TICK))
        .draw()?;
    Ok(())
}

fn paper_panel(area: &Area<'_>, r: &Results, ti: usize) -> anyhow::Result<()> {
    let table = &TABLES[ti];
    let x_max = 1500.0 * 1.05;
    let y_max = table.rows.iter().map(|p| p.levoy_s.max(p.new_s)).fold(0.0, f64::max) * 1.15;
    let mut chart = ChartBuilder::on(area)
        .caption("(b) the paper, SGI Indigo R4000 (its own s)", ("sans-serif", 16))
        .margin(10)
        .x_label_area_size(44)
        .y_label_area_size(56)
        .build_cartesian_2d(0.0..x_max, 0.0..y_max)?;
    chart
        .configure_mesh()
        .x_desc("X·Y/SR (thousands)")
        .y_desc("time (s)")
        .label_style(("sans-serif", TICK))
        .axis_desc_style(("sans-serif", TICK))
        .light_line_style(RGBColor(242, 242, 242))
        .x_labels(6)
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| format!("{v:.0}"))
        .draw()?;
    let _ = r;
    for p in Pipeline::ALL {
        let v: Vec<(f64, f64)> = table
            .rows
            .iter()
            .map(|row| (f64::from(row.units_k), if p == Pipeline::Levoy { row.levoy_s } else { row.new_s }))
            .collect();
        chart.draw_series(LineSeries::new(v.clone(), PAPER.stroke_width(2)))?;
        let style = PAPER.filled();
        let series = match p {
            Pipeline::Levoy => chart.draw_series(v.iter().map(|&xy| Circle::new(xy, 4, style)))?,
            Pipeline::Fused => chart
                .draw_series(v.iter().map(|&xy| EmptyElement::at(xy) + Rectangle::new([(-4, -4), (4, 4)], style)))?,
        };
        series.label(format!("paper: {}", label(p))).legend(move |(x, y)| {
            EmptyElement::at((x, y)) + PathElement::new(vec![(0, 0), (18, 0)], PAPER.stroke_width(2))
        });
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(180, 180, 180))
        .label_font(("sans-serif", TICK))
        .draw()?;
    Ok(())
}

fn ratio_panel(area: &Area<'_>, r: &Results, ti: usize) -> anyhow::Result<()> {
    let table = &TABLES[ti];
    let paper_scale = r.plan.side_scale * r.plan.side_scale;
    let paper: Vec<(f64, f64)> =
        table.rows.iter().skip(1).map(|row| (f64::from(row.units_k) * paper_scale, row.levoy_s / row.new_s)).collect();
    // (run, [(units, point, lo, hi)])
    type Series = Vec<(Run, Vec<(f64, f64, f64, f64)>)>;
    let mut series: Series = Vec::new();
    for &run in &r.plan.runs {
        if let Some((_, u)) = r.group(run, ti, Threads::Single) {
            series.push((
                run,
                u.rows.iter().map(|row| (row.units / 1e3, row.ratio.point, row.ratio.lo, row.ratio.hi)).collect(),
            ));
        }
    }
    let x_max = 1500.0 * paper_scale * 1.05;
    let y_hi = paper
        .iter()
        .map(|p| p.1)
        .chain(series.iter().flat_map(|(_, v)| v.iter().map(|p| p.3)))
        .fold(1.0, f64::max)
        .min(6.0)
        * 1.3;
    let mut chart = ChartBuilder::on(area)
        .caption("(c) T_Levoy / T_New (no unit; above 1: fused faster)", ("sans-serif", 16))
        .margin(10)
        .x_label_area_size(44)
        .y_label_area_size(56)
        .build_cartesian_2d(0.0..x_max, 0.0..y_hi)?;
    chart
        .configure_mesh()
        .x_desc(x_desc(r))
        .y_desc("T_Levoy / T_New")
        .label_style(("sans-serif", TICK))
        .axis_desc_style(("sans-serif", TICK))
        .light_line_style(RGBColor(242, 242, 242))
        .x_labels(6)
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| format!("{v:.1}"))
        .draw()?;
    chart.draw_series(LineSeries::new(vec![(0.0, 1.0), (x_max, 1.0)], BLACK.mix(0.5).stroke_width(1)))?;
    chart
        .draw_series(LineSeries::new(paper.clone(), PAPER.stroke_width(2)))?
        .label("paper (the 0 x 0 row, 22, is off the scale)")
        .legend(|(x, y)| EmptyElement::at((x, y)) + PathElement::new(vec![(0, 0), (18, 0)], PAPER.stroke_width(2)));
    for (run, v) in &series {
        let c = if *run == Run::Paper { BLACK } else { RUN_B };
        let style = if *run == Run::Paper { c.filled() } else { c.stroke_width(2) };
        chart.draw_series(v.iter().map(|&(x, _, lo, hi)| {
            PathElement::new(vec![(x, lo.min(y_hi)), (x, hi.min(y_hi))], c.mix(0.6).stroke_width(1))
        }))?;
        chart
            .draw_series(
                v.iter().map(|&(x, y, _, _)| EmptyElement::at((x, y.min(y_hi))) + Circle::new((0, 0), 4, style)),
            )?
            .label(if *run == Run::Paper {
                "run A (paper's setting), 1 thread"
            } else {
                "run B (today's default), 1 thread"
            })
            .legend(move |(x, y)| EmptyElement::at((x, y)) + Circle::new((9, 0), 4, style));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(180, 180, 180))
        .label_font(("sans-serif", TICK))
        .draw()?;
    Ok(())
}

/// The chart of table `ti` (0: Figure 14, SR = 0.2; 1: Figure 15, SR = 0.8) as an SVG document.
pub fn figure(r: &Results, ti: usize) -> anyhow::Result<String> {
    let table = &TABLES[ti];
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1500, 560)).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(
            &format!(
                "Figure {} reproduced: Table {}, SR = {} ({}; {}; bars: min to max of {} repetitions in (a), bootstrap 95 % in (c))",
                table.figure, table.number, table.sr, r.volume_short, r.machine.cpu, r.plan.reps
            ),
            ("sans-serif", 16),
        )?;
        let panels = root.split_evenly((1, 3));
        ours_panel(&panels[0], r, ti)?;
        paper_panel(&panels[1], r, ti)?;
        ratio_panel(&panels[2], r, ti)?;
        root.present()?;
    }
    Ok(svg)
}
