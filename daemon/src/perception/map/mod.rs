//! The evidence map (SPEC §5.1): a rolling log-odds grid around the platform, fed by
//! an inverse sonar model, decaying towards unknown, and judged cell by cell against
//! the collision model's path.
//!
//! One reading of a wide-beam sonar says: nothing nearer than r anywhere in the cone,
//! and something at r somewhere on the arc. Many readings from several poses and
//! sensors say where (Moravec & Elfes 1985; ROS's range_sensor_layer). Each reading
//! adds free evidence inside its cone up to the range and occupied evidence on a band
//! behind it (the range is the nearest echo: nothing is nearer, and the band's near
//! edge is the surface, not `band / 2` before it), weighted by the angle off the axis,
//! γ(θ) = 1 − (θ/half-angle)² (range_sensor_layer), and by the range,
//! 1 / (1 + (ρ/`range_half_weight`)²). The two cones differ: free space is vouched for
//! in `sonar.pattern`'s cone, where a modest target would have been heard, while the
//! echo may come from anywhere in the widest pattern, D's (`sonar.half_angle_d_deg`:
//! the datasheet's board, so a wall is heard that far off the axis); the band and the
//! arc span D's cone. The occupied evidence is weighted by γ² rather than γ: the echo
//! comes from one point of the arc, and a point at the cone's edge is heard only if
//! the target is big, where a neighbour's cone looks through it too. It is shared out
//! along the band by conflict resolution (`conflict`): a cell takes
//! (p / p_peak)^conflict of it, so an echo that a known obstacle explains does not
//! raise the rest of its arc. A reading at or beyond `reliable_range` clears its cone
//! out to that range. A reading at the sensor's floor (`sonar.min_range`: anything
//! nearer reads the same, 6 in on the MB1000) vouches for nothing nearer: its band
//! reaches back to the sensor, and it adds no free evidence.
//!
//! Only a big target is heard in the wide stripe, pattern D's cone beyond
//! `sonar.pattern`'s (the datasheet's board is heard out to 40°, a 3-inch dowel to 30°),
//! so an echo there tells of something big (`big_echoes`): the band cells it raises
//! from the stripe are marked [`BIG`]. A later reading whose stripe looks past a big
//! cell, short of its own range, would have heard it there, and adds free evidence to
//! it (`free · γ_D`, pattern D's angle weight); a cell raised only from near an axis,
//! where a thin post is heard, may hold a thin post the stripe cannot hear, and the
//! stripe leaves it. And something big does not hide in the blind gaps between the
//! cones, as a thin leg does: a big cell fades at the plain decay even when no reading
//! covers it, while an unobserved thin target is kept (`unobserved_decay`). So the
//! ghost of a person who has gone fades, and a chair leg carried into the gap before
//! the front corners stays.
//!
//! Nor is a cell located that only echoes from far off their axes raised: an echo
//! beyond pattern A's cone (`sonar.half_angle_a_deg`, where even a quarter-inch dowel
//! echoes) is one point of a wide arc, which its source may lie anywhere on. With
//! `off_axis_fades` such a cell is marked [`OFF_AXIS`], and fades at the plain decay
//! unobserved, as a big one does; an echo from within pattern A's cone clears the mark,
//! and so does free evidence that leaves the cell free. Every point around the ring is
//! within about half the sensors' spacing of some axis, so a post the platform nears
//! is heard near an axis before it falls into a blind gap, and is kept; the ghost a
//! person walking ahead left beside the path, heard 18° off a front sensor's axis,
//! no longer holds the platform for good.
//!
//! A target heard at some angle off an axis is at least big enough to be heard that far
//! off, and no more is known of its size (the datasheet's patterns: a quarter-inch
//! dowel within A's 10°, a 1-inch one within B's 15°, `sonar.pattern`'s cone, and D's
//! stripe for a board). With `heard_by_size` a cell keeps, in [`HEARD`], the widest of
//! those classes an echo raised it from since it last held no occupied evidence, and
//! while it is occupied, free evidence from a wider class of a cone passes it by: that
//! part of the cone could not have heard it. So a thin dowel near the edge of the
//! path, which leaves every pattern-A cone as the platform nears it, is not cleared by
//! the cones that still cover it and cannot hear it.
//!
//! An echo whose range has not changed while its sensor travelled `slide_distance`
//! slides along with the platform: a rough wall beside the path, heard at the edge of
//! a front sensor's cone. The points of its arc that the sensor was farther from, at
//! the oldest of those readings, than that range did not give the echo; they take
//! none of its occupied evidence and are not judged as unknown arc points ([`slide`]).
//!
//! An echo that a wall explains came from that wall: a straight surface along one of
//! the platform's axes, through the point at the echo's range along the direction of
//! its cone most nearly facing it (the foot of the perpendicular, or the cone's edge,
//! where a rough wall beside the path scatters a front sensor's ping back), which
//! another sensor's recent reading names too, within `wall_tolerance`. The points of
//! its arc farther from that wall than the tolerance take none of its occupied
//! evidence and are not judged as unknown arc points ([`walls`]): in a corridor, the
//! front sensors' arcs no longer cross the path ahead, standing or driving. With
//! `oblique_walls`, an echo no axis explains may be explained by a wall at any angle
//! that two other recent readings name too ([`walls::oblique`]).
//!
//! A smooth surface echoes only where its normal from the sensor lies in the beam
//! (SPEC §11.1), so a cone that meets it obliquely hears nothing through it, and its
//! free evidence would clear a wall the map had heard squarely. With `specular`, a
//! cell keeps the direction of the look that last raised it (its facing, in 256ths of
//! a turn), and while it is occupied, free evidence from a look more than pattern D's
//! half-angle away from that direction passes it by, as in Konolige's MURIEL (1997):
//! a look along about the same direction would have heard it, one from the side says
//! nothing of it.
//!
//! An unknown point of an echo's arc θ off the axis can only have echoed from a target
//! whose pattern reaches θ, which any sensor that sees it at most θ off its own axis,
//! and no farther away, would hear too. With `cross_check`, such a point that another
//! sensor's current reading looked past, short of its range by the band, is not
//! judged as an unknown arc point ([`lookouts`]): the ends of an arc, which curl back
//! beside the platform where no cone's free evidence reaches well, no longer stand on
//! a turn's path while the neighbour that looks straight through them reads far.
//!
//! An occupied cell is judged at its centre, but a reading knows better where its
//! surface is: nothing in its cone is nearer than its range. With `judge_at_range`, a
//! cell whose centre lies nearer to the sensor that raised it than that sensor's
//! current range, by at most half a cell (the range's arc crosses the cell), is judged
//! on the arc, along the ray through its centre ([`on_the_arc`]). A cell the arc
//! crosses behind its centre stays at the centre, so no cell is judged nearer than
//! before. Standing before a quarter-inch dowel, its cell had put it 2–5 cm short
//! along the path, 1.5 N at the exponential law's slope there.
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
//! (by default not at all), so that a thin post heard from afar and then carried into
//! the blind gap before the front corners is kept there; a [`BIG`] cell fades at the
//! plain decay, watched or not. A cell never seen is unknown, not free.
//!
//! The cost per frame (SPEC §14: ≤ 250 µs for 12 readings) is kept down: the arcs'
//! directions and angle weights are tabled per point count ([`arcs`]); the decay costs
//! a multiplication per cell; a swept point's cell is found by one multiplication per
//! axis, counted from the window's corner (so the window test and the floor are one
//! range test and a truncation), and its storage slot from two small tables of the
//! window's rows and columns, without a division; each ring's points are found first
//! and its cells updated after (a free sweep's, all its rings' points first, in one
//! update loop a reading), so many cells' loads are under way at once, and the
//! band's points are found once, for the conflict resolution's peak and its evidence
//! alike; the free rings and the band are found and updated each in a small loop of
//! its own ([`find_free`], [`add_free`], [`add_band`]), which keeps the pose, the
//! window and the decay in registers; the wide stripe's free evidence sweeps only the
//! arc's ends and reads a dense byte a cell, the cell's flags, before it touches the
//! cell (still, its points are a third more than the free cone's: 26 % more
//! instructions a frame, callgrind of `map_frames map 300`); a cell is 16 bytes on one
//! cache line (its world cell kept as a 32-bit key, its tag, sensor and bigness in one
//! word); the NaN-safe `min`, `max` and `clamp` give way to plain comparisons, and the
//! comparisons whose outcome is a coin toss to selects without a branch (the limits of
//! the log-odds, which two thirds of the updates reach; a cell's bigness, which picks
//! its decay); and the threat's scan reads the dense flags, eight cells at a time,
//! looks further only at those raised to the threshold, and lowers the ones it finds
//! faded, so that it does not look at them again until new evidence comes.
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
mod lookouts;
mod percent;
mod slide;
mod walls;

use super::reading::Reading;
use super::threat::{Obstacle, ObstacleSet, Threat, outranks};
use crate::collision::{Assessment, Bound, SweptPath};
use crate::config::{Config, MAX_SENSORS_IN_RING, RankBy};
use arcs::{Arcs, Evidence, SweepPoint};
use decay::{Decay, Look};
use nalgebra::{Isometry2, Point2};

/// [`Cell::mark`]'s low byte: the sensor, [`HEARD`], [`OFF_AXIS`] and [`BIG`].
const SENSOR_BITS: u32 = 8;
/// The reading tags run over the 16 bits of [`Cell::mark`] above its two low bytes
/// (the sensor's and the facing's, [`FACING_SHIFT`]); when they wrap, every cell's tag
/// is cleared, so a tag never meets its old self (every 65,535 readings: nine minutes
/// at the firmware's 120 readings a second).
const TAG_SHIFT: u32 = 16;
const TAG_MASK: u32 = u32::MAX >> TAG_SHIFT;
/// [`Cell::mark`]'s second byte: the direction, in 256ths of a turn of the odometry
/// frame, along which the reading that last raised the cell looked at it.
const FACING_SHIFT: u32 = SENSOR_BITS;
/// The low two bytes (the sensor, [`HEARD`], [`OFF_AXIS`], [`BIG`] and the facing): what
/// a reading's free evidence keeps of a mark.
const KEPT: u32 = (1 << TAG_SHIFT) - 1;
/// 256ths of a turn per radian.
const FACING_PER_RADIAN: f64 = 256.0 / std::f64::consts::TAU;

/// The bit of [`Cell::mark`] that says an echo heard from the wide stripe once raised
/// the cell: what is there is big, so a reading whose wide stripe looks past it clears
/// it, and it fades at the plain decay even unobserved (see the module's text). Sensor
/// ids are at most 12, in the bits below.
const BIG: u32 = 0x80;

/// The bit of [`Cell::mark`] that says every echo that raised the cell since it last
/// held no occupied evidence came from beyond pattern A's cone off its sensor's axis
/// (`off_axis_fades`): the cell is one point of wide arcs, not a target located near
/// an axis, so it fades at the plain decay even unobserved, as a [`BIG`] cell does.
/// An echo from within pattern A's cone clears it, and the cell is kept unobserved.
const OFF_AXIS: u32 = 0x40;

/// The bits of [`Cell::mark`] that hold the widest class of angle off its sensor's
/// axis at which an echo raised the cell since it last held no occupied evidence
/// (`heard_by_size`, [`heard_class`]): the target there is big enough to be heard that far
/// off an axis, and no more is known of its size. A look from a wider class does not
/// clear it: a cone that cannot hear a quarter-inch dowel says nothing of one.
const HEARD: u32 = 0x30;
const HEARD_SHIFT: u32 = 4;
/// The sensor's id in [`Cell::mark`] (at most 12).
const SENSOR_MASK: u32 = 0x0f;

/// [`EvidenceMap::flags`]: the cell's raw log-odds reach the occupied threshold.
const RAISED: u8 = 1;
/// [`EvidenceMap::flags`]: the cell is [`BIG`].
const IS_BIG: u8 = 2;
/// [`RAISED`] in each byte of a word of eight flags.
const RAISED_WORD: u64 = 0x0101_0101_0101_0101;

/// One cell of the grid, in 16 bytes aligned to 16, so a swept point reads and writes
/// one cache line.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(16))]
struct Cell {
    /// The log-odds as of the last evidence.
    odds: f32,
    /// The weight of the last evidence, which tells its age ([`decay`]).
    weight: f32,
    /// The world cell this slot holds, as [`key`]: its slot tells the world cell modulo
    /// the side, and the key the rest.
    key: u32,
    /// The tag of the reading that last touched the cell (so one reading counts once
    /// per cell) in the high 16 bits ([`TAG_SHIFT`]); the facing of the look that last
    /// raised it in bits 8–15 ([`FACING_SHIFT`]); the sensor whose reading last raised
    /// it (bits 0–3), [`HEARD`] (bits 4–5), [`OFF_AXIS`] (bit 6) and [`BIG`] (bit 7).
    mark: u32,
}

/// A slot that holds nothing: unknown, whichever world cell it is taken for (log-odds
/// and weight 0 read as unknown, tag 0 is no reading's), so it needs no key of its own.
const UNSEEN: Cell = Cell {
    odds: 0.0,
    weight: 0.0,
    key: 0,
    mark: 0,
};

/// The key of world cell `(ix, iy)`: the low 16 bits of each index. With the slot,
/// which is the index modulo the odd side `n`, it tells the index modulo `n · 2¹⁶`
/// (n and 2¹⁶ are coprime): two world cells share slot and key only if they lie a
/// multiple of `n · 2¹⁶` cells apart (527 km at the default 161 cells of 5 cm).
fn key(ix: i32, iy: i32) -> u32 {
    (ix as u32 & 0xffff) | (iy as u32) << 16
}

impl Cell {
    fn sensor(&self) -> u8 {
        (self.mark & SENSOR_MASK) as u8
    }

    /// The widest [`heard_class`] class an echo raised the cell from.
    fn heard(&self) -> u8 {
        ((self.mark & HEARD) >> HEARD_SHIFT) as u8
    }

    /// The log-odds decayed as seen in `look`: a [`BIG`] or [`OFF_AXIS`] cell at the
    /// plain decay, watched or not.
    #[inline(always)]
    fn decayed(&self, look: Look) -> f32 {
        look.apply_or_plain(self.odds, self.weight, self.mark & (BIG | OFF_AXIS) != 0)
    }
}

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

/// A reading of one sensor, as the map placed it (the latest per sensor, and the
/// recent ones [`slide`] keeps).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Placed {
    range_m: f64,
    stamp_ns: u64,
    /// The sensor's pose in the odometry frame at the echo.
    pose: Isometry2<f64>,
}

/// A reading's free sweep, put off until [`EvidenceMap::settle`]: the ring it starts
/// at (the band's near edge), the sensor's pose and echo time, the reading's tag, and
/// the sensor's position in cells ([`add_free`]'s facings).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Unswept {
    rho: f64,
    pose: Isometry2<f64>,
    stamp_ns: u64,
    tag: u32,
    sensor_cells: (f64, f64),
}

