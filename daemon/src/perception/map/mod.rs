//! The evidence map (SPEC §5.1): a rolling log-odds grid around the platform, fed by
//! an inverse sonar model, decaying towards unknown, and judged cell by cell against
//! the collision model's path.
//!
//! One reading of a wide-beam sonar says: nothing nearer than r anywhere in the cone,
//! and something at r somewhere on the arc. Many readings from several poses and
//! sensors say where (Moravec & Elfes 1985; ROS's range_sensor_layer). Each reading
//! adds free evidence inside its cone before the range and occupied evidence on a band
//! at the range, weighted by the angle off the axis, γ(θ) = 1 − (θ/half-angle)²
//! (range_sensor_layer), and by the range, 1 / (1 + (ρ/`range_half_weight`)²). The
//! occupied evidence is weighted by γ² rather than γ: the echo comes from one point of
//! the arc, and a point at the cone's edge is heard only if the target is big, where
//! a neighbour's cone looks through it too; free space is vouched for by the whole
//! cone. A reading at or beyond `reliable_range` clears its cone out to that range.
//!
//! An echo whose whole arc the map holds free contradicts it: something has moved in
//! (someone stepped in front, or a thin post first heard near an axis), and it is
//! somewhere on the arc. The band's free cells are then taken back to unknown before
//! the occupied evidence is added, so the arc is judged as unknown at once (the worst
//! case over it), and the other sensors' readings clear the parts where it is not.
//!
//! Cells are anchored in the odometry frame (world cell index = floor(x / resolution)),
//! and the window follows the platform by whole cells, as costmap_2d's rolling window
//! does: storage is indexed modulo the window's side and every cell remembers which
//! world cell it holds, so a cell that scrolled out and in again starts unknown, and
//! nothing is ever resampled. Storage is allocated once.
//!
//! Decay is lazy: a cell keeps its log-odds and the time of its last evidence and is
//! read as `l · exp(−age / decay)`. A cell never seen is unknown, not free.
//!
//! The threat: every occupied cell that the path can reach within the horizon is
//! judged by the collision model, and so is every unknown cell on a current reading's
//! arc at its range (something is there, and nothing says it is not here); the first
//! by `collision.rank` is the threat. Its sensor is the one whose reading last raised
//! the cell (for an arc point, the reading's own); its stamp is the time of the
//! newest reading the map has taken, since the map, not one reading, is the evidence,
//! and its age is told by the decay.

pub mod clock;

use super::reading::Reading;
use super::threat::{Obstacle, ObstacleSet, Threat, outranks};
use crate::collision::{Assessment, SweptPath};
use crate::config::{Config, MAX_SENSORS_IN_RING, RankBy};
use nalgebra::{Isometry2, Point2};

/// No world cell: the storage slot has never held one.
const EMPTY: i32 = i32::MIN;

/// One cell of the grid.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Cell {
    /// World cell this slot holds.
    ix: i32,
    iy: i32,
    /// Log-odds at `stamp_ns`.
    log_odds: f32,
    /// Time of the last evidence (ns).
    stamp_ns: u64,
    /// The sensor whose reading last raised the cell.
    sensor: u8,
    /// The reading that last touched the cell, so one reading counts once per cell.
    tag: u32,
}

const UNSEEN: Cell = Cell {
    ix: EMPTY,
    iy: EMPTY,
    log_odds: 0.0,
    stamp_ns: 0,
    sensor: 0,
    tag: 0,
};

/// The latest reading of one sensor, as the map placed it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Placed {
    range_m: f64,
    stamp_ns: u64,
    /// The sensor's pose in the odometry frame at the echo.
    pose: Isometry2<f64>,
}

/// The map's settings, from `[perception.map]`, `[sonar]` and `[collision]`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Params {
    resolution: f64,
    occupied: f64,
    free: f64,
    min: f32,
    max: f32,
    occupied_threshold: f32,
    free_threshold: f32,
    decay_ns: f64,
    band: f64,
    reliable_range: f64,
    range_half_weight: f64,
    half_angle: f64,
    min_range: f64,
    stale_after_ns: u64,
    rank: RankBy,
}

impl Params {
    fn of(config: &Config) -> Self {
        let m = &config.perception.map;
        let s = &config.sonar;
        Self {
            resolution: m.resolution,
            occupied: m.occupied_evidence,
            free: m.free_evidence,
            min: m.min_log_odds as f32,
            max: m.max_log_odds as f32,
            occupied_threshold: m.occupied_threshold as f32,
            free_threshold: m.free_threshold as f32,
            decay_ns: m.decay * 1e9,
            band: m.band,
            reliable_range: m.reliable_range.min(s.max_range),
            range_half_weight: m.range_half_weight,
            half_angle: s.half_angle(s.pattern),
            min_range: s.min_range,
            stale_after_ns: crate::time::secs_to_ns(config.perception.stale_after),
            rank: config.collision.rank,
        }
    }
}

