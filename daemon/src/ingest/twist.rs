//! The twist's gate (issue 11, item 8): a twist that is not finite, or that the
//! platform cannot drive, is refused where it enters, before it reaches the dead
//! reckoning.
//!
//! A twist of 9e307 m/s is finite, so the odometry took it and its pose became
//! infinite; every obstacle carried by it became NaN, and the force stayed 0 N with
//! NO_THREAT long after the twist was sane again. The limit is `source.twist_limit`
//! times what the platform can do: `v_max` for each linear component and
//! `v_max / (l1 + l2)` for the yaw rate (the mecanum wheels' kinematics, SPEC §3).

use crate::collision::Twist;
use crate::config::Config;
use crate::platform::Platform;

/// Why a twist was refused.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum TwistRefusal {
    /// A component is NaN or infinite.
    #[error("{component} is not finite ({value})")]
    NotFinite {
        /// `vx`, `vy` or `wz`.
        component: &'static str,
        /// The value.
        value: f64,
    },
    /// A component is beyond what the platform can do, times `source.twist_limit`.
    #[error(
        "{component} = {value} is beyond the limit ±{limit} (source.twist_limit × the platform's top speed)"
    )]
    Impossible {
        /// `vx`, `vy` or `wz`.
        component: &'static str,
        /// The value.
        value: f64,
        /// The largest magnitude accepted.
        limit: f64,
    },
}

/// The largest twist accepted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwistLimits {
    /// Largest |v_x| and |v_y| (m/s).
    pub linear_mps: f64,
    /// Largest |ω_z| (rad/s).
    pub yaw_radps: f64,
}

impl TwistLimits {
    /// The limits of a (validated) configuration.
    pub fn from_config(config: &Config) -> Self {
        let platform = Platform::from_config(config);
        let k = config.source.twist_limit;
        Self {
            linear_mps: k * platform.v_max,
            yaw_radps: k * platform.v_max / platform.wheel_base,
        }
    }

    /// Accepts `twist`, or says which component is refused and why.
    pub fn check(&self, twist: &Twist) -> Result<(), TwistRefusal> {
        for (component, value, limit) in [
            ("vx", twist.vx, self.linear_mps),
            ("vy", twist.vy, self.linear_mps),
            ("wz", twist.wz, self.yaw_radps),
        ] {
            if !value.is_finite() {
                return Err(TwistRefusal::NotFinite { component, value });
            }
            // Positive containment, so a NaN limit refuses too.
            if !(-limit..=limit).contains(&value) {
                return Err(TwistRefusal::Impossible {
                    component,
                    value,
                    limit,
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sane_twists_pass_and_absurd_ones_are_refused() {
        let limits = TwistLimits::from_config(&Config::default());
        // The thesis platform: v_max 0.829 m/s, l1 + l2 = 0.439 m, limit 3×.
        assert!((limits.linear_mps - 3.0 * 0.829_375).abs() < 1e-9);
        assert!(limits.check(&Twist::new(0.3, -0.2, 0.5)).is_ok());
        assert!(limits.check(&Twist::new(-2.4, 2.4, 0.0)).is_ok());
        assert!(matches!(
            limits.check(&Twist::new(9e307, 0.0, 0.0)),
            Err(TwistRefusal::Impossible {
                component: "vx",
                ..
            })
        ));
        assert!(matches!(
            limits.check(&Twist::new(0.0, 0.0, -1e3)),
            Err(TwistRefusal::Impossible {
                component: "wz",
                ..
            })
        ));
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert!(matches!(
                limits.check(&Twist::new(0.1, bad, 0.0)),
                Err(TwistRefusal::NotFinite {
                    component: "vy",
                    ..
                })
            ));
        }
    }
}