/// How many readings' free sweeps may wait for [`EvidenceMap::settle`]: two frames of
/// the whole ring. The next reading settles them first.
const MAX_UNSWEPT: usize = 2 * MAX_SENSORS_IN_RING;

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
    /// The widest cone an echo can come from, pattern D's: the band and the arc span it.
    echo_half_angle: f64,
    /// How sharply an echo's occupied evidence goes to the likeliest cells of its band.
    conflict: Conflict,
    /// Whether an echo from the wide stripe marks its cells [`BIG`] (`big_echoes`), and
    /// the angle weight in the echo's cone at the free cone's edge: a point of the
    /// echo's cone with a smaller positive one lies in the stripe.
    big_echoes: bool,
    stripe_gamma: f64,
    /// Pattern D's γ at pattern A's half-angle, with `off_axis_fades` (−∞ without):
    /// an echo from a point of a higher γ was heard within pattern A's cone.
    near_gamma: f64,
    /// The γ of the echo's arc (pattern D's) and of the free cone's arc at the edges of
    /// patterns A and B ([`heard_class`]); with `heard_by_size` off, the free cone's are −∞,
    /// so every free point is of the narrowest class and clears any cell.
    heard_echo: [f64; 2],
    heard_free: [f64; 2],
    /// The class of the wide stripe's free points: 3, or 0 with `heard_by_size` off.
    heard_stripe: u8,
    /// How far (in 256ths of a turn) a look may be from the way an occupied cell was
    /// heard for its free evidence to count there; 255 for every look.
    specular: u8,
    /// Whether an arc's unknown points that another sensor looked past are left out
    /// ([`lookouts`]).
    cross_check: bool,
    /// Whether an occupied cell the current reading of its sensor crosses is judged on
    /// that reading's arc ([`on_the_arc`]).
    judge_at_range: bool,
    min_range: f64,
    stale_after_ns: u64,
    rank: RankBy,
    slide: slide::Settings,
    walls: walls::Settings,
}

impl Params {
    /// Whether an echo from beyond pattern A's cone marks its cells [`OFF_AXIS`].
    fn off_axis_fades(&self) -> bool {
        self.near_gamma > f64::NEG_INFINITY
    }

    /// Whether a reading of `range_m` is at the sensor's floor, `sonar.min_range`:
    /// anything nearer reads the same.
    fn at_floor(&self, range_m: f64) -> bool {
        super::reading::at_floor(range_m, self.min_range)
    }

    /// Whether `placed` is a current echo at `now_ns`: not older than
    /// `perception.stale_after`, and short of `reliable_range` (a reading there heard
    /// nothing).
    fn is_current_echo(&self, placed: &Placed, now_ns: u64) -> bool {
        now_ns.saturating_sub(placed.stamp_ns) <= self.stale_after_ns
            && placed.range_m < self.reliable_range
    }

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
            unobserved_decay_ns: m.unobserved_decay * 1e9,
            band: m.band,
            reliable_range: m.reliable_range.min(s.max_range),
            range_half_weight: m.range_half_weight,
            half_angle: s.half_angle(s.pattern),
            echo_half_angle: s.half_angle_d_deg.to_radians(),
            conflict: Conflict::of(m.conflict),
            big_echoes: m.big_echoes,
            stripe_gamma: {
                let u = s.half_angle(s.pattern) / s.half_angle_d_deg.to_radians();
                1.0 - u * u
            },
            heard_echo: {
                let g = |deg: f64| 1.0 - (deg / s.half_angle_d_deg).powi(2);
                [g(s.half_angle_a_deg), g(s.half_angle_b_deg)]
            },
            heard_free: if m.heard_by_size {
                let c = s.half_angle(s.pattern).to_degrees();
                let g = |deg: f64| 1.0 - (deg / c).powi(2);
                [g(s.half_angle_a_deg), g(s.half_angle_b_deg)]
            } else {
                [f64::NEG_INFINITY; 2]
            },
            heard_stripe: if m.heard_by_size { 3 } else { 0 },
            near_gamma: if m.off_axis_fades {
                let u = s.half_angle_a_deg / s.half_angle_d_deg;
                1.0 - u * u
            } else {
                f64::NEG_INFINITY
            },
            // 255 (more than any two facings are apart, 128): every look clears.
            specular: if m.specular {
                (s.half_angle_d_deg.to_radians() * FACING_PER_RADIAN) as u8
            } else {
                u8::MAX
            },
            cross_check: m.cross_check,
            judge_at_range: m.judge_at_range,
            min_range: s.min_range,
            stale_after_ns: crate::time::secs_to_ns(config.perception.stale_after),
            rank: config.collision.rank,
            slide: slide::Settings {
                distance: m.slide_distance,
                tolerance: m.slide_tolerance,
                window_ns: crate::time::secs_to_ns(m.slide_window),
                cos_half_angle: s.half_angle_d_deg.to_radians().cos(),
                min_range: s.min_range,
            },
            walls: walls::Settings {
                tolerance: m.wall_tolerance,
                cos_half_angle: s.half_angle_d_deg.to_radians().cos(),
                sin_half_angle: s.half_angle_d_deg.to_radians().sin(),
                window_ns: crate::time::secs_to_ns(config.perception.stale_after),
                min_range: s.min_range,
                reliable_range: m.reliable_range.min(s.max_range),
                oblique: m.oblique_walls,
            },
        }
    }
}

/// The window as a reading sweeps it: its first world cell, as an index pair and as
/// floats, its span in cells, the cells per metre, and its slot tables (the storage row
/// and column of each cell counted from the first), each `span` long.
#[derive(Debug, Clone, Copy)]
struct Sweep<'t> {
    first: (i32, i32),
    corner: (f64, f64),
    span: f64,
    per_metre: f64,
    rows: &'t [u32],
    columns: &'t [u32],
}

impl<'t> Sweep<'t> {
    /// The window of `span` cells a side whose first world cell is `first`.
    ///
    /// # Panics
    /// If a slot table is shorter than the span ([`Self::cell`] relies on it).
    fn new(
        first: (i32, i32),
        span: usize,
        per_metre: f64,
        (rows, columns): (&'t [u32], &'t [u32]),
    ) -> Self {
        assert!(
            rows.len() >= span && columns.len() >= span,
            "slot tables shorter than the window"
        );
        Self {
            first,
            corner: (f64::from(first.0), f64::from(first.1)),
            span: span as f64,
            per_metre,
            rows,
            columns,
        }
    }

    /// The storage slot and [`key`] of the cell of `q` (odometry frame), if the window
    /// holds it.
    #[inline(always)]
    fn cell(&self, q: Point2<f64>) -> Option<(usize, u32)> {
        self.counted(
            q.x * self.per_metre - self.corner.0,
            q.y * self.per_metre - self.corner.1,
        )
    }

    /// The ring of radius `rho` (m) of a sensor at `pose` (odometry frame), as a map
    /// from a direction off its beam axis to its cell: the rotation, the radius and the
    /// cells per metre in one matrix, so a point costs four products and four sums
    /// (against eight and six through the pose, the point and [`Self::cell`]; the
    /// cells differ only where a point lies within rounding of a cell's edge).
    fn ring(&self, pose: &Isometry2<f64>, rho: f64) -> RingCells<'_> {
        let k = rho * self.per_metre;
        let (re, im) = (pose.rotation.re, pose.rotation.im);
        RingCells {
            m: [
                [
                    re * k,
                    -im * k,
                    pose.translation.x * self.per_metre - self.corner.0,
                ],
                [
                    im * k,
                    re * k,
                    pose.translation.y * self.per_metre - self.corner.1,
                ],
            ],
            grid: self,
        }
    }

    /// The storage slot and [`key`] of the cell `u` (in cells from the window's
    /// corner), if the window holds it.
    #[inline(always)]
    fn counted(&self, u0: f64, u1: f64) -> Option<(usize, u32)> {
        // In the window iff both lie in [0, span) (a NaN in neither), and then
        // truncation is the floor.
        if !(u0 >= 0.0 && u0 < self.span && u1 >= 0.0 && u1 < self.span) {
            return None;
        }
        // SAFETY: both lie in [0, span), and span ≤ 801 fits an i32; the slot tables
        // are at least `span` long ([`Self::new`]), so the indices are in bounds.
        let (a0, a1) = unsafe { (u0.to_int_unchecked::<i32>(), u1.to_int_unchecked::<i32>()) };
        let slot = unsafe {
            self.rows.get_unchecked(a0 as usize) + self.columns.get_unchecked(a1 as usize)
        };
        Some((slot as usize, key(self.first.0 + a0, self.first.1 + a1)))
    }
}

/// One ring of a sweep as a map from a direction off the beam axis to the cell it
/// crosses ([`Sweep::ring`]).
#[derive(Debug, Clone, Copy)]
struct RingCells<'t> {
    /// Two rows: the sensor's rotation scaled by the ring's radius in cells, and (last
    /// column) the sensor's position in cells from the window's corner.
    m: [[f64; 3]; 2],
    grid: &'t Sweep<'t>,
}

impl RingCells<'_> {
    /// The storage slot and [`key`] of the cell the ring crosses in direction `dir`
    /// (cos θ, sin θ) off the beam axis, if the window holds it.
    #[inline(always)]
    fn cell(&self, dir: (f64, f64)) -> Option<(usize, u32)> {
        let [a, b] = self.m;
        self.grid.counted(
            a[0] * dir.0 + a[1] * dir.1 + a[2],
            b[0] * dir.0 + b[1] * dir.1 + b[2],
        )
    }
}

/// A swept point of one ring: its cell's storage slot and [`key`], and the evidence it
/// adds there.
#[derive(Debug, Clone, Copy)]
struct RingCell {
    slot: u32,
    key: u32,
    delta: f32,
    /// The point lies in the wide stripe: on the band, its echo marks the cell
    /// [`BIG`]; inside the cone, its free evidence goes only to a big cell.
    wide: bool,
    /// The point lies within pattern A's cone, or `off_axis_fades` is off: on the
    /// band, its echo clears the cell's [`OFF_AXIS`] (an echo from beyond it sets it
    /// on a cell that held no occupied evidence, and keeps it on one that did).
    near: bool,
    /// The direction the sensor looks at the point along ([`FACING_SHIFT`]).
    facing: u8,
    /// The point's class of angle off the sensor's axis ([`heard_class`]): on the band
    /// what the cell's [`HEARD`] widens to, inside the cone the widest it may clear.
    class: u8,
}

/// How a point on a reading's band takes its evidence.
#[derive(Debug, Clone, Copy, PartialEq)]
struct OnBand {
    /// Something moved in: a free cell is first taken back to unknown.
    unfree: bool,
    /// The conflict resolution's (1 + e^−l_peak, conflict), or none (every band cell
    /// alike).
    peak: Option<(f32, Conflict)>,
}

/// `perception.map.conflict`, as the band's evidence is shared out by it.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Conflict {
    /// 0: every band cell alike.
    Off,
    /// A whole power, taken by multiplications (the default, 4).
    Whole(u32),
    Power(f32),
}

impl Conflict {
    fn of(k: f64) -> Self {
        if k == 0.0 {
            Self::Off
        } else if k.fract() == 0.0 {
            Self::Whole(k as u32)
        } else {
            Self::Power(k as f32)
        }
    }

    /// `ratio` (in [0, 1]) to this power.
    fn share(self, ratio: f32) -> f32 {
        match self {
            Self::Off => 1.0,
            Self::Whole(k) => {
                let mut s = ratio;
                for _ in 1..k {
                    s *= ratio;
                }
                s
            }
            Self::Power(k) => ratio.powf(k),
        }
    }
}

