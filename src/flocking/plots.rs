//! The paper's pictures, drawn with `plotters` (pure: `draw_*` draw onto a drawing area the
//! caller provides, e.g. a bitmap for PNG files; `*_svg` return the SVG text; nothing here
//! touches the file system).
//!
//! - [`snapshots_svg`]: swarm snapshots (x–y in metres) with 5 s trails, velocity (cyan) and
//!   acceleration (red) arrows with heads, scaled by [`ARROW_S`], and a legend strip that
//!   states the scale (paper Fig. 3).
//! - [`time_series_svg`]: average distance and velocity difference over time, one line per
//!   controller (paper Fig. 4c–f).
//! - [`convergence_svg`]: KL per sweep for several k, and solve time against the number of
//!   labels for several k (paper Fig. 4a, b).
//!
//! Every axis names its quantity and unit; legends sit in strips beside or under the data,
//! never on it; sweep axes carry integer ticks only.

use plotters::coord::Shift;
use plotters::prelude::*;
use thiserror::Error;

use crate::model::Vec3;

#[derive(Debug, Error)]
#[error("drawing {figure}: {message}")]
pub struct PlotError {
    pub figure: &'static str,
    pub message: String,
}

/// Turns a drawing error of `figure` into a [`PlotError`] (shared with `crate::report`).
pub(crate) fn err<E: std::fmt::Display>(figure: &'static str) -> impl Fn(E) -> PlotError {
    move |e| PlotError {
        figure,
        message: e.to_string(),
    }
}

/// One snapshot of the swarm.
#[derive(Debug, Clone, PartialEq)]
pub struct SnapshotFrame {
    pub time_s: f64,
    pub positions: Vec<Vec3>,
    pub velocities: Vec<Vec3>,
    pub accelerations: Vec<Vec3>,
    /// Per robot, its positions over the last seconds (oldest first).
    pub trails: Vec<Vec<Vec3>>,
}

/// One named line.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
}

/// Line colours, in the order series are drawn (the first six tell controllers apart; the
/// rest tell ten drones apart).
pub(crate) const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(23, 190, 207),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(188, 189, 34),
    RGBColor(127, 127, 127),
];

/// Height in pixels of the legend strip under the snapshot panels.
const SNAPSHOT_LEGEND_H: u32 = 64;

/// Size in pixels of the snapshots picture for `frames` panels.
pub fn snapshots_size(frames: usize) -> (u32, u32) {
    (330 * frames.max(1) as u32, 360 + SNAPSHOT_LEGEND_H)
}

/// Seconds an arrow stands for: a velocity v is drawn as v·ARROW_S (1 m/s ↦ 1 m on the axes),
/// an acceleration a as a·ARROW_S² (1 m/s² ↦ 1 m).
pub const ARROW_S: f64 = 1.0;

/// How a legend entry is marked.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Mark {
    Line,
    Arrow,
    Dot,
    /// A filled box (a shaded span).
    Block,
    /// A filled triangle (an event marker).
    Triangle,
}

/// A legend drawn in its own strip (never on the data): entries side by side when
/// `horizontal`, else one per row.
pub(crate) fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    figure: &'static str,
    entries: &[(String, RGBColor, Mark)],
    horizontal: bool,
) -> Result<(), PlotError> {
    let font = ("sans-serif", 14).into_font();
    let (w, _) = area.dim_in_pixel();
    let mut x = 10i32;
    let mut y = 14i32;
    for (label, color, mark) in entries {
        let style = color.stroke_width(2);
        match mark {
            Mark::Line => {
                area.draw(&PathElement::new(vec![(x, y), (x + 24, y)], style))
                    .map_err(err(figure))?;
            }
            Mark::Arrow => {
                area.draw(&PathElement::new(vec![(x, y), (x + 24, y)], style))
                    .map_err(err(figure))?;
                area.draw(&PathElement::new(
                    vec![(x + 17, y - 5), (x + 24, y), (x + 17, y + 5)],
                    style,
                ))
                .map_err(err(figure))?;
            }
            Mark::Dot => {
                area.draw(&Circle::new((x + 12, y), 4, color.filled()))
                    .map_err(err(figure))?;
            }
            Mark::Block => {
                area.draw(&Rectangle::new(
                    [(x, y - 7), (x + 24, y + 7)],
                    color.filled(),
                ))
                .map_err(err(figure))?;
                area.draw(&Rectangle::new(
                    [(x, y - 7), (x + 24, y + 7)],
                    BLACK.mix(0.4),
                ))
                .map_err(err(figure))?;
            }
            Mark::Triangle => {
                area.draw(&TriangleMarker::new((x + 12, y), 7, color.filled()))
                    .map_err(err(figure))?;
            }
        }
        area.draw(&Text::new(label.clone(), (x + 32, y - 8), font.clone()))
            .map_err(err(figure))?;
        if horizontal {
            x += 44 + 8 * label.chars().count() as i32;
            if x > w as i32 - 120 {
                x = 10;
                y += 22;
            }
        } else {
            y += 22;
        }
    }
    Ok(())
}

