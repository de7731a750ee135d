//! The twelve simulated MB1000 sensors (SPEC §4, §11.1). A reading is the FIRST echo
//! the sensor hears — the MB1000 reports the first return above its threshold
//! (datasheet: "the first detectable target") — with optional Gaussian noise,
//! quantised to whole inches (147 µs per inch) and clamped to the sensor's 6–254 in.
//! Nothing heard within 254 in reads 254 in ("nothing seen reads near the maximum"); a
//! dropout is a missing pulse, invalid in the frame.
//!
//! With `sim.echoes = "physics"` (the default) every echo path is computed in closed
//! form, one rule per kind of target, each with its source:
//! - **Beam patterns by target size.** The MB1000 (LV-MaxSonar-EZ0) datasheet plots four
//!   detection patterns: A a 1/4-inch dowel, B a 1-inch dowel, C a 3.25-inch dowel, D an
//!   11-inch board; "smaller targets are detected over a narrower beam angle and a
//!   shorter distance". A target's half-angle and reach ([`Beam`]) are interpolated in
//!   the logarithm of its size between those four (`sonar.half_angle_*_deg`,
//!   `sim.reach_*`, estimates from the figure). A post's size is its diameter, a flat
//!   face's its length, so a wall is a D target and a thin table leg an A one.
//! - **Smooth flat faces are specular** (Kuc & Siegel 1987; Leonard & Durrant-Whyte
//!   1991, §2.2; Borenstein & Koren on the specular problem of ultrasonic sensing): the
//!   only direct echo comes back along the face's normal through the sensor, so it is
//!   heard only when that foot of the perpendicular lies on the face and inside the
//!   beam, and its range is the perpendicular distance. A wall seen more obliquely than
//!   the half-angle is silent.
//! - **Rough faces scatter** (Lambert's cosine law, as in Kleeman & Kuc, "Sonar
//!   Sensing", Springer Handbook of Robotics, ch. 30): the nearest point of the face
//!   inside the beam echoes, weaker with the incidence angle θ: heard while the range
//!   is at most the reach × cos θ.
//! - **Round posts echo along the radial line** (Leonard & Durrant-Whyte 1991: a
//!   cylinder's specular point faces the sensor): at centre distance − radius, only
//!   when the centre's direction lies inside the cone for the post's diameter. A rough
//!   post also scatters from the part inside the cone, like a rough face.
//! - **Edges** (a wall's free end, a box's corner, the outside of two walls' corner)
//!   diffract a weak echo back from the vertex (Kuc & Siegel 1987, edges): heard like
//!   the thinnest target, pattern A.
//! - **Second reflections and inner corners** (image method, Kuc & Siegel 1987): the
//!   ping goes off one smooth face to another and back; its path is the distance to
//!   the sensor's image in both faces, so a 90° inner corner returns straight back from
//!   its vertex (a retro-reflector), and other pairs give a longer echo than the
//!   direct path, or the only one, when the direct path is silent. Only faces that
//!   face each other do this: at an outer corner (a box's) the image path runs through
//!   the vertex too, but the ping cannot pass from one face to the other, and the
//!   vertex only diffracts ([`inner_corner`]).
//! - **Crosstalk** (the MaxBotix note on running several sensors at once: sensors that
//!   fire together hear each other): a sensor also hears the ping of each other
//!   sensor of its firing group by a reflection (specular, scatter, post, edge), at half
//!   the path's length, as its own timing measures it.
//! - Every path is checked for occlusion by the other shapes.
//!
//! `firmware/harness/mb1000.cpp` emulates the same sensor's pulse timing for the real
//! firmware; it takes ranges as given and leaves the physics to this module.
//!
//! `sim.echoes = "rays"` keeps the older model: rays over one cone, nearest hit.

use super::rng::SplitMix64;
use super::world::{Shape, Surface, World};
use crate::config::{Config, EchoModel, MAX_SENSORS_IN_RING};
use crate::platform::Platform;
use ipc_types::wire::pulse::{M_PER_INCH, MAX_PULSE_US, MIN_PULSE_US, US_PER_INCH};
use nalgebra::{Isometry2, Point2, Vector2};

