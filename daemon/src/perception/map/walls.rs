//! Echoes that a wall explains (`perception.map.wall_tolerance`).
//!
//! A rough wall scatters the beam back from its nearest point inside the cone (SPEC
//! §11.1): for a sensor that does not face it, that point is at the cone's edge. The
//! reading's arc, though, spans the whole cone, and off the wall it crosses whatever
//! lies ahead: in a corridor 1.4 m wide a front sensor's arc crosses the path 0.5 to
//! 1 m ahead, where nothing is, while the platform stands as much as while it drives.
//! One reading cannot tell where on its arc the echo came from; the other sensors can.
//!
//! A straight wall at offset `c` along a unit normal `n` (the points `q` with
//! `n·q = c`) gives each sensor that faces it an echo from the direction of its cone
//! most nearly along `n`, at the range that reaches the wall along that direction:
//! the foot of the perpendicular when the cone holds it, the cone's edge otherwise.
//! Turned round, a reading names one wall for each normal: the one through the point
//! at its range along that direction ([`offset`]). When another sensor's recent reading
//! names the same wall, within the tolerance, the two echoes are one wall's, and the
//! wall explains this one. Its source is where the arc meets the wall: a point of the
//! arc farther from the wall than the tolerance takes none of the echo's occupied
//! evidence and is not judged as an unknown point of the arc. The free evidence inside
//! the range is unchanged.
//!
//! The normals tried first are the platform's four axes: walls beside the path, ahead
//! and behind it, as in corridors, rooms and doorways the platform drives along or
//! towards; one other reading that agrees is enough there. A reading none of them
//! explains may be explained by a wall at any angle ([`oblique`], with
//! `perception.map.oblique_walls`): there one other reading proves nothing, since two
//! arcs always have common tangents, and two others must agree. Turned round, a
//! reading's wall at each normal is its arc's support: the farthest point of the arc
//! along the normal, which is what [`offset`] finds, so a common tangent of two
//! readings is where the two support functions cross.
//!
//! What it gives up: an obstacle hidden at the wall's range, in the part of the arc the
//! wall explains away, is not raised by this sensor until it is nearer than the wall
//! by the tolerance; other sensors that hear it raise it at once. Two echoes from
//! something that is not a wall (a post straight ahead heard by two front sensors at
//! the same range) may name a wall facing the platform; the part of the arc kept is
//! then the band of width 2 × tolerance around that wall, which holds the post while
//! it is ahead of both sensors: within ±18° of the foot at 1 m, ±26° at 0.5 m.

use super::Placed;
use nalgebra::{Point2, Vector2};

/// A direction of the cone must meet the wall at least this squarely (its cosine with
/// the normal): an echo grazing along a wall names no offset worth comparing.
pub const MIN_COS: f64 = 0.2;

/// The rule's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// How far two readings' walls may differ and still be one, and how far from the
    /// wall a point of the arc may lie and still be its source (m; 0: off).
    pub tolerance: f64,
    /// Cosine and sine of the echo cone's half-angle (pattern D's: a wall is a large
    /// target).
    pub cos_half_angle: f64,
    pub sin_half_angle: f64,
    /// How much older than the reading another sensor's may be (ns).
    pub window_ns: u64,
    /// The sonar's minimum range (m): a reading there is clipped and names no wall.
    pub min_range: f64,
    /// A reading at or beyond this range saw nothing and names no wall (m).
    pub reliable_range: f64,
    /// Walls at any angle too, each named by three readings at least
    /// (`perception.map.oblique_walls`, [`oblique`]).
    pub oblique: bool,
}

/// A straight wall: the points `q` with `n·q = c`, `n` a unit vector (odometry frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wall {
    /// The wall's normal, pointing away from the sensors that hear it.
    pub n: Vector2<f64>,
    /// Its offset along `n` (m).
    pub c: f64,
}

impl Wall {
    /// Whether `q` lies farther from the wall than the tolerance: not where the echo
    /// that the wall explains came from.
    pub fn off(&self, q: Point2<f64>, s: &Settings) -> bool {
        (self.n.dot(&q.coords) - self.c).abs() > s.tolerance
    }
}