/// An arrow from `from` by `d` (data units) with a head `head` long (data units).
fn arrow(from: (f64, f64), d: (f64, f64), head: f64) -> [Vec<(f64, f64)>; 2] {
    let to = (from.0 + d.0, from.1 + d.1);
    let len = (d.0 * d.0 + d.1 * d.1).sqrt();
    if len < 1e-9 {
        return [vec![from, to], Vec::new()];
    }
    let head = head.min(0.5 * len);
    let (ux, uy) = (d.0 / len, d.1 / len);
    // Two barbs at ±25° from the shaft, pointing back.
    let (c, s) = (25f64.to_radians().cos(), 25f64.to_radians().sin());
    let left = (
        to.0 - head * (ux * c - uy * s),
        to.1 - head * (uy * c + ux * s),
    );
    let right = (
        to.0 - head * (ux * c + uy * s),
        to.1 - head * (uy * c - ux * s),
    );
    [vec![from, to], vec![left, to, right]]
}

/// Paper Fig. 3: one panel per frame, x–y plane in metres, square view of side `view_m`
/// around the swarm's centroid at that frame; trails, velocity and acceleration arrows
/// (scaled by [`ARROW_S`]) and robots, with a legend strip under the panels.
pub fn draw_snapshots<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    frames: &[SnapshotFrame],
    view_m: f64,
) -> Result<(), PlotError> {
    const F: &str = "snapshots";
    root.fill(&WHITE).map_err(err(F))?;
    let (_, height) = root.dim_in_pixel();
    let (panels_area, legend_area) = root.split_vertically(height - SNAPSHOT_LEGEND_H);
    let panels = panels_area.split_evenly((1, frames.len().max(1)));
    let trail_s = frames
        .iter()
        .find(|f| f.trails.iter().any(|t| t.len() > 1))
        .map(|f| f.time_s.min(5.0))
        .unwrap_or(5.0);
    let head = 0.03 * view_m;
    for (area, frame) in panels.iter().zip(frames) {
        let n = frame.positions.len().max(1) as f64;
        let c: Vec3 = frame.positions.iter().sum::<Vec3>() / n;
        let h = view_m / 2.0;
        let mut chart = ChartBuilder::on(area)
            .caption(format!("t = {:.0} s", frame.time_s), ("sans-serif", 16))
            .margin(8)
            .margin_right(18)
            .x_label_area_size(40)
            .y_label_area_size(48)
            .build_cartesian_2d((c.x - h)..(c.x + h), (c.y - h)..(c.y + h))
            .map_err(err(F))?;
        chart
            .configure_mesh()
            .x_labels(5)
            .y_labels(5)
            .x_desc("x (m)")
            .y_desc("y (m)")
            .x_label_formatter(&|x| format!("{x:.0}"))
            .y_label_formatter(&|y| format!("{y:.0}"))
            .draw()
            .map_err(err(F))?;
        for trail in &frame.trails {
            chart
                .draw_series(LineSeries::new(
                    trail.iter().map(|p| (p.x, p.y)),
                    BLUE.mix(0.6),
                ))
                .map_err(err(F))?;
        }
        for ((p, v), a) in frame
            .positions
            .iter()
            .zip(&frame.velocities)
            .zip(&frame.accelerations)
        {
            let scaled = [
                ((v.x * ARROW_S, v.y * ARROW_S), CYAN),
                ((a.x * ARROW_S * ARROW_S, a.y * ARROW_S * ARROW_S), RED),
            ];
            for (d, color) in scaled {
                for part in arrow((p.x, p.y), d, head) {
                    if part.len() > 1 {
                        chart
                            .draw_series(std::iter::once(PathElement::new(
                                part,
                                color.stroke_width(2),
                            )))
                            .map_err(err(F))?;
                    }
                }
            }
            chart
                .draw_series(std::iter::once(Circle::new((p.x, p.y), 4, BLACK.filled())))
                .map_err(err(F))?;
        }
    }
    draw_legend(
        &legend_area,
        F,
        &[
            ("robot".to_string(), BLACK, Mark::Dot),
            (format!("trail (last {trail_s:.0} s)"), BLUE, Mark::Line),
            (
                format!("velocity × {ARROW_S} s (1 m/s ↦ 1 m)"),
                CYAN,
                Mark::Arrow,
            ),
            (
                format!("acceleration × {ARROW_S} s² (1 m/s² ↦ 1 m)"),
                RED,
                Mark::Arrow,
            ),
        ],
        true,
    )?;
    root.present().map_err(err(F))
}