/// A candidate threat: a point of the current base frame and what the path says.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    point: Point2<f64>,
    assessment: Assessment,
    sensor: u8,
}

/// The rolling evidence grid.
#[derive(Debug, Clone)]
pub struct EvidenceMap {
    params: Params,
    side: usize,
    half: i32,
    cells: Vec<Cell>,
    tag: u32,
    latest: [Option<Placed>; MAX_SENSORS_IN_RING],
    newest_ns: u64,
    /// The platform's cell at the last reading: the window's centre.
    centre: (i32, i32),
}

impl EvidenceMap {
    /// An empty (all unknown) map of a (validated) configuration.
    pub fn new(config: &Config) -> Self {
        let side = config.perception.map.cells_per_side();
        Self {
            params: Params::of(config),
            side,
            half: (side / 2) as i32,
            cells: vec![UNSEEN; side * side],
            tag: 0,
            latest: [None; MAX_SENSORS_IN_RING],
            newest_ns: 0,
            centre: (0, 0),
        }
    }

    /// Takes new settings (a reload); a new grid size or resolution starts a new map.
    pub fn reconfigure(&mut self, config: &Config) {
        let params = Params::of(config);
        let side = config.perception.map.cells_per_side();
        if side != self.side || params.resolution != self.params.resolution {
            *self = Self::new(config);
        } else {
            self.params = params;
        }
    }

    /// The world cell of a point of the odometry frame.
    fn cell_of(&self, p: Point2<f64>) -> (i32, i32) {
        let r = self.params.resolution;
        ((p.x / r).floor() as i32, (p.y / r).floor() as i32)
    }

    fn slot(&self, ix: i32, iy: i32) -> usize {
        let n = self.side as i32;
        (ix.rem_euclid(n) * n + iy.rem_euclid(n)) as usize
    }

    fn in_window(&self, centre: (i32, i32), ix: i32, iy: i32) -> bool {
        (ix - centre.0).abs() <= self.half && (iy - centre.1).abs() <= self.half
    }

    /// The cell holding world cell `(ix, iy)`, if it has been seen since it last
    /// scrolled in.
    fn get(&self, ix: i32, iy: i32) -> Option<&Cell> {
        let c = &self.cells[self.slot(ix, iy)];
        (c.ix == ix && c.iy == iy).then_some(c)
    }

    /// A cell's log-odds at `now_ns`, decayed towards unknown.
    fn log_odds_at(&self, c: &Cell, now_ns: u64) -> f32 {
        let age = now_ns.saturating_sub(c.stamp_ns) as f64;
        c.log_odds * (-age / self.params.decay_ns).exp() as f32
    }

    /// Log-odds of a point of the odometry frame at `now_ns`; 0 (unknown) if never seen.
    pub fn log_odds(&self, p: Point2<f64>, now_ns: u64) -> f32 {
        let (ix, iy) = self.cell_of(p);
        if !self.in_window(self.centre, ix, iy) {
            return 0.0;
        }
        self.get(ix, iy)
            .map_or(0.0, |c| self.log_odds_at(c, now_ns))
    }