/// The offset along `n` of the wall that would give `reading` its echo: through the
/// point at its range along the direction of its cone most nearly along `n`, and
/// whether that is the foot of the perpendicular (the cone holds the normal) rather
/// than the cone's edge. None when no direction of the cone meets such a wall squarely
/// enough ([`MIN_COS`]).
pub fn offset(reading: &Placed, n: &Vector2<f64>, s: &Settings) -> Option<(f64, bool)> {
    let (dn, foot) = squareness(reading, n, s)?;
    Some((
        n.dot(&reading.pose.translation.vector) + reading.range_m * dn,
        foot,
    ))
}

/// How squarely the direction of `reading`'s cone most nearly along `n` meets a wall of
/// normal `n` (their cosine), and whether that direction is the foot of the
/// perpendicular rather than the cone's edge; None below [`MIN_COS`].
fn squareness(reading: &Placed, n: &Vector2<f64>, s: &Settings) -> Option<(f64, bool)> {
    let rot = reading.pose.rotation;
    let axis = rot * Vector2::x();
    let (cos_a, sin_a) = (s.cos_half_angle, s.sin_half_angle);
    // The foot of the perpendicular when the cone holds it, else the nearer edge.
    let foot = axis.dot(n) >= cos_a;
    let dn = if foot {
        1.0
    } else {
        let side = if axis.perp(n) >= 0.0 { 1.0 } else { -1.0 };
        (rot * Vector2::new(cos_a, side * sin_a)).dot(n)
    };
    (dn >= MIN_COS).then_some((dn, foot))
}

/// The wall that explains `reading`, the latest of sensor slot `own`, with the
/// platform's heading `heading` (rad, odometry frame) at its echo: of the walls it
/// names along the platform's four axes, the one that the most other sensors' readings
/// in `latest` name too, within the tolerance; of those, the one that most of these
/// readings name through the foot of their perpendicular, the strongest echo a wall
/// gives and the only one a smooth wall gives; and of those the most closely. None
/// when the rule is off, the reading is clipped or saw nothing, or no other reading
/// agrees.
///
/// The feet come before the closeness because two front sensors hearing something
/// ahead at one range name both a wall ahead, through their feet, and a wall beside
/// the path, through their cones' edges, a centimetre or two apart: the readings of a
/// driving platform are taken 49 ms apart, and that moves the wall ahead by as much as
/// the one beside. Taken as the wall beside, the echo ahead was explained away.
pub fn explain(
    own: usize,
    reading: &Placed,
    heading: f64,
    latest: &[Option<Placed>],
    s: &Settings,
) -> Option<Wall> {
    if s.tolerance.is_nan() || s.tolerance <= 0.0 || !usable(reading, s) {
        return None;
    }
    let (cos_h, sin_h) = (heading.cos(), heading.sin());
    let mut best = None;
    // Ahead, to the left, behind and to the right.
    for n in [
        (cos_h, sin_h),
        (-sin_h, cos_h),
        (-cos_h, -sin_h),
        (sin_h, -cos_h),
    ]
    .map(|(x, y)| Vector2::new(x, y))
    {
        keep_better(
            &mut best,
            rank(reading, &n, others(own, reading, latest, s), 1, s),
        );
    }
    best.map(|(_, _, w)| w)
}

/// Whether a reading can name a wall: neither clipped at the floor nor blind.
fn usable(r: &Placed, s: &Settings) -> bool {
    r.range_m > s.min_range && r.range_m < s.reliable_range
}

