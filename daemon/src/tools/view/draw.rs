//! The view's rendering: a pure function of a [`ViewState`] and a [`ViewModel`] onto a
//! ratatui [`Frame`], so that it is tested on ratatui's `TestBackend`.
//!
//! The top-down canvas has the platform's forward (+x) up and its left (+y) to the
//! left, at one scale on both axes (a terminal cell is taken as twice as tall as wide).

use super::state::{ViewModel, ViewState};
use crate::collision::CollisionModel;
use crate::collision::Model;
use crate::collision::Twist;
use crate::collision::exact::{ExactModel, Motion};
use crate::platform::Footprint;
use crate::tools::plot::swept;
use ipc_types::force::{ForceSample, LawId, flags};
use ipc_types::map::{MapSample, UNKNOWN};
use ipc_types::obstacles::Obstacle;
use ipc_types::stats::{HISTOGRAM_NAMES, LoopStats, RT_FIFO, RT_MLOCK, RT_PINNED};
use nalgebra::Point2;
use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::canvas::{Canvas, Circle, Context, Line as Segment, Points};
use ratatui::widgets::{Block, Gauge, Paragraph};

/// Colour of the footprint outline.
pub const FOOTPRINT_COLOR: Color = Color::White;
/// Colour of a beam cone with a reading, and of its range label.
pub const BEAM_COLOR: Color = Color::Cyan;
/// Colour of a sensor's axis stub when it sees nothing.
pub const IDLE_BEAM_COLOR: Color = Color::DarkGray;
/// Colour of an obstacle in the path.
pub const IN_PATH_COLOR: Color = Color::Red;
/// Colour of an obstacle outside the path.
pub const CLEAR_COLOR: Color = Color::Green;
/// Colour of the ring around the threat.
pub const THREAT_COLOR: Color = Color::Magenta;
/// Colour of the swept path.
pub const PATH_COLOR: Color = Color::LightBlue;
/// Colour of the evidence map's occupied cells.
pub const OCCUPIED_COLOR: Color = Color::Yellow;
/// Colour of the evidence map's free cells; unknown cells are left blank.
pub const FREE_COLOR: Color = Color::DarkGray;

/// Width of the panels to the right of the canvas (cells).
const SIDE_WIDTH: u16 = 52;
/// Age (s) beyond which the force bar is shown as old.
const OLD_AFTER_S: f64 = 1.0;
/// Length of the axis stub of a sensor without a reading (m).
const IDLE_STUB_M: f64 = 0.25;
/// Segments of a beam cone's arc at its range.
const ARC_SEGMENTS: usize = 12;

/// Draws the whole view into `frame`: the top-down platform on the left; the threat,
/// the force bar and the loop statistics on the right; a status line at the bottom.
pub fn draw(frame: &mut Frame, state: &ViewState, model: &ViewModel) {
    let [main, status] =
        Layout::vertical([Constraint::Min(10), Constraint::Length(1)]).areas(frame.area());
    let [canvas, side] =
        Layout::horizontal([Constraint::Min(24), Constraint::Length(SIDE_WIDTH)]).areas(main);
    let [threat, force, stats] = Layout::vertical([
        Constraint::Length(9),
        Constraint::Length(4),
        Constraint::Min(6),
    ])
    .areas(side);
    draw_platform(frame, canvas, state, model);
    draw_threat(frame, threat, state);
    let force_age = state.force.and_then(|f| state.age_s(f.stamp_ns));
    draw_force(frame, force, state.force.as_ref(), force_age, model.f_max);
    draw_stats(frame, stats, state.stats.as_ref());
    draw_status(frame, status, state, model);
}

/// Base frame (x forward, y left) to canvas (right, up) with forward up.
fn to_canvas(p: Point2<f64>) -> (f64, f64) {
    (-p.y, p.x)
}

