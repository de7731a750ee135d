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
//! Decay is lazy: a cell keeps its log-odds and the weight of its last evidence, which
//! tells its age, and is read as `l · exp(−age / decay)` while the sensors watch it
//! ([`decay`]: one multiplication per cell, one `exp` per reading); a cell that no
//! current reading has covered is unobserved, and fades at `unobserved_decay` instead
//! (by default the same), so that a thin post heard from afar and then carried into the
//! blind gap before the front corners can be kept there. A cell never seen is unknown,
//! not free.
//!
//! The cost per frame (SPEC §14: ≤ 250 µs for 12 readings) is kept down: the arcs'
//! directions and angle weights are tabled per point count ([`arcs`]); the decay costs
//! a multiplication per cell; a swept point's cell is found by one multiplication per
//! axis, counted from the window's corner (so the window test and the floor are one
//! range test and a truncation), and its storage slot from the window's centre without
//! a division; and the cells' log-odds lie apart from the rest, so the threat's scan
//! over the window reads a dense array of `f32` and looks further only at the cells
//! above the threshold.
//!
//! The threat: every occupied cell that the path can reach within the horizon is
//! judged by the collision model, and so is every unknown cell on a current reading's
//! arc at its range (something is there, and nothing says it is not here); the first
//! by `collision.rank` is the threat. Its sensor is the one whose reading last raised
//! the cell (for an arc point, the reading's own); its stamp is the time of the
//! newest reading the map has taken, since the map, not one reading, is the evidence,
//! and its age is told by the decay.

mod arcs;
pub mod clock;
mod decay;

use super::reading::Reading;
use super::threat::{Obstacle, ObstacleSet, Threat, outranks};
use crate::collision::{Assessment, SweptPath};
use crate::config::{Config, MAX_SENSORS_IN_RING, RankBy};
use arcs::{Arcs, SweepPoint};
use decay::{Decay, Look};
use nalgebra::{Isometry2, Point2};

/// No world cell: the storage slot has never held one.
const EMPTY: i32 = i32::MIN;

/// One cell of the grid but its log-odds (which lie in their own array, at the same
/// slot, as of its last evidence).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Cell {
    /// World cell this slot holds.
    ix: i32,
    iy: i32,
    /// The weight of the last evidence, which tells its age ([`decay`]).
    weight: f32,
    /// The sensor whose reading last raised the cell.
    sensor: u8,
    /// The reading that last touched the cell, so one reading counts once per cell.
    tag: u32,
}

const UNSEEN: Cell = Cell {
    ix: EMPTY,
    iy: EMPTY,
    weight: 0.0,
    sensor: 0,
    tag: 0,
};

/// The window around one centre cell, for slots without a division: a world cell
/// within `half` of the centre is at most one side away from the centre's slot.
#[derive(Debug, Clone, Copy)]
struct Window {
    centre: (i32, i32),
    /// The centre's storage row and column, `centre` modulo the side.
    home: (i32, i32),
    side: i32,
}

impl Window {
    fn new(centre: (i32, i32), side: usize) -> Self {
        let n = side as i32;
        Self {
            centre,
            home: (centre.0.rem_euclid(n), centre.1.rem_euclid(n)),
            side: n,
        }
    }

    /// `centre + d` modulo the side, for |d| ≤ half.
    fn wrap(&self, home: i32, d: i32) -> usize {
        let v = home + d;
        let v = if v < 0 {
            v + self.side
        } else if v >= self.side {
            v - self.side
        } else {
            v
        };
        v as usize
    }

