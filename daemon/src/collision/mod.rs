//! Collision: which obstacles lie in the platform's path over the horizon, and how far
//! along that path each one is (SPEC §7).
//!
//! Two models sit behind [`CollisionModel`]. Each turns one twist into a
//! [`SweptPath`], prepared once, that then judges any number of points cheaply:
//! - [`thesis`]: the 2018 thesis's collision area, reproduced with its errors, as a
//!   reference;
//! - [`exact`]: the closed-form first contact of the footprint (the default).
//!
//! [`sweep`] is the brute-force ground truth the exact model is tested against;
//! [`hold`] says under which twist the path of a platform (nearly) at rest is judged.
//!
//! This module is pure path geometry: it knows points and twists, not readings,
//! obstacles or forces, and imports nothing from `perception` or `haptics` (a test
//! below holds it to that). Where a reading's obstacle lies and which one is the
//! threat is `perception`'s business.
//!
//! ```
//! use hapticd::collision::{exact::ExactModel, CollisionModel, SweptPath, Twist};
//! use hapticd::platform::Footprint;
//! use nalgebra::Point2;
//! let model = ExactModel::new(Footprint { front: 0.293, back: 0.422, half_width: 0.283 }, 5.0);
//! let path = model.path(&Twist::new(0.5, 0.0, 0.0));
//! let hit = path.assess(Point2::new(1.5, 0.0));
//! assert!(hit.in_path);
//! assert!((hit.path_length_m.unwrap() - (1.5 - 0.293)).abs() < 1e-12);
//! ```

pub mod exact;
pub mod hold;
pub mod sweep;
pub mod thesis;

use crate::config::{Config, ModelKind};
use crate::platform::Platform;
use nalgebra::{Point2, Vector2};

/// The platform's velocity in its own frame: forward, left, counter-clockwise.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Twist {
    /// Forward speed (m/s).
    pub vx: f64,
    /// Leftward speed (m/s).
    pub vy: f64,
    /// Yaw rate, counter-clockwise positive (rad/s).
    pub wz: f64,
}

impl Twist {
    /// A twist from its three components.
    pub const fn new(vx: f64, vy: f64, wz: f64) -> Self {
        Self { vx, vy, wz }
    }

    /// Whether every component is finite.
    pub fn is_finite(&self) -> bool {
        self.vx.is_finite() && self.vy.is_finite() && self.wz.is_finite()
    }
}

/// What a model says about one obstacle point for one twist.
///
/// A point that is not in the path still carries its numbers where they exist
/// (a contact beyond the horizon), and `None` where they do not.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Assessment {
    /// Reachable within the horizon (exact) or inside the collision area (thesis).
    pub in_path: bool,
    /// Distance the hitting point travels before contact (m).
    pub path_length_m: Option<f64>,
    /// Time to collision at the current twist (s).
    pub ttc_s: Option<f64>,
    /// Speed at which the hitting point approaches the obstacle (m/s).
    pub approach_speed_mps: Option<f64>,
    /// Where the contact happens, in the current base frame (m).
    pub contact: Option<Point2<f64>>,
    /// Unit direction in which the platform's contact point moves; the force pushes
    /// back along it.
    pub direction: Option<Vector2<f64>>,
    /// The point is already touching or inside the footprint.
    pub inside: bool,
}

impl Assessment {
    /// Nothing in the path and no numbers: the point is never reached.
    pub const NEVER: Self = Self {
        in_path: false,
        path_length_m: None,
        ttc_s: None,
        approach_speed_mps: None,
        contact: None,
        direction: None,
        inside: false,
    };
}

/// A disc of the base frame that holds every point a path has in it: a point outside
/// it is never in the path, so a caller with many points may pass it by unassessed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bound {
    /// The disc's centre (base frame).
    pub centre: Point2<f64>,
    /// Its radius (m).
    pub radius: f64,
}

impl Bound {
    /// Whether `p` (base frame) lies within the disc widened by `margin` (m).
    pub fn holds(&self, p: Point2<f64>, margin: f64) -> bool {
        let r = self.radius + margin;
        (p - self.centre).norm_squared() <= r * r
    }
}

/// One twist, prepared by a model, judging obstacle points.
pub trait SweptPath {
    /// Judges one point given in the base frame.
    fn assess(&self, p: Point2<f64>) -> Assessment;

    /// A disc outside which no point is in the path ([`Bound`]), or none if the model
    /// does not tell one (any point may be).
    fn bound(&self) -> Option<Bound> {
        None
    }
}

/// A collision model: turns a twist into the path it sweeps.
pub trait CollisionModel {
    /// The prepared path of one twist.
    type Path: SweptPath;

    /// Prepares the path of `twist`.
    fn path(&self, twist: &Twist) -> Self::Path;
}

/// The model chosen by `collision.model`.
#[derive(Debug, Clone, PartialEq)]
pub enum Model {
    /// The thesis reference model.
    Thesis(thesis::ThesisModel),
    /// The exact model.
    Exact(exact::ExactModel),
}

impl Model {
    /// The model of a configuration.
    pub fn from_config(config: &Config) -> Self {
        let platform = Platform::from_config(config);
        Self::new(config.collision.model, &platform)
    }

    /// The model of `kind` for `platform`.
    pub fn new(kind: ModelKind, platform: &Platform) -> Self {
        match kind {
            ModelKind::Thesis => Self::Thesis(thesis::ThesisModel::new(platform)),
            ModelKind::Exact => {
                Self::Exact(exact::ExactModel::new(platform.footprint, platform.horizon))
            }
        }
    }
}

/// The prepared path of either model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AnyPath {
    /// Prepared by the thesis model.
    Thesis(thesis::ThesisPath),
    /// Prepared by the exact model.
    Exact(exact::ExactPath),
}

impl SweptPath for AnyPath {
    fn assess(&self, p: Point2<f64>) -> Assessment {
        match self {
            Self::Thesis(path) => path.assess(p),
            Self::Exact(path) => path.assess(p),
        }
    }

    fn bound(&self) -> Option<Bound> {
        match self {
            Self::Thesis(path) => path.bound(),
            Self::Exact(path) => path.bound(),
        }
    }
}

impl CollisionModel for Model {
    type Path = AnyPath;

    fn path(&self, twist: &Twist) -> AnyPath {
        match self {
            Self::Thesis(m) => AnyPath::Thesis(m.path(twist)),
            Self::Exact(m) => AnyPath::Exact(m.path(twist)),
        }
    }
}

#[cfg(test)]
mod tests {
    /// Every source file of this module, by name.
    const SOURCES: [(&str, &str); 5] = [
        ("mod.rs", include_str!("mod.rs")),
        ("exact.rs", include_str!("exact.rs")),
        ("hold.rs", include_str!("hold.rs")),
        ("sweep.rs", include_str!("sweep.rs")),
        ("thesis.rs", include_str!("thesis.rs")),
    ];

    #[test]
    fn collision_imports_nothing_from_perception_or_haptics() {
        // Split so that this file's own text does not match.
        let banned = [
            concat!("crate::", "perception"),
            concat!("crate::", "haptics"),
        ];
        for (name, text) in SOURCES {
            for b in banned {
                assert!(!text.contains(b), "collision/{name} uses {b}");
            }
        }
    }
}