fn segment(ctx: &mut Context, a: Point2<f64>, b: Point2<f64>, color: Color) {
    let ((x1, y1), (x2, y2)) = (to_canvas(a), to_canvas(b));
    ctx.draw(&Segment::new(x1, y1, x2, y2, color));
}

fn polyline(ctx: &mut Context, points: &[Point2<f64>], closed: bool, color: Color) {
    for pair in points.windows(2) {
        segment(ctx, pair[0], pair[1], color);
    }
    if closed && points.len() > 2 {
        segment(ctx, points[points.len() - 1], points[0], color);
    }
}

fn draw_platform(frame: &mut Frame, area: Rect, state: &ViewState, model: &ViewModel) {
    let horizon = model.platform.horizon;
    let legend = Line::from(vec![
        Span::raw(" "),
        Span::styled("● in path", Style::new().fg(IN_PATH_COLOR)),
        Span::raw("  "),
        Span::styled("● clear", Style::new().fg(CLEAR_COLOR)),
        Span::raw("  "),
        Span::styled("◯ threat", Style::new().fg(THREAT_COLOR)),
        Span::raw("  "),
        Span::styled("beams", Style::new().fg(BEAM_COLOR)),
        Span::raw("  "),
        Span::styled(format!("path {horizon:.0} s"), Style::new().fg(PATH_COLOR)),
        Span::raw("  "),
        Span::styled("▪ occupied", Style::new().fg(OCCUPIED_COLOR)),
        Span::raw("  "),
        Span::styled("· free", Style::new().fg(FREE_COLOR)),
        Span::raw(" "),
    ]);
    let block = Block::bordered()
        .title(format!(
            " platform · top-down, forward ↑ · {:.1} m across ",
            2.0 * model.extent_m
        ))
        .title_bottom(legend);
    let inner = block.inner(area);
    // One scale on both axes: a cell is about twice as tall as it is wide.
    let (w, h) = (
        f64::from(inner.width.max(1)),
        f64::from(inner.height.max(1)),
    );
    let scale = 2.0 * model.extent_m / w.min(2.0 * h);
    let (half_x, half_y) = (w * scale / 2.0, h * scale);
    // One braille dot is half a cell wide and a quarter of a cell tall.
    let dot = scale / 2.0;
    let canvas = Canvas::default()
        .block(block)
        .marker(Marker::Braille)
        .x_bounds([-half_x, half_x])
        .y_bounds([-half_y, half_y])
        .paint(|ctx| {
            if let Some(map) = &state.map {
                draw_map(ctx, map, half_x.max(half_y));
                ctx.layer();
            }
            if let Some(t) = &state.twist {
                draw_path(ctx, model, Twist::new(t.vx_mps, t.vy_mps, t.wz_radps), dot);
                ctx.layer();
            }
            draw_beams(ctx, state, model);
            ctx.layer();
            let outline = model.platform.footprint.corners();
            polyline(ctx, &outline, true, FOOTPRINT_COLOR);
            // A chevron at the front, so that the heading reads at a glance.
            let front = model.platform.footprint.front;
            let tip = Point2::new(front - 0.03, 0.0);
            segment(ctx, Point2::new(front - 0.15, 0.1), tip, FOOTPRINT_COLOR);
            segment(ctx, Point2::new(front - 0.15, -0.1), tip, FOOTPRINT_COLOR);
            ctx.layer();
            draw_obstacles(ctx, state, dot);
        });
    frame.render_widget(canvas, area);
}

/// The evidence map's cells within `reach` (m) of the platform, in its base frame:
/// occupied cells in [`OCCUPIED_COLOR`], free ones in [`FREE_COLOR`], unknown ones
/// (no evidence either way) left blank.
pub fn draw_map(ctx: &mut Context, map: &MapSample, reach: f64) {
    let (occupied, free) = map_points(map, reach);
    if !free.is_empty() {
        ctx.draw(&Points {
            coords: &free,
            color: FREE_COLOR,
        });
    }
    ctx.layer();
    if !occupied.is_empty() {
        ctx.draw(&Points {
            coords: &occupied,
            color: OCCUPIED_COLOR,
        });
    }
}