/// The readings of `latest` but sensor slot `own`'s that may name the same wall as
/// `reading`: usable, and within the window of it.
fn others<'a>(
    own: usize,
    reading: &'a Placed,
    latest: &'a [Option<Placed>],
    s: &'a Settings,
) -> impl Iterator<Item = (usize, &'a Placed)> + 'a {
    latest.iter().enumerate().filter_map(move |(j, o)| {
        let o = o.as_ref()?;
        (j != own && usable(o, s) && reading.stamp_ns.abs_diff(o.stamp_ns) <= s.window_ns)
            .then_some((j, o))
    })
}

/// A candidate wall: how many other readings name it and through how many feet (its
/// own included), their mean difference from it, and the wall.
type Ranked = ((usize, usize), f64, Wall);

/// The wall along `n` that `reading` names, with how many of `others` name it too, at
/// least `at_least` (≥ 1), and through how many feet, and their mean difference from it.
fn rank<'a>(
    reading: &Placed,
    n: &Vector2<f64>,
    others: impl Iterator<Item = (usize, &'a Placed)>,
    at_least: usize,
    s: &Settings,
) -> Option<Ranked> {
    let (c, foot) = offset(reading, n, s)?;
    let (mut agree, mut feet, mut err) = (0usize, usize::from(foot), 0.0f64);
    for (_, o) in others {
        let Some((co, foot_o)) = offset(o, n, s) else {
            continue;
        };
        let e = (co - c).abs();
        if e <= s.tolerance {
            agree += 1;
            feet += usize::from(foot_o);
            err += e;
        }
    }
    (agree >= at_least).then(|| ((agree, feet), err / agree as f64, Wall { n: *n, c }))
}

/// Keeps in `best` the better of it and `candidate`: more readings and feet, then the
/// closer agreement.
fn keep_better(best: &mut Option<Ranked>, candidate: Option<Ranked>) {
    if let Some((rank, mean, wall)) = candidate
        && best.is_none_or(|(b, m, _)| rank > b || (rank == b && mean < m))
    {
        *best = Some((rank, mean, wall));
    }
}

/// Normals on the grid of [`Profiles`], a whole turn.
pub const GRID: usize = 64;

/// The grid's normals, (cos, sin) of `2πk / GRID`.
fn grid_normal(k: usize) -> (f64, f64) {
    let t = std::f64::consts::TAU * k as f64 / GRID as f64;
    (t.cos(), t.sin())
}

/// Each sensor's latest reading as the walls it names, for [`oblique`]: at each normal
/// `n` of a grid of [`GRID`] a turn, the wall's offset less `n·s`, `s` the sensor's
/// position (`range × (n·d)`, `d` the direction of its cone most nearly along `n`, as
/// [`offset`] finds it), or NaN where no direction meets such a wall squarely enough.
/// Apart from the position, so two readings' walls differ by `n·(s_i − s_j)` plus
/// their profiles' difference: smooth in the normal's angle between the grid's points.
#[derive(Debug, Clone)]
pub struct Profiles {
    normals: [(f64, f64); GRID],
    of: [[f64; GRID]; super::MAX_SENSORS_IN_RING],
}

impl Default for Profiles {
    fn default() -> Self {
        Self {
            normals: std::array::from_fn(grid_normal),
            of: [[f64::NAN; GRID]; super::MAX_SENSORS_IN_RING],
        }
    }
}

impl Profiles {
    /// Takes `reading` as sensor slot `slot`'s latest.
    pub fn take(&mut self, slot: usize, reading: &Placed, s: &Settings) {
        let Some(g) = self.of.get_mut(slot) else {
            return;
        };
        for (g, &(cn, sn)) in g.iter_mut().zip(&self.normals) {
            *g = squareness(reading, &Vector2::new(cn, sn), s)
                .map_or(f64::NAN, |(dn, _)| reading.range_m * dn);
        }
    }
}

/// A wall met at any angle that explains `reading`, the latest of sensor slot `own`,
/// when none along the platform's axes does ([`explain`]): a straight wall that two
/// other recent readings in `latest` name too, within the tolerance. Of those, as
/// [`explain`] ranks them: the most readings, then the most feet, then the closest.
///
/// Two readings alone always name a common wall: two arcs have common tangents, and a
/// wall tangent to both explains both. A third one agrees with them only when a wall is
/// there, or when the three echoes came from one small target, whose walls through it
/// keep it on the arcs (the rule then keeps the part of each arc near the target: the
/// triangulation of the three). The common tangents of `reading` and each other one are
/// found on the grid of `profiles` (where their walls' difference changes sign, between
/// two of its normals by linear interpolation); each is then put to the others.
pub fn oblique(
    own: usize,
    reading: &Placed,
    latest: &[Option<Placed>],
    profiles: &Profiles,
    s: &Settings,
) -> Option<Wall> {
    if !s.oblique || s.tolerance.is_nan() || s.tolerance <= 0.0 || !usable(reading, s) {
        return None;
    }
    let mine = profiles.of.get(own)?;
    let at = reading.pose.translation.vector;
    let mut best = None;
    for (j, o) in others(own, reading, latest, s) {
        let Some(g) = profiles.of.get(j) else {
            continue;
        };
        // Reading `o`'s wall less this one's at grid normal `k` (NaN where either
        // names none).
        let d = o.pose.translation.vector - at;
        let diff = |k: usize| {
            let (cn, sn) = profiles.normals[k];
            cn * d.x + sn * d.y + g[k] - mine[k]
        };
        let mut prev = diff(GRID - 1);
        for k in 0..GRID {
            let here = diff(k);
            // A sign change between two walls both named (NaN compares false).
            if (prev < 0.0 && here >= 0.0) || (prev >= 0.0 && here < 0.0) {
                let (c0, s0) = profiles.normals[(k + GRID - 1) % GRID];
                let (c1, s1) = profiles.normals[k];
                let f = prev / (prev - here);
                let n = Vector2::new(c0 + f * (c1 - c0), s0 + f * (s1 - s0)).normalize();
                keep_better(
                    &mut best,
                    rank(reading, &n, others(own, reading, latest, s), 2, s),
                );
            }
            prev = here;
        }
    }
    best.map(|(_, _, w)| w)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Isometry2;

    const MS: u64 = 1_000_000;

    fn settings() -> Settings {
        Settings {
            tolerance: 0.05,
            cos_half_angle: 40f64.to_radians().cos(),
            sin_half_angle: 40f64.to_radians().sin(),
            window_ns: 500 * MS,
            min_range: 0.1524,
            reliable_range: 4.0,
            oblique: true,
        }
    }

    /// A sensor at (x, y) facing `deg`, reading `range_m` at `t_ms`.
    fn sensor(x: f64, y: f64, deg: f64, range_m: f64, t_ms: u64) -> Placed {
        Placed {
            range_m,
            stamp_ns: t_ms * MS,
            pose: Isometry2::new(Vector2::new(x, y), deg.to_radians()),
        }
    }

    /// The latest readings of a ring with only `readings` (slot, reading) in it.
    fn ring(readings: &[(usize, Placed)]) -> [Option<Placed>; 12] {
        let mut latest = [None; 12];
        for &(slot, r) in readings {
            latest[slot] = Some(r);
        }
        latest
    }

    /// What a sensor at height `y` facing `deg` reads of the rough wall y = `wall`:
    /// the range to it along the direction of its 40° cone nearest to the wall's normal.
    fn rough(y: f64, deg: f64, wall: f64) -> f64 {
        let toward = if wall > y { 90.0 } else { -90.0 };
        let d = (toward - deg).clamp(-40.0, 40.0) + deg;
        (wall - y) / d.to_radians().sin()
    }

    #[test]
    fn the_front_sensors_echo_off_a_corridor_wall_is_explained_and_kept_on_it() {
        let s = settings();
        // The left wall of a corridor, 0.7 m off the axis: the platform's front sensor
        // at 15° hears it at its cone's 55° edge, 1 m off; the one at the corner, facing
        // 30°, at its 70° edge.
        let front = sensor(0.29, -0.13, 15.0, rough(-0.13, 15.0, 0.7), 100);
        let corner = sensor(0.29, 0.28, 30.0, rough(0.28, 30.0, 0.7), 60);
        assert!((front.range_m - 1.013).abs() < 1e-3, "{}", front.range_m);
        let latest = ring(&[(6, corner), (7, front)]);
        let wall = explain(7, &front, 0.0, &latest, &s).expect("the wall explains it");
        assert!((wall.n - Vector2::y()).norm() < 1e-9 && (wall.c - 0.7).abs() < 1e-9);
        // The arc's middle, 1 m ahead in the path, is not the source; its edge on the
        // wall is.
        let at = |deg: f64| {
            let a: f64 = deg.to_radians();
            front.pose * Point2::new(front.range_m * a.cos(), front.range_m * a.sin())
        };
        assert!(wall.off(at(0.0), &s));
        assert!(!wall.off(at(40.0), &s));
        // Alone it explains nothing: one reading names a wall for every normal.
        assert_eq!(explain(7, &front, 0.0, &ring(&[(7, front)]), &s), None);
    }

    #[test]
    fn a_wall_fed_ahead_at_one_range_or_a_person_in_a_corridor_is_not_a_side_wall() {
        let s = settings();
        // `hapticd feed --wall`: the two front sensors read the same range, the rest
        // nothing. They agree on a wall ahead (their feet), never on one beside.
        let a = sensor(0.29, -0.13, 15.0, 1.2, 100);
        let b = sensor(0.29, 0.13, -15.0, 1.2, 50);
        let wall = explain(7, &a, 0.0, &ring(&[(7, a), (8, b)]), &s).expect("a wall ahead");
        assert!((wall.n - Vector2::x()).norm() < 1e-9);
        assert!((wall.c - 1.49).abs() < 1e-9);
        // Its foot straight ahead of the sensor is kept.
        assert!(!wall.off(Point2::new(1.49, -0.13), &s));
        // Driving at 0.3 m/s, the other reading was taken 49 ms and 1.5 cm back: the
        // wall ahead it names lies 1.5 cm nearer, and the wall beside that both name
        // through their cones' edges (at 0.43 m) lies only 1.2 cm apart. The wall ahead,
        // which both name through their feet, is still the one (the echo ahead stays).
        let a = sensor(0.29, -0.13, 15.0, 0.686, 100);
        let b = sensor(0.29 - 0.3 * 0.049, 0.13, -15.0, 0.686, 51);
        let wall = explain(7, &a, 0.0, &ring(&[(7, a), (8, b)]), &s).expect("a wall ahead");
        assert!((wall.n - Vector2::x()).norm() < 1e-9, "{wall:?}");
        assert!(!wall.off(Point2::new(0.968, -0.029), &s));
        // A person 0.8 m ahead in the corridor: the front sensor's echo names a wall
        // beside the path that the corner sensor, hearing the real one, does not.
        let front = sensor(0.29, -0.13, 15.0, 0.8, 100);
        let corner = sensor(0.29, 0.28, 30.0, rough(0.28, 30.0, 0.7), 60);
        let latest = ring(&[(6, corner), (7, front)]);
        assert_eq!(explain(7, &front, 0.0, &latest, &s), None);
    }

    #[test]
    fn clipped_blind_stale_and_turned_off_readings_explain_nothing() {
        let s = settings();
        let front = sensor(0.29, -0.13, 15.0, 1.013, 1_000);
        let corner = sensor(0.29, 0.28, 30.0, rough(0.28, 30.0, 0.7), 960);
        let mut latest = ring(&[(6, corner), (7, front)]);
        assert!(explain(7, &front, 0.0, &latest, &s).is_some());
        let off = Settings {
            tolerance: 0.0,
            ..s
        };
        assert_eq!(explain(7, &front, 0.0, &latest, &off), None);
        // The other reading is too old.
        latest[6] = Some(Placed {
            stamp_ns: 400 * MS,
            ..corner
        });
        assert_eq!(explain(7, &front, 0.0, &latest, &s), None);
        // Or it saw nothing, or it touches.
        for r in [4.0, 0.1524] {
            latest[6] = Some(Placed {
                range_m: r,
                ..corner
            });
            assert_eq!(explain(7, &front, 0.0, &latest, &s), None, "{r}");
        }
    }

    /// What a sensor at `(x, y)` facing `deg` reads of the rough wall of the points `q`
    /// with `n·q = c` (`n` a unit vector pointing away from the sensor): the range to its
    /// nearest point inside the 40° cone, the cone swept in hundredths of a degree.
    fn rough_at(x: f64, y: f64, deg: f64, n: Vector2<f64>, c: f64) -> f64 {
        let s = Vector2::new(x, y);
        (-4000..=4000)
            .map(|k| {
                let a = (deg + f64::from(k) / 100.0).to_radians();
                let nd = n.dot(&Vector2::new(a.cos(), a.sin()));
                if nd > 1e-9 {
                    (c - n.dot(&s)) / nd
                } else {
                    f64::INFINITY
                }
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// The platform's four front sensors (slots 6 to 9: x, y, heading) reading, at
    /// 100, 90, 80 and 70 ms, what `range` gives each.
    fn front_ring(range: impl Fn(f64, f64, f64) -> f64) -> [Option<Placed>; 12] {
        let poses = [
            (0.29, 0.28, 30.0),
            (0.29, -0.13, 15.0),
            (0.29, 0.13, -15.0),
            (0.29, -0.28, -30.0),
        ];
        let mut latest = [None; 12];
        for (i, &(x, y, deg)) in poses.iter().enumerate() {
            latest[6 + i] = Some(sensor(x, y, deg, range(x, y, deg), 100 - 10 * i as u64));
        }
        latest
    }

    fn profiles_of(latest: &[Option<Placed>; 12], s: &Settings) -> Profiles {
        let mut profiles = Profiles::default();
        for (slot, r) in latest.iter().enumerate() {
            if let Some(r) = r {
                profiles.take(slot, r, s);
            }
        }
        profiles
    }

    #[test]
    fn a_rough_wall_at_thirty_degrees_that_three_readings_name_explains_each_and_two_do_not() {
        let s = settings();
        // The wall through (2, 0) running at 30° to the path, the platform at the origin
        // heading along +x: its normal away from the platform is at −60°.
        let n = Vector2::new(30f64.to_radians().sin(), -(30f64.to_radians().cos()));
        let c = n.dot(&Vector2::new(2.0, 0.0));
        let latest = front_ring(|x, y, deg| rough_at(x, y, deg, n, c));
        let profiles = profiles_of(&latest, &s);
        let own = 7;
        let front = latest[own].expect("read");
        // No axis of the platform explains it.
        assert_eq!(explain(own, &front, 0.0, &latest, &s), None);
        let wall = oblique(own, &front, &latest, &profiles, &s).expect("the wall explains it");
        let angle = wall.n.y.atan2(wall.n.x).to_degrees();
        assert!((angle + 60.0).abs() < 0.5, "{angle}");
        assert!((wall.c - c).abs() < 0.01, "{} against {c}", wall.c);
        // The echo came from the cone's edge nearest the wall's normal; the arc's middle,
        // ahead in the path, is not where it came from.
        let at = |deg: f64| {
            let a: f64 = deg.to_radians();
            front.pose * Point2::new(front.range_m * a.cos(), front.range_m * a.sin())
        };
        assert!(!wall.off(at(-40.0), &s));
        assert!(wall.off(at(0.0), &s));
        // Two readings always have common tangents: they alone explain nothing.
        let mut two = [None; 12];
        two[6] = latest[6];
        two[7] = latest[7];
        assert_eq!(oblique(own, &front, &two, &profiles_of(&two, &s), &s), None);
        // Nor does the rule when it is off.
        let off = Settings {
            oblique: false,
            ..s
        };
        assert_eq!(oblique(own, &front, &latest, &profiles, &off), None);
    }

    #[test]
    fn a_small_post_that_three_readings_hear_stays_on_whatever_wall_they_name() {
        let s = settings();
        // A post 1.5 m ahead, a little to the left: each sensor reads the range to it.
        let post = Point2::new(1.8, 0.1);
        let latest = front_ring(|x, y, _| (post - Point2::new(x, y)).norm());
        let profiles = profiles_of(&latest, &s);
        let mut named = 0;
        for own in 6..10 {
            let r = latest[own].expect("read");
            if let Some(wall) = explain(own, &r, 0.0, &latest, &s)
                .or_else(|| oblique(own, &r, &latest, &profiles, &s))
            {
                named += 1;
                assert!(!wall.off(post, &s), "sensor slot {own}: {wall:?}");
            }
        }
        // They do name walls: facing the platform, through the post.
        assert!(named > 0);
    }

    #[test]
    fn the_profiles_are_the_offsets_less_the_sensors_position() {
        let s = settings();
        let readings = [
            sensor(0.29, 0.28, 30.0, 1.3, 0),
            sensor(-3.2, 7.5, 171.0, 0.4, 0),
            sensor(12.0, -4.0, -97.5, 3.9, 0),
        ];
        let mut profiles = Profiles::default();
        for (slot, r) in readings.iter().enumerate() {
            profiles.take(slot, r, &s);
            let mut named = 0;
            for k in 0..GRID {
                let (cn, sn) = profiles.normals[k];
                let n = Vector2::new(cn, sn);
                let g = profiles.of[slot][k];
                match offset(r, &n, &s) {
                    Some((c, _)) => {
                        named += 1;
                        let from_profile = g + n.dot(&r.pose.translation.vector);
                        assert!((from_profile - c).abs() < 1e-9, "slot {slot} normal {k}");
                    }
                    None => assert!(g.is_nan(), "slot {slot} normal {k}: {g}"),
                }
            }
            // The cone's half-angle plus the grazing limit, on each side of the axis.
            assert!(named > GRID / 2 && named < GRID, "{named}");
        }
    }
}