    /// The storage slot of world cell `(ix, iy)` within `half` of the centre: the same
    /// as [`EvidenceMap::slot`].
    fn slot(&self, ix: i32, iy: i32) -> usize {
        self.wrap(self.home.0, ix - self.centre.0) * self.side as usize
            + self.wrap(self.home.1, iy - self.centre.1)
    }
}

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
    /// 1 / `resolution`: cells per metre.
    per_metre: f64,
    occupied: f64,
    free: f64,
    min: f32,
    max: f32,
    occupied_threshold: f32,
    free_threshold: f32,
    decay_ns: f64,
    /// How long a watched cell can go untouched, and the decay once it is unobserved
    /// ([`decay`]).
    watch_ns: u64,
    unobserved_decay_ns: f64,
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
            per_metre: 1.0 / m.resolution,
            occupied: m.occupied_evidence,
            free: m.free_evidence,
            min: m.min_log_odds as f32,
            max: m.max_log_odds as f32,
            occupied_threshold: m.occupied_threshold as f32,
            free_threshold: m.free_threshold as f32,
            decay_ns: m.decay * 1e9,
            watch_ns: crate::time::secs_to_ns(config.perception.stale_after),
            unobserved_decay_ns: m.unobserved_decay.unwrap_or(m.decay) * 1e9,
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

/// The half-angle and the largest point counts of the arcs the map takes: swept ones
/// out to the reliable range plus half the band (an echo's band ends there), at the
/// resolution; looked-at ones out to the reliable range at half the resolution. One
/// more of each, against rounding.
fn arc_sizes(p: &Params) -> (f64, usize, usize) {
    let a = p.half_angle;
    let points = |rho: f64, step: f64| ((2.0 * a * rho / step).ceil().max(1.0) as usize) + 2;
    (
        a,
        points(p.reliable_range + p.band / 2.0, p.resolution),
        points(p.reliable_range, p.resolution / 2.0),
    )
}

/// `x.floor() as i32`, without the call to libm's `floor` that the baseline x86-64
/// target makes of it (no SSE4.1 rounding instruction): truncate, and step down when
/// that rounded up. Saturating, and 0 for NaN, as the cast is.
fn floor_i32(x: f64) -> i32 {
    let t = x as i32;
    if f64::from(t) > x {
        t.saturating_sub(1)
    } else {
        t
    }
}

/// The tabled arcs of a map's settings.
fn arcs_of(p: &Params) -> Arcs {
    let (a, sweep, direct) = arc_sizes(p);
    Arcs::new(a, sweep, direct)
}

/// The rolling evidence grid.
#[derive(Debug, Clone)]
pub struct EvidenceMap {
    params: Params,
    side: usize,
    half: i32,
    cells: Vec<Cell>,
    /// Each slot's log-odds as of its cell's last evidence.
    odds: Vec<f32>,
    tag: u32,
    arcs: Arcs,
    decay: Decay,
    /// Where an arc beyond the tables is swept (kept, so it is allocated once).
    spare_arc: Vec<SweepPoint>,
    latest: [Option<Placed>; MAX_SENSORS_IN_RING],
    newest_ns: u64,
    /// The platform's cell at the last reading: the window's centre.
    centre: (i32, i32),
}

impl EvidenceMap {
    /// An empty (all unknown) map of a (validated) configuration.
    pub fn new(config: &Config) -> Self {
        let side = config.perception.map.cells_per_side();
        let params = Params::of(config);
        Self {
            params,
            side,
            half: (side / 2) as i32,
            cells: vec![UNSEEN; side * side],
            odds: vec![0.0; side * side],
            tag: 0,
            arcs: arcs_of(&params),
            decay: Decay::new(params.decay_ns, params.watch_ns, params.unobserved_decay_ns),
            spare_arc: Vec::new(),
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
            if arc_sizes(&params) != arc_sizes(&self.params) {
                self.arcs = arcs_of(&params);
            }
            if params.decay_ns != self.decay.decay_ns() {
                self.decay.retime(
                    params.decay_ns,
                    self.newest_ns,
                    self.cells.iter_mut().map(|c| &mut c.weight),
                );
            }
            self.decay
                .set_unobserved(params.watch_ns, params.unobserved_decay_ns);
            self.params = params;
        }
    }

    /// The world cell of a point of the odometry frame.
    fn cell_of(&self, p: Point2<f64>) -> (i32, i32) {
        let k = self.params.per_metre;
        (floor_i32(p.x * k), floor_i32(p.y * k))
    }

    fn slot(&self, ix: i32, iy: i32) -> usize {
        let n = self.side as i32;
        (ix.rem_euclid(n) * n + iy.rem_euclid(n)) as usize
    }

