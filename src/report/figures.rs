//! The report's figures, drawn with `plotters` onto a drawing area the caller provides (a
//! bitmap for PNG files, [`Figure::svg`] for SVG text); nothing here touches the file
//! system.
//!
//! Contract: every figure has time (s since the run start) on its x axis, shared by all
//! figures of a report; axes name their quantity and unit; legends sit in a strip beside
//! (or, for the timeline, under) the data, never on it; the swarm's take-off, flocking and
//! landing phases are shaded behind the data. Colours, legends and errors are those of
//! [`crate::flocking::plots`]. A figure is only offered ([`Figure::available`]) when the
//! recording holds its data.

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::flocking::plots::{
    bounds, draw_legend, err, Mark, PlotError, Series, LEGEND_W, PALETTE,
};

use super::model::{ReportModel, Span, PACKET_CLASSES};

/// Figure width, px.
const WIDTH: u32 = 1000;
/// Height of one time panel, px.
const PANEL_H: u32 = 260;
const OTHER_GREY: RGBColor = RGBColor(190, 190, 190);
/// The fine grid lines (barely there: the bold grid carries the ticks).
const GRID_LIGHT: RGBColor = RGBColor(244, 244, 244);

/// A tick label with as many decimals as an axis spanning `span` needs (`10`, `2.5`,
/// `0.25`, `0.025`).
fn tick(v: f64, span: f64) -> String {
    let digits = if span >= 20.0 {
        0
    } else if span >= 2.0 {
        1
    } else if span >= 0.2 {
        2
    } else {
        3
    };
    format!("{v:.digits$}")
}

const CAPTION_FONT: u32 = 20;
const LABEL_FONT: u32 = 15;
const DESC_FONT: u32 = 16;

/// The report's figures.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Figure {
    /// Paper Fig. 4 from the flight: d_nn (and the minimum separation), D_v^nb, order,
    /// components per planning period.
    FlockMetrics,
    /// Each drone's distance from its setpoint (beyond ten drones: each in grey, the
    /// swarm's mean and maximum, and the worst drone).
    TrackingError,
    /// Packets per second by class, one panel per radio.
    Link,
    /// Solver sweeps (and planner time when recorded) per planning period.
    Planner,
    /// Per drone its phases as coloured spans and its failsafes as markers.
    Timeline,
}

impl Figure {
    pub const ALL: [Figure; 5] = [
        Figure::FlockMetrics,
        Figure::TrackingError,
        Figure::Link,
        Figure::Planner,
        Figure::Timeline,
    ];

    /// File stem (`flock_metrics` → `flock_metrics.png`, `flock_metrics.svg`).
    pub fn stem(self) -> &'static str {
        match self {
            Figure::FlockMetrics => "flock_metrics",
            Figure::TrackingError => "tracking_error",
            Figure::Link => "link",
            Figure::Planner => "planner",
            Figure::Timeline => "timeline",
        }
    }

    fn name(self) -> &'static str {
        match self {
            Figure::FlockMetrics => "flock metrics",
            Figure::TrackingError => "tracking error",
            Figure::Link => "link",
            Figure::Planner => "planner",
            Figure::Timeline => "timeline",
        }
    }

    /// Whether the recording holds this figure's data.
    pub fn available(self, model: &ReportModel) -> bool {
        match self {
            Figure::FlockMetrics => model.flock.periods > 0,
            Figure::TrackingError => model.drones.iter().any(|d| d.tracking.samples > 0),
            Figure::Link => model.packets_recorded,
            Figure::Planner => {
                !model.flock.mean_sweeps.is_empty() || !model.flock.planner_ms.is_empty()
            }
            Figure::Timeline => !model.drones.is_empty() || model.swarm_phases.seen() > 0,
        }
    }

    /// Size in pixels.
    pub fn size(self, model: &ReportModel) -> (u32, u32) {
        match self {
            Figure::FlockMetrics => (WIDTH, 4 * PANEL_H),
            Figure::TrackingError => (WIDTH, PANEL_H + 200),
            Figure::Link => (WIDTH, PANEL_H * model.radios.len().max(1) as u32),
            Figure::Planner => {
                let panels = if model.flock.planner_ms.is_empty() {
                    1
                } else {
                    2
                };
                (WIDTH, PANEL_H * panels)
            }
            Figure::Timeline => {
                let rows = model.drones.len() as u32 + 1;
                (WIDTH, 110 + timeline_row_h(rows) * rows + TIMELINE_LEGEND_H)
            }
        }
    }

    /// Draw the figure of `model` on `root`.
    pub fn draw<DB: DrawingBackend>(
        self,
        root: &DrawingArea<DB, Shift>,
        model: &ReportModel,
    ) -> Result<(), PlotError> {
        let f = self.name();
        root.fill(&WHITE).map_err(err(f))?;
        match self {
            Figure::FlockMetrics => draw_flock(root, model)?,
            Figure::TrackingError => draw_tracking(root, model)?,
            Figure::Link => draw_link(root, model)?,
            Figure::Planner => draw_planner(root, model)?,
            Figure::Timeline => draw_timeline(root, model)?,
        }
        root.present().map_err(err(f))
    }

    /// The figure as an SVG document.
    pub fn svg(self, model: &ReportModel) -> Result<String, PlotError> {
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, self.size(model)).into_drawing_area();
            self.draw(&root, model)?;
        }
        Ok(svg)
    }
}