    /// Takes one reading of `sensor`: range `range_m`, echo at `stamp_ns`, the sensor
    /// at `pose` (odometry frame) then; the window is centred on `platform` (odometry
    /// frame). A non-finite range is no evidence.
    pub fn insert(
        &mut self,
        sensor: u8,
        range_m: f64,
        stamp_ns: u64,
        pose: &Isometry2<f64>,
        platform: Point2<f64>,
    ) {
        let Some(slot) = usize::from(sensor)
            .checked_sub(1)
            .filter(|&i| i < MAX_SENSORS_IN_RING)
        else {
            return;
        };
        if !range_m.is_finite() {
            return;
        }
        let p = self.params;
        let r = range_m.max(p.min_range);
        let clear = r >= p.reliable_range;
        let (occupied_from, end) = if clear {
            (f64::INFINITY, p.reliable_range)
        } else {
            (r - p.band / 2.0, r + p.band / 2.0)
        };
        self.latest[slot] = Some(Placed {
            range_m: r,
            stamp_ns,
            pose: *pose,
        });
        self.newest_ns = self.newest_ns.max(stamp_ns);
        self.tag = self.tag.wrapping_add(1).max(1);
        let centre = self.cell_of(platform);
        self.centre = centre;
        let a = p.half_angle;
        let moved_in = !clear && self.arc_is_free(r, pose, stamp_ns);
        // From the band inwards, so a cell on the band takes the band's evidence.
        let step = p.resolution;
        let mut rho = end;
        while rho > 0.0 {
            let on_band = rho >= occupied_from;
            let w = 1.0 / (1.0 + (rho / p.range_half_weight).powi(2));
            let n = ((2.0 * a * rho / step).ceil() as usize).max(1) + 1;
            let d_theta = 2.0 * a / (n - 1) as f64;
            let (s0, c0) = (-a).sin_cos();
            let (sd, cd) = d_theta.sin_cos();
            let mut dir = (c0, s0);
            for k in 0..n {
                let theta = -a + d_theta * k as f64;
                let local = Point2::new(rho * dir.0, rho * dir.1);
                dir = (dir.0 * cd - dir.1 * sd, dir.0 * sd + dir.1 * cd);
                let u = theta / a;
                let gamma = 1.0 - u * u;
                if gamma <= 0.0 {
                    continue;
                }
                let delta = if on_band {
                    p.occupied * gamma * gamma * w
                } else {
                    p.free * gamma * w
                };
                let q = pose * local;
                let (ix, iy) = self.cell_of(q);
                if !self.in_window(centre, ix, iy) {
                    continue;
                }
                self.add(ix, iy, delta as f32, stamp_ns, sensor, moved_in && on_band);
            }
            rho -= step;
        }
    }

    /// Whether every point of the arc at range `r` of a sensor at `pose` inside the
    /// cone is free at `now_ns`.
    fn arc_is_free(&self, r: f64, pose: &Isometry2<f64>, now_ns: u64) -> bool {
        let a = self.params.half_angle;
        let n = ((2.0 * a * r / self.params.resolution).ceil() as usize).max(1) + 1;
        let d_theta = 2.0 * a / (n - 1) as f64;
        // The ends have no weight in the model; they are not part of the echo's arc.
        (1..n - 1).all(|k| {
            let theta = -a + d_theta * k as f64;
            let (s, c) = theta.sin_cos();
            self.log_odds(pose * Point2::new(r * c, r * s), now_ns) <= self.params.free_threshold
        })
    }

    /// Adds evidence to world cell `(ix, iy)`, once per reading; `unfree` first takes a
    /// free cell back to unknown.
    fn add(&mut self, ix: i32, iy: i32, delta: f32, stamp_ns: u64, sensor: u8, unfree: bool) {
        let slot = self.slot(ix, iy);
        let tag = self.tag;
        let (decay_ns, min, max) = (self.params.decay_ns, self.params.min, self.params.max);
        let c = &mut self.cells[slot];
        if c.ix != ix || c.iy != iy {
            *c = Cell { ix, iy, ..UNSEEN };
        }
        if c.tag == tag {
            return;
        }
        let age = stamp_ns.saturating_sub(c.stamp_ns) as f64;
        let mut decayed = c.log_odds * (-age / decay_ns).exp() as f32;
        if unfree {
            decayed = decayed.max(0.0);
        }
        c.log_odds = (decayed + delta).clamp(min, max);
        c.stamp_ns = c.stamp_ns.max(stamp_ns);
        c.tag = tag;
        if delta > 0.0 {
            c.sensor = sensor;
        }
    }