/// The nearest reading, in inches.
pub const MIN_INCHES: u16 = MIN_PULSE_US / US_PER_INCH as u16;
/// The farthest reading, in inches; also what "nothing seen" reads.
pub const MAX_INCHES: u16 = MAX_PULSE_US / US_PER_INCH as u16;
/// The farthest range a sensor reports (m): 254 in.
pub const MAX_RANGE_M: f64 = MAX_INCHES as f64 * M_PER_INCH;

/// The datasheet's four target sizes (m): patterns A, B, C and D are a 1/4-inch, a
/// 1-inch and a 3.25-inch dowel, and an 11-inch board (MB1000 datasheet, beam figure).
pub const PATTERN_SIZES_M: [f64; 4] = [0.25 * 0.0254, 0.0254, 3.25 * 0.0254, 11.0 * 0.0254];

/// Below this (m) two points coincide and a path leg counts as unobstructed.
const EPS: f64 = 1e-6;

/// A wall's end or a box's corner this near another shape (m) is joined to it, a
/// corner rather than a free, diffracting edge.
const JOINED_M: f64 = 0.01;

/// What an echo came back by.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EchoPath {
    /// Off a smooth face, along its normal.
    Specular,
    /// Scattered by a rough face or post from the nearest point in the beam.
    Scatter,
    /// Off a round post, along the radial line.
    Radial,
    /// Diffracted by a wall's end or a box's corner.
    Edge,
    /// Off two smooth faces in turn: an inner corner, or a longer second reflection.
    SecondReflection,
    /// Another sensor's ping of the same firing group, by a reflection.
    Crosstalk,
    /// The nearest hit of the `rays` model.
    Ray,
}

/// One firing of one sensor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Echo {
    /// Sensor number, 1 to 12.
    pub sensor: u8,
    /// The range of the first echo heard (m), before noise; `None` when nothing is
    /// heard within 254 in.
    pub true_range_m: Option<f64>,
    /// How the first echo came back; `None` when nothing was heard.
    pub path: Option<EchoPath>,
    /// The reading in whole inches, 6 to 254.
    pub inches: u16,
    /// The pulse width the firmware measured (µs): 147 µs per inch, 0 for a dropout.
    pub width_us: u16,
    /// False when the pulse went missing.
    pub valid: bool,
}

impl Echo {
    /// The reading in metres (whole inches).
    pub fn range_m(&self) -> f64 {
        f64::from(self.inches) * M_PER_INCH
    }
}

/// The beam patterns by target size: half-angle and reach of patterns A–D.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Beam {
    /// Half-angles of A, B, C, D (rad).
    pub half_angle: [f64; 4],
    /// Reaches of A, B, C, D (m).
    pub reach: [f64; 4],
}

impl Beam {
    /// The patterns of a (validated) configuration: `sonar.half_angle_{a,b,c,d}_deg`
    /// and `sim.reach_{a,b,c,d}`.
    pub fn from_config(config: &Config) -> Self {
        let (so, si) = (&config.sonar, &config.sim);
        Self {
            half_angle: [
                so.half_angle_a_deg,
                so.half_angle_b_deg,
                so.half_angle_c_deg,
                so.half_angle_d_deg,
            ]
            .map(f64::to_radians),
            reach: [si.reach_a, si.reach_b, si.reach_c, si.reach_d],
        }
    }

    /// Half-angle (rad) and reach (m) for a target `size_m` across: linear in the
    /// logarithm of the size between the datasheet's four targets (their sizes grow
    /// by factors of 3–4, so the logarithm spaces them evenly), A below A's size, D
    /// above D's.
    pub fn for_size(&self, size_m: f64) -> (f64, f64) {
        let x = size_m.max(PATTERN_SIZES_M[0]).ln();
        let xs = PATTERN_SIZES_M.map(f64::ln);
        for k in 0..3 {
            if x < xs[k + 1] {
                let t = ((x - xs[k]) / (xs[k + 1] - xs[k])).clamp(0.0, 1.0);
                let lerp = |v: &[f64; 4]| v[k] + (v[k + 1] - v[k]) * t;
                return (lerp(&self.half_angle), lerp(&self.reach));
            }
        }
        (self.half_angle[3], self.reach[3])
    }
}

/// A sensor as the simulator casts it: mount point, axis and ray directions in the
/// base frame.
#[derive(Debug, Clone, PartialEq)]
struct Cone {
    mount: Point2<f64>,
    axis: Vector2<f64>,
    rays: Vec<Vector2<f64>>,
}