    fn in_window(&self, centre: (i32, i32), ix: i32, iy: i32) -> bool {
        (ix - centre.0).abs() <= self.half && (iy - centre.1).abs() <= self.half
    }

    /// The slot holding world cell `(ix, iy)`, if it has been seen since it last
    /// scrolled in.
    fn get(&self, ix: i32, iy: i32) -> Option<usize> {
        let slot = self.slot(ix, iy);
        let c = &self.cells[slot];
        (c.ix == ix && c.iy == iy).then_some(slot)
    }

    /// A slot's log-odds at `now_ns`, decayed towards unknown.
    fn log_odds_at(&self, slot: usize, now_ns: u64) -> f32 {
        self.decay
            .look(now_ns)
            .apply(self.odds[slot], self.cells[slot].weight)
    }

    /// Log-odds of a point of the odometry frame at `now_ns`; 0 (unknown) if never seen.
    pub fn log_odds(&self, p: Point2<f64>, now_ns: u64) -> f32 {
        let (ix, iy) = self.cell_of(p);
        if !self.in_window(self.centre, ix, iy) {
            return 0.0;
        }
        self.get(ix, iy)
            .map_or(0.0, |slot| self.log_odds_at(slot, now_ns))
    }

    /// [`Self::log_odds`] in `window` (the window around [`Self::centre`]), with the
    /// decay as seen then.
    fn log_odds_in(&self, window: &Window, p: Point2<f64>, look: Look) -> f32 {
        let (ix, iy) = self.cell_of(p);
        if !self.in_window(window.centre, ix, iy) {
            return 0.0;
        }
        let slot = window.slot(ix, iy);
        let c = &self.cells[slot];
        if c.ix != ix || c.iy != iy {
            return 0.0;
        }
        look.apply(self.odds[slot], c.weight)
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
        let window = Window::new(centre, self.side);
        // The window's first cell, and its side, as floats: the sweep's cells are
        // found relative to it.
        let corner = (
            f64::from(centre.0 - self.half),
            f64::from(centre.1 - self.half),
        );
        let span = f64::from(2 * self.half + 1);
        let a = p.half_angle;
        self.decay
            .rebase(stamp_ns, self.cells.iter_mut().map(|c| &mut c.weight));
        let weight = self.decay.weight(stamp_ns);
        let look = self.decay.look(stamp_ns);
        let moved_in = !clear && self.arc_is_free(&window, r, pose, look);
        // From the band inwards, so a cell on the band takes the band's evidence.
        let step = p.resolution;
        // Both are only read below, while the cells are written.
        let mut spare = std::mem::take(&mut self.spare_arc);
        let arcs = std::mem::take(&mut self.arcs);
        let mut rho = end;
        while rho > 0.0 {
            let on_band = rho >= occupied_from;
            let w = 1.0 / (1.0 + (rho / p.range_half_weight).powi(2));
            let n = ((2.0 * a * rho / step).ceil() as usize).max(1) + 1;
            let arc = match arcs.sweep(n) {
                Some(arc) => arc,
                None => {
                    spare.clear();
                    arcs::sweep_into(a, n, &mut spare);
                    &spare[..]
                }
            };
            for point in arc {
                let gamma = point.gamma;
                if gamma <= 0.0 {
                    continue;
                }
                let local = Point2::new(rho * point.dir.0, rho * point.dir.1);
                let delta = if on_band {
                    p.occupied * gamma * gamma * w
                } else {
                    p.free * gamma * w
                };
                let q = pose * local;
                // The cell counted from the window's corner: in the window iff both
                // lie in [0, span) (a NaN in neither), and then truncation is the floor.
                let u = (q.x * p.per_metre - corner.0, q.y * p.per_metre - corner.1);
                if !(u.0 >= 0.0 && u.0 < span && u.1 >= 0.0 && u.1 < span) {
                    continue;
                }
                let (ix, iy) = (
                    u.0 as i32 + centre.0 - self.half,
                    u.1 as i32 + centre.1 - self.half,
                );
                let slot = window.slot(ix, iy);
                self.add(
                    slot,
                    (ix, iy),
                    delta as f32,
                    (weight, look),
                    sensor,
                    moved_in && on_band,
                );
            }
            rho -= step;
        }
        self.arcs = arcs;
        self.spare_arc = spare;
    }