/// Shading of the swarm phases that matter for the flight (light, opaque: the legend
/// shows the same colour).
fn band_colour(phase: &str) -> Option<(RGBColor, &'static str)> {
    match phase {
        "take_off" => Some((RGBColor(253, 226, 190), "take-off")),
        "flock" => Some((RGBColor(214, 239, 214), "flocking")),
        "land" => Some((RGBColor(210, 226, 243), "landing")),
        "emergency_stop" => Some((RGBColor(246, 200, 200), "emergency stop")),
        _ => None,
    }
}

fn time_range(model: &ReportModel) -> (f64, f64) {
    (0.0, model.header.duration_s.max(1.0))
}

/// How a panel's y axis is scaled.
#[derive(Debug, Clone, Copy, PartialEq)]
enum YScale {
    /// From 0 (or below, if the data is) to the data's maximum and a little more.
    FromZero,
    /// A fixed range.
    Fixed(f64, f64),
    /// From 0 to the maximum + 1, integer ticks only.
    Counts,
}

/// One line of a panel.
struct Line {
    series: Series,
    colour: RGBColor,
    width: u32,
    /// Listed in the legend.
    legend: bool,
}

fn line(name: &str, points: Vec<(f64, f64)>, colour: RGBColor) -> Line {
    Line {
        series: Series {
            name: name.to_string(),
            points,
        },
        colour,
        width: 2,
        legend: true,
    }
}

/// What a time panel shows.
struct Panel<'a> {
    title: &'a str,
    y_label: &'a str,
    lines: &'a [Line],
    scale: YScale,
    /// List the shaded phases in the legend too.
    band_legend: bool,
}

/// A time panel: shaded phases, lines, a legend strip on the right (lines, then the
/// phases shaded when `band_legend`).
fn time_panel<DB: DrawingBackend>(
    panel: &DrawingArea<DB, Shift>,
    figure: &'static str,
    model: &ReportModel,
    spec: &Panel,
) -> Result<(), PlotError> {
    let Panel {
        title,
        y_label,
        lines,
        scale,
        band_legend,
    } = *spec;
    let (width, _) = panel.dim_in_pixel();
    let (area, legend) = panel.split_horizontally(width.saturating_sub(LEGEND_W));
    let bands: Vec<(&Span, RGBColor, &str)> = model
        .swarm_phases
        .items
        .iter()
        .filter_map(|s| band_colour(&s.label).map(|(c, name)| (s, c, name)))
        .collect();
    let mut entries: Vec<(String, RGBColor, Mark)> = lines
        .iter()
        .filter(|l| l.legend)
        .map(|l| (l.series.name.clone(), l.colour, Mark::Line))
        .collect();
    if band_legend {
        for (_, c, name) in &bands {
            if !entries.iter().any(|e| e.0 == *name) {
                entries.push((name.to_string(), *c, Mark::Block));
            }
        }
    }
    draw_legend(&legend.margin(40, 0, 0, 0), figure, &entries, false)?;
    let (x0, x1) = time_range(model);
    let all: Vec<Series> = lines.iter().map(|l| l.series.clone()).collect();
    let (_, _, d0, d1) = bounds(&all);
    let (y0, y1) = match scale {
        YScale::FromZero => (d0.min(0.0), if d1 > 0.0 { d1 * 1.08 } else { 1.0 }),
        YScale::Fixed(a, b) => (a, b),
        YScale::Counts => (0.0, d1.max(1.0).ceil() + 1.0),
    };
    let mut chart = ChartBuilder::on(&area)
        .caption(title, ("sans-serif", CAPTION_FONT))
        .margin(8)
        .margin_right(16)
        .x_label_area_size(44)
        .y_label_area_size(72)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err(figure))?;
    let integer_labels = |y: &f64| {
        if (y - y.round()).abs() < 1e-6 {
            format!("{:.0}", y.round())
        } else {
            String::new()
        }
    };
    // Shading first: the grid and the lines go over it.
    chart
        .draw_series(bands.iter().map(|(s, c, _)| {
            Rectangle::new([(s.start.max(x0), y0), (s.end.min(x1), y1)], c.filled())
        }))
        .map_err(err(figure))?;
    let x_ticks = |x: &f64| tick(*x, x1 - x0);
    let y_ticks = |y: &f64| tick(*y, y1 - y0);
    let mut mesh = chart.configure_mesh();
    mesh.x_desc("time (s)")
        .y_desc(y_label)
        .x_labels(12)
        .x_label_formatter(&x_ticks)
        .y_label_formatter(&y_ticks)
        .label_style(("sans-serif", LABEL_FONT))
        .axis_desc_style(("sans-serif", DESC_FONT))
        .light_line_style(GRID_LIGHT);
    if scale == YScale::Counts {
        mesh.y_labels((y1 as usize + 1).min(12))
            .y_label_formatter(&integer_labels);
    }
    mesh.draw().map_err(err(figure))?;
    for l in lines {
        chart
            .draw_series(LineSeries::new(
                l.series.points.iter().copied(),
                l.colour.stroke_width(l.width),
            ))
            .map_err(err(figure))?;
    }
    Ok(())
}