/// Positions on the canvas (right, up; m).
pub type CanvasPoints = Vec<(f64, f64)>;

/// The canvas positions of the map's occupied and free cells within `reach` (m).
pub fn map_points(map: &MapSample, reach: f64) -> (CanvasPoints, CanvasPoints) {
    let (mut occupied, mut free) = (Vec::new(), Vec::new());
    let threshold = map.occupied_threshold;
    for row in 0..usize::from(map.rows) {
        for col in 0..usize::from(map.cols) {
            let Some(code) = map.cell(col, row).filter(|&c| c != UNKNOWN) else {
                continue;
            };
            let (x, y) = map.cell_in_base(col, row);
            let p = Point2::new(f64::from(x), f64::from(y));
            if !(p.x.is_finite() && p.y.is_finite()) || p.x.abs() > reach || p.y.abs() > reach {
                continue;
            }
            if code >= threshold {
                occupied.push(to_canvas(p));
            } else if code < 50 {
                free.push(to_canvas(p));
            }
        }
    }
    (occupied, free)
}

/// The path over the horizon: the exact model's footprint traced along the arc (its
/// corner paths and its outline at the end), or the thesis model's area.
fn draw_path(ctx: &mut Context, model: &ViewModel, twist: Twist, dot: f64) {
    match &model.model {
        Model::Thesis(thesis) => {
            if let Some(area) = thesis.area(twist.vx, twist.wz) {
                polyline(ctx, &swept::thesis_outline(&area, 90), true, PATH_COLOR);
            }
        }
        Model::Exact(ExactModel { footprint, horizon }) => {
            let poses = swept::footprint_poses(footprint, &twist, *horizon, dot);
            if poses.len() < 2 {
                return;
            }
            for corner in 0..4 {
                let trace: Vec<Point2<f64>> = poses
                    .iter()
                    .map(|pose| swept::outline(footprint, pose)[corner])
                    .collect();
                polyline(ctx, &trace, false, PATH_COLOR);
            }
            // Turning about a centre outside the footprint, the inner edge of the swept
            // region is traced by the footprint's nearest point to it, often no corner.
            if let Motion::Arc { centre, .. } = model_path(footprint, *horizon, &twist) {
                let nearest = Point2::new(
                    centre.x.clamp(-footprint.back, footprint.front),
                    centre.y.clamp(-footprint.half_width, footprint.half_width),
                );
                if nearest != centre {
                    let trace: Vec<Point2<f64>> = poses.iter().map(|pose| pose * nearest).collect();
                    polyline(ctx, &trace, false, PATH_COLOR);
                }
            }
            if let Some(last) = poses.last() {
                polyline(ctx, &swept::outline(footprint, last), true, PATH_COLOR);
            }
        }
    }
}

/// The exact model's motion for `twist`.
fn model_path(footprint: &Footprint, horizon: f64, twist: &Twist) -> Motion {
    ExactModel::new(*footprint, horizon).path(twist).motion
}

/// Each sensor's cone to its measured range, with the range printed beyond the arc;
/// a short dim stub on the axis of a sensor that sees nothing.
fn draw_beams(ctx: &mut Context, state: &ViewState, model: &ViewModel) {
    let list = state.obstacle_list();
    let half = model.half_angle;
    for sensor in model.platform.sensors() {
        let mount = sensor.mount();
        let Some(o) = list
            .iter()
            .find(|o| o.sensor == sensor.id && o.range_m.is_finite() && o.range_m > 0.0)
        else {
            segment(
                ctx,
                mount,
                sensor.point_at(IDLE_STUB_M, 0.0),
                IDLE_BEAM_COLOR,
            );
            continue;
        };
        let range = f64::from(o.range_m);
        segment(ctx, mount, sensor.point_at(range, half), BEAM_COLOR);
        segment(ctx, mount, sensor.point_at(range, -half), BEAM_COLOR);
        let arc: Vec<Point2<f64>> = (0..=ARC_SEGMENTS)
            .map(|k| {
                let b = -half + 2.0 * half * k as f64 / ARC_SEGMENTS as f64;
                sensor.point_at(range, b)
            })
            .collect();
        polyline(ctx, &arc, false, BEAM_COLOR);
        let (x, y) = to_canvas(sensor.point_at(range + 0.12, 0.0));
        ctx.print(
            x,
            y,
            Span::styled(format!("{range:.2}"), Style::new().fg(BEAM_COLOR)),
        );
    }
}