/// A sensor at the moment it fires: its mount and unit axis in the world.
#[derive(Debug, Clone, Copy)]
struct Ping {
    at: Point2<f64>,
    axis: Vector2<f64>,
}

impl Ping {
    /// Whether `q` lies inside this sensor's cone of half-angle `half`.
    fn hears(&self, q: Point2<f64>, half: f64) -> bool {
        let v = q - self.at;
        let n = v.norm();
        n > EPS && v.dot(&self.axis) >= half.cos() * n
    }

    /// The span `[lo, hi]` of the parameter u of `a + e·u` inside the cone of
    /// half-angle `half` (< 90°): between its two edge rays.
    fn clip(&self, a: Point2<f64>, e: Vector2<f64>, half: f64, lo: &mut f64, hi: &mut f64) {
        let cross = |p: Vector2<f64>, q: Vector2<f64>| p.x * q.y - p.y * q.x;
        let rot = |ang: f64| nalgebra::Rotation2::new(ang) * self.axis;
        let (l, r) = (rot(half), rot(-half));
        let w = a - self.at;
        // Right of the left edge: cross(l, v) ≤ 0; left of the right edge: −cross(r, v) ≤ 0.
        for (c0, c1) in [(cross(l, w), cross(l, e)), (-cross(r, w), -cross(r, e))] {
            if c1.abs() < 1e-15 {
                if c0 > 0.0 {
                    *hi = f64::NEG_INFINITY;
                }
            } else if c1 > 0.0 {
                *hi = hi.min(-c0 / c1);
            } else {
                *lo = lo.max(-c0 / c1);
            }
        }
    }
}

/// One flat face of a wall or box.
#[derive(Debug, Clone, Copy)]
struct Face {
    a: Point2<f64>,
    e: Vector2<f64>,
    /// Unit normal: outwards for a box; either side for a wall.
    n: Vector2<f64>,
    two_sided: bool,
    surface: Surface,
    len: f64,
}

impl Face {
    fn new(a: Point2<f64>, b: Point2<f64>, two_sided: bool, surface: Surface) -> Option<Self> {
        let e = b - a;
        let len = e.norm();
        (len > EPS).then(|| Self {
            a,
            e,
            n: Vector2::new(e.y, -e.x) / len,
            two_sided,
            surface,
            len,
        })
    }

    /// Signed distance of `p` from the face's line along its normal.
    fn side(&self, p: Point2<f64>) -> f64 {
        (p - self.a).dot(&self.n)
    }

    /// Whether `p` and `q` both see the reflecting side of the face.
    fn both_see(&self, p: Point2<f64>, q: Point2<f64>) -> bool {
        let (sp, sq) = (self.side(p), self.side(q));
        if self.two_sided {
            sp * sq > 0.0 && sp.abs() > EPS && sq.abs() > EPS
        } else {
            sp > EPS && sq > EPS
        }
    }

    fn param(&self, p: Point2<f64>) -> f64 {
        (p - self.a).dot(&self.e) / (self.len * self.len)
    }

    fn at(&self, u: f64) -> Point2<f64> {
        self.a + self.e * u
    }

    fn mirror(&self, p: Point2<f64>) -> Point2<f64> {
        p - self.n * (2.0 * self.side(p))
    }

    /// Distance from `p` to the face.
    fn distance(&self, p: Point2<f64>) -> f64 {
        (p - self.at(self.param(p).clamp(0.0, 1.0))).norm()
    }
}

/// The directions along `f` from a point `v` on it (within [`JOINED_M`]) towards each
/// of its ends farther than [`JOINED_M`] from `v`: one for a face that ends at `v`, two
/// for a face that `v` lies in the middle of (the bar of a T).
fn arms(f: &Face, v: Point2<f64>) -> impl Iterator<Item = Vector2<f64>> {
    let on = f.distance(v) <= JOINED_M;
    [f.a, f.at(1.0)]
        .into_iter()
        .filter(move |&end| on && (end - v).norm() > JOINED_M)
        .map(move |end| end - v)
}