fn draw_flock<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    model: &ReportModel,
) -> Result<(), PlotError> {
    const F: &str = "flock metrics";
    let f = &model.flock;
    let panels = root.split_evenly((4, 1));
    time_panel(
        &panels[0],
        F,
        model,
        &Panel {
            title: "Nearest-neighbour distance",
            y_label: "distance (m)",
            lines: &[
                line("d_nn (mean)", f.nearest_neighbour_m.points(), PALETTE[0]),
                line(
                    "min separation",
                    f.minimum_separation_m.points(),
                    PALETTE[1],
                ),
            ],
            scale: YScale::FromZero,
            band_legend: true,
        },
    )?;
    time_panel(
        &panels[1],
        F,
        model,
        &Panel {
            title: "Neighbourhood velocity difference",
            y_label: "D_v^nb (m/s)",
            lines: &[line(
                "D_v^nb",
                f.velocity_difference_m_s.points(),
                PALETTE[2],
            )],
            scale: YScale::FromZero,
            band_legend: false,
        },
    )?;
    time_panel(
        &panels[2],
        F,
        model,
        &Panel {
            title: "Order (alignment)",
            y_label: "order parameter",
            lines: &[line("order", f.order.points(), PALETTE[3])],
            scale: YScale::Fixed(0.0, 1.05),
            band_legend: false,
        },
    )?;
    time_panel(
        &panels[3],
        F,
        model,
        &Panel {
            title: "Connected components",
            y_label: "components",
            lines: &[line("components", f.components.points(), PALETTE[4])],
            scale: YScale::Counts,
            band_legend: false,
        },
    )
}

fn draw_tracking<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    model: &ReportModel,
) -> Result<(), PlotError> {
    const F: &str = "tracking error";
    let tracked: Vec<usize> = (0..model.drones.len())
        .filter(|&i| model.drones[i].tracking.samples > 0)
        .collect();
    let lines: Vec<Line> = if tracked.len() <= PALETTE.len() {
        tracked
            .iter()
            .enumerate()
            .map(|(n, &i)| {
                let d = &model.drones[i];
                line(&d.name, d.tracking_error_m.points(), PALETTE[n])
            })
            .collect()
    } else {
        // Too many for a colour each: every drone in grey, the swarm's mean and maximum
        // over drones, and the drone with the largest error.
        let mut lines: Vec<Line> = tracked
            .iter()
            .enumerate()
            .map(|(n, &i)| Line {
                legend: n == 0,
                width: 1,
                ..line(
                    &format!("each of {} drones", tracked.len()),
                    model.drones[i].tracking_error_m.points(),
                    OTHER_GREY,
                )
            })
            .collect();
        if let Some(&worst) = tracked.iter().max_by(|&&a, &&b| {
            let max = |i: usize| model.drones[i].tracking.max_m;
            max(a).total_cmp(&max(b))
        }) {
            let d = &model.drones[worst];
            lines.push(line(
                &format!("{} (largest)", d.name),
                d.tracking_error_m.points(),
                PALETTE[2],
            ));
        }
        lines.push(line(
            "max over drones",
            model.swarm_tracking_max_m.points(),
            PALETTE[1],
        ));
        lines.push(line(
            "mean over drones",
            model.swarm_tracking_mean_m.points(),
            PALETTE[0],
        ));
        lines
    };
    time_panel(
        root,
        F,
        model,
        &Panel {
            title: "Tracking error (distance from the setpoint)",
            y_label: "tracking error (m)",
            lines: &lines,
            scale: YScale::FromZero,
            band_legend: true,
        },
    )
}

