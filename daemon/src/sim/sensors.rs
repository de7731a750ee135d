//! The twelve simulated MB1000 sensors: each a cone of rays over the beam pattern's
//! half-angle; a reading is the nearest echo in the cone (the MB1000 reports the first
//! echo it hears), with optional Gaussian noise, quantised to whole inches and
//! clamped to the sensor's 6–254 in. Nothing within 254 in reads 254 in ("nothing
//! seen reads near the maximum"); a dropout is a missing pulse, invalid in the frame.

use super::rng::SplitMix64;
use super::world::World;
use crate::config::{Config, MAX_SENSORS_IN_RING};
use crate::platform::Platform;
use ipc_types::wire::pulse::{M_PER_INCH, MAX_PULSE_US, MIN_PULSE_US, US_PER_INCH};
use nalgebra::{Isometry2, Point2, Vector2};

/// The nearest reading, in inches.
pub const MIN_INCHES: u16 = MIN_PULSE_US / US_PER_INCH as u16;
/// The farthest reading, in inches; also what "nothing seen" reads.
pub const MAX_INCHES: u16 = MAX_PULSE_US / US_PER_INCH as u16;
/// The farthest range a sensor reports (m): 254 in.
pub const MAX_RANGE_M: f64 = MAX_INCHES as f64 * M_PER_INCH;

/// One firing of one sensor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Echo {
    /// Sensor number, 1 to 12.
    pub sensor: u8,
    /// The true distance of the nearest hit in the cone (m), before noise; `None`
    /// when nothing is within 254 in.
    pub true_range_m: Option<f64>,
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

/// A sensor as the simulator casts it: mount point and ray directions in the base frame.
#[derive(Debug, Clone, PartialEq)]
struct Cone {
    mount: Point2<f64>,
    rays: Vec<Vector2<f64>>,
}

/// The ring of simulated sensors with their noise and dropouts.
#[derive(Debug, Clone, PartialEq)]
pub struct SonarRing {
    cones: [Option<Cone>; MAX_SENSORS_IN_RING],
    half_angle: f64,
    noise_m: f64,
    dropout: f64,
    rng: SplitMix64,
}

impl SonarRing {
    /// The ring of a (validated) configuration: the platform's sensor poses,
    /// `sim.rays` rays over the half-angle of `sim.pattern` (default `sonar.pattern`),
    /// `sim.noise_m`, `sim.dropout` and `sim.seed`.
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
                    rays,
                });
            }
        }
        Self {
            cones,
            half_angle,
            noise_m: sim.noise_m,
            dropout: sim.dropout,
            rng: SplitMix64::new(sim.seed),
        }
    }

    /// The cone's half-angle (rad).
    pub fn half_angle(&self) -> f64 {
        self.half_angle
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

    /// The true distance of the nearest hit in sensor `id`'s cone with the platform at
    /// `pose`, within 254 in; no noise, no quantisation.
    pub fn true_range(&self, world: &World, pose: &Isometry2<f64>, id: u8) -> Option<f64> {
        let cone = self.cone(id)?;
        let origin = pose * cone.mount;
        cone.rays
            .iter()
            .filter_map(|d| world.ray(origin, pose.rotation * d, MAX_RANGE_M))
            .reduce(f64::min)
    }

    /// Fires sensor `id` with the platform at `pose`. It always draws the same amount
    /// of randomness, so noise and dropouts do not shift each other's sequences.
    pub fn fire(&mut self, world: &World, pose: &Isometry2<f64>, id: u8) -> Option<Echo> {
        if !self.has(id) {
            return None;
        }
        let true_range_m = self.true_range(world, pose, id);
        let noise = self.rng.gaussian() * self.noise_m;
        let lost = self.rng.uniform() < self.dropout;
        let inches = match true_range_m {
            None => MAX_INCHES,
            Some(d) => quantise(d + noise),
        };
        Some(Echo {
            sensor: id,
            true_range_m,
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
