//! PNG plots of an evaluation, after the paper's figures.
//!
//! - `fig3_speed_error.png`: speed error of the raw odometer and of the fused speed (Fig. 3);
//! - `fig5_heading.png`: heading error of GPS only (course over ground) and of the fused heading
//!   (Fig. 5);
//! - `fig7_trajectory.png`: truth, GPS fixes and the fused track in the local ENU frame, with the
//!   GNSS outages shaded (Fig. 7);
//! - `horizontal_error.png`: fused horizontal error against time with the filter's 2σ envelope,
//!   outages shaded.
//!
//! Text is drawn with the bundled DejaVu Sans (`assets/DejaVuSans.ttf`, Bitstream Vera licence in
//! `assets/DejaVuSans-LICENSE.txt`) through plotters' `ab_glyph` backend, so no system font is
//! needed.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use landfix_core::Sample;
use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::EvalError;
use crate::outage::OutageWindow;
use crate::plot_data::{Decimated, N, PlotCollector, PlotData};
use crate::reference::Reference;
use crate::run::Evaluation;
use crate::score::SampleStats;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
const FONT_NAME: &str = "sans-serif";

fn register_font() -> Result<(), EvalError> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = *DONE
        .get_or_init(|| plotters::style::register_font(FONT_NAME, FontStyle::Normal, FONT).is_ok());
    if ok {
        Ok(())
    } else {
        Err(EvalError::Plot {
            file: "assets/DejaVuSans.ttf".into(),
            msg: "bundled font did not load".into(),
        })
    }
}

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Style {
    /// Connected line.
    Line,
    /// Small dots.
    Dots,
}

/// One plotted series.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// Colour.
    pub color: RGBColor,
    /// Points (x, y).
    pub points: Vec<(f64, f64)>,
    /// Line or dots.
    pub style: Style,
}

fn perr<E: std::fmt::Display>(path: &Path) -> impl Fn(E) -> EvalError + '_ {
    move |e| EvalError::Plot {
        file: path.display().to_string(),
        msg: e.to_string(),
    }
}

fn range(series: &[Series], f: impl Fn(&(f64, f64)) -> f64) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for s in series {
        for p in &s.points {
            let v = f(p);
            if v.is_finite() {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-9 {
        return (lo - 0.5, hi + 0.5);
    }
    let pad = 0.03 * (hi - lo);
    (lo - pad, hi + pad)
}

/// A time-series chart: `series` over x, outage windows `shade` (x ranges) in light red, y clipped
/// to `y_range` when given.
pub fn xy_chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    y_range: Option<(f64, f64)>,
    shade: &[(f64, f64)],
) -> Result<(), EvalError> {
    register_font()?;
    let e = perr(path);
    let root = BitMapBackend::new(path, (1200, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let (x0, x1) = range(series, |p| p.0);
    let (y0, y1) = y_range.unwrap_or_else(|| range(series, |p| p.1));
    let mut chart = ChartBuilder::on(&root)
        .caption(title, (FONT_NAME, 26))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(&e)?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .label_style((FONT_NAME, 16))
        .axis_desc_style((FONT_NAME, 18))
        .draw()
        .map_err(&e)?;
    let shade_color = RGBColor(255, 200, 200).mix(0.5);
    chart
        .draw_series(shade.iter().map(|&(a, b)| {
            Rectangle::new([(a.max(x0), y0), (b.min(x1), y1)], shade_color.filled())
        }))
        .map_err(&e)?;
    for s in series {
        let c = s.color;
        let clip = |p: &(f64, f64)| (p.0, p.1.clamp(y0, y1));
        match s.style {
            Style::Line => chart
                .draw_series(LineSeries::new(
                    s.points.iter().map(clip),
                    c.stroke_width(2),
                ))
                .map_err(&e)?
                .label(s.label.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(3))
                }),
            Style::Dots => chart
                .draw_series(s.points.iter().map(|p| Circle::new(clip(p), 2, c.filled())))
                .map_err(&e)?
                .label(s.label.clone())
                .legend(move |(x, y)| Circle::new((x + 10, y), 4, c.filled())),
        };
    }
    chart
        .configure_series_labels()
        .label_font((FONT_NAME, 18))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(&e)?;
    root.present().map_err(&e)?;
    Ok(())
}

/// Trajectory chart with equal axes; `shade_paths` are drawn as wide translucent bands.
pub fn trajectory_chart(
    path: &Path,
    title: &str,
    series: &[Series],
    shade_paths: &[Vec<(f64, f64)>],
) -> Result<(), EvalError> {
    register_font()?;
    let e = perr(path);
    let (w, h) = (1200u32, 1000u32);
    let root = BitMapBackend::new(path, (w, h)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let (mut x0, mut x1) = range(series, |p| p.0);
    let (mut y0, mut y1) = range(series, |p| p.1);
    // Equal scale: widen the narrower axis (plot area ≈ (w−100) × (h−110) pixels).
    let (pw, ph) = (f64::from(w - 100), f64::from(h - 110));
    let m_per_px = ((x1 - x0) / pw).max((y1 - y0) / ph);
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    (x0, x1) = (cx - 0.5 * m_per_px * pw, cx + 0.5 * m_per_px * pw);
    (y0, y1) = (cy - 0.5 * m_per_px * ph, cy + 0.5 * m_per_px * ph);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, (FONT_NAME, 26))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(&e)?;
    chart
        .configure_mesh()
        .x_desc("east, m")
        .y_desc("north, m")
        .label_style((FONT_NAME, 16))
        .axis_desc_style((FONT_NAME, 18))
        .draw()
        .map_err(&e)?;
    let band = RGBColor(255, 120, 120).mix(0.35);
    for p in shade_paths {
        chart
            .draw_series(LineSeries::new(p.iter().copied(), band.stroke_width(14)))
            .map_err(&e)?;
    }
    if !shade_paths.is_empty() {
        chart
            .draw_series(std::iter::once(PathElement::new(
                Vec::<(f64, f64)>::new(),
                band.stroke_width(14),
            )))
            .map_err(&e)?
            .label("GNSS outage")
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], band.stroke_width(10))
            });
    }
    for s in series {
        let c = s.color;
        match s.style {
            Style::Line => chart
                .draw_series(LineSeries::new(s.points.iter().copied(), c.stroke_width(2)))
                .map_err(&e)?
                .label(s.label.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(3))
                }),
            Style::Dots => chart
                .draw_series(s.points.iter().map(|p| Circle::new(*p, 2, c.filled())))
                .map_err(&e)?
                .label(s.label.clone())
                .legend(move |(x, y)| Circle::new((x + 10, y), 4, c.filled())),
        };
    }
    chart
        .configure_series_labels()
        .label_font((FONT_NAME, 18))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(&e)?;
    root.present().map_err(&e)?;
    Ok(())
}