fn draw_link<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    model: &ReportModel,
) -> Result<(), PlotError> {
    const F: &str = "link";
    let n = model.radios.len().max(1);
    let panels = root.split_evenly((n, 1));
    for (panel, radio) in panels.iter().zip(&model.radios) {
        let lines: Vec<Line> = PACKET_CLASSES
            .iter()
            .zip(&radio.packets_per_s)
            .enumerate()
            .filter(|(c, _)| radio.packets[*c] > 0)
            .map(|(c, (name, s))| line(name, s.points(), PALETTE[c]))
            .collect();
        time_panel(
            panel,
            F,
            model,
            &Panel {
                title: &format!("Radio {}: packets per second by class", radio.name),
                y_label: "packets/s",
                lines: &lines,
                scale: YScale::FromZero,
                band_legend: true,
            },
        )?;
    }
    Ok(())
}

fn draw_planner<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    model: &ReportModel,
) -> Result<(), PlotError> {
    const F: &str = "planner";
    let f = &model.flock;
    let timed = !f.planner_ms.is_empty();
    let panels = root.split_evenly((if timed { 2 } else { 1 }, 1));
    time_panel(
        &panels[0],
        F,
        model,
        &Panel {
            title: "MFA solver sweeps per planning period",
            y_label: "sweeps",
            lines: &[
                line("mean over robots", f.mean_sweeps.points(), PALETTE[0]),
                line("max over robots", f.max_sweeps.points(), PALETTE[1]),
            ],
            scale: YScale::Counts,
            band_legend: true,
        },
    )?;
    if timed {
        time_panel(
            &panels[1],
            F,
            model,
            &Panel {
                title: "Planner time per planning period",
                y_label: "planner time (ms)",
                lines: &[line("planner time", f.planner_ms.points(), PALETTE[2])],
                scale: YScale::FromZero,
                band_legend: false,
            },
        )?;
    }
    Ok(())
}

/// Height of the timeline's legend strip, px.
const TIMELINE_LEGEND_H: u32 = 70;

fn timeline_row_h(rows: u32) -> u32 {
    (520 / rows.max(1)).clamp(14, 28)
}

/// Colour of a drone phase in the timeline (swarm phases map onto the same colours).
fn phase_colour(phase: &str) -> RGBColor {
    match phase {
        "taking_off" | "take_off" => RGBColor(255, 170, 80),
        "flocking" | "flock" => RGBColor(60, 170, 60),
        "holding" => RGBColor(235, 205, 40),
        "landing" | "land" => RGBColor(70, 130, 200),
        "landed" | "disarmed" | "disarm" | "done" => RGBColor(150, 150, 150),
        "stopping" => RGBColor(227, 119, 194),
        "stopped" => RGBColor(148, 103, 189),
        "lost" => RGBColor(140, 86, 75),
        "failed" => RGBColor(40, 40, 40),
        "emergency_stopped" | "emergency_stop" => RGBColor(214, 39, 40),
        // Connecting, configuring, arming, armed, ready: setting up on the ground.
        _ => RGBColor(215, 215, 215),
    }
}

/// The legend name of a phase colour (phases sharing a colour share an entry).
fn phase_group(phase: &str) -> &'static str {
    match phase {
        "taking_off" | "take_off" => "taking off",
        "flocking" | "flock" => "flocking",
        "holding" => "holding",
        "landing" | "land" => "landing",
        "landed" | "disarmed" | "disarm" | "done" => "landed / disarmed",
        "stopping" => "stopping motors",
        "stopped" => "motors stopped",
        "lost" => "lost",
        "failed" => "failed",
        "emergency_stopped" | "emergency_stop" => "emergency stopped",
        _ => "setting up",
    }
}

const FAILSAFE_COLOURS: [RGBColor; 5] = [
    RGBColor(200, 0, 0),
    RGBColor(0, 0, 0),
    RGBColor(230, 120, 0),
    RGBColor(120, 0, 160),
    RGBColor(0, 120, 120),
];