    /// Whether every point of the arc at range `r` of a sensor at `pose` inside the
    /// cone is free, as the decay is seen in `look`; `window` is the one around
    /// [`Self::centre`].
    fn arc_is_free(&self, window: &Window, r: f64, pose: &Isometry2<f64>, look: Look) -> bool {
        let a = self.params.half_angle;
        let n = ((2.0 * a * r / self.params.resolution).ceil() as usize).max(1) + 1;
        // The ends have no weight in the model; they are not part of the echo's arc.
        (1..n - 1).all(|k| {
            let (s, c) = self.arcs.direct(n, k);
            self.log_odds_in(window, pose * Point2::new(r * c, r * s), look)
                <= self.params.free_threshold
        })
    }

    /// Adds evidence to world cell `(ix, iy)` at storage `slot`, once per reading: the
    /// reading's evidence `delta`, its weight and the decay as seen at its time; `unfree`
    /// first takes a free cell back to unknown.
    fn add(
        &mut self,
        slot: usize,
        (ix, iy): (i32, i32),
        delta: f32,
        (weight, look): (f32, Look),
        sensor: u8,
        unfree: bool,
    ) {
        let tag = self.tag;
        let (min, max) = (self.params.min, self.params.max);
        let c = &mut self.cells[slot];
        if c.ix != ix || c.iy != iy {
            *c = Cell { ix, iy, ..UNSEEN };
            self.odds[slot] = 0.0;
        }
        if c.tag == tag {
            return;
        }
        let mut decayed = look.apply(self.odds[slot], c.weight);
        if unfree {
            decayed = decayed.max(0.0);
        }
        self.odds[slot] = (decayed + delta).clamp(min, max);
        c.weight = c.weight.max(weight);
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
        &mut self,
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
        // A point of the odometry frame heard by `sensor`: kept if in the path and the
        // sensor's worst so far.
        let mut consider = |q: Point2<f64>, sensor: u8| {
            let point = to_base * q;
            let assessment = path.assess(point);
            if !assessment.in_path {
                return;
            }
            let Some(slot) = usize::from(sensor)
                .checked_sub(1)
                .and_then(|i| per_sensor.get_mut(i))
            else {
                return;
            };
            if slot.is_none_or(|b| outranks(&assessment, &b.assessment, p.rank)) {
                *slot = Some(Candidate {
                    point,
                    assessment,
                    sensor,
                });
            }
        };
        let r = p.resolution;
        // Row by row, over the dense log-odds; a cell is looked at only if its raw
        // log-odds reach the threshold (decay only lowers them), and only then is it
        // checked to be the world cell it should be.
        let scan = Window::new(centre, self.side);
        let look = self.decay.look(now_ns);
        let first_column = scan.wrap(scan.home.1, -k);
        let span = (2 * k + 1) as usize;
        // A row's slots from the first column wrap at the side: at most two runs,
        // each contiguous, of world columns from `centre.1 − k` on.
        let runs = [
            (
                centre.1 - k,
                first_column,
                (first_column + span).min(self.side),
            ),
            (
                centre.1 - k + (self.side - first_column) as i32,
                0,
                (first_column + span).saturating_sub(self.side),
            ),
        ];
        for ix in centre.0 - k..=centre.0 + k {
            let row = scan.wrap(scan.home.0, ix - centre.0) * self.side;
            for (iy0, from, to) in runs {
                for (j, &l) in self.odds[row + from..row + to].iter().enumerate() {
                    if l < p.occupied_threshold {
                        continue;
                    }
                    let (slot, iy) = (row + from + j, iy0 + j as i32);
                    let c = self.cells[slot];
                    if c.ix != ix || c.iy != iy {
                        continue;
                    }
                    if look.apply(l, c.weight) < p.occupied_threshold {
                        continue;
                    }
                    let q = Point2::new((f64::from(ix) + 0.5) * r, (f64::from(iy) + 0.5) * r);
                    consider(q, c.sensor);
                }
            }
        }
        // Unknown points on the current readings' arcs.
        let window = Window::new(self.centre, self.side);
        let latest = self.latest;
        for (i, placed) in latest.iter().enumerate() {
            let Some(pl) = *placed else { continue };
            if now_ns.saturating_sub(pl.stamp_ns) > p.stale_after_ns
                || pl.range_m >= p.reliable_range
            {
                continue;
            }
            let a = p.half_angle;
            let n = ((2.0 * a * pl.range_m / (r / 2.0)).ceil() as usize).max(1) + 1;
            for k in 0..n {
                let (s, c) = self.arcs.direct(n, k);
                let q = pl.pose * Point2::new(pl.range_m * c, pl.range_m * s);
                let l = self.log_odds_in(&window, q, look);
                if l <= p.free_threshold || l >= p.occupied_threshold {
                    continue;
                }
                consider(q, i as u8 + 1);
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
        let look = self.decay.look(now_ns);
        // Row by row (x fastest), each cell's slot found from the window's centre
        // without a division.
        let window = Window::new(self.centre, self.side);
        let (used, rest) = out.cells.split_at_mut((n * n) as usize);
        rest.fill(UNKNOWN);
        for (row, iy) in used.chunks_exact_mut(n as usize).zip(cy - half..) {
            for (cell, ix) in row.iter_mut().zip(cx - half..) {
                let s = window.slot(ix, iy);
                let c = &self.cells[s];
                *cell = if c.ix == ix && c.iy == iy && self.odds[s] != 0.0 {
                    percent(look.apply(self.odds[s], c.weight))
                } else {
                    UNKNOWN
                };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{EvidenceMap, floor_i32};
    use crate::config::Config;
    use nalgebra::{Isometry2, Point2};

    const S: u64 = 1_000_000_000;
    const MS: u64 = 1_000_000;

    /// A map of the shipped settings but `unobserved_decay` (s).
    fn map(unobserved_decay: f64) -> (EvidenceMap, Config) {
        let mut config = Config::default();
        config.perception.map.unobserved_decay = Some(unobserved_decay);
        (EvidenceMap::new(&config), config)
    }

    /// A sensor at the origin looking along +x hears an echo at 1.02 m five times, one
    /// ring (100 ms) apart; the last echo is at 400 ms.
    fn hear_post(m: &mut EvidenceMap) {
        let ahead = Isometry2::identity();
        for k in 0..5 {
            m.insert(1, 1.02, k * 100 * MS, &ahead, Point2::origin());
        }
    }

    /// A sensor at the origin looking along −x, away from the post, reading nothing,
    /// every 100 ms from `from_ns` to `to_ns`: the map goes on taking readings, none of
    /// whose cones covers the post.
    fn look_away(m: &mut EvidenceMap, from_ns: u64, to_ns: u64) {
        let behind = Isometry2::new(nalgebra::Vector2::zeros(), std::f64::consts::PI);
        let mut t = from_ns;
        while t <= to_ns {
            m.insert(2, 5.0, t, &behind, Point2::origin());
            t += 100 * MS;
        }
    }

    #[test]
    fn an_obstacle_no_cone_covers_is_not_forgotten() {
        let post = Point2::new(1.02, 0.0);
        let (mut m, config) = map(f64::INFINITY);
        let occupied = config.perception.map.occupied_threshold as f32;
        hear_post(&mut m);
        assert!(m.log_odds(post, 400 * MS) >= occupied);
        // Five decay times (10 s) later, no reading having covered it, it is still
        // occupied; with the plain decay it has long faded to unknown.
        look_away(&mut m, 500 * MS, 10_400 * MS);
        assert!(m.log_odds(post, 10_400 * MS) >= occupied);
        // A minute on, past a move of the decay's epoch, still.
        look_away(&mut m, 10_500 * MS, 70_400 * MS);
        assert!(m.log_odds(post, 70_400 * MS) >= occupied);
        let (mut plain, _) = map(config.perception.map.decay);
        hear_post(&mut plain);
        look_away(&mut plain, 500 * MS, 10_400 * MS);
        assert!(plain.log_odds(post, 10_400 * MS).abs() < 0.05);
    }

    #[test]
    fn an_unobserved_obstacle_fades_at_the_slow_rate() {
        let post = Point2::new(1.02, 0.0);
        let (mut m, config) = map(20.0);
        let occupied = config.perception.map.occupied_threshold as f32;
        hear_post(&mut m);
        let heard = m.log_odds(post, 400 * MS);
        // Watched for stale_after, then unobserved for 10 s at 20 s.
        let watch = config.perception.stale_after;
        let expected = heard * (-watch / 2.0 - 10.0 / 20.0).exp() as f32;
        let now = 400 * MS + crate::time::secs_to_ns(watch + 10.0);
        assert!((m.log_odds(post, now) - expected).abs() < 1e-4);
        assert!(m.log_odds(post, now) >= occupied);
    }

    #[test]
    fn a_remembered_obstacle_is_cleared_once_a_cone_reads_beyond_it() {
        let post = Point2::new(1.02, 0.0);
        let (mut m, config) = map(f64::INFINITY);
        let map_config = &config.perception.map;
        hear_post(&mut m);
        look_away(&mut m, 500 * MS, 10_400 * MS);
        // The cone looks at it again and hears nothing nearer than 3 m: free.
        let ahead = Isometry2::identity();
        for k in 0..10 {
            let t = 10_500 * MS + k * 100 * MS;
            m.insert(1, 3.0, t, &ahead, Point2::origin());
        }
        assert!(m.log_odds(post, 11_400 * MS) <= map_config.free_threshold as f32);
    }

    #[test]
    fn evidence_fades_as_exp_of_its_age_across_epochs_and_a_new_time_constant() {
        let mut config = Config::default();
        let tau = config.perception.map.decay;
        let mut map = EvidenceMap::new(&config);
        let ahead = Isometry2::identity();
        let origin = Point2::origin();
        let t0 = 5 * S;
        // An echo at 2 m on the axis: the band there is occupied.
        map.insert(1, 2.0, t0, &ahead, origin);
        let band = Point2::new(2.02, 0.0);
        let l0 = map.log_odds(band, t0);
        assert!(l0 > 0.5, "{l0}");
        let expect = |age_s: f64, tau: f64| l0 * (-age_s / tau).exp() as f32;
        for age in [0.5, 1.0, 3.0, 7.5] {
            let got = map.log_odds(band, t0 + (age * 1e9) as u64);
            assert!((got - expect(age, tau)).abs() < 1e-5, "{age} s: {got}");
        }
        // Evidence taken 55 s in, then a reading far from it 62 s in, which moves the
        // epoch (30 time constants): the evidence keeps its age.
        let mut map = EvidenceMap::new(&config);
        map.insert(1, 2.0, 55 * S, &ahead, origin);
        let l55 = map.log_odds(band, 55 * S);
        let behind = Isometry2::new(nalgebra::Vector2::new(0.0, 0.0), std::f64::consts::PI);
        map.insert(2, 1.0, 62 * S, &behind, origin);
        let got = map.log_odds(band, 63 * S);
        let want = l55 * (-8.0 / tau).exp() as f32;
        assert!((got / want - 1.0).abs() < 1e-4, "{got} against {want}");
        // A new time constant keeps every cell's age: 1 s old, now read with 4 s.
        let mut map = EvidenceMap::new(&config);
        map.insert(1, 2.0, t0, &ahead, origin);
        config.perception.map.decay = 4.0;
        map.reconfigure(&config);
        let got = map.log_odds(band, t0 + S);
        assert!((got - expect(1.0, 4.0)).abs() < 1e-5, "{got}");
    }

    #[test]
    fn floor_i32_is_the_floor_cast() {
        let special = [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.0,
            -1.0,
            -1e-300,
            2147483647.5,
            2147483648.0,
            -2147483648.0,
            -2147483648.5,
            -2147483649.0,
            1e300,
            -1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ];
        let mut x = 0x2545_f491_4f6c_dd1du64;
        let random = (0..100_000).map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x as i64 as f64) * 1e-15
        });
        for v in special.into_iter().chain(random) {
            assert_eq!(floor_i32(v), v.floor() as i32, "{v}");
        }
    }
}