/// The classes of angle off a sensor's axis by the MB1000's beam patterns (datasheet):
/// 0 within pattern A's cone (a quarter-inch dowel is heard there), 1 within B's, 2
/// within the free cone's (`sonar.pattern`), 3 in the wide stripe beyond it. A point
/// of an arc of γ `gamma` is of the class of the first of `edges` (the γ of A's and
/// B's edges on that arc) it reaches, else `beyond`.
#[inline(always)]
fn heard_class(gamma: f64, edges: [f64; 2], stripe_gamma: f64) -> u8 {
    if gamma >= edges[0] {
        0
    } else if gamma >= edges[1] {
        1
    } else if gamma >= stripe_gamma {
        2
    } else {
        3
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
/// out to the reliable range plus the band (an echo's band ends there), at the
/// resolution; looked-at ones out to the reliable range at half the resolution, for a
/// cone of half-angle `a` (the free cone's or the echo's). One more of each, against
/// rounding.
fn arc_sizes(p: &Params, a: f64) -> (f64, usize, usize) {
    let points = |rho: f64, step: f64| ((2.0 * a * rho / step).ceil().max(1.0) as usize) + 2;
    (
        a,
        points(p.reliable_range + p.band, p.resolution),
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

/// `x.ceil() as usize`, for every `x` (NaN and below 0 give 0, as the cast does), without
/// the call to libm's `ceil` (see [`floor_i32`]): twice for every ring a reading sweeps.
fn ceil_usize(x: f64) -> usize {
    let t = x as usize;
    // Without a branch: whether the truncation fell short is as likely as not.
    t.saturating_add(usize::from((t as f64) < x))
}

/// The points of an arc of radius `rho` over a cone of half-angle `a`, one about every
/// `step` along it, ends included.
fn arc_points(a: f64, rho: f64, step: f64) -> usize {
    ceil_usize(2.0 * a * rho / step).max(1) + 1
}

/// The evidence of a map's settings, which its swept arcs weigh.
fn evidence_of(p: &Params) -> Evidence {
    Evidence {
        free: p.free,
        occupied: p.occupied,
    }
}

/// Room for the most points a reading sweeps at once: the longest band's (its rings,
/// one a cell apart, over the echo's cone, at the longest tabled arc), or the longest
/// free sweep's, whose rings [`EvidenceMap::settle`] finds all before it updates any:
/// from `reliable_range` in, the free cone's arc and, with `big_echoes`, at most the
/// whole echo arc for the stripe's two sides.
fn ring_capacity(p: &Params) -> usize {
    let rings = (p.band / p.resolution).ceil() as usize + 2;
    let band = rings
        * arc_sizes(p, p.echo_half_angle)
            .1
            .max(arc_sizes(p, p.half_angle).1);
    let mut free = 0;
    let mut rho = p.reliable_range;
    while rho > 0.0 {
        free += arc_points(p.half_angle, rho, p.resolution);
        if p.big_echoes {
            free += arc_points(p.echo_half_angle, rho, p.resolution);
        }
        rho -= p.resolution;
    }
    band.max(free)
}

/// The tabled arcs of a map's settings.
fn arcs_of(p: &Params, a: f64) -> Arcs {
    let (a, sweep, direct) = arc_sizes(p, a);
    Arcs::new(a, evidence_of(p), sweep, direct)
}

/// `l` within `[min, max]` (`min` < `max`, `l` never NaN), as two selects the compiler
/// makes `maxss` and `minss` of. Two thirds of the swept points end at a limit, so the
/// branches of a chained `if` were mispredicted about as often as not.
#[inline(always)]
fn clamp_log_odds(l: f32, min: f32, max: f32) -> f32 {
    let above_min = if l > min { l } else { min };
    if above_min < max { above_min } else { max }
}

/// Adds a ring's evidence point by point, in order, once per reading of tag `tag` per
/// cell, and not to a cell that one of the `later` readings tagged after it (those
/// whose bands were taken before this free sweep, [`EvidenceMap::settle`]; 0 for a
/// band): `evidence` takes a point and what its slot holds for the point's world cell
/// (its cell, or an unknown one if the slot holds another world cell or none) and
/// gives the cell's new log-odds and mark, or nothing to leave it; the cell keeps the
/// newer of `weight` and its own weight, and its flags follow (raised at
/// `occupied_threshold`). The loop of [`add_band`] and [`add_free`], inlined into
/// each. (Plain comparisons rather than `max`, which guards against NaN at a price on
/// every point: neither the log-odds nor the weights are ever NaN.)
#[inline(always)]
fn update_ring(
    ring: &[RingCell],
    (tag, later, weight, occupied_threshold): (u32, u32, f32, f32),
    (cells, flags): (&mut [Cell], &mut [u8]),
    mut evidence: impl FnMut(&RingCell, Cell) -> Option<(f32, u32)>,
) {
    // As long as the cells, so a slot within the cells is within the flags: one bounds
    // check a point, not two.
    let flags = &mut flags[..cells.len()];
    for point in ring {
        let slot = point.slot as usize;
        let c = &mut cells[slot];
        let held = if c.key == point.key {
            *c
        } else {
            Cell {
                key: point.key,
                ..UNSEEN
            }
        };
        // This reading's, or a later one's: its tag at most `later` past `tag`.
        if (held.mark >> TAG_SHIFT).wrapping_sub(tag) & TAG_MASK <= later {
            continue;
        }
        let Some((odds, mark)) = evidence(point, held) else {
            continue;
        };
        *c = Cell {
            key: held.key,
            odds,
            weight: if weight > held.weight {
                weight
            } else {
                held.weight
            },
            mark,
        };
        flags[slot] =
            u8::from(odds >= occupied_threshold) | if mark & BIG != 0 { IS_BIG } else { 0 };
    }
}

/// Adds the evidence of a reading's band, point by point in order, once per reading
/// of tag `tag` per cell, with the reading's weight and the decay as seen at its time
/// (`decay`); `band` says how ([`OnBand`]). A point with occupied evidence marks its
/// cell with `sensor`, and [`BIG`] if it lies in the wide stripe. Its own loop, apart
/// from [`EvidenceMap::insert`]'s (as [`add_free`]).
#[inline(never)]
fn add_band(
    ring: &[RingCell],
    (tag, sensor): (u32, u8),
    (weight, look): (f32, Look),
    p: &Params,
    OnBand { unfree, peak }: OnBand,
    cells_and_flags: (&mut [Cell], &mut [u8]),
) {
    let limits = (tag, 0, weight, p.occupied_threshold);
    update_ring(ring, limits, cells_and_flags, |point, held| {
        let mut decayed = held.decayed(look);
        if unfree && decayed < 0.0 {
            decayed = 0.0;
        }
        let delta = match peak {
            // p / p_peak = (1 + e^−l_peak) / (1 + e^−l), at most 1.
            Some((norm, k)) => {
                // An unknown cell's 1 + e^−0 is 2, exactly, without the `exp`.
                let ratio = norm
                    / if decayed == 0.0 {
                        2.0
                    } else {
                        1.0 + (-decayed).exp()
                    };
                point.delta * k.share(if ratio < 1.0 { ratio } else { 1.0 })
            }
            None => point.delta,
        };
        let mark = tag << TAG_SHIFT
            | if delta > 0.0 {
                u32::from(point.facing) << FACING_SHIFT
                    | u32::from(sensor)
                    | if point.wide { BIG } else { held.mark & BIG }
                    | if point.near {
                        0
                    } else if decayed > 0.0 {
                        held.mark & OFF_AXIS
                    } else {
                        OFF_AXIS
                    }
                    | u32::from(if decayed > 0.0 {
                        held.heard().max(point.class)
                    } else {
                        point.class
                    }) << HEARD_SHIFT
            } else {
                held.mark & KEPT
            };
        Some((clamp_log_odds(decayed + delta, p.min, p.max), mark))
    });
}

/// The facings of an arc's points, in 256ths of a turn as 8.24 fixed point (so a whole
/// turn is 2³², and adding wraps as the angle does): the first's and the step to the
/// next, for an arc of `n` points over a cone of half-angle `a` of a sensor heading
/// `heading` (in 256ths of a turn, at least `a`'s, so the first is not negative).
fn facings(heading: f64, a: f64, n: usize) -> (u32, u32) {
    let step = 2.0 * a / (n - 1) as f64 * FACING_PER_RADIAN;
    let first = heading - a * FACING_PER_RADIAN;
    let fixed = |x: f64| (x * (1u64 << 24) as f64) as u64 as u32;
    (fixed(first), fixed(step))
}

/// The facing (in 256ths of a turn) of a look from `from`, a sensor's position in the
/// odometry frame in cells, at the centre of the world cell of [`key`] `key`, which
/// lies within 32,767 cells of it.
fn facing_of(key: u32, from: (f64, f64)) -> u8 {
    let base = (floor_i32(from.0), floor_i32(from.1));
    // The key holds the low 16 bits of each index: the difference from the sensor's
    // cell, taken in 16 bits, is the whole of it.
    let dx = f64::from((key as u16).wrapping_sub(base.0 as u16) as i16) + 0.5
        - (from.0 - f64::from(base.0));
    let dy = f64::from(((key >> 16) as u16).wrapping_sub(base.1 as u16) as i16) + 0.5
        - (from.1 - f64::from(base.1));
    (dy.atan2(dx) * FACING_PER_RADIAN + 1024.0) as i32 as u8
}

/// How far apart (in 256ths of a turn, at most 128) `facing` is from the facing in
/// `mark`.
#[inline(always)]
fn apart(facing: u8, mark: u32) -> u8 {
    (facing.wrapping_sub((mark >> FACING_SHIFT) as u8) as i8).unsigned_abs()
}

/// Finds the cells of one free ring's points, in the order of `arc`: the ring at
/// radius `rho` of a sensor at `pose`, its evidence weighed by `w` (the range's), in
/// the window `grid`, appended to `ring`. In the free cone (`STRIPE` false) every point
/// with weight (the cone's edges, γ ≤ 0, carry nothing); in the wide stripe (`STRIPE`
/// true) only the points of positive weight below `edge_gamma` (γ at the free cone's
/// edge) whose cell is [`BIG`] in `flags`, marked `wide`. Apart from
/// [`EvidenceMap::insert`]'s other loops, so its loop keeps the ring's map to cells
/// ([`Sweep::ring`]) in registers, and one copy for each kind of ring, so neither tests
/// the other's conditions; it writes into the ring's reserved room, without a
/// capacity check per point.
#[inline(never)]
fn find_free<const STRIPE: bool>(
    arc: &[SweepPoint],
    (rho, w): (f64, f64),
    pose: &Isometry2<f64>,
    grid: &Sweep,
    (flags, edge_gamma, heard): (&[u8], f64, ([f64; 2], u8)),
    ring: &mut Vec<RingCell>,
) {
    // The points that carry evidence: in the free cone every point of positive
    // weight, in a side of the stripe those below the free cone's edge too. γ rises
    // towards the axis, so they are one run of the arc (of a side, where it only
    // rises or only falls), found from its ends.
    let carries = |p: &SweepPoint| p.gamma > 0.0 && (!STRIPE || p.gamma < edge_gamma);
    let first = arc.iter().position(carries).unwrap_or(arc.len());
    let last = arc.iter().rposition(carries).map_or(first, |i| i + 1);
    let arc = &arc[first..last];
    debug_assert!(arc.iter().all(carries), "the carrying points are one run");
    ring.reserve(arc.len());
    let start = ring.len();
    let room = &mut ring.spare_capacity_mut()[..arc.len()];
    let mut found = 0;
    let to_cells = grid.ring(pose, rho);
    for point in arc {
        let Some((slot, key)) = to_cells.cell(point.dir) else {
            continue;
        };
        if STRIPE && flags[slot] & IS_BIG == 0 {
            continue;
        }
        let cell = RingCell {
            slot: slot as u32,
            key,
            // (free · γ) · w, as it always was (γ_D in the stripe).
            delta: (point.free * w) as f32,
            wide: STRIPE,
            // Free evidence keeps a cell's [`OFF_AXIS`] as it is.
            near: true,
            // Found only where it is needed, by [`add_free`].
            facing: 0,
            class: if STRIPE {
                heard.1
            } else {
                heard_class(point.gamma, heard.0, f64::NEG_INFINITY)
            },
        };
        // SAFETY: at most one cell per point, so `found` < `arc.len()`, the room's
        // length.
        unsafe { room.get_unchecked_mut(found) }.write(cell);
        found += 1;
    }
    // SAFETY: the first `found` cells of the room, just past the old length, are written.
    unsafe { ring.set_len(start + found) };
}

/// Adds one free ring's evidence (every `delta` < 0), what [`add_band`] does with
/// free evidence, once per reading of tag `tag` per cell and not to a cell that one of
/// the `later` readings' bands raised ([`update_ring`]); a point of the wide stripe
/// only to a [`BIG`] cell. Its own loop, specialised to free evidence: no cell gains
/// occupied evidence, is marked big or resolved, so its loop is shorter than [`add_band`]'s.
#[inline(never)]
fn add_free(
    ring: &[RingCell],
    (tag, later, from): (u32, u32, (f64, f64)),
    (weight, look): (f32, Look),
    p: &Params,
    cells_and_flags: (&mut [Cell], &mut [u8]),
) {
    let limits = (tag, later, weight, p.occupied_threshold);
    update_ring(ring, limits, cells_and_flags, |point, held| {
        if point.wide && held.mark & BIG == 0 {
            return None;
        }
        let decayed = held.decayed(look);
        // An obstacle seen from too far off the way it was heard: a smooth surface
        // there would not have echoed, so this look says nothing of it. (The look's
        // facing is found only here: few free points meet an occupied cell.)
        if decayed >= p.occupied_threshold
            && (point.class > held.heard()
                || p.specular < u8::MAX
                    && apart(facing_of(point.key, from), held.mark) > p.specular)
        {
            return None;
        }
        let odds = clamp_log_odds(decayed + point.delta, p.min, p.max);
        // Free evidence keeps the sensor, the bigness and the facing ([`add_band`]'s
        // `delta ≤ 0` case), and [`OFF_AXIS`] while occupied evidence is left: a cell
        // it takes to free or below was not left by echoes at all, and fades as free
        // evidence does, kept unobserved.
        let kept = if odds > 0.0 { KEPT } else { KEPT & !OFF_AXIS };
        Some((odds, tag << TAG_SHIFT | held.mark & kept))
    });
}

/// Where an occupied cell centred at `q` (odometry frame) is judged, for a sensor at
/// `pose` whose current reading is `range` and which raised the cell: on the reading's
/// arc, along the ray from the sensor through `q`, if `q` lies nearer than the range
/// by at most `half_cell` and within the cone of half-angle cosine `cos_half_angle`
/// (the arc crosses the cell in front of its centre); at `q` otherwise. Never nearer
/// to the sensor than `q`, and at most `half_cell` farther.
fn on_the_arc(
    q: Point2<f64>,
    pose: &Isometry2<f64>,
    range: f64,
    half_cell: f64,
    cos_half_angle: f64,
) -> Point2<f64> {
    let local = pose.inverse_transform_point(&q);
    let d = local.coords.norm();
    if d > 0.0 && d < range && range - d <= half_cell && local.x >= d * cos_half_angle {
        pose * Point2::from(local.coords * (range / d))
    } else {
        q
    }
}

/// The rolling evidence grid.
#[derive(Debug, Clone)]
pub struct EvidenceMap {
    params: Params,
    side: usize,
    half: i32,
    cells: Vec<Cell>,
    /// A byte a slot: [`RAISED`] where its raw log-odds reach the occupied threshold,
    /// cleared once the threat's scan finds that they have faded below it (what the
    /// scan reads, mostly zero, eight at a time), and [`IS_BIG`] where its cell is
    /// [`BIG`] (what the wide stripe's sweep reads before it touches a cell, as most
    /// cells it crosses are not big). One byte for both, so a swept point writes one
    /// line besides its cell's.
    flags: Vec<u8>,
    /// The time the map was last judged at.
    looked_ns: u64,
    /// Per row and column of the window, counted from its first cell: the storage
    /// row's first slot and the storage column (allocated once), for the window whose
    /// first cell is `tabled`.
    rows: Vec<u32>,
    columns: Vec<u32>,
    tabled: Option<(i32, i32)>,
    /// The tag of the reading being taken (1 ..= [`TAG_MASK`]).
    tag: u32,
    arcs: Arcs,
    /// The arcs of the echo's cone.
    echo_arcs: Arcs,
    decay: Decay,
    /// Where an arc beyond the tables is swept (kept, so it is allocated once).
    spare_arc: Vec<SweepPoint>,
    /// One free ring's swept points, or the band's (allocated once for the longest
    /// band; it grows only for an arc beyond the tables).
    ring: Vec<RingCell>,
    latest: [Option<Placed>; MAX_SENSORS_IN_RING],
    /// Each sensor's recent readings, for the echoes that slide along ([`slide`]);
    /// allocated once.
    tracks: Box<[slide::Track; MAX_SENSORS_IN_RING]>,
    /// The wall that explains each sensor's latest reading, if one does ([`walls`]).
    walls: [Option<walls::Wall>; MAX_SENSORS_IN_RING],
    /// The walls each sensor's latest reading names at any angle ([`walls::oblique`]).
    profiles: Box<walls::Profiles>,
    newest_ns: u64,
    /// The free sweeps put off by [`Self::insert_deferred`], oldest first: the first
    /// `n_unswept` are waiting (the rest are stale).
    unswept: [Unswept; MAX_UNSWEPT],
    n_unswept: usize,
    /// The platform's cell at the last reading: the window's centre.
    centre: (i32, i32),
    /// The log-odds as the export's percentages ([`percent`]).
    percent: percent::Percent,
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
            flags: vec![0; side * side],
            rows: vec![0; side],
            columns: vec![0; side],
            tabled: None,
            looked_ns: 0,
            tag: 0,
            arcs: arcs_of(&params, params.half_angle),
            echo_arcs: arcs_of(&params, params.echo_half_angle),
            decay: Decay::new(params.decay_ns, params.watch_ns, params.unobserved_decay_ns),
            spare_arc: Vec::new(),
            ring: Vec::with_capacity(ring_capacity(&params)),
            latest: [None; MAX_SENSORS_IN_RING],
            tracks: Box::new([slide::Track::default(); MAX_SENSORS_IN_RING]),
            walls: [None; MAX_SENSORS_IN_RING],
            profiles: Box::default(),
            newest_ns: 0,
            unswept: [Unswept {
                rho: 0.0,
                pose: Isometry2::identity(),
                stamp_ns: 0,
                tag: 0,
                sensor_cells: (0.0, 0.0),
            }; MAX_UNSWEPT],
            n_unswept: 0,
            centre: (0, 0),
            percent: percent::Percent::new(),
        }
    }

    /// Takes new settings (a reload); a new grid size or resolution starts a new map.
    pub fn reconfigure(&mut self, config: &Config) {
        // What was taken under the old settings is swept under them.
        self.settle();
        let params = Params::of(config);
        let side = config.perception.map.cells_per_side();
        if side != self.side || params.resolution != self.params.resolution {
            *self = Self::new(config);
        } else {
            if arc_sizes(&params, params.half_angle)
                != arc_sizes(&self.params, self.params.half_angle)
                || arc_sizes(&params, params.echo_half_angle)
                    != arc_sizes(&self.params, self.params.echo_half_angle)
                || evidence_of(&params) != evidence_of(&self.params)
            {
                self.arcs = arcs_of(&params, params.half_angle);
                self.echo_arcs = arcs_of(&params, params.echo_half_angle);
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
            if !params.off_axis_fades() {
                // No cell is off-axis any more: all are kept alike.
                for c in &mut self.cells {
                    c.mark &= !OFF_AXIS;
                }
            }
            if !params.big_echoes {
                // No cell is big any more: all fade alike.
                for c in &mut self.cells {
                    c.mark &= !BIG;
                }
                for f in &mut self.flags {
                    *f &= !IS_BIG;
                }
            }
            // Room for the new settings' longest sweep (nothing if it is there).
            self.ring.clear();
            self.ring.reserve(ring_capacity(&params));
            self.params = params;
            // A new threshold or a longer decay can raise what had faded.
            self.reraise();
        }
    }

    /// Sets every slot's [`RAISED`] from its raw log-odds.
    fn reraise(&mut self) {
        let threshold = self.params.occupied_threshold;
        for (f, c) in self.flags.iter_mut().zip(&self.cells) {
            *f = (*f & !RAISED) | u8::from(c.odds >= threshold);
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
        (self.cells[slot].key == key(ix, iy)).then_some(slot)
    }

    /// A slot's log-odds at `now_ns`, decayed towards unknown.
    fn log_odds_at(&self, slot: usize, now_ns: u64) -> f32 {
        let c = &self.cells[slot];
        c.decayed(self.decay.look(now_ns))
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
        let c = &self.cells[window.slot(ix, iy)];
        if c.key != key(ix, iy) {
            return 0.0;
        }
        c.decayed(look)
    }

    /// Takes one reading of `sensor`: range `range_m`, echo at `stamp_ns`, the sensor
    /// at `pose` (odometry frame) then and the platform heading `heading` (rad, the
    /// axes of the walls that may explain it, [`walls`]); the window is centred on
    /// `platform` (odometry frame). A non-finite range is no evidence. Its band and
    /// its free sweep both, and every free sweep put off before it
    /// ([`Self::insert_deferred`]).
    pub fn insert(
        &mut self,
        sensor: u8,
        range_m: f64,
        stamp_ns: u64,
        pose: &Isometry2<f64>,
        platform: Point2<f64>,
        heading: f64,
    ) {
        self.insert_deferred(sensor, range_m, stamp_ns, pose, platform, heading);
        self.settle();
    }

    /// [`Self::insert`], with the free sweep put off until [`Self::settle`]: the
    /// reading's band (its occupied evidence) is taken now, its free evidence later.
    ///
    /// Only occupied evidence raises a threat; free evidence can only lower a cell,
    /// so it takes threats away or leaves them. And the free sweeps are most of a
    /// reading's cost (a reading that reads nothing clears its whole cone, some 3,000
    /// cells, against a band of about 300). So the perception takes a frame's bands
    /// first, judges the path and hands the threat to the loop, and sweeps the frame's
    /// free cones after: a new obstacle reaches the hand without waiting for them,
    /// and what they clear follows one judgement later.
    ///
    /// Each reading's free sweep weighs its evidence at its own echo time and passes
    /// by every cell of its own band, as [`Self::insert`]'s does. What differs is the
    /// order within the batch: a reading's band sees the map before the free sweeps
    /// of the readings taken with it (the conflict resolution's peak and the
    /// moved-in test look at the map as the last settled batch left it), and a free
    /// sweep passes by the cells of the later readings' bands too, as they were
    /// raised first. At most [`MAX_UNSWEPT`] sweeps wait; another reading settles them.
    pub fn insert_deferred(
        &mut self,
        sensor: u8,
        range_m: f64,
        stamp_ns: u64,
        pose: &Isometry2<f64>,
        platform: Point2<f64>,
        heading: f64,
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
        // Room for this reading's sweep, and no wrap of the tags while sweeps wait
        // (their test of what the later bands raised counts the tags since theirs).
        if self.n_unswept == MAX_UNSWEPT || self.tag == TAG_MASK {
            self.settle();
        }
        let p = self.params;
        let r = range_m.max(p.min_range);
        let clear = r >= p.reliable_range;
        let (occupied_from, end) = if clear {
            (f64::INFINITY, p.reliable_range)
        } else if p.at_floor(r) {
            // The sensor's floor: anything nearer than `sonar.min_range` reads the same
            // (MB1000 datasheet: 6 in), so the echo may come from anywhere in the cone
            // short of it, and nothing there is vouched free. The band reaches back to
            // the sensor.
            (0.0, r + p.band)
        } else {
            // Nothing is nearer than the first echo: the band lies behind the range. (A
            // micrometre's slack, so the ring swept at the range is on the band whatever
            // the rounding of the steps down to it.)
            (r - 1e-6, r + p.band)
        };
        let placed = Placed {
            range_m: r,
            stamp_ns,
            pose: *pose,
        };
        self.latest[slot] = Some(placed);
        self.newest_ns = self.newest_ns.max(stamp_ns);
        let sliding = self.tracks[slot].take(placed, &p.slide);
        self.profiles.take(slot, &placed, &p.walls);
        let wall = walls::explain(slot, &placed, heading, &self.latest, &p.walls)
            .or_else(|| walls::oblique(slot, &placed, &self.latest, &self.profiles, &p.walls));
        self.walls[slot] = wall;
        self.tag = (self.tag + 1) & TAG_MASK;
        if self.tag == 0 {
            for c in &mut self.cells {
                c.mark &= !(TAG_MASK << TAG_SHIFT);
            }
            self.tag = 1;
        }
        let centre = self.cell_of(platform);
        self.centre = centre;
        let window = Window::new(centre, self.side);
        let (rows, columns, grid_first) = self.take_tables();
        let grid = self.sweep(grid_first, (&rows, &columns));
        self.decay
            .rebase(stamp_ns, self.cells.iter_mut().map(|c| &mut c.weight));
        let weight = self.decay.weight(stamp_ns);
        let look = self.decay.look(stamp_ns);
        let moved_in = !clear && self.arc_is_free(&window, r, pose, look);
        let step = p.resolution;
        // Only read below, while the cells are written.
        let mut spare = std::mem::take(&mut self.spare_arc);
        let echo_arcs = std::mem::take(&mut self.echo_arcs);
        let ae = p.echo_half_angle;
        // Conflict resolution, as Moravec & Elfes (1985) weigh an arc's occupied evidence
        // by how likely each cell still is to be occupied: the echo came from one place
        // on its band, most likely where the map already holds an obstacle. A band cell
        // takes (p / p_peak)^conflict of the occupied evidence, p its probability of
        // being occupied and p_peak the likeliest band cell's (the edges' included), as
        // seen before this reading. So an echo that a known wall explains does not raise
        // the free or unknown cells of its arc, and an echo whose band is all unknown
        // raises it all alike. Carried as (1 + e^−l_peak, conflict).
        // Ring by ring, from the band's far edge in, so a cell on the band takes the
        // band's evidence; each ring's points' cells and evidence are found first
        // (arithmetic only) and the cells updated after, so that the loads of many cells
        // are under way at once rather than one after the other behind each point's
        // arithmetic. The band's rings are all found before any is updated: the
        // conflict resolution's peak is the band as seen before this reading.
        // A swept point at radius `rho`, in the odometry frame.
        let at =
            |rho: f64, point: &SweepPoint| pose * Point2::new(rho * point.dir.0, rho * point.dir.1);
        let mut ring = std::mem::take(&mut self.ring);
        ring.clear();
        // The sensor's heading in 256ths of a turn, whole turns ahead so that no point's
        // facing is negative ([`facings`]).
        let facing = pose.rotation.angle() * FACING_PER_RADIAN + 1024.0;
        let resolve = p.conflict != Conflict::Off;
        let mut peak = f32::NEG_INFINITY;
        let mut rho = end;
        while rho > 0.0 && rho >= occupied_from {
            let w = 1.0 / (1.0 + (rho / p.range_half_weight).powi(2));
            let n = arc_points(ae, rho, step);
            let (mut at_facing, facing_step) = facings(facing, ae, n);
            for point in echo_arcs.sweep_or(n, evidence_of(&p), &mut spare) {
                let point_facing = (at_facing >> 24) as u8;
                at_facing = at_facing.wrapping_add(facing_step);
                let q = at(rho, point);
                let Some((slot, key)) = grid.cell(q) else {
                    continue;
                };
                // Not where an echo that slides along came from ([`slide`]): no part
                // of its peak, nor of its evidence.
                if sliding.is_some_and(|k| k.slid_past(q, &p.slide))
                    || wall.is_some_and(|w| w.off(q, &p.walls))
                {
                    continue;
                }
                if resolve {
                    let c = &self.cells[slot];
                    let mut l = if c.key == key { c.decayed(look) } else { 0.0 };
                    if moved_in && l < 0.0 {
                        l = 0.0;
                    }
                    if l > peak {
                        peak = l;
                    }
                }
                // The ends (γ = 0) count for the peak but carry no evidence.
                if point.gamma > 0.0 {
                    ring.push(RingCell {
                        slot: slot as u32,
                        key,
                        // (occupied · γ · γ) · w, as it always was.
                        delta: (point.occupied * w) as f32,
                        wide: p.big_echoes && point.gamma < p.stripe_gamma,
                        near: point.gamma >= p.near_gamma,
                        facing: point_facing,
                        class: heard_class(point.gamma, p.heard_echo, p.stripe_gamma),
                    });
                }
            }
            rho -= step;
        }
        let band = OnBand {
            unfree: moved_in,
            peak: (resolve && peak.is_finite()).then(|| (1.0 + (-peak).exp(), p.conflict)),
        };
        add_band(
            &ring,
            (self.tag, sensor),
            (weight, look),
            &self.params,
            band,
            (&mut self.cells, &mut self.flags),
        );
        self.ring = ring;
        self.echo_arcs = echo_arcs;
        self.spare_arc = spare;
        self.rows = rows;
        self.columns = columns;
        if rho > 0.0 {
            self.unswept[self.n_unswept] = Unswept {
                rho,
                pose: *pose,
                stamp_ns,
                tag: self.tag,
                // The sensor's position in cells, whence [`add_free`] finds a look's
                // facing.
                sensor_cells: (
                    pose.translation.x * p.per_metre,
                    pose.translation.y * p.per_metre,
                ),
            };
            self.n_unswept += 1;
        }
    }

    /// Whether free sweeps wait for [`Self::settle`].
    pub fn unsettled(&self) -> bool {
        self.n_unswept > 0
    }

    /// Sweeps the free cones put off by [`Self::insert_deferred`], oldest first, in the
    /// window around the latest reading's platform: a reading's free evidence inside
    /// its cone up to its band, weighed at its echo time, and not on the cells that
    /// its own band or a later reading's band raised (so a cell a later echo heard is
    /// not cleared by an earlier look through it, as that echo came after it).
    pub fn settle(&mut self) {
        if self.n_unswept == 0 {
            return;
        }
        let p = self.params;
        let (rows, columns, grid_first) = self.take_tables();
        let grid = self.sweep(grid_first, (&rows, &columns));
        let mut spare = std::mem::take(&mut self.spare_arc);
        let arcs = std::mem::take(&mut self.arcs);
        let echo_arcs = std::mem::take(&mut self.echo_arcs);
        let mut ring = std::mem::take(&mut self.ring);
        let (a, ae, step) = (p.half_angle, p.echo_half_angle, p.resolution);
        for &u in &self.unswept[..self.n_unswept] {
            let weight = self.decay.weight(u.stamp_ns);
            let look = self.decay.look(u.stamp_ns);
            // The tags given since this reading's: the later bands of the batch.
            let later = self.tag.wrapping_sub(u.tag) & TAG_MASK;
            // Every ring's cells found first, the farthest ring's first, and then
            // updated in that order: what one update loop per ring would do, since a
            // free update never makes a cell big, so the stripe's test of [`IS_BIG`]
            // before the nearer rings' updates only lets by points that
            // [`add_free`] turns away (it looks at the cell's own mark).
            ring.clear();
            let mut rho = u.rho;
            while rho > 0.0 {
                let w = 1.0 / (1.0 + (rho / p.range_half_weight).powi(2));
                let n = arc_points(a, rho, step);
                find_free::<false>(
                    arcs.sweep_or(n, evidence_of(&p), &mut spare),
                    (rho, w),
                    &u.pose,
                    &grid,
                    (&self.flags, p.stripe_gamma, (p.heard_free, p.heard_stripe)),
                    &mut ring,
                );
                if p.big_echoes {
                    // The wide stripe, beyond the free cone and inside the echo's: only a
                    // big target is heard there, so a big cell there would have been
                    // heard. The stripe is the arc's first and last `edge` points (and
                    // the weight tells exactly which); only big cells take its evidence.
                    let n = arc_points(ae, rho, step);
                    let arc = echo_arcs.sweep_or(n, evidence_of(&p), &mut spare);
                    let edge =
                        (ceil_usize((ae - a) / (2.0 * ae) * (n - 1) as f64) + 1).min(n.div_ceil(2));
                    for side in [&arc[..edge], &arc[n - edge..]] {
                        find_free::<true>(
                            side,
                            (rho, w),
                            &u.pose,
                            &grid,
                            (&self.flags, p.stripe_gamma, (p.heard_free, p.heard_stripe)),
                            &mut ring,
                        );
                    }
                }
                rho -= step;
            }
            add_free(
                &ring,
                (u.tag, later, u.sensor_cells),
                (weight, look),
                &self.params,
                (&mut self.cells, &mut self.flags),
            );
        }
        self.n_unswept = 0;
        self.ring = ring;
        self.arcs = arcs;
        self.echo_arcs = echo_arcs;
        self.spare_arc = spare;
        self.rows = rows;
        self.columns = columns;
    }

    /// The window whose first world cell is `first`, as a sweep reads it, with the slot
    /// tables [`Self::take_tables`] took out.
    fn sweep<'t>(&self, first: (i32, i32), tables: (&'t [u32], &'t [u32])) -> Sweep<'t> {
        Sweep::new(
            first,
            (2 * self.half + 1) as usize,
            self.params.per_metre,
            tables,
        )
    }

    /// The slot tables of the window around [`Self::centre`] (the storage row's first
    /// slot and the storage column of each row and column counted from its first
    /// cell), taken out of the map while a sweep reads them, and that first cell. They
    /// are tabled again only when the window has moved: a cell `u` < side from the
    /// first is at `first_slot + u` modulo the side.
    fn take_tables(&mut self) -> (Vec<u32>, Vec<u32>, (i32, i32)) {
        let first = (self.centre.0 - self.half, self.centre.1 - self.half);
        if self.tabled != Some(first) {
            let n = self.side as i32;
            let first_slot = (first.0.rem_euclid(n), first.1.rem_euclid(n));
            let wrap = |s: i32| (if s >= n { s - n } else { s }) as u32;
            for (u, (row, column)) in self.rows.iter_mut().zip(&mut self.columns).enumerate() {
                *row = wrap(first_slot.0 + u as i32) * n as u32;
                *column = wrap(first_slot.1 + u as i32);
            }
            self.tabled = Some(first);
        }
        (
            std::mem::take(&mut self.rows),
            std::mem::take(&mut self.columns),
            first,
        )
    }

    /// Whether every point of the arc at range `r` of a sensor at `pose` inside the
    /// cone is free, as the decay is seen in `look`; `window` is the one around
    /// [`Self::centre`].
    fn arc_is_free(&self, window: &Window, r: f64, pose: &Isometry2<f64>, look: Look) -> bool {
        let a = self.params.echo_half_angle;
        let n = arc_points(a, r, self.params.resolution);
        // The ends have no weight in the model; they are not part of the echo's arc.
        (1..n - 1).all(|k| {
            let (s, c) = self.echo_arcs.direct(n, k);
            self.log_odds_in(window, pose * Point2::new(r * c, r * s), look)
                <= self.params.free_threshold
        })
    }

    /// Judges the map at `now_ns` with the platform at `pose` (odometry frame) against
    /// `path`: every occupied cell within `reach` of the platform (m) and every unknown
    /// point on a current reading's arc, of those inside the path's bound
    /// ([`SweptPath::bound`]; the rest cannot be in it, and are not looked at). Returns
    /// the threat; `out` holds the first candidate of each sensor afterwards.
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
        // `excluded` is asked last, only of a point that would be the sensor's worst.
        let mut consider = |q: Point2<f64>, sensor: u8, excluded: &dyn Fn() -> bool| {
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
            if slot.is_none_or(|b| outranks(&assessment, &b.assessment, p.rank)) && !excluded() {
                *slot = Some(Candidate {
                    point,
                    assessment,
                    sensor,
                });
            }
        };
        let r = p.resolution;
        // Each sensor's current reading, where `judge_at_range` judges the cells it
        // raised (none at the sonar's floor: anything nearer reads the same).
        let mut at_range: [Option<(Isometry2<f64>, f64)>; MAX_SENSORS_IN_RING] =
            [None; MAX_SENSORS_IN_RING];
        if p.judge_at_range {
            for (slot, placed) in at_range.iter_mut().zip(&self.latest) {
                *slot = placed
                    .filter(|pl| p.is_current_echo(pl, now_ns) && !p.at_floor(pl.range_m))
                    .map(|pl| (pl.pose, pl.range_m));
            }
        }
        let cos_echo = p.echo_half_angle.cos();
        // Row by row, over the raised bytes; a cell is looked at only if its raw
        // log-odds reach the threshold (decay only lowers them), and only then is it
        // checked to be the world cell it should be.
        let scan = Window::new(centre, self.side);
        let look = self.decay.look(now_ns);
        if now_ns < self.looked_ns {
            // Judged before the last time: what had faded by then may not have yet.
            self.reraise();
        }
        self.looked_ns = now_ns;
        // The path's bound in the odometry frame, widened by a cell: a cell is judged at
        // its centre or at most half a cell farther along a sensor's ray
        // ([`on_the_arc`]), and half a cell more stands against rounding. Only the
        // cells whose centres lie within it, and within `k` of the centre, can be in
        // the path; the rest are not looked at (`consider` would find them out of it).
        let disc = path
            .bound()
            .map(|b| Bound {
                centre: pose * b.centre,
                radius: b.radius + r,
            })
            .filter(|b| b.centre.x.is_finite() && b.centre.y.is_finite() && b.radius.is_finite());
        // The cells within `k` of the centre (`at` along the axis) whose centres lie
        // within `half` of `mid`, as a range of world indices (empty if `from > to`).
        let within = |at: i32, mid: f64, half: f64| {
            (
                (at - k).max(((mid - half) / r - 0.5).ceil() as i32),
                (at + k).min(((mid + half) / r - 0.5).floor() as i32),
            )
        };
        let (rows_from, rows_to) = match disc {
            Some(b) => within(centre.0, b.centre.x, b.radius),
            None => (centre.0 - k, centre.0 + k),
        };
        for ix in rows_from..=rows_to {
            // The row's world columns: all within `k` of the centre, or the chord of the
            // disc.
            let (iy_from, iy_to) = match disc {
                Some(b) => {
                    let dx = (f64::from(ix) + 0.5) * r - b.centre.x;
                    within(
                        centre.1,
                        b.centre.y,
                        (b.radius * b.radius - dx * dx).max(0.0).sqrt(),
                    )
                }
                None => (centre.1 - k, centre.1 + k),
            };
            if iy_from > iy_to {
                continue;
            }
            let first_column = scan.wrap(scan.home.1, iy_from - centre.1);
            let span = (iy_to - iy_from + 1) as usize;
            // The row's slots from the first column wrap at the side: at most two runs,
            // each contiguous, of world columns from `iy_from` on.
            let runs = [
                (iy_from, first_column, (first_column + span).min(self.side)),
                (
                    iy_from + (self.side - first_column) as i32,
                    0,
                    (first_column + span).saturating_sub(self.side),
                ),
            ];
            let row = scan.wrap(scan.home.0, ix - centre.0) * self.side;
            for (iy0, from, to) in runs {
                let flags = &mut self.flags[row + from..row + to];
                let mut j = 0;
                while j < flags.len() {
                    if let Some(word) = flags.get(j..j + 8)
                        && u64::from_ne_bytes([
                            word[0], word[1], word[2], word[3], word[4], word[5], word[6], word[7],
                        ]) & RAISED_WORD
                            == 0
                    {
                        j += 8;
                        continue;
                    }
                    j += 1;
                    if flags[j - 1] & RAISED == 0 {
                        continue;
                    }
                    let c = &self.cells[row + from + j - 1];
                    let iy = iy0 + j as i32 - 1;
                    if c.key != key(ix, iy) {
                        continue;
                    }
                    if c.decayed(look) < p.occupied_threshold {
                        // Faded below the threshold: it stays below, for every later
                        // look, until new evidence raises it again.
                        flags[j - 1] &= !RAISED;
                        continue;
                    }
                    let mut q = Point2::new((f64::from(ix) + 0.5) * r, (f64::from(iy) + 0.5) * r);
                    let sensor = c.sensor();
                    if let Some(&Some((pose, range))) = usize::from(sensor)
                        .checked_sub(1)
                        .and_then(|i| at_range.get(i))
                    {
                        q = on_the_arc(q, &pose, range, r / 2.0, cos_echo);
                    }
                    consider(q, sensor, &|| false);
                }
            }
        }
        // Unknown points on the current readings' arcs.
        let window = Window::new(self.centre, self.side);
        let latest = self.latest;
        let looks = lookouts::current(
            &latest,
            now_ns,
            p.stale_after_ns,
            (p.reliable_range, p.band),
        );
        for (i, placed) in latest.iter().enumerate() {
            let Some(pl) = *placed else { continue };
            if !p.is_current_echo(&pl, now_ns) {
                continue;
            }
            let a = p.echo_half_angle;
            let n = arc_points(a, pl.range_m, r / 2.0);
            let sliding = self.tracks[i].reference();
            let wall = self.walls[i];
            // The ends have no weight in the model (γ = 0): they are not part of the
            // echo's arc, here as in the moved-in test. Off the axis the arc curls
            // towards the sensor, and its very ends reach into the stripes between the
            // cones that no reading covers well.
            for k in 1..n - 1 {
                let (s, c) = self.echo_arcs.direct(n, k);
                let q = pl.pose * Point2::new(pl.range_m * c, pl.range_m * s);
                // Beyond the path's bound: never in the path.
                if disc.is_some_and(|b| !b.holds(q, 0.0)) {
                    continue;
                }
                let l = self.log_odds_in(&window, q, look);
                if l <= p.free_threshold
                    || l >= p.occupied_threshold
                    || sliding.is_some_and(|k| k.slid_past(q, &p.slide))
                    || wall.is_some_and(|w| w.off(q, &p.walls))
                {
                    continue;
                }
                // Not where another sensor looked past ([`lookouts`]).
                consider(q, i as u8 + 1, &|| {
                    p.cross_check && lookouts::any_looked_past(&looks, i, q, c, pl.range_m)
                });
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
                touching: p.at_floor(range_m),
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
        // round(100 / (1 + e^−l)), from the table.
        let percent = |l: f32| self.percent.of(l);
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
        // The payload is row by row, x fastest; the storage is the other way round (a
        // storage row is one x), so the cells are read in the storage's order, one
        // storage row after the other, and written a payload row apart: the reads run
        // along the cells (16 bytes each), the writes within the payload's few
        // kilobytes. Each cell's slot is found from the window's centre without a
        // division.
        let window = Window::new(self.centre, self.side);
        let (used, rest) = out.cells.split_at_mut((n * n) as usize);
        rest.fill(UNKNOWN);
        let n = n as usize;
        for (jx, ix) in (cx - half..=cx + half).enumerate() {
            let row = window.wrap(window.home.0, ix - cx) * self.side;
            for (jy, iy) in (cy - half..=cy + half).enumerate() {
                let c = &self.cells[row + window.wrap(window.home.1, iy - cy)];
                used[jy * n + jx] = if c.key == key(ix, iy) && c.odds != 0.0 {
                    percent(c.decayed(look))
                } else {
                    UNKNOWN
                };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{
        EvidenceMap, FACING_PER_RADIAN, RAISED, apart, ceil_usize, clamp_log_odds, facing_of,
        facings, floor_i32, key,
    };
    use crate::config::Config;
    use nalgebra::{Isometry2, Point2};

    const S: u64 = 1_000_000_000;
    const MS: u64 = 1_000_000;

    /// A map of the shipped settings but `unobserved_decay` (s).
    fn map(unobserved_decay: f64) -> (EvidenceMap, Config) {
        let mut config = Config::default();
        config.perception.map.unobserved_decay = unobserved_decay;
        (EvidenceMap::new(&config), config)
    }

    /// A sensor at the origin looking along +x hears an echo at 1.02 m five times, one
    /// ring (100 ms) apart; the last echo is at 400 ms.
    fn hear_post(m: &mut EvidenceMap) {
        let ahead = Isometry2::identity();
        for k in 0..5 {
            m.insert(1, 1.02, k * 100 * MS, &ahead, Point2::origin(), 0.0);
        }
    }

    /// A sensor at the origin looking along −x, away from the post, reading nothing,
    /// every 100 ms from `from_ns` to `to_ns`: the map goes on taking readings, none of
    /// whose cones covers the post.
    fn look_away(m: &mut EvidenceMap, from_ns: u64, to_ns: u64) {
        let behind = Isometry2::new(nalgebra::Vector2::zeros(), std::f64::consts::PI);
        let mut t = from_ns;
        while t <= to_ns {
            m.insert(2, 5.0, t, &behind, Point2::origin(), 0.0);
            t += 100 * MS;
        }
    }

    /// The log-odds at `(range, θ)` of a sensor at the origin looking along +x.
    fn at(m: &EvidenceMap, range: f64, deg: f64, now_ns: u64) -> f32 {
        let (s, c) = deg.to_radians().sin_cos();
        m.log_odds(Point2::new(range * c, range * s), now_ns)
    }

    /// Three readings of `range`, 100 ms apart from 0, by sensor 1 at the origin
    /// looking along +x: a wall across its beam.
    fn hear_wall(m: &mut EvidenceMap, range: f64) {
        for k in 0..3 {
            m.insert(
                1,
                range,
                k * 100 * MS,
                &Isometry2::identity(),
                Point2::origin(),
                0.0,
            );
        }
    }

    /// A reading that reads nothing sweeps its whole cone out to the reliable range,
    /// the longest free sweep there is: its rings' cells, all found before any is
    /// updated, fit the room reserved when the map was made, or by the reload that
    /// turned big echoes on (the stripe's sides add to each ring), so no sweep
    /// allocates.
    #[test]
    fn the_longest_free_sweep_fits_the_room_reserved_for_it() {
        for big_echoes in [false, true] {
            let mut config = Config::default();
            config.perception.map.unobserved_decay = f64::INFINITY;
            config.perception.map.big_echoes = false;
            let mut m = EvidenceMap::new(&config);
            config.perception.map.big_echoes = big_echoes;
            m.reconfigure(&config);
            let room = m.ring.capacity();
            // Every slot flagged big: the stripe's points are all found, the most a
            // sweep can hold ([`add_free`] turns them away by the cells' own marks).
            for f in &mut m.flags {
                *f |= super::IS_BIG;
            }
            for k in 0..4u64 {
                let pose = Isometry2::new(nalgebra::Vector2::new(0.1 * k as f64, 0.0), 0.3);
                m.insert(1, 10.0, k * 100 * MS, &pose, Point2::origin(), 0.0);
                assert!(m.ring.len() > 100, "the cone's rings were swept");
            }
            assert_eq!(m.ring.capacity(), room, "big echoes {big_echoes}");
        }
    }

    #[test]
    fn the_band_lies_behind_the_range_and_the_way_to_it_is_free() {
        let (mut m, config) = map(2.0);
        let occupied = config.perception.map.occupied_threshold as f32;
        let free = config.perception.map.free_threshold as f32;
        // A wall across the beam at x = 1.02 m; three readings.
        hear_wall(&mut m, 1.02);
        let now = 200 * MS;
        // The cells the range falls in and just behind it are occupied; the cell a band
        // half-width before it (0.97 m, in the band when it was centred on the range)
        // is free, as nothing nearer than the first echo was heard.
        assert!(at(&m, 1.02, 0.0, now) >= occupied);
        assert!(at(&m, 1.08, 0.0, now) >= occupied);
        assert!(at(&m, 0.97, 0.0, now) <= free, "{}", at(&m, 0.97, 0.0, now));
        assert!(at(&m, 0.5, 0.0, now) <= free);
        // Beyond the band: nothing said.
        assert_eq!(at(&m, 1.3, 0.0, now), 0.0);
    }

    #[test]
    fn an_echo_may_come_from_anywhere_in_the_widest_cone() {
        // A wall heard 35° off the axis, beyond pattern C's 30° (sonar.pattern, the
        // free cone) but inside pattern D's 40°: the band spans D's cone, so the echo
        // is placed there too; free space only in C's.
        let mut config = Config::default();
        config.perception.map.conflict = 0.0;
        let mut m = EvidenceMap::new(&config);
        m.insert(1, 1.5, 0, &Isometry2::identity(), Point2::origin(), 0.0);
        assert!(at(&m, 1.52, 35.0, 0) > 0.0);
        assert_eq!(
            at(&m, 1.0, 35.0, 0),
            0.0,
            "no free evidence outside C's cone"
        );
        assert!(at(&m, 1.0, 25.0, 0) < 0.0);
        // With D's cone as narrow as C's, the band ends at 30°.
        config.sonar.half_angle_d_deg = config.sonar.half_angle_c_deg;
        let mut narrow = EvidenceMap::new(&config);
        narrow.insert(1, 1.5, 0, &Isometry2::identity(), Point2::origin(), 0.0);
        assert_eq!(at(&narrow, 1.52, 35.0, 0), 0.0);
    }

    #[test]
    fn an_echo_a_known_obstacle_explains_does_not_raise_the_rest_of_its_arc() {
        // A post at 1.5 m, 20° to the left of sensor 1's axis, made sure by sensor 2
        // looking straight at it; the area right of sensor 1's axis seen free by sensor
        // 3. Then sensor 1 hears the post (its nearest echo) ten times.
        let occupied = Config::default().perception.map.occupied_threshold as f32;
        let run = |conflict: f64| {
            let mut config = Config::default();
            config.perception.map.conflict = conflict;
            let mut m = EvidenceMap::new(&config);
            let post = Point2::new(
                1.5 * 20f64.to_radians().cos(),
                1.5 * 20f64.to_radians().sin(),
            );
            let from = Point2::new(0.0, post.y);
            let to_post = Isometry2::new(from.coords, 0.0);
            let right = Isometry2::new(nalgebra::Vector2::new(0.0, -0.6), 0.0);
            let mut t = 0;
            for _ in 0..10 {
                m.insert(2, post.x, t, &to_post, Point2::origin(), 0.0);
                m.insert(3, 6.0, t, &right, Point2::origin(), 0.0);
                t += 50 * MS;
            }
            assert!(m.log_odds(post, t) >= occupied);
            for _ in 0..10 {
                m.insert(1, 1.5, t, &Isometry2::identity(), Point2::origin(), 0.0);
                t += 100 * MS;
            }
            (at(&m, 1.52, 0.0, t), m.log_odds(post, t) >= occupied)
        };
        // Shared out by conflict resolution: the post keeps the echo, the axis, which
        // sensor 3 saw free, is not raised to occupied.
        let (axis, post_kept) = run(4.0);
        assert!(post_kept);
        assert!(axis < occupied, "{axis}");
        // Every cell of the band alike: the axis takes the full evidence and ends up
        // occupied, a phantom in front of the sensor.
        let (axis, _) = run(0.0);
        assert!(axis >= occupied, "{axis}");
    }

    #[test]
    fn an_echo_that_slides_along_does_not_raise_its_arc_ahead() {
        // Sensor 7's pose in the 1.4 m corridor, driving along the left wall at
        // 0.5 m/s: the rough wall scatters back from the edge of pattern D's cone, so
        // the range stays 0.457 m every 100 ms while the arc's middle, ahead of the
        // platform, moves on with it.
        let occupied = Config::default().perception.map.occupied_threshold as f32;
        let run = |slide_distance: f64| {
            let mut config = Config::default();
            config.perception.map.slide_distance = slide_distance;
            let mut m = EvidenceMap::new(&config);
            let mut t = 0;
            let mut x = 0.0;
            for _ in 0..20 {
                let pose = Isometry2::new(nalgebra::Vector2::new(x, 0.28), 30f64.to_radians());
                m.insert(7, 0.457, t, &pose, Point2::new(x, 0.0), 0.0);
                t += 100 * MS;
                x += 0.05;
            }
            let last = Isometry2::new(nalgebra::Vector2::new(x - 0.05, 0.28), 30f64.to_radians());
            // The arc's point on the axis, 0.4 m ahead of the platform, in its path.
            m.log_odds(last * Point2::new(0.46, 0.0), t)
        };
        // Without the rule each reading raises the arc a little further on, ahead.
        let axis = run(0.0);
        assert!(axis >= occupied, "{axis}");
        // With it, once the sensor has travelled 0.3 m with the range unchanged, the
        // arc beyond the old range is not the echo's source: not raised.
        let axis = run(0.3);
        assert!(axis < occupied, "{axis}");
    }

    #[test]
    fn an_echo_that_a_wall_explains_does_not_raise_its_arc_ahead() {
        // The platform stands at the start of the 1.4 m rough corridor. Sensor 8, at
        // the front facing 15°, hears the left wall at its cone's 55° edge, 1.013 m
        // off; sensor 7, at the corner facing 30°, hears it at its 70° edge, 0.447 m
        // off. Both name the wall y = 0.7 along the platform's left axis.
        let occupied = Config::default().perception.map.occupied_threshold as f32;
        let front = Isometry2::new(nalgebra::Vector2::new(0.29, -0.13), 15f64.to_radians());
        let corner = Isometry2::new(nalgebra::Vector2::new(0.29, 0.28), 30f64.to_radians());
        let run = |wall_tolerance: f64, with_corner: bool| {
            let mut config = Config::default();
            config.perception.map.wall_tolerance = wall_tolerance;
            let mut m = EvidenceMap::new(&config);
            let mut t = 0;
            for _ in 0..10 {
                if with_corner {
                    m.insert(7, 0.447, t, &corner, Point2::origin(), 0.0);
                }
                m.insert(8, 1.013, t + 50 * MS, &front, Point2::origin(), 0.0);
                t += 100 * MS;
            }
            // Sensor 8's arc on its axis, a metre ahead in the path.
            m.log_odds(front * Point2::new(1.013, 0.0), t)
        };
        // Without the rule the arc's middle is raised like any echo's.
        let axis = run(0.0, true);
        assert!(axis >= occupied, "{axis}");
        // With it, the wall explains the echo, and the arc is kept only on the wall.
        let axis = run(0.05, true);
        assert!(axis < occupied, "{axis}");
        // One sensor alone names a wall for every axis, and explains nothing.
        let axis = run(0.05, false);
        assert!(axis >= occupied, "{axis}");
    }

    #[test]
    fn a_wall_heard_squarely_is_not_cleared_by_a_look_from_the_side() {
        // A wall across sensor 1's beam at 1.02 m, heard five times: occupied, heard
        // along +x. Then sensor 2 looks through that cell 60° away from +x, twenty
        // times, and reads nothing: a smooth wall there would not have echoed to it.
        let occupied = Config::default().perception.map.occupied_threshold as f32;
        let wall = Point2::new(1.02, 0.0);
        let run = |specular: bool, side_deg: f64| {
            let mut config = Config::default();
            config.perception.map.specular = specular;
            let mut m = EvidenceMap::new(&config);
            hear_post(&mut m);
            assert!(m.log_odds(wall, 400 * MS) >= occupied);
            // From 1.04 m away, looking at the wall's cell along `side_deg`.
            let (s, c) = side_deg.to_radians().sin_cos();
            let from = wall - nalgebra::Vector2::new(1.04 * c, 1.04 * s);
            let look = Isometry2::new(from.coords, side_deg.to_radians());
            let mut t = 500 * MS;
            for _ in 0..20 {
                m.insert(2, 6.0, t, &look, Point2::origin(), 0.0);
                t += 100 * MS;
            }
            m.log_odds(wall, t)
        };
        // From the side, it stands (fading only with its decay).
        let kept = run(true, 60.0);
        assert!(kept >= occupied, "{kept}");
        // Every look clears, as the inverse sonar model alone has it.
        let cleared = run(false, 60.0);
        assert!(cleared < 0.0, "{cleared}");
        // A look along about the way it was heard clears it.
        let cleared = run(true, 20.0);
        assert!(cleared < 0.0, "{cleared}");
    }

    /// The cells whose centres lie in a cone of half-angle `a` of a sensor at `pose`,
    /// from 0.1 m out to `reach`, in the window, and how many of them one reading left
    /// unknown.
    fn unswept(m: &EvidenceMap, pose: &Isometry2<f64>, a: f64, reach: f64) -> (usize, usize) {
        let r = m.params.resolution;
        let (cx, cy) = m.centre;
        let (mut cells, mut left) = (0, 0);
        for ix in cx - m.half..=cx + m.half {
            for iy in cy - m.half..=cy + m.half {
                let c = Point2::new((f64::from(ix) + 0.5) * r, (f64::from(iy) + 0.5) * r);
                let d = pose.inverse() * c;
                let rho = d.coords.norm();
                if rho > 0.1 && rho < reach && d.y.atan2(d.x).abs() < a {
                    cells += 1;
                    left += usize::from(m.log_odds(c, S) == 0.0);
                }
            }
        }
        (cells, left)
    }

    #[test]
    fn the_free_sweep_reaches_nearly_every_cell_of_its_cone() {
        // One reading into an empty map, from five poses and ranges: the cells of the
        // free cone (within 90 % of its half-angle, 0.1 m out to a cell short of the
        // range, or to the reliable range) that it left unknown. The arcs are a cell
        // apart and a point about every cell along them, so a few cells take none
        // (3.7 to 8.2 % here, the same ones on every reading of a sensor that stands
        // still; README); no more than a tenth.
        for (x, y, heading, range) in [
            (0.0, 0.0, 0.0, 6.4),
            (0.013, 0.021, 0.3, 6.4),
            (0.2, -0.1, 1.0, 2.0),
            (0.0, 0.0, 0.0, 1.0),
            (0.031, 0.017, -0.7, 1.5),
        ] {
            let (mut m, _) = map(f64::INFINITY);
            let pose = Isometry2::new(nalgebra::Vector2::new(x, y), heading);
            m.insert(1, range, S, &pose, Point2::new(x, y), 0.0);
            let p = m.params;
            let reach = if range >= p.reliable_range {
                p.reliable_range
            } else {
                range - p.resolution
            };
            let (cells, left) = unswept(&m, &pose, 0.9 * p.half_angle, reach);
            assert!(cells > 100, "{cells} cells");
            assert!(
                left * 10 <= cells,
                "{range} m from ({x}, {y}): {left} of {cells} left unknown"
            );
        }
    }

    #[test]
    fn a_reading_at_the_minimum_range_clears_nothing_nearer() {
        // An obstacle 8 cm ahead of sensor 1, nearer than the 6 in the sensor can tell:
        // it reads 6 in (SPEC §4), so the reading says something lies within 6 in, and
        // nothing of where. Heard so five times, nothing nearer is taken for free.
        let (mut m, config) = map(f64::INFINITY);
        let floor = config.sonar.min_range;
        let ahead = Isometry2::identity();
        for k in 0..5 {
            m.insert(1, floor, k * 100 * MS, &ahead, Point2::origin(), 0.0);
        }
        let now = 400 * MS;
        for range in [0.03, 0.08, 0.12] {
            let l = at(&m, range, 0.0, now);
            assert!(l >= 0.0, "{range} m ahead: {l}");
        }
        // The band still lies at 6 in and behind it: something is that near.
        let occupied = config.perception.map.occupied_threshold as f32;
        assert!(at(&m, floor + 0.02, 0.0, now) >= occupied);
        // One inch farther, the reading is a range again: nearer is free.
        let (mut m, _) = map(f64::INFINITY);
        for k in 0..5 {
            m.insert(
                1,
                floor + 0.0254,
                k * 100 * MS,
                &ahead,
                Point2::origin(),
                0.0,
            );
        }
        assert!(at(&m, 0.08, 0.0, now) < 0.0);
    }

    #[test]
    fn a_facing_is_the_direction_of_the_look_in_256ths_of_a_turn_across_the_keys_wrap() {
        // A sensor 40,000 cells out, past the keys' 16 bits, at a cell's corner and
        // inside one; the look at each cell around it, against atan2 of its centre.
        for from in [
            (40_000.0f64, -70_000.0f64),
            (40_000.3, -70_000.8),
            (-3.5, 2.25),
        ] {
            for (dx, dy) in [(5, 0), (0, 5), (-5, 1), (3, -4), (-7, -7), (120, 33)] {
                let (ix, iy) = (from.0.floor() as i32 + dx, from.1.floor() as i32 + dy);
                let want = (f64::from(iy) + 0.5 - from.1).atan2(f64::from(ix) + 0.5 - from.0);
                let got = facing_of(key(ix, iy), from);
                let want = ((want * FACING_PER_RADIAN + 1024.0) as i32 as u8, 0u32);
                assert!(
                    apart(got, u32::from(want.0) << 8) <= 1,
                    "{from:?} {dx} {dy}: {got} {want:?}"
                );
            }
        }
        // An arc's facings: its first point is `a` before the heading, its last `a`
        // after, wrapping past a whole turn.
        let a = 40f64.to_radians();
        let heading = 1024.0 + 250.0;
        let (first, step) = facings(heading, a, 9);
        let last = first.wrapping_add(8 * step);
        let units = |f: u32| f64::from(f) / f64::from(1u32 << 24);
        assert!((units(first) - (250.0 - 40.0 / 360.0 * 256.0)).abs() < 1e-6);
        assert!((units(last) - (250.0 + 40.0 / 360.0 * 256.0 - 256.0)).abs() < 1e-6);
        assert!((units(first.wrapping_add(4 * step)) - 250.0).abs() < 1e-6);
    }

    #[test]
    fn an_arc_point_another_sensor_looked_past_is_not_the_threat() {
        // Sensor 7 at the front left corner, its axis 36° to the left, hears something
        // 0.6 m away: the right end of its arc, 36°–40° off the axis, lies just ahead of
        // the corner, in the path, and is unknown. Sensor 8, 50 ms before, looked 31°–33°
        // off its own axis through that part of the arc, nearer than 0.6 m, and read 3 m:
        // whatever echoed 36° off sensor 7's axis would have been heard by it.
        let run = |cross_check: bool| {
            let mut config = Config::default();
            config.perception.map.cross_check = cross_check;
            config.perception.map.wall_tolerance = 0.0;
            let mut m = EvidenceMap::new(&config);
            let corner = Isometry2::new(nalgebra::Vector2::new(0.29, 0.28), 36f64.to_radians());
            let beside = Isometry2::new(nalgebra::Vector2::new(0.5, -0.1), 10f64.to_radians());
            m.insert(8, 3.0, 0, &beside, Point2::origin(), 0.0);
            m.insert(7, 0.6, 50 * MS, &corner, Point2::origin(), 0.0);
            threat_ahead(&mut m, 60 * MS)
        };
        let judged = run(false).expect("the arc's end is in the path");
        assert_eq!(judged.sensor, 7, "{judged:?}");
        assert!(
            judged.point.y <= 0.283 && judged.point.x < 0.9,
            "{judged:?}"
        );
        assert!(run(true).is_none(), "{:?}", run(true));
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

    /// The point `range` m away at `deg` off the axis of a sensor at `from` looking
    /// along `heading_deg`.
    fn polar(from: Point2<f64>, heading_deg: f64, range: f64, deg: f64) -> Point2<f64> {
        let (s, c) = (heading_deg + deg).to_radians().sin_cos();
        Point2::new(from.x + range * c, from.y + range * s)
    }

    /// Someone big heard 35° off sensor 1's axis (in pattern D's stripe: only a big
    /// target is heard there), and a thin post heard on sensor 2's axis, each five
    /// times, 100 ms apart, the last at 400 ms: the map with `big_echoes` as given (and
    /// `off_axis_fades` as well), and the person's and the post's points.
    fn hear_person_and_post(big_echoes: bool) -> (EvidenceMap, Point2<f64>, Point2<f64>) {
        let mut config = Config::default();
        config.perception.map.big_echoes = big_echoes;
        config.perception.map.off_axis_fades = big_echoes;
        let mut m = EvidenceMap::new(&config);
        let person = polar(Point2::origin(), 0.0, 1.22, 35.0);
        let post_sensor = Point2::new(0.0, -1.0);
        let post = polar(post_sensor, 0.0, 1.02, 0.0);
        for k in 0..5 {
            let t = k * 100 * MS;
            m.insert(1, 1.2, t, &Isometry2::identity(), Point2::origin(), 0.0);
            let pose = Isometry2::new(post_sensor.coords, 0.0);
            m.insert(2, 1.0, t, &pose, Point2::origin(), 0.0);
        }
        (m, person, post)
    }

    /// Sensor 3, half a metre from `target`, with `target` 35° off its axis (in its
    /// stripe, outside its free cone), reading nothing (beyond the reliable range) at
    /// `t`.
    fn look_past(m: &mut EvidenceMap, target: Point2<f64>, t: u64) {
        let from = polar(target, 0.0, -0.5, 35.0);
        m.insert(
            3,
            5.0,
            t,
            &Isometry2::new(from.coords, 0.0),
            Point2::origin(),
            0.0,
        );
    }

    #[test]
    fn a_big_echo_from_the_stripe_is_cleared_by_a_stripe_that_looks_past_it_and_a_thin_post_is_not()
    {
        let t = 400 * MS;
        let (mut m, person, post) = hear_person_and_post(true);
        let (heard_person, heard_post) = (m.log_odds(person, t), m.log_odds(post, t));
        assert!(heard_person > 0.0 && heard_post > 0.0);
        // A reading that hears nothing and whose stripe looks past the person: a big
        // target there would have been heard, so the cell takes free evidence.
        look_past(&mut m, person, t);
        assert!(
            m.log_odds(person, t) < heard_person,
            "{} against {heard_person}",
            m.log_odds(person, t)
        );
        // Its stripe past the post: a thin post is heard only near an axis, so the
        // stripe says nothing of it.
        look_past(&mut m, post, t);
        assert_eq!(m.log_odds(post, t), heard_post);
        // Without big_echoes the stripe clears nothing.
        let (mut plain, person, _) = hear_person_and_post(false);
        let heard = plain.log_odds(person, t);
        look_past(&mut plain, person, t);
        assert_eq!(plain.log_odds(person, t), heard);
    }

    #[test]
    fn an_unobserved_big_echo_fades_at_the_plain_decay_and_an_unobserved_thin_post_is_kept() {
        let config = Config::default();
        let map_config = &config.perception.map;
        assert_eq!(map_config.unobserved_decay, f64::INFINITY);
        let (mut m, person, post) = hear_person_and_post(true);
        let t = 400 * MS;
        let heard_person = m.log_odds(person, t);
        let heard_post = m.log_odds(post, t);
        assert!(heard_post >= map_config.occupied_threshold as f32);
        // Ten seconds of readings none of whose cones covers either: the post is kept
        // as it was once unobserved, the person has faded at the plain decay.
        look_away(&mut m, 500 * MS, 10_400 * MS);
        let now = 10_400 * MS;
        let watch = config.perception.stale_after;
        let kept = heard_post * (-watch / map_config.decay).exp() as f32;
        assert!((m.log_odds(post, now) - kept).abs() < 1e-4);
        let faded = heard_person * (-10.0 / map_config.decay).exp() as f32;
        assert!((m.log_odds(person, now) - faded).abs() < 1e-4);
        // Without big_echoes (nor off_axis_fades), the person's cell is kept as well.
        let (mut plain, person, _) = hear_person_and_post(false);
        let heard = plain.log_odds(person, t);
        look_away(&mut plain, 500 * MS, 10_400 * MS);
        let kept = heard * (-watch / map_config.decay).exp() as f32;
        assert!((plain.log_odds(person, now) - kept).abs() < 1e-4);
        // And so it is once a reload turns both off: no cell stays big or off-axis.
        let (mut reloaded, person, _) = hear_person_and_post(true);
        let mut off = Config::default();
        off.perception.map.big_echoes = false;
        off.perception.map.off_axis_fades = false;
        reloaded.reconfigure(&off);
        look_away(&mut reloaded, 500 * MS, 10_400 * MS);
        assert!((reloaded.log_odds(person, now) - kept).abs() < 1e-4);
    }

    /// The mark of the cell holding point `p`, which the map has seen.
    fn mark(m: &EvidenceMap, p: Point2<f64>) -> u32 {
        let (ix, iy) = m.cell_of(p);
        m.cells[m.get(ix, iy).expect("seen")].mark
    }

    /// Sensor 2 at the origin, turned `deg` from +x, reads `range` five times 100 ms
    /// apart from `from_ms`.
    fn hear_turned(m: &mut EvidenceMap, deg: f64, range: f64, from_ms: u64) {
        let turned = Isometry2::new(nalgebra::Vector2::zeros(), deg.to_radians());
        for k in 0..5 {
            m.insert(
                2,
                range,
                (from_ms + k * 100) * MS,
                &turned,
                Point2::origin(),
                0.0,
            );
        }
    }

    #[test]
    fn a_cell_only_echoes_far_off_their_axes_raised_fades_unobserved_and_one_heard_near_an_axis_is_kept()
     {
        let config = Config::default();
        let map_config = &config.perception.map;
        let (a, c) = (config.sonar.half_angle_a_deg, config.sonar.half_angle_c_deg);
        assert!(map_config.off_axis_fades && map_config.unobserved_decay.is_infinite());
        let occupied = map_config.occupied_threshold as f32;
        let watch = config.perception.stale_after;
        let (t, now) = (400 * MS, 10_400 * MS);
        // Sensor 1 hears an echo at 1.02 m on +x. Its arc is a ring about the sensor:
        // the point (a + c) / 2 off the axis, beyond pattern A's cone but inside
        // `sonar.pattern`'s (not the stripe, so not big), is one point of a wide arc.
        let off = (a + c) / 2.0;
        let ghost = polar(Point2::origin(), 0.0, 1.02, off);
        let on_axis = polar(Point2::origin(), 0.0, 1.02, 0.0);
        let mut m = EvidenceMap::new(&config);
        hear_post(&mut m);
        let heard = m.log_odds(ghost, t);
        assert!(heard >= occupied, "{heard}");
        assert_eq!(
            mark(&m, ghost) & (super::BIG | super::OFF_AXIS),
            super::OFF_AXIS
        );
        // On the axis the same readings located their target.
        assert_eq!(mark(&m, on_axis) & super::OFF_AXIS, 0);
        // Ten seconds in which no cone covers either: the ghost has faded at the plain
        // decay, the target on the axis is kept as it was once unobserved.
        look_away(&mut m, 500 * MS, now);
        let faded = heard * (-10.0 / map_config.decay).exp() as f32;
        assert!((m.log_odds(ghost, now) - faded).abs() < 1e-4);
        let kept = m.log_odds(on_axis, t) * (-watch / map_config.decay).exp() as f32;
        assert!((m.log_odds(on_axis, now) - kept).abs() < 1e-4);
        // Heard again by a sensor that has it on its axis, the cell is located: an echo
        // from within pattern A's cone clears the mark, and the cell is kept.
        let mut m = EvidenceMap::new(&config);
        hear_post(&mut m);
        hear_turned(&mut m, off, 1.02, 500);
        assert_eq!(mark(&m, ghost) & super::OFF_AXIS, 0);
        let heard = m.log_odds(ghost, 900 * MS);
        look_away(&mut m, 1_000 * MS, 10_900 * MS);
        let kept = heard * (-watch / map_config.decay).exp() as f32;
        assert!((m.log_odds(ghost, 10_900 * MS) - kept).abs() < 1e-4);
        // Without off_axis_fades the off-axis cell is kept too.
        let mut keep_all = config.clone();
        keep_all.perception.map.off_axis_fades = false;
        let mut m = EvidenceMap::new(&keep_all);
        hear_post(&mut m);
        assert_eq!(mark(&m, ghost) & super::OFF_AXIS, 0);
        let heard = m.log_odds(ghost, t);
        look_away(&mut m, 500 * MS, now);
        let kept = heard * (-watch / map_config.decay).exp() as f32;
        assert!((m.log_odds(ghost, now) - kept).abs() < 1e-4);
        // And a reload that turns it off keeps every cell from then on.
        let mut m = EvidenceMap::new(&config);
        hear_post(&mut m);
        m.reconfigure(&keep_all);
        assert_eq!(mark(&m, ghost) & super::OFF_AXIS, 0);
    }

    /// The post of [`hear_post`] (on sensor 1's axis at 1.02 m, heard within pattern A)
    /// at 1 s, after five clear readings, 500 to 900 ms, of sensor 2 at the origin turned
    /// `deg` (none: looking away, its cone far from the post).
    fn post_after_clear_looks(config: &Config, deg: Option<f64>) -> f32 {
        let mut m = EvidenceMap::new(config);
        hear_post(&mut m);
        assert_eq!(heard_of(&m, polar(Point2::origin(), 0.0, 1.02, 0.0)), 0);
        match deg {
            Some(d) => hear_turned(&mut m, d, 5.0, 500),
            None => look_away(&mut m, 500 * MS, 900 * MS),
        }
        m.log_odds(polar(Point2::origin(), 0.0, 1.02, 0.0), 1_000 * MS)
    }

    /// The [`super::HEARD`] class of the cell at `p`.
    fn heard_of(m: &EvidenceMap, p: Point2<f64>) -> u32 {
        (mark(m, p) & super::HEARD) >> super::HEARD_SHIFT
    }

    #[test]
    fn a_post_heard_only_near_an_axis_is_not_cleared_by_wider_looks_and_a_look_within_its_class_clears_it()
     {
        let config = Config::default();
        assert!(config.perception.map.heard_by_size);
        let occupied = config.perception.map.occupied_threshold as f32;
        let (a, b, c) = (
            config.sonar.half_angle_a_deg,
            config.sonar.half_angle_b_deg,
            config.sonar.half_angle_c_deg,
        );
        let untouched = post_after_clear_looks(&config, None);
        assert!(untouched >= occupied, "{untouched}");
        // Looks that have the post between pattern B's edge and the free cone's: a
        // quarter-inch dowel is not heard there, so they say nothing of it, and it is
        // exactly as if no cone had covered it.
        let wide = (b + c) / 2.0;
        let after = post_after_clear_looks(&config, Some(wide));
        assert!(
            (after - untouched).abs() < 1e-6,
            "{after} against {untouched}"
        );
        // Within pattern B's cone too, as the post was only heard within A's.
        let after = post_after_clear_looks(&config, Some((a + b) / 2.0));
        assert!(
            (after - untouched).abs() < 1e-6,
            "{after} against {untouched}"
        );
        // A look that has it within pattern A's cone would have heard it: cleared.
        let after = post_after_clear_looks(&config, Some(a / 2.0));
        assert!(after < occupied, "{after}");
        // Without the rule, the wide looks take evidence away as any look does.
        let mut off = config.clone();
        off.perception.map.heard_by_size = false;
        let after = post_after_clear_looks(&off, Some(wide));
        assert!(after < untouched - 1.0, "{after} against {untouched}");
    }

    #[test]
    fn a_cell_heard_far_off_an_axis_is_cleared_by_a_look_of_that_class() {
        let config = Config::default();
        let (b, c) = (config.sonar.half_angle_b_deg, config.sonar.half_angle_c_deg);
        let occupied = config.perception.map.occupied_threshold as f32;
        // Sensor 2 turned −20° hears something at 1.02 m: its arc's point on +x, 20° off
        // its axis, is of the free cone's class (beyond pattern B, within `sonar.pattern`).
        let off = (b + c) / 2.0;
        let q = polar(Point2::origin(), 0.0, 1.02, 0.0);
        let mut m = EvidenceMap::new(&config);
        hear_turned(&mut m, -off, 1.02, 0);
        assert_eq!(heard_of(&m, q), 2);
        let heard = m.log_odds(q, 400 * MS);
        assert!(heard >= occupied, "{heard}");
        // A later echo on sensor 1's axis from the same place widens nothing: the cell
        // keeps the widest class it was heard from.
        m.insert(
            1,
            1.02,
            450 * MS,
            &Isometry2::identity(),
            Point2::origin(),
            0.0,
        );
        assert_eq!(heard_of(&m, q), 2);
        // Clear looks that have it as far off their axis clear it.
        let turned = Isometry2::new(nalgebra::Vector2::zeros(), (-off - 2.0).to_radians());
        for k in 0..8 {
            m.insert(3, 5.0, (500 + k * 100) * MS, &turned, Point2::origin(), 0.0);
        }
        let after = m.log_odds(q, 1_300 * MS);
        assert!(after < occupied, "{after}");
    }

    #[test]
    fn free_evidence_that_takes_an_off_axis_cell_to_free_clears_its_mark() {
        let config = Config::default();
        let off = (config.sonar.half_angle_a_deg + config.sonar.half_angle_c_deg) / 2.0;
        let ghost = polar(Point2::origin(), 0.0, 1.02, off);
        let mut m = EvidenceMap::new(&config);
        hear_post(&mut m);
        assert_ne!(mark(&m, ghost) & super::OFF_AXIS, 0);
        // A sensor whose axis runs through the cell's centre and reads well beyond it.
        let (ix, iy) = m.cell_of(ghost);
        let towards = (f64::from(iy) + 0.5)
            .atan2(f64::from(ix) + 0.5)
            .to_degrees();
        assert!((towards - off).abs() < 3.0, "{towards}");
        let mut from = 500;
        while m.log_odds(ghost, from * MS) > 0.0 {
            assert_ne!(mark(&m, ghost) & super::OFF_AXIS, 0);
            hear_turned(&mut m, towards, 3.0, from);
            from += 500;
            assert!(
                from < 10_000,
                "never cleared: {}",
                m.log_odds(ghost, from * MS)
            );
        }
        assert_eq!(mark(&m, ghost) & super::OFF_AXIS, 0);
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
            m.insert(1, 3.0, t, &ahead, Point2::origin(), 0.0);
        }
        assert!(m.log_odds(post, 11_400 * MS) <= map_config.free_threshold as f32);
    }

    #[test]
    fn evidence_fades_as_exp_of_its_age_across_epochs_and_a_new_time_constant() {
        let mut config = Config::default();
        // Every cell at the plain decay, watched or not.
        config.perception.map.unobserved_decay = config.perception.map.decay;
        let tau = config.perception.map.decay;
        let mut map = EvidenceMap::new(&config);
        let ahead = Isometry2::identity();
        let origin = Point2::origin();
        let t0 = 5 * S;
        // An echo at 2 m on the axis: the band there is occupied.
        map.insert(1, 2.0, t0, &ahead, origin, 0.0);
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
        map.insert(1, 2.0, 55 * S, &ahead, origin, 0.0);
        let l55 = map.log_odds(band, 55 * S);
        let behind = Isometry2::new(nalgebra::Vector2::new(0.0, 0.0), std::f64::consts::PI);
        map.insert(2, 1.0, 62 * S, &behind, origin, 0.0);
        let got = map.log_odds(band, 63 * S);
        let want = l55 * (-8.0 / tau).exp() as f32;
        assert!((got / want - 1.0).abs() < 1e-4, "{got} against {want}");
        // A new time constant keeps every cell's age: 1 s old, now read with 4 s.
        let mut map = EvidenceMap::new(&config);
        map.insert(1, 2.0, t0, &ahead, origin, 0.0);
        config.perception.map.decay = 4.0;
        config.perception.map.unobserved_decay = 4.0;
        map.reconfigure(&config);
        let got = map.log_odds(band, t0 + S);
        assert!((got - expect(1.0, 4.0)).abs() < 1e-5, "{got}");
    }

    /// The threat the map holds at `now_ns`, the platform at the origin driving
    /// straight ahead at 0.3 m/s.
    fn threat_ahead(m: &mut EvidenceMap, now_ns: u64) -> Option<crate::perception::threat::Threat> {
        use crate::collision::CollisionModel;
        let model =
            crate::collision::exact::ExactModel::new(crate::platform::Footprint::THESIS, 5.0);
        let path = model.path(&crate::collision::Twist::new(0.3, 0.0, 0.0));
        let mut out = crate::perception::threat::ObstacleSet::default();
        m.evaluate(&path, now_ns, &Isometry2::identity(), 3.0, &mut out)
    }

    #[test]
    fn a_cell_found_faded_is_judged_again_after_new_evidence_an_earlier_look_or_a_longer_decay() {
        let (mut m, mut config) = map(2.0);
        hear_post(&mut m);
        assert!(threat_ahead(&mut m, 400 * MS).is_some());
        // Ten decay times later it has faded, and the scan has lowered its cells.
        assert!(threat_ahead(&mut m, 20 * S).is_none());
        assert!(m.flags.iter().all(|&f| f & RAISED == 0));
        // Judged at an earlier time, it is there again: the same answer as before.
        assert!(threat_ahead(&mut m, 400 * MS).is_some());
        assert!(threat_ahead(&mut m, 20 * S).is_none());
        // A much longer decay keeps it, 20 s on.
        config.perception.map.decay = 200.0;
        config.perception.map.unobserved_decay = 200.0;
        m.reconfigure(&config);
        assert!(threat_ahead(&mut m, 20 * S).is_some());
        // And new evidence raises it again under the old decay.
        let (mut m, _) = map(2.0);
        hear_post(&mut m);
        assert!(threat_ahead(&mut m, 20 * S).is_none());
        m.insert(
            1,
            1.02,
            20 * S,
            &Isometry2::identity(),
            Point2::origin(),
            0.0,
        );
        assert!(threat_ahead(&mut m, 20 * S).is_some());
    }

    #[test]
    fn readings_tagged_across_the_tags_wrap_each_count_once_per_cell() {
        // A cell half a metre down the axis, which two readings leave short of the
        // lowest log-odds.
        let free = Point2::new(0.52, 0.0);
        let ahead = Isometry2::identity();
        let config = Config::default();
        // The same three readings with fresh tags, and with tags that wrap among them:
        // the first reading's tag 1, then the last tag on a cone looking away, then
        // 1 again on the first cone, which must not take the cells the first reading
        // tagged as already counted.
        let behind = Isometry2::new(nalgebra::Vector2::zeros(), std::f64::consts::PI);
        let mut fresh = EvidenceMap::new(&config);
        let mut wrapped = EvidenceMap::new(&config);
        for (k, pose) in [ahead, behind, ahead].iter().enumerate() {
            if k == 1 {
                wrapped.tag = super::TAG_MASK - 1;
            }
            for m in [&mut fresh, &mut wrapped] {
                m.insert(1, 1.02, k as u64 * 100 * MS, pose, Point2::origin(), 0.0);
            }
        }
        assert_eq!((fresh.tag, wrapped.tag), (3, 1));
        let (a, b) = (
            fresh.log_odds(free, 200 * MS),
            wrapped.log_odds(free, 200 * MS),
        );
        assert_eq!(a.to_bits(), b.to_bits(), "{a} against {b}");
        // Both readings on the axis count: more than one reading's free evidence.
        let lowest = config.perception.map.min_log_odds as f32;
        assert!(
            a < config.perception.map.free_evidence as f32 && a > lowest,
            "{a}"
        );
    }

    #[test]
    fn a_reload_of_the_evidence_weighs_the_next_readings_with_it() {
        let mut config = Config::default();
        let mut reloaded = EvidenceMap::new(&config);
        config.perception.map.free_evidence = -0.3;
        config.perception.map.occupied_evidence = 2.0;
        reloaded.reconfigure(&config);
        let mut fresh = EvidenceMap::new(&config);
        for m in [&mut reloaded, &mut fresh] {
            hear_post(m);
        }
        for p in [Point2::new(0.52, 0.0), Point2::new(1.02, 0.0)] {
            let (a, b) = (reloaded.log_odds(p, 400 * MS), fresh.log_odds(p, 400 * MS));
            assert_eq!(a.to_bits(), b.to_bits(), "{p}: {a} against {b}");
        }
    }

    #[test]
    fn a_cell_the_range_crosses_in_front_of_its_centre_is_judged_on_the_arc() {
        use super::on_the_arc;
        let sensor = Isometry2::new(nalgebra::Vector2::new(1.0, 2.0), 0.5);
        let cos = 40f64.to_radians().cos();
        let at = |range: f64, deg: f64| {
            let (s, c) = deg.to_radians().sin_cos();
            sensor * Point2::new(range * c, range * s)
        };
        // 1.5 cm in front of a 1.04 m range, 10° off the axis: on the arc, on its ray.
        let q = at(1.025, 10.0);
        let judged = on_the_arc(q, &sensor, 1.04, 0.025, cos);
        assert!((judged - at(1.04, 10.0)).norm() < 1e-12, "{judged}");
        // Behind the range, more than half a cell in front of it, outside the cone,
        // or at the sensor: where it is.
        for q in [at(1.05, 10.0), at(1.01, 10.0), at(1.03, 45.0), at(0.0, 0.0)] {
            assert_eq!(on_the_arc(q, &sensor, 1.04, 0.025, cos), q);
        }
    }

    #[test]
    fn a_wall_is_judged_at_its_echo_not_at_its_cells_centre() {
        // A wall across the axis of a sensor at the origin, read at 1.04 m: the range
        // falls 1.5 cm behind the centres of the cells [1.00, 1.05) beside the axis,
        // which the band raises. A footprint 6 cm wide driving along the axis meets
        // only those. Judged at the centres, the threat is 1.5 cm short of the echo;
        // judged on the arc, it is at the echo.
        use crate::collision::CollisionModel;
        let narrow = crate::platform::Footprint {
            front: 0.05,
            back: 0.05,
            half_width: 0.03,
        };
        let path = crate::collision::exact::ExactModel::new(narrow, 5.0)
            .path(&crate::collision::Twist::new(0.3, 0.0, 0.0));
        let threat_at = |judge_at_range: bool| {
            let mut config = Config::default();
            config.perception.map.judge_at_range = judge_at_range;
            let mut m = EvidenceMap::new(&config);
            hear_wall(&mut m, 1.04);
            let mut out = crate::perception::threat::ObstacleSet::default();
            m.evaluate(&path, 200 * MS, &Isometry2::identity(), 3.0, &mut out)
                .expect("the wall is in the path")
        };
        let (centre, arc) = (threat_at(false), threat_at(true));
        assert!(
            (centre.path_length_m - (1.025 - narrow.front)).abs() < 1e-9,
            "{} at {}",
            centre.path_length_m,
            centre.point
        );
        // On the arc, 1.4° off the axis: 1.04 · cos 1.4° along it.
        let on_arc = 1.04 * (0.025f64).atan2(1.025).cos() - narrow.front;
        assert!(
            (arc.path_length_m - on_arc).abs() < 1e-9
                && (arc.point.coords.norm() - 1.04).abs() < 1e-9,
            "{} at {}",
            arc.path_length_m,
            arc.point
        );
    }

    #[test]
    fn a_cell_is_sixteen_bytes_on_one_cache_line() {
        assert_eq!(std::mem::size_of::<super::Cell>(), 16);
        assert_eq!(std::mem::align_of::<super::Cell>(), 16);
    }

    #[test]
    fn keys_tell_the_world_cells_of_one_slot_apart() {
        let config = Config::default();
        let m = EvidenceMap::new(&config);
        let n = m.side as i32;
        // World cells of one slot are n apart; their keys differ unless n · 2^16 apart.
        for ix in [-3 * n, -n, 0, 5, n, 7 * n, 1000 * n] {
            for d in [1, 2, 100, 65_535] {
                assert_ne!(super::key(ix, 4), super::key(ix + d * n, 4), "{ix} {d}");
                assert_ne!(super::key(4, ix), super::key(4, ix + d * n), "{ix} {d}");
            }
            assert_eq!(super::key(ix, 4), super::key(ix + 65_536 * n, 4));
        }
    }

    #[test]
    fn the_log_odds_clamp_is_the_clamp() {
        for l in [
            -5.0f32, -2.0, -1.999, -0.0, 0.0, 0.5, 2.999, 3.0, 3.001, 1e30, -1e30,
        ] {
            let want = l.clamp(-2.0, 3.0);
            assert_eq!(
                clamp_log_odds(l, -2.0, 3.0).to_bits(),
                want.to_bits(),
                "{l}"
            );
        }
    }

    /// A reading: the sensor, its range, and the sensor's pose (x, y, heading in °).
    type Taken = (u8, f64, (f64, f64, f64));

    fn pose_of((x, y, deg): (f64, f64, f64)) -> Isometry2<f64> {
        Isometry2::new(nalgebra::Vector2::new(x, y), deg.to_radians())
    }

    /// The log-odds of every cell of the window around the origin, at `now_ns`.
    fn every_cell(m: &EvidenceMap, now_ns: u64) -> Vec<f32> {
        let r = m.params.resolution;
        let h = m.half;
        let mut out = Vec::new();
        for ix in -h..=h {
            for iy in -h..=h {
                let q = Point2::new((f64::from(ix) + 0.5) * r, (f64::from(iy) + 0.5) * r);
                out.push(m.log_odds(q, now_ns));
            }
        }
        out
    }

    /// A map that took `history` one by one, 10 ms apart, and then `batch` deferred, 1
    /// ms apart, its free sweeps waiting; and the first of the batch's times.
    fn batch_taken(history: &[Taken], batch: &[Taken]) -> (EvidenceMap, u64) {
        let (mut m, _) = map(2.0);
        for (k, &(s, r, p)) in history.iter().enumerate() {
            m.insert(s, r, k as u64 * 10 * MS, &pose_of(p), Point2::origin(), 0.0);
        }
        let t0 = history.len() as u64 * 10 * MS;
        for (k, &(s, r, p)) in batch.iter().enumerate() {
            m.insert_deferred(s, r, t0 + k as u64 * MS, &pose_of(p), Point2::origin(), 0.0);
        }
        (m, t0)
    }

    fn readings() -> impl proptest::strategy::Strategy<Value = Vec<Taken>> {
        proptest::collection::vec(
            (
                1u8..=12,
                0.1f64..6.5,
                (-0.3f64..0.3, -0.3f64..0.3, -180.0f64..180.0),
            ),
            1..=24,
        )
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(48))]

        /// A cell judged on the arc ([`super::on_the_arc`]) is never nearer to the sensor
        /// than its centre, at most half a cell farther, on the same ray, and moved only
        /// when the arc crosses it in front of its centre.
        #[test]
        fn a_cell_judged_on_the_arc_is_never_nearer_and_stays_on_its_ray(
            (x, y, heading) in (-50.0f64..50.0, -50.0f64..50.0, -7.0f64..7.0),
            (d, bearing) in (0.0f64..4.0, -1.2f64..1.2),
            range in 0.1f64..4.0,
        ) {
            let pose = Isometry2::new(nalgebra::Vector2::new(x, y), heading);
            let q = pose * Point2::new(d * bearing.cos(), d * bearing.sin());
            let judged = super::on_the_arc(q, &pose, range, 0.025, 40f64.to_radians().cos());
            let (from, to) = ((q - pose.translation.vector).coords, (judged - pose.translation.vector).coords);
            proptest::prop_assert!(to.norm() >= from.norm() - 1e-9);
            proptest::prop_assert!(to.norm() <= from.norm() + 0.025 + 1e-9);
            proptest::prop_assert!((from.x * to.y - from.y * to.x).abs() <= 1e-9 * (1.0 + to.norm_squared()));
            let moved = (judged - q).norm() > 1e-12;
            let crosses = d < range && range - d <= 0.025 && bearing.abs() <= 40f64.to_radians();
            proptest::prop_assert!(!moved || crosses);
            if moved {
                proptest::prop_assert!((to.norm() - range).abs() < 1e-9);
            }
        }

        /// A free ring's folded map to cells ([`super::Sweep::ring`]) finds the cell
        /// that the sensor's pose and the point find ([`super::Sweep::cell`]), for
        /// every point of every arc size, wherever the window lies, but for points
        /// within rounding of a cell's edge (or of the window's).
        #[test]
        fn a_rings_folded_map_finds_the_cells_of_its_points(
            x in -300.0f64..300.0,
            y in -300.0f64..300.0,
            heading in -7.0f64..7.0,
            rho in 0.01f64..4.2,
            shift in (-40i32..40, -40i32..40),
        ) {
            use super::{SweepPoint, arcs};
            let (m, _) = map(2.0);
            let side = m.side;
            let tables: Vec<u32> = (0..side as u32).collect();
            let centre = m.cell_of(Point2::new(x, y));
            let first = (centre.0 - m.half + shift.0, centre.1 - m.half + shift.1);
            let grid = m.sweep(first, (&tables, &tables));
            let pose = Isometry2::new(nalgebra::Vector2::new(x, y), heading);
            let ring = grid.ring(&pose, rho);
            let k = m.params.per_metre;
            for n in [2, 3, 17, 86, 169] {
                let mut arc: Vec<SweepPoint> = Vec::new();
                arcs::sweep_into(0.6, n, super::evidence_of(&m.params), &mut arc);
                for point in &arc {
                    let q = pose * Point2::new(rho * point.dir.0, rho * point.dir.1);
                    let near_edge = |v: f64| (v - v.round()).abs() < 1e-6;
                    if near_edge(q.x * k) || near_edge(q.y * k) {
                        continue;
                    }
                    proptest::prop_assert_eq!(ring.cell(point.dir), grid.cell(q));
                }
            }
        }

        /// A batch's free sweeps only lower cells: the map before they are settled holds
        /// every cell at least as likely occupied as after, so a threat judged then is
        /// never missing an obstacle the settled map has.
        #[test]
        fn settling_a_batch_only_lowers_its_cells(history in readings(), batch in readings()) {
            let (mut m, t0) = batch_taken(&history, &batch);
            let now = t0 + 50 * MS;
            let early = every_cell(&m, now);
            m.settle();
            let settled = every_cell(&m, now);
            // (Within rounding: a cell a sweep touches is decayed to the sweep's echo
            // time and then on, the same in exact arithmetic, e^−a·e^−b = e^−(a+b).)
            for (i, (e, s)) in early.iter().zip(&settled).enumerate() {
                proptest::prop_assert!(*s <= e + 1e-6, "cell {}: {} early, {} settled", i, e, s);
            }
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(48))]

        /// A free sweep never makes a cell big, and every slot's flags tell whether its
        /// cell is big: what lets [`EvidenceMap::settle`] find the cells of all of a
        /// sweep's rings, testing the stripe's points against the flags, before it
        /// updates any (a point that test lets by, [`add_free`] turns away by the cell's
        /// own mark, so the updates are those of a loop a ring).
        #[test]
        fn settling_a_batch_makes_no_cell_big_and_the_flags_tell_the_big_ones(
            history in readings(),
            batch in readings(),
        ) {
            let (mut m, _) = batch_taken(&history, &batch);
            let big = |m: &EvidenceMap| -> Vec<(usize, u32)> {
                m.cells
                    .iter()
                    .enumerate()
                    .filter(|(_, c)| c.mark & super::BIG != 0)
                    .map(|(i, c)| (i, c.key))
                    .collect()
            };
            let before = big(&m);
            m.settle();
            for cell in big(&m) {
                proptest::prop_assert!(before.contains(&cell), "slot {} made big", cell.0);
            }
            for (i, c) in m.cells.iter().enumerate() {
                proptest::prop_assert_eq!(m.flags[i] & super::IS_BIG != 0, c.mark & super::BIG != 0, "slot {}", i);
            }
        }
    }

    #[test]
    fn a_batch_of_readings_whose_cones_do_not_meet_settles_to_the_readings_taken_one_by_one() {
        // Four sensors 0.3 m out from the origin, each looking outwards, so that no cell
        // lies in two cones: the order of their evidence cannot matter, and the batch,
        // its sweeps put off, must read as the readings taken one at a time. The last
        // two come 61 s (30 decay time constants) after the first two, so the decay's
        // epoch moves between the first two bands and their sweeps: a sweep weighed in
        // the old epoch would read as fresh evidence, not faded.
        let (mut batch, config) = map(2.0);
        let (mut one_by_one, _) = map(2.0);
        let readings = [
            (1, 1.5, (0.3, 0.0, 0.0), 0),
            (2, 6.4, (0.0, 0.3, 90.0), MS),
            (3, config.sonar.min_range, (-0.3, 0.0, 180.0), 61 * S),
            (4, 2.0, (0.0, -0.3, -90.0), 61 * S + MS),
        ];
        for &(sensor, range, at, t) in &readings {
            batch.insert_deferred(sensor, range, t, &pose_of(at), Point2::origin(), 0.0);
            one_by_one.insert(sensor, range, t, &pose_of(at), Point2::origin(), 0.0);
        }
        // Three sweeps wait: a reading at the sensor's floor vouches for nothing free.
        assert_eq!(batch.n_unswept, 3);
        assert!(batch.unsettled());
        batch.settle();
        assert!(!batch.unsettled());
        let now = 61 * S + 10 * MS;
        let (b, o) = (every_cell(&batch, now), every_cell(&one_by_one, now));
        for (i, (b, o)) in b.iter().zip(&o).enumerate() {
            assert!(
                (b - o).abs() <= 1e-6,
                "cell {i}: {b} batched, {o} one by one"
            );
        }
        // The last reading's sweep is there, and the first one's has faded.
        assert!(at(&batch, 1.0, -90.0, now) < -0.1);
        assert!(batch.log_odds(Point2::new(1.0, 0.0), now).abs() < 1e-6);
    }

    #[test]
    fn a_free_sweep_put_off_passes_by_a_band_raised_after_it() {
        // A sensor at the origin reads 3 m ahead, its sweep put off; another, 0.5 m to
        // the side and turned in, hears something at 1 m that lies inside the first
        // cone. Settled, the second echo's band is what it would be alone: the first
        // look, which came before it, does not clear it.
        let (mut batch, config) = map(2.0);
        let (mut alone, _) = map(2.0);
        let side = pose_of((0.0, -0.5, 30.0));
        batch.insert_deferred(1, 3.0, 0, &Isometry2::identity(), Point2::origin(), 0.0);
        batch.insert_deferred(2, 1.0, MS, &side, Point2::origin(), 0.0);
        batch.settle();
        alone.insert(2, 1.0, MS, &side, Point2::origin(), 0.0);
        let occupied = config.perception.map.occupied_threshold as f32;
        let on_band = side * Point2::new(1.0 + config.perception.map.band / 2.0, 0.0);
        assert!(
            on_band.x < 2.5 && on_band.y.abs() < on_band.x * 0.5,
            "{on_band}"
        );
        let (b, a) = (
            batch.log_odds(on_band, 2 * MS),
            alone.log_odds(on_band, 2 * MS),
        );
        assert!(a >= occupied, "{a}");
        assert_eq!(b, a);
        // And the first look's free evidence is there, nearer than the band.
        assert!(batch.log_odds(Point2::new(0.6, 0.0), 2 * MS) < 0.0);
    }

    /// 100,000 values from the workspace's generator, within about ±9,200 and with
    /// their fractions down to 1e-15, for the rounding helpers' tests.
    fn random_values(seed: u64) -> impl Iterator<Item = f64> {
        let mut rng = crate::sim::rng::SplitMix64::new(seed);
        (0..100_000).map(move |_| (rng.next_u64() as i64 as f64) * 1e-15)
    }

    #[test]
    fn ceil_usize_is_the_ceil_cast() {
        let special = [
            0.0,
            -0.0,
            0.5,
            1.0,
            1.0 + f64::EPSILON,
            2.5,
            84.000_000_001,
            -0.5,
            -1.5,
            1e30,
            f64::MAX,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            4503599627370495.5,
        ];
        for v in special
            .into_iter()
            .chain(random_values(0x9e37_79b9_7f4a_7c15))
        {
            assert_eq!(ceil_usize(v), v.ceil() as usize, "{v}");
        }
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
        for v in special
            .into_iter()
            .chain(random_values(0x2545_f491_4f6c_dd1d))
        {
            assert_eq!(floor_i32(v), v.floor() as i32, "{v}");
        }
    }
}