fn draw_timeline<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    model: &ReportModel,
) -> Result<(), PlotError> {
    const F: &str = "timeline";
    let (_, height) = root.dim_in_pixel();
    let (area, legend) = root.split_vertically(height.saturating_sub(TIMELINE_LEGEND_H));
    let rows = model.drones.len() as i32 + 1;
    // Row 0 (top) is the swarm, then the drones in config order.
    let row_name = |r: i32| -> String {
        if r == 0 {
            "swarm".to_string()
        } else {
            model
                .drones
                .get(r as usize - 1)
                .map(|d| d.name.clone())
                .unwrap_or_default()
        }
    };
    let (x0, x1) = time_range(model);
    let mut chart = ChartBuilder::on(&area)
        .caption(
            "Phases and failsafes per drone",
            ("sans-serif", CAPTION_FONT),
        )
        .margin(8)
        .margin_right(24)
        .x_label_area_size(44)
        .y_label_area_size(72)
        .build_cartesian_2d(x0..x1, (0..rows - 1).into_segmented())
        .map_err(err(F))?;
    let x_ticks = |x: &f64| tick(*x, x1 - x0);
    chart
        .configure_mesh()
        .disable_y_mesh()
        .x_desc("time (s)")
        .x_labels(12)
        .x_label_formatter(&x_ticks)
        .y_labels(rows as usize + 1)
        .y_label_formatter(&|v| match v {
            SegmentValue::CenterOf(r) => row_name(rows - 1 - *r),
            _ => String::new(),
        })
        .label_style(("sans-serif", LABEL_FONT.min(timeline_row_h(rows as u32))))
        .axis_desc_style(("sans-serif", DESC_FONT))
        .light_line_style(GRID_LIGHT)
        .draw()
        .map_err(err(F))?;
    // Bottom-up coordinates: row r is drawn at rows - 1 - r.
    let band = |r: i32| {
        let y = rows - 1 - r;
        (SegmentValue::Exact(y), SegmentValue::Exact(y + 1))
    };
    let mut entries: Vec<(String, RGBColor, Mark)> = Vec::new();
    let note = |label: &str, entries: &mut Vec<(String, RGBColor, Mark)>| {
        let group = phase_group(label);
        if !entries.iter().any(|e| e.0 == group) {
            entries.push((group.to_string(), phase_colour(label), Mark::Block));
        }
    };
    let mut spans: Vec<(i32, &Span)> = model.swarm_phases.items.iter().map(|s| (0, s)).collect();
    for (i, d) in model.drones.iter().enumerate() {
        spans.extend(d.phases.items.iter().map(|s| (i as i32 + 1, s)));
    }
    for (r, s) in &spans {
        note(&s.label, &mut entries);
        let (lo, hi) = band(*r);
        let start = s.start.clamp(x0, x1);
        let end = s.end.clamp(x0, x1);
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(start, lo.clone()), (end, hi.clone())],
                phase_colour(&s.label).filled(),
            )))
            .map_err(err(F))?;
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(start, lo), (end, hi)],
                WHITE.stroke_width(1),
            )))
            .map_err(err(F))?;
    }
    entries.sort_by_key(|e| group_order(&e.0));
    let mut failsafe_kinds: Vec<String> = Vec::new();
    let marker_size = (timeline_row_h(rows as u32) / 3).max(4) as i32;
    for (i, d) in model.drones.iter().enumerate() {
        for m in &d.failsafes.items {
            let k = match failsafe_kinds.iter().position(|x| *x == m.label) {
                Some(k) => k,
                None => {
                    failsafe_kinds.push(m.label.clone());
                    failsafe_kinds.len() - 1
                }
            };
            let y = rows - 1 - (i as i32 + 1);
            chart
                .draw_series(std::iter::once(TriangleMarker::new(
                    (m.t.clamp(x0, x1), SegmentValue::CenterOf(y)),
                    marker_size,
                    FAILSAFE_COLOURS[k % FAILSAFE_COLOURS.len()].filled(),
                )))
                .map_err(err(F))?;
        }
    }
    for (k, name) in failsafe_kinds.iter().enumerate() {
        entries.push((
            format!("failsafe: {name}"),
            FAILSAFE_COLOURS[k % FAILSAFE_COLOURS.len()],
            Mark::Triangle,
        ));
    }
    draw_legend(&legend.margin(4, 0, 60, 0), F, &entries, true)
}

/// Legend order of the phase groups: flight order.
fn group_order(group: &str) -> usize {
    [
        "setting up",
        "taking off",
        "flocking",
        "holding",
        "landing",
        "landed / disarmed",
        "stopping motors",
        "motors stopped",
        "lost",
        "failed",
        "emergency stopped",
    ]
    .iter()
    .position(|g| *g == group)
    .unwrap_or(usize::MAX)
}