/// Whether the faces meet at vertex `v` in an inner corner as seen from `from`: two
/// arms of different faces ([`arms`]) less than half a turn apart with `from` strictly
/// between them. The ping can then go from one face to the other and back (a
/// retro-reflector at a right angle); at an outer corner (a box's, the outside of an L)
/// the faces face away from each other, and the vertex only diffracts (an edge).
fn inner_corner<'f>(
    faces: impl Iterator<Item = &'f Face> + Clone,
    v: Point2<f64>,
    from: Point2<f64>,
) -> bool {
    let w = from - v;
    let cross = |a: &Vector2<f64>, b: &Vector2<f64>| a.x * b.y - a.y * b.x;
    faces.clone().enumerate().any(|(i, fi)| {
        faces.clone().enumerate().any(|(j, fj)| {
            i != j
                && arms(fi, v).any(|u| {
                    arms(fj, v).any(|t| {
                        let turn = cross(&u, &t);
                        // u to t turns less than half a turn, and w lies inside: the
                        // same turn from u to w and from w to t.
                        turn.abs() > EPS * u.norm() * t.norm()
                            && cross(&u, &w) * turn > 0.0
                            && cross(&w, &t) * turn > 0.0
                    })
                })
        })
    })
}

/// Appends the flat faces of a shape (none for a post).
fn faces_of(shape: &Shape, out: &mut Vec<Face>) {
    match *shape {
        Shape::Segment { a, b, surface } => out.extend(Face::new(a, b, true, surface)),
        Shape::Box {
            pose,
            half,
            surface,
        } => {
            // Counter-clockwise, so (e.y, −e.x) points out.
            let c = [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)]
                .map(|(sx, sy)| pose * Point2::new(sx * half.x, sy * half.y));
            for k in 0..4 {
                out.extend(Face::new(c[k], c[(k + 1) % 4], false, surface));
            }
        }
        Shape::Post { .. } => {}
    }
}

/// The vertices that diffract: a wall's two ends, a box's four corners.
fn edges_of(shape: &Shape, mut f: impl FnMut(Point2<f64>)) {
    match *shape {
        Shape::Segment { a, b, .. } => {
            f(a);
            f(b);
        }
        Shape::Box { pose, half, .. } => {
            for (sx, sy) in [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)] {
                f(pose * Point2::new(sx * half.x, sy * half.y));
            }
        }
        Shape::Post { .. } => {}
    }
}

/// Whether the straight leg from `p` to `q` crosses no shape (touching at its ends
/// does not count).
fn clear(world: &World, p: Point2<f64>, q: Point2<f64>) -> bool {
    let d = q - p;
    let len = d.norm();
    if len <= EPS {
        return true;
    }
    let dir = d / len;
    world
        .shapes()
        .iter()
        .all(|s| s.ray(p, dir).is_none_or(|t| t <= EPS || t >= len - EPS))
}

/// The first echo found so far: range (m) and path.
#[derive(Debug, Clone, Copy)]
struct First(Option<(f64, EchoPath)>);

impl First {
    fn bound(&self) -> f64 {
        self.0.map_or(MAX_RANGE_M, |(r, _)| r)
    }

    /// Offers an echo at `range`; `check` (occlusion, the costly part) runs only when
    /// it would be the first.
    fn offer(&mut self, range: f64, path: EchoPath, check: impl FnOnce() -> bool) {
        if range.is_finite() && range < self.bound() && check() {
            self.0 = Some((range, path));
        }
    }
}

/// The ring of simulated sensors with their noise and dropouts.
#[derive(Debug, Clone, PartialEq)]
pub struct SonarRing {
    cones: [Option<Cone>; MAX_SENSORS_IN_RING],
    half_angle: f64,
    model: EchoModel,
    beam: Beam,
    crosstalk: bool,
    noise_m: f64,
    dropout: f64,
    rng: SplitMix64,
}

impl SonarRing {
    /// The ring of a (validated) configuration: the platform's sensor poses,
    /// `sim.echoes` with the beam patterns of `[sonar]` and `sim.reach_*`, or
    /// `sim.rays` rays over the half-angle of `sim.pattern` (default `sonar.pattern`);
    /// `sim.crosstalk`, `sim.noise_m`, `sim.dropout` and `sim.seed`.
    pub fn new(config: &Config) -> Self {
        let platform = Platform::from_config(config);
        let sim = &config.sim;
        let half_angle = config
            .sonar
            .half_angle(sim.pattern.unwrap_or(config.sonar.pattern));
        let n = sim.rays.max(1);
        let mut cones: [Option<Cone>; MAX_SENSORS_IN_RING] = Default::default();
        for s in platform.sensors() {
            let rays = (0..n)
                .map(|k| {
                    let bearing = if n == 1 {
                        0.0
                    } else {
                        -half_angle + 2.0 * half_angle * f64::from(k) / f64::from(n - 1)
                    };
                    s.pose.rotation * Vector2::new(bearing.cos(), bearing.sin())
                })
                .collect();
            if let Some(slot) = cones.get_mut(usize::from(s.id).wrapping_sub(1)) {
                *slot = Some(Cone {
                    mount: s.mount(),
                    axis: s.pose.rotation * Vector2::x(),
                    rays,
                });
            }
        }
        Self {
            cones,
            half_angle,
            model: sim.echoes,
            beam: Beam::from_config(config),
            crosstalk: sim.crosstalk,
            noise_m: sim.noise_m,
            dropout: sim.dropout,
            rng: SplitMix64::new(sim.seed),
        }
    }