    /// Judges the map at `now_ns` with the platform at `pose` (odometry frame) against
    /// `path`: every occupied cell within `reach` of the platform (m) and every unknown
    /// point on a current reading's arc. Returns the threat; `out` holds the first
    /// candidate of each sensor afterwards.
    pub fn evaluate<P: SweptPath>(
        &self,
        path: &P,
        now_ns: u64,
        pose: &Isometry2<f64>,
        reach: f64,
        out: &mut ObstacleSet,
    ) -> Option<Threat> {
        let p = self.params;
        let to_base = pose.inverse();
        let centre = self.cell_of(Point2::from(pose.translation.vector));
        let k = if reach.is_finite() {
            ((reach / p.resolution).ceil() as i32 + 1).min(self.half)
        } else {
            self.half
        };
        let mut per_sensor: [Option<Candidate>; MAX_SENSORS_IN_RING] = [None; MAX_SENSORS_IN_RING];
        let mut consider = |c: Candidate| {
            let Some(slot) = usize::from(c.sensor)
                .checked_sub(1)
                .and_then(|i| per_sensor.get_mut(i))
            else {
                return;
            };
            if slot.is_none_or(|b| outranks(&c.assessment, &b.assessment, p.rank)) {
                *slot = Some(c);
            }
        };
        let r = p.resolution;
        for ix in centre.0 - k..=centre.0 + k {
            for iy in centre.1 - k..=centre.1 + k {
                let Some(c) = self.get(ix, iy) else {
                    continue;
                };
                if c.log_odds < p.occupied_threshold
                    || self.log_odds_at(c, now_ns) < p.occupied_threshold
                {
                    continue;
                }
                let q = Point2::new((f64::from(ix) + 0.5) * r, (f64::from(iy) + 0.5) * r);
                let point = to_base * q;
                let assessment = path.assess(point);
                if assessment.in_path {
                    consider(Candidate {
                        point,
                        assessment,
                        sensor: c.sensor,
                    });
                }
            }
        }
        // Unknown points on the current readings' arcs.
        for (i, placed) in self.latest.iter().enumerate() {
            let Some(pl) = placed else { continue };
            if now_ns.saturating_sub(pl.stamp_ns) > p.stale_after_ns
                || pl.range_m >= p.reliable_range
            {
                continue;
            }
            let a = p.half_angle;
            let n = ((2.0 * a * pl.range_m / (r / 2.0)).ceil() as usize).max(1) + 1;
            let d_theta = 2.0 * a / (n - 1) as f64;
            for k in 0..n {
                let theta = -a + d_theta * k as f64;
                let (s, c) = theta.sin_cos();
                let q = pl.pose * Point2::new(pl.range_m * c, pl.range_m * s);
                let l = self.log_odds(q, now_ns);
                if l <= p.free_threshold || l >= p.occupied_threshold {
                    continue;
                }
                let point = to_base * q;
                let assessment = path.assess(point);
                if assessment.in_path {
                    consider(Candidate {
                        point,
                        assessment,
                        sensor: i as u8 + 1,
                    });
                }
            }
        }
        out.clear();
        for (i, c) in per_sensor.iter().enumerate() {
            let Some(c) = c else { continue };
            let range_m = self.latest[i].map_or(0.0, |pl| pl.range_m);
            out.push(Obstacle {
                reading: Reading::new(c.sensor, range_m, self.newest_ns),
                point: c.point,
                assessment: c.assessment,
                touching: range_m <= p.min_range,
            });
        }
        out.threat(p.rank)
    }

    /// Writes the map as it reads at `now_ns` into `out` (SPEC §5.1, `<prefix>/map`):
    /// the window around the platform, cropped to the payload's 255 × 255 cells when
    /// it is larger, in the odometry frame with the platform at `platform` (its pose
    /// there), each cell as a percentage of occupancy or [`ipc_types::map::UNKNOWN`].
    /// Allocates nothing.
    pub fn export(
        &self,
        now_ns: u64,
        platform: &Isometry2<f64>,
        out: &mut ipc_types::map::MapSample,
    ) {
        use ipc_types::map::{MAX_MAP_CELLS, UNKNOWN};
        let max_side = (MAX_MAP_CELLS as f64).sqrt() as i32 - 1;
        let half = self.half.min(max_side / 2);
        let n = 2 * half + 1;
        let r = self.params.resolution;
        let (cx, cy) = self.centre;
        let percent = |l: f32| (100.0 / (1.0 + (-l).exp())).round().clamp(0.0, 100.0) as i8;
        out.stamp_ns = self.newest_ns;
        out.cols = n as u16;
        out.rows = n as u16;
        out.resolution_m = r as f32;
        out.origin_x_m = ((cx - half) as f64 * r) as f32;
        out.origin_y_m = ((cy - half) as f64 * r) as f32;
        out.pose_x_m = platform.translation.x as f32;
        out.pose_y_m = platform.translation.y as f32;
        out.pose_heading_rad = platform.rotation.angle() as f32;
        out.occupied_threshold = percent(self.params.occupied_threshold);
        let cells = out.cells.iter_mut();
        for (k, slot) in cells.enumerate() {
            let k = k as i32;
            if k >= n * n {
                *slot = UNKNOWN;
                continue;
            }
            let (ix, iy) = (cx - half + k % n, cy - half + k / n);
            *slot = match self.get(ix, iy) {
                Some(c) if c.log_odds != 0.0 => percent(self.log_odds_at(c, now_ns)),
                _ => UNKNOWN,
            };
        }
    }
}