const RED: RGBColor = RGBColor(214, 39, 40);
const BLUE: RGBColor = RGBColor(31, 119, 180);
const GREEN: RGBColor = RGBColor(44, 160, 44);
const GREY: RGBColor = RGBColor(90, 90, 90);
const ORANGE: RGBColor = RGBColor(255, 127, 14);

/// Write the four plots of an evaluation into `dir`. `fused` names the run shown as "fused"
/// (normally `extended`). Returns the files written. (In memory: the series are collected from
/// the kept solutions exactly as a stream collects them, [`crate::plot_data`].)
pub fn write_plots(
    ev: &Evaluation,
    reference: &Reference,
    samples: &[Sample],
    fused: &str,
    dir: &Path,
) -> Result<Vec<PathBuf>, EvalError> {
    let run = ev.run(fused).ok_or_else(|| EvalError::Plot {
        file: dir.display().to_string(),
        msg: format!("no run named `{fused}`"),
    })?;
    let gps = ev.run("gps_only");
    let mut c = PlotCollector::new(fused, reference, gps.is_some());
    let mut stats = SampleStats::default();
    for s in samples {
        let odo = stats.push(s, reference);
        c.sample(s, odo);
    }
    for r in gps.into_iter().chain((fused != "gps_only").then_some(run)) {
        for s in &r.solutions {
            c.solution(&r.name, s);
        }
    }
    write_plot_data(&c.finish(), reference, &ev.outages, dir)
}

/// Draw the four plots from collected series (see [`crate::stream::StreamEval::with_plots`]).
pub fn write_plot_data(
    data: &PlotData,
    reference: &Reference,
    outages: &[OutageWindow],
    dir: &Path,
) -> Result<Vec<PathBuf>, EvalError> {
    let t0 = data.t0_s;
    let shade: Vec<(f64, f64)> = outages
        .iter()
        .map(|w| (w.start_s - t0, w.end_s() - t0))
        .collect();
    Ok(vec![
        fig3_speed_error(data, &shade, dir)?,
        fig5_heading(data, &shade, dir)?,
        fig7_trajectory(data, reference, outages, dir)?,
        horizontal_error(data, &shade, dir)?,
    ])
}