/// [`draw_snapshots`] as an SVG document.
pub fn snapshots_svg(frames: &[SnapshotFrame], view_m: f64) -> Result<String, PlotError> {
    let mut svg = String::new();
    {
        let root =
            SVGBackend::with_string(&mut svg, snapshots_size(frames.len())).into_drawing_area();
        draw_snapshots(&root, frames, view_m)?;
    }
    Ok(svg)
}

/// The finite data range of `series`: (x min, x max, y min, y max), never empty.
pub(crate) fn bounds(series: &[Series]) -> (f64, f64, f64, f64) {
    let pts = series.iter().flat_map(|s| s.points.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for &(x, y) in pts {
        if x.is_finite() && y.is_finite() {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    if !x0.is_finite() {
        return (0.0, 1.0, 0.0, 1.0);
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    if y1 <= y0 {
        y1 = y0 + 1.0;
    }
    (x0, x1, y0, y1)
}

/// Width in pixels of the legend strip right of a line panel.
pub(crate) const LEGEND_W: u32 = 170;

/// How a panel labels its x axis.
#[derive(Debug, Clone, Copy, PartialEq)]
enum XTicks {
    /// Any value (time).
    Continuous,
    /// Integers only (sweeps, label counts): no fractional ticks.
    Integers,
}

/// A line panel: the chart on the left, its legend in a strip on the right (off the data).
#[allow(clippy::too_many_arguments)]
fn line_panel<DB: DrawingBackend>(
    panel: &DrawingArea<DB, Shift>,
    figure: &'static str,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    log_y: bool,
    x_ticks: XTicks,
) -> Result<(), PlotError> {
    let (width, _) = panel.dim_in_pixel();
    let (area, legend) = panel.split_horizontally(width.saturating_sub(LEGEND_W));
    let entries: Vec<(String, RGBColor, Mark)> = series
        .iter()
        .enumerate()
        .map(|(i, s)| (s.name.clone(), PALETTE[i % PALETTE.len()], Mark::Line))
        .collect();
    let (_, legend_h) = legend.dim_in_pixel();
    draw_legend(
        &legend.margin(legend_h.min(40) as i32, 0, 0, 0),
        figure,
        &entries,
        false,
    )?;
    let (x0, x1, mut y0, y1) = bounds(series);
    let integer_labels = |x: &f64| {
        if (x - x.round()).abs() < 1e-6 {
            format!("{:.0}", x.round())
        } else {
            String::new()
        }
    };
    let x_count = match x_ticks {
        XTicks::Continuous => 10,
        XTicks::Integers => ((x1 - x0).round() as usize + 1).clamp(2, 12),
    };
    let mut builder = ChartBuilder::on(&area);
    builder
        .caption(title, ("sans-serif", 18))
        .margin(10)
        .margin_right(20)
        .x_label_area_size(40)
        .y_label_area_size(64);
    if log_y {
        y0 = series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.1))
            .filter(|y| *y > 0.0)
            .fold(f64::INFINITY, f64::min);
        if !y0.is_finite() {
            y0 = 1e-12;
        }
        let mut chart = builder
            .build_cartesian_2d(x0..x1, (y0..y1.max(y0 * 10.0)).log_scale())
            .map_err(err(figure))?;
        let mut mesh = chart.configure_mesh();
        mesh.x_desc(x_label)
            .y_desc(y_label)
            .x_labels(x_count)
            .y_label_formatter(&|y| format!("{y:.0e}"));
        if x_ticks == XTicks::Integers {
            mesh.x_label_formatter(&integer_labels);
        }
        mesh.draw().map_err(err(figure))?;
        for (i, s) in series.iter().enumerate() {
            let color = PALETTE[i % PALETTE.len()];
            chart
                .draw_series(LineSeries::new(
                    s.points.iter().copied().filter(|p| p.1 > 0.0),
                    color.stroke_width(2),
                ))
                .map_err(err(figure))?;
        }
    } else {
        let mut chart = builder
            .build_cartesian_2d(x0..x1, (y0.min(0.0))..(y1 * 1.05))
            .map_err(err(figure))?;
        let mut mesh = chart.configure_mesh();
        mesh.x_desc(x_label).y_desc(y_label).x_labels(x_count);
        if x_ticks == XTicks::Integers {
            mesh.x_label_formatter(&integer_labels);
        }
        mesh.draw().map_err(err(figure))?;
        for (i, s) in series.iter().enumerate() {
            let color = PALETTE[i % PALETTE.len()];
            chart
                .draw_series(LineSeries::new(
                    s.points.iter().copied(),
                    color.stroke_width(2),
                ))
                .map_err(err(figure))?;
        }
    }
    Ok(())
}

/// Size in pixels of the distance/velocity picture.
pub const TIME_SERIES_SIZE: (u32, u32) = (900, 700);
/// Size in pixels of the convergence picture.
pub const CONVERGENCE_SIZE: (u32, u32) = (1400, 460);

/// Paper Fig. 4c–f: average distance (top) and velocity difference (bottom) over time.
pub fn draw_time_series<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    distance: &[Series],
    velocity_difference: &[Series],
) -> Result<(), PlotError> {
    const F: &str = "distance/velocity";
    root.fill(&WHITE).map_err(err(F))?;
    let (top, bottom) = root.split_vertically(TIME_SERIES_SIZE.1 / 2);
    line_panel(
        &top,
        F,
        "Average inter-robot distance",
        "time (s)",
        "mean distance D̄ (m)",
        distance,
        false,
        XTicks::Continuous,
    )?;
    line_panel(
        &bottom,
        F,
        "Average velocity difference",
        "time (s)",
        "mean velocity difference D_v (m/s)",
        velocity_difference,
        false,
        XTicks::Continuous,
    )?;
    root.present().map_err(err(F))
}

/// [`draw_time_series`] as an SVG document.
pub fn time_series_svg(
    distance: &[Series],
    velocity_difference: &[Series],
) -> Result<String, PlotError> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, TIME_SERIES_SIZE).into_drawing_area();
        draw_time_series(&root, distance, velocity_difference)?;
    }
    Ok(svg)
}

/// Paper Fig. 4a, b: KL per sweep (left, log scale) and solve time against labels (right).
pub fn draw_convergence<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    kl_per_sweep: &[Series],
    solve_time_ms: &[Series],
) -> Result<(), PlotError> {
    const F: &str = "convergence";
    root.fill(&WHITE).map_err(err(F))?;
    let (left, right) = root.split_horizontally(CONVERGENCE_SIZE.0 / 2);
    line_panel(
        &left,
        F,
        "MFA convergence",
        "sweep",
        "KL(Q_new ‖ Q_old) (nats)",
        kl_per_sweep,
        true,
        XTicks::Integers,
    )?;
    line_panel(
        &right,
        F,
        "Solve time per neighbourhood",
        "labels (lattice size)",
        "solve time (ms)",
        solve_time_ms,
        false,
        XTicks::Integers,
    )?;
    root.present().map_err(err(F))
}

/// [`draw_convergence`] as an SVG document.
pub fn convergence_svg(
    kl_per_sweep: &[Series],
    solve_time_ms: &[Series],
) -> Result<String, PlotError> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, CONVERGENCE_SIZE).into_drawing_area();
        draw_convergence(&root, kl_per_sweep, solve_time_ms)?;
    }
    Ok(svg)
}