    /// The `rays` model's cone half-angle (rad).
    pub fn half_angle(&self) -> f64 {
        self.half_angle
    }

    /// The beam patterns by target size of the `physics` model.
    pub fn beam(&self) -> &Beam {
        &self.beam
    }

    /// Whether the ring has sensor `id`.
    pub fn has(&self, id: u8) -> bool {
        self.cone(id).is_some()
    }

    fn cone(&self, id: u8) -> Option<&Cone> {
        self.cones
            .get(usize::from(id).wrapping_sub(1))
            .and_then(Option::as_ref)
    }

    fn ping(&self, pose: &Isometry2<f64>, id: u8) -> Option<Ping> {
        let cone = self.cone(id)?;
        Some(Ping {
            at: pose * cone.mount,
            axis: pose.rotation * cone.axis,
        })
    }

    /// The range of the first echo sensor `id` hears of its own ping with the platform
    /// at `pose`, within 254 in; no crosstalk, noise or quantisation.
    pub fn true_range(&self, world: &World, pose: &Isometry2<f64>, id: u8) -> Option<f64> {
        self.first_echo(world, pose, id, 0).map(|(r, _)| r)
    }

    /// The first echo sensor `id` hears when the sensors of `group` (bit k − 1 for
    /// sensor k) fire with it: its own, or by crosstalk.
    fn first_echo(
        &self,
        world: &World,
        pose: &Isometry2<f64>,
        id: u8,
        group: u16,
    ) -> Option<(f64, EchoPath)> {
        let cone = self.cone(id)?;
        if self.model == EchoModel::Rays {
            let origin = pose * cone.mount;
            return cone
                .rays
                .iter()
                .filter_map(|d| world.ray(origin, pose.rotation * d, MAX_RANGE_M))
                .reduce(f64::min)
                .map(|r| (r, EchoPath::Ray));
        }
        let me = self.ping(pose, id)?;
        let mut faces = Vec::new();
        for s in world.shapes() {
            faces_of(s, &mut faces);
        }
        let mut first = First(None);
        self.bistatic(world, &faces, &me, &me, None, &mut first);
        self.second_reflections(world, &faces, &me, &mut first);
        if self.crosstalk {
            for other in 1..=MAX_SENSORS_IN_RING as u8 {
                if other != id
                    && group & (1 << (other - 1)) != 0
                    && let Some(k) = self.ping(pose, other)
                {
                    self.bistatic(
                        world,
                        &faces,
                        &k,
                        &me,
                        Some(EchoPath::Crosstalk),
                        &mut first,
                    );
                }
            }
        }
        first.0.filter(|&(r, _)| r <= MAX_RANGE_M)
    }