fn draw_obstacles(ctx: &mut Context, state: &ViewState, dot: f64) {
    for o in state.obstacle_list() {
        let Some(p) = point_of(o) else { continue };
        let color = if o.in_path != 0 {
            IN_PATH_COLOR
        } else {
            CLEAR_COLOR
        };
        let (x, y) = to_canvas(p);
        ctx.draw(&Circle {
            x,
            y,
            radius: 1.5 * dot,
            color,
        });
        ctx.draw(&Circle {
            x,
            y,
            radius: 0.6 * dot,
            color,
        });
    }
    if let Some(p) = state.threat().and_then(point_of) {
        let (x, y) = to_canvas(p);
        ctx.draw(&Circle {
            x,
            y,
            radius: 4.0 * dot,
            color: THREAT_COLOR,
        });
        // Left of the ring: the beam's range label is printed to its right.
        let cell = 2.0 * dot;
        ctx.print(
            x - 4.0 * dot - 7.0 * cell,
            y,
            Span::styled("threat", Style::new().fg(THREAT_COLOR)),
        );
    }
}

fn point_of(o: &Obstacle) -> Option<Point2<f64>> {
    let (x, y) = (f64::from(o.x_m), f64::from(o.y_m));
    (x.is_finite() && y.is_finite()).then(|| Point2::new(x, y))
}

fn age(state: &ViewState, stamp_ns: Option<u64>) -> String {
    match stamp_ns.and_then(|s| state.age_s(s)) {
        Some(a) if a < 1.0 => format!("{:.0} ms", a * 1e3),
        Some(a) => format!("{a:.1} s"),
        None => "—".to_owned(),
    }
}

fn draw_threat(frame: &mut Frame, area: Rect, state: &ViewState) {
    let dim = Style::new().fg(Color::DarkGray);
    let mut lines = Vec::new();
    match state
        .force
        .filter(|f| !f.has(flags::NO_THREAT) && f.threat_sensor != 0)
    {
        Some(f) => {
            lines.push(Line::from(vec![
                Span::styled(
                    format!("sensor {:>2}", f.threat_sensor),
                    Style::new().fg(THREAT_COLOR).add_modifier(Modifier::BOLD),
                ),
                Span::raw(format!(
                    "  path {:.2} m  ttc {:.2} s",
                    f.path_length_m, f.ttc_s
                )),
            ]));
            lines.push(Line::raw(format!(
                "approach {:.2} m/s",
                f.approach_speed_mps
            )));
        }
        None if state.force.is_some() => {
            lines.push(Line::styled(
                "no threat in the path",
                Style::new().fg(CLEAR_COLOR),
            ));
            lines.push(Line::raw(""));
        }
        None => {
            lines.push(Line::styled("waiting for force samples…", dim));
            lines.push(Line::raw(""));
        }
    }
    let law = state
        .force
        .and_then(|f| LawId::from_u8(f.law))
        .map_or("—", LawId::name);
    lines.push(Line::raw(format!("law {law}")));
    let list = state.obstacle_list();
    let in_path = list.iter().filter(|o| o.in_path != 0).count();
    lines.push(Line::raw(format!(
        "obstacles {}  in path {in_path}",
        list.len()
    )));
    lines.push(Line::raw(match &state.twist {
        Some(t) => format!(
            "twist vx {:+.2} m/s  vy {:+.2} m/s  ωz {:+.2} rad/s",
            t.vx_mps, t.vy_mps, t.wz_radps
        ),
        None => "twist —  (no path without a twist)".to_owned(),
    }));
    lines.push(Line::styled(
        format!(
            "age force {} · obst {} · twist {}",
            age(state, state.force.map(|f| f.stamp_ns)),
            age(state, state.obstacles.map(|o| o.stamp_ns)),
            age(state, state.twist.map(|t| t.stamp_ns)),
        ),
        dim,
    ));
    frame.render_widget(
        Paragraph::new(lines).block(Block::bordered().title(" threat ")),
        area,
    );
}