/// Fig. 3: speed error, odometer alone vs fused.
fn fig3_speed_error(d: &PlotData, shade: &[(f64, f64)], dir: &Path) -> Result<PathBuf, EvalError> {
    let p = dir.join("fig3_speed_error.png");
    let lim = d.odometer_p995.unwrap_or(1.0).max(0.2) * 1.3;
    xy_chart(
        &p,
        "Speed error: odometer alone vs fused (paper Fig. 3)",
        "time, s",
        "speed error, m/s",
        &[
            Series {
                label: "odometer (raw CAN speed)".into(),
                color: GREY,
                points: d.odometer_err.clone(),
                style: Style::Line,
            },
            Series {
                label: format!("fused ({})", d.fused),
                color: BLUE,
                points: d.fused_speed_err.clone(),
                style: Style::Line,
            },
        ],
        Some((-lim, lim)),
        shade,
    )?;
    Ok(p)
}

/// Fig. 5: heading error, GPS only vs fused.
fn fig5_heading(d: &PlotData, shade: &[(f64, f64)], dir: &Path) -> Result<PathBuf, EvalError> {
    let p = dir.join("fig5_heading.png");
    let mut series = Vec::new();
    if let Some(g) = &d.gps_heading_err {
        series.push(Series {
            label: "GPS only (course over ground)".into(),
            color: ORANGE,
            points: g.clone(),
            style: Style::Dots,
        });
    }
    series.push(Series {
        label: format!("fused ({}, FOG + GPS)", d.fused),
        color: BLUE,
        points: d.fused_heading_err.clone(),
        style: Style::Line,
    });
    xy_chart(
        &p,
        "Heading error: GPS only vs fused (paper Fig. 5)",
        "time, s",
        "heading error, deg",
        &series,
        Some((-5.0, 5.0)),
        shade,
    )?;
    Ok(p)
}

/// Points per outage band of the trajectory plot.
const BAND_POINTS: usize = 500;

/// Fig. 7: trajectory (truth, GPS fixes, fused; outage stretches marked).
fn fig7_trajectory(
    d: &PlotData,
    reference: &Reference,
    outages: &[OutageWindow],
    dir: &Path,
) -> Result<PathBuf, EvalError> {
    let p = dir.join("fig7_trajectory.png");
    let mut truth = Decimated::new(2 * N);
    for r in reference.enu() {
        truth.push((r.east_m, r.north_m));
    }
    let bands: Vec<Vec<(f64, f64)>> = outages
        .iter()
        .map(|w| {
            let mut b = Decimated::new(BAND_POINTS);
            for i in reference.indices_between(w.start_s, w.end_s()) {
                let r = reference.enu_at(i);
                b.push((r.east_m, r.north_m));
            }
            b.points()
        })
        .filter(|v| v.len() > 1)
        .collect();
    trajectory_chart(
        &p,
        "Trajectory: truth, GPS fixes, fused (paper Fig. 7)",
        &[
            Series {
                label: "truth".into(),
                color: GREEN,
                points: truth.points(),
                style: Style::Line,
            },
            Series {
                label: "GPS fixes".into(),
                color: ORANGE,
                points: d.gps_fixes.clone(),
                style: Style::Dots,
            },
            Series {
                label: format!("fused ({})", d.fused),
                color: BLUE,
                points: d.fused_track.clone(),
                style: Style::Line,
            },
        ],
        &bands,
    )?;
    Ok(p)
}

/// Horizontal error with its 2σ envelope.
fn horizontal_error(d: &PlotData, shade: &[(f64, f64)], dir: &Path) -> Result<PathBuf, EvalError> {
    let p = dir.join("horizontal_error.png");
    let top = d.horizontal_p999.unwrap_or(1.0).max(1.0) * 1.2;
    xy_chart(
        &p,
        &format!(
            "Horizontal error of {} with its 2σ envelope (GNSS outages shaded)",
            d.fused
        ),
        "time, s",
        "m",
        &[
            Series {
                label: "horizontal error".into(),
                color: BLUE,
                points: d.fused_horizontal.clone(),
                style: Style::Line,
            },
            Series {
                label: "2σ = 2·sqrt(σe² + σn²)".into(),
                color: RED,
                points: d.fused_two_sigma.clone(),
                style: Style::Line,
            },
        ],
        Some((0.0, top)),
        shade,
    )?;
    Ok(p)
}