    /// Every single-bounce path from the ping of `k` to the receiver `m` (the same
    /// sensor for its own echo): range = half the path, as the receiver's timing
    /// measures it. `tag` replaces the path's kind (crosstalk).
    fn bistatic(
        &self,
        world: &World,
        faces: &[Face],
        k: &Ping,
        m: &Ping,
        tag: Option<EchoPath>,
        first: &mut First,
    ) {
        let kind = |p: EchoPath| tag.unwrap_or(p);
        let path_of = |p: Point2<f64>| ((p - k.at).norm() + (p - m.at).norm()) / 2.0;
        let heard = |p: Point2<f64>, half: f64| k.hears(p, half) && m.hears(p, half);
        let open = |p: Point2<f64>| clear(world, k.at, p) && clear(world, p, m.at);
        for f in faces {
            if !f.both_see(k.at, m.at) {
                continue;
            }
            let (half, reach) = self.beam.for_size(f.len);
            // The specular point: where the line from m to k's mirror image crosses the
            // face (image method; for k = m the foot of the perpendicular).
            let image = f.mirror(k.at);
            let (dm, di) = (f.side(m.at), f.side(image));
            let spec = m.at + (image - m.at) * (dm / (dm - di));
            let u_spec = f.param(spec);
            match f.surface {
                Surface::Smooth => {
                    if (0.0..=1.0).contains(&u_spec) && heard(spec, half) {
                        let r = (image - m.at).norm() / 2.0;
                        if r <= reach {
                            first.offer(r, kind(EchoPath::Specular), || open(spec));
                        }
                    }
                }
                Surface::Rough => {
                    // The path length is convex along the face, least at the specular
                    // point; inside the beams' common span it is least at the specular
                    // point clamped to that span.
                    let (mut lo, mut hi) = (0.0f64, 1.0f64);
                    k.clip(f.a, f.e, half, &mut lo, &mut hi);
                    m.clip(f.a, f.e, half, &mut lo, &mut hi);
                    if lo > hi {
                        continue;
                    }
                    let p = f.at(u_spec.clamp(lo, hi));
                    let r = path_of(p);
                    // Lambert: the echo weakens as cos θ; it is heard while the range
                    // is within reach·cos θ (the geometric mean of both ends' cosines).
                    let cos_k = f.side(k.at).abs() / (p - k.at).norm().max(EPS);
                    let cos_m = f.side(m.at).abs() / (p - m.at).norm().max(EPS);
                    if r <= reach * (cos_k * cos_m).sqrt() {
                        first.offer(r, kind(EchoPath::Scatter), || open(p));
                    }
                }
            }
        }
        let (edge_half, edge_reach) = self.beam.for_size(PATTERN_SIZES_M[0]);
        for s in world.shapes() {
            edges_of(s, |e| {
                let r = path_of(e);
                if r <= edge_reach && heard(e, edge_half) {
                    // A vertex where faces meet in an inner corner, as seen from either
                    // end of the path, is no edge: its echo is the corner's (second
                    // reflections). A free wall end, a box's corner and the outside of
                    // an L diffract.
                    let edge = || {
                        !inner_corner(faces.iter(), e, k.at) && !inner_corner(faces.iter(), e, m.at)
                    };
                    first.offer(r, kind(EchoPath::Edge), || edge() && open(e));
                }
            });
            let Shape::Post {
                centre,
                radius,
                surface,
            } = *s
            else {
                continue;
            };
            let (half, reach) = self.beam.for_size(2.0 * radius);
            let (uk, um) = (k.at - centre, m.at - centre);
            let (nk, nm) = (uk.norm(), um.norm());
            if nk <= radius || nm <= radius {
                continue;
            }
            // A cylinder reflects where its normal bisects the directions to both ends:
            // for one sensor, the radial line.
            let bis = uk / nk + um / nm;
            if bis.norm() > EPS {
                let p = centre + bis.normalize() * radius;
                let r = path_of(p);
                if r <= reach && k.hears(centre, half) && m.hears(centre, half) {
                    first.offer(r, kind(EchoPath::Radial), || open(p));
                }
            }
            if surface == Surface::Rough && std::ptr::eq(k, m) {
                // A rough post whose centre is outside the cone still scatters from
                // the part inside it: nearest on an edge ray, weaker with incidence.
                for sign in [1.0, -1.0] {
                    let dir = nalgebra::Rotation2::new(sign * half) * k.axis;
                    if let Some(t) = s.ray(k.at, dir) {
                        let p = k.at + dir * t;
                        let cos = ((p - centre) / radius).dot(&-dir).abs();
                        if t <= reach * cos {
                            first.offer(t, EchoPath::Scatter, || clear(world, k.at, p));
                        }
                    }
                }
            }
        }
    }