/// The names and colours of the set flags of a force sample.
fn flag_spans(bits: u16) -> Vec<Span<'static>> {
    let color = |bit: u16| match bit {
        flags::NO_THREAT => Color::DarkGray,
        flags::STALE_RANGES | flags::STALE_TWIST => Color::Yellow,
        flags::SATURATED => Color::Red,
        flags::HELD => Color::Cyan,
        _ => Color::LightRed,
    };
    let mut spans = vec![Span::raw("flags ")];
    let set: Vec<_> = flags::NAMES.iter().filter(|(b, _)| bits & b != 0).collect();
    if set.is_empty() {
        spans.push(Span::styled("none", Style::new().fg(Color::DarkGray)));
    }
    for &&(bit, name) in &set {
        spans.push(Span::styled(
            name,
            Style::new().fg(color(bit)).add_modifier(Modifier::BOLD),
        ));
        spans.push(Span::raw(" "));
    }
    spans
}

fn draw_force(
    frame: &mut Frame,
    area: Rect,
    force: Option<&ForceSample>,
    age_s: Option<f64>,
    f_max: f64,
) {
    // The daemon publishes at 1 kHz: a sample this old means it has stopped.
    let old = age_s.filter(|a| *a > OLD_AFTER_S);
    let block = match old {
        Some(a) => Block::bordered()
            .title(format!(" force · no sample for {a:.1} s "))
            .border_style(Style::new().fg(Color::Yellow)),
        None => Block::bordered().title(" force "),
    };
    let inner = block.inner(area);
    frame.render_widget(block, area);
    let [bar, flags_row] =
        Layout::vertical([Constraint::Length(1), Constraint::Length(1)]).areas(inner);
    let magnitude = force.map_or(0.0, |f| f64::from(f.magnitude_n));
    let magnitude = if magnitude.is_finite() {
        magnitude
    } else {
        0.0
    };
    let ratio = if f_max > 0.0 {
        (magnitude / f_max).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let color = match ratio {
        _ if old.is_some() => Color::DarkGray,
        r if r >= 0.999 => Color::Red,
        r if r >= 0.5 => Color::Yellow,
        _ => Color::Green,
    };
    let label = match force {
        Some(_) => format!("{magnitude:.2} N / {f_max:.1} N"),
        None => format!("— N / {f_max:.1} N"),
    };
    frame.render_widget(
        Gauge::default()
            .gauge_style(Style::new().fg(color).bg(Color::Black))
            .use_unicode(true)
            .ratio(ratio)
            .label(Span::styled(
                label,
                Style::new().fg(Color::White).add_modifier(Modifier::BOLD),
            )),
        bar,
    );
    let spans = force.map_or_else(|| vec![Span::raw("flags —")], |f| flag_spans(f.flags));
    frame.render_widget(Paragraph::new(Line::from(spans)), flags_row);
}

/// A duration in ns, in at most eight characters.
fn short(ns: u64) -> String {
    let v = ns as f64;
    if ns < 1_000 {
        format!("{ns}ns")
    } else if v < 1e6 {
        format!("{:.1}µs", v / 1e3)
    } else if v < 1e9 {
        format!("{:.2}ms", v / 1e6)
    } else {
        format!("{:.2}s", v / 1e9)
    }
}

fn draw_stats(frame: &mut Frame, area: Rect, stats: Option<&LoopStats>) {
    let block = Block::bordered().title(" loop statistics ");
    let Some(s) = stats else {
        frame.render_widget(
            Paragraph::new(Line::styled(
                "waiting for loop statistics…",
                Style::new().fg(Color::DarkGray),
            ))
            .block(block),
            area,
        );
        return;
    };
    let head = Style::new().add_modifier(Modifier::BOLD);
    let mut lines = vec![Line::styled(
        format!(
            "{:<16}{:>8}{:>8}{:>8}{:>8}",
            "last interval", "p50", "p99", "p99.9", "max"
        ),
        head,
    )];
    for (name, p) in HISTOGRAM_NAMES.iter().zip(&s.histograms) {
        let row = if p.count == 0 {
            format!("{name:<16}{:>8}{:>8}{:>8}{:>8}", "—", "—", "—", "—")
        } else {
            format!(
                "{name:<16}{:>8}{:>8}{:>8}{:>8}",
                short(p.p50_ns),
                short(p.p99_ns),
                short(p.p999_ns),
                short(p.max_ns)
            )
        };
        lines.push(Line::raw(row));
    }
    lines.push(Line::raw(format!(
        "ticks {}  missed {}",
        s.ticks, s.missed_ticks
    )));
    lines.push(Line::raw(format!(
        "frames {} ok, {} rejected",
        s.frames_accepted, s.frames_rejected
    )));
    lines.push(Line::raw(format!(
        "  crc {} · length {} · version {} · cobs {}",
        s.rejected_crc, s.rejected_length, s.rejected_version, s.rejected_cobs
    )));
    lines.push(Line::raw(format!(
        "reconnects {}  stale events {}  frames dropped {}",
        s.reconnects, s.stale_events, s.frames_dropped
    )));
    lines.push(Line::raw(format!(
        "refused: twists {}  commands {}",
        s.twists_refused, s.commands_refused
    )));
    if s.link_rtt_ns > 0 {
        lines.push(Line::raw(format!(
            "link: robot clock {:+.3} ms, round trip {:.3} ms",
            s.link_offset_ns as f64 / 1e6,
            s.link_rtt_ns as f64 / 1e6
        )));
    }
    let yes_no = |bit: u8| {
        if s.rt & bit != 0 {
            Span::styled("yes", Style::new().fg(Color::Green))
        } else {
            Span::styled("no", Style::new().fg(Color::Yellow))
        }
    };
    lines.push(Line::from(vec![
        Span::raw("RT fifo "),
        yes_no(RT_FIFO),
        Span::raw(" mlock "),
        yes_no(RT_MLOCK),
        Span::raw(" pinned "),
        yes_no(RT_PINNED),
        Span::raw("  serial "),
        if s.serial_up != 0 {
            Span::styled("up", Style::new().fg(Color::Green))
        } else {
            Span::styled("down", Style::new().fg(Color::Red))
        },
    ]));
    frame.render_widget(Paragraph::new(lines).block(block), area);
}

fn draw_status(frame: &mut Frame, area: Rect, state: &ViewState, model: &ViewModel) {
    let model_name = match model.model {
        Model::Thesis(_) => "thesis",
        Model::Exact(_) => "exact",
    };
    let mut spans = vec![
        Span::styled(" q", Style::new().add_modifier(Modifier::BOLD)),
        Span::raw(" quit  "),
        Span::styled("+/-", Style::new().add_modifier(Modifier::BOLD)),
        Span::raw(" zoom  "),
        Span::raw(format!(
            "model {model_name} · stats {}",
            age(state, state.stats.map(|s| s.stamp_ns))
        )),
    ];
    if let Some(m) = &state.message {
        spans.push(Span::raw("  "));
        spans.push(Span::styled(m.clone(), Style::new().fg(Color::Yellow)));
    }
    frame.render_widget(Paragraph::new(Line::from(spans)), area);
}