    /// Second reflections off two smooth faces back to the sensor itself (image
    /// method, Kuc & Siegel 1987): the path is as long as the distance to the sensor's
    /// image in face i and then in face j; a right-angled inner corner returns straight
    /// back from its vertex.
    fn second_reflections(&self, world: &World, faces: &[Face], s: &Ping, first: &mut First) {
        for (i, fi) in faces.iter().enumerate() {
            if fi.surface != Surface::Smooth || !fi.both_see(s.at, s.at) {
                continue;
            }
            let di = fi.distance(s.at);
            if di >= first.bound() {
                continue;
            }
            let (half_i, reach_i) = self.beam.for_size(fi.len);
            let si = fi.mirror(s.at);
            for (j, fj) in faces.iter().enumerate() {
                if i == j || fj.surface != Surface::Smooth || fj.distance(s.at) >= first.bound() {
                    continue;
                }
                let (half_j, reach_j) = self.beam.for_size(fj.len);
                let sij = fj.mirror(si);
                let r = (sij - s.at).norm() / 2.0;
                if r >= first.bound() || r > reach_i.min(reach_j) {
                    continue;
                }
                // The last bounce: where the line from the sensor to its double image
                // crosses face j; the first: where the line from there to the single
                // image crosses face i.
                let (a, b) = (fj.side(s.at), fj.side(sij));
                if a * b >= 0.0 {
                    continue;
                }
                let p2 = s.at + (sij - s.at) * (a / (a - b));
                // At a right-angled corner the point sensor's path runs through the
                // vertex itself (p2 on face i's line too): both bounces there.
                let (c, d) = (fi.side(p2), fi.side(si));
                if c * d > 0.0 && c.abs() > EPS {
                    continue;
                }
                let p1 = if c.abs() <= EPS {
                    // Only if the faces meet there in an inner corner: at an outer
                    // corner the ping cannot go from one face to the other, and the
                    // vertex only diffracts (an edge, heard in pattern A).
                    if !inner_corner([fi, fj].into_iter(), p2, s.at) {
                        continue;
                    }
                    p2
                } else {
                    p2 + (si - p2) * (c / (c - d))
                };
                let on = |f: &Face, p: Point2<f64>| (-1e-9..=1.0 + 1e-9).contains(&f.param(p));
                if !(on(fi, p1) && on(fj, p2)) {
                    continue;
                }
                if !fj.two_sided && fj.side(p1) < -EPS {
                    continue;
                }
                if !(s.hears(p1, half_i) && s.hears(p2, half_j)) {
                    continue;
                }
                first.offer(r, EchoPath::SecondReflection, || {
                    clear(world, s.at, p1) && clear(world, p1, p2) && clear(world, p2, s.at)
                });
            }
        }
    }

    /// Fires sensor `id` alone with the platform at `pose`.
    pub fn fire(&mut self, world: &World, pose: &Isometry2<f64>, id: u8) -> Option<Echo> {
        self.fire_in_group(world, pose, id, 0)
    }

    /// Fires sensor `id` with the sensors of `group` (bit k − 1 for sensor k) firing at
    /// the same instant, so it may hear theirs (`sim.crosstalk`). It always draws the
    /// same amount of randomness, so noise and dropouts do not shift each other's
    /// sequences.
    pub fn fire_in_group(
        &mut self,
        world: &World,
        pose: &Isometry2<f64>,
        id: u8,
        group: u16,
    ) -> Option<Echo> {
        if !self.has(id) {
            return None;
        }
        let first = self.first_echo(world, pose, id, group);
        let noise = self.rng.gaussian() * self.noise_m;
        let lost = self.rng.uniform() < self.dropout;
        let inches = match first {
            None => MAX_INCHES,
            Some((d, _)) => quantise(d + noise),
        };
        Some(Echo {
            sensor: id,
            true_range_m: first.map(|(r, _)| r),
            path: first.map(|(_, p)| p),
            inches,
            width_us: if lost { 0 } else { inches * US_PER_INCH as u16 },
            valid: !lost,
        })
    }
}

/// A distance (m) to the MB1000's reading in whole inches, 6 to 254.
pub fn quantise(range_m: f64) -> u16 {
    let inches = (range_m / M_PER_INCH).round();
    if inches.is_nan() {
        return MAX_INCHES;
    }
    inches.clamp(f64::from(MIN_INCHES), f64::from(MAX_INCHES)) as u16
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_datasheet_limits() {
        assert_eq!((MIN_INCHES, MAX_INCHES), (6, 254));
        assert_eq!(quantise(0.0), 6);
        assert_eq!(quantise(-3.0), 6);
        assert_eq!(quantise(1.0), 39); // 39.37 in
        assert_eq!(quantise(100.0), 254);
        assert_eq!(quantise(f64::NAN), 254);
    }
}
