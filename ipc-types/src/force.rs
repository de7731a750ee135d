//! Identifiers carried by every force sample: which law produced it, and its flags.

/// The force law that produced a sample (`haptics.law` in `config.toml`).
#[repr(u8)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LawId {
    /// The thesis's spring-damper, `F = k·max(0, engage − x) + c·ẋ`.
    Linear = 1,
    /// `F = (e^(c·ẋ) − 1) + (e^(k/x) − 1)`.
    Exponential = 2,
    /// Zones with `F = c_i·ẋ + k_i/x`.
    IncreasingLinear = 3,
    /// Zones of constant force scaled by speed, like a parking sensor.
    Staircase = 4,
}

impl LawId {
    /// The law for a wire value, or `None` for an unknown one.
    pub const fn from_u8(value: u8) -> Option<Self> {
        match value {
            1 => Some(Self::Linear),
            2 => Some(Self::Exponential),
            3 => Some(Self::IncreasingLinear),
            4 => Some(Self::Staircase),
            _ => None,
        }
    }

    /// The name used for the law in `config.toml`.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Linear => "linear",
            Self::Exponential => "exponential",
            Self::IncreasingLinear => "increasing_linear",
            Self::Staircase => "staircase",
        }
    }
}

/// Bits of a force sample's `flags` field.
pub mod flags {
    /// No obstacle is in the path; the force is zero (or fading to zero).
    pub const NO_THREAT: u16 = 1 << 0;
    /// The range readings behind the threat are older than `stale_after`.
    pub const STALE_RANGES: u16 = 1 << 1;
    /// The twist is older than `stale_after`.
    pub const STALE_TWIST: u16 = 1 << 2;
    /// The law asked for more than `f_max`; the force was clipped.
    pub const SATURATED: u16 = 1 << 3;
    /// A non-finite value appeared on the way to the force; the force was set to zero.
    pub const FAULT: u16 = 1 << 4;
    /// The obstacle is already touching or inside the footprint.
    pub const IN_CONTACT: u16 = 1 << 5;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn law_ids_round_trip() {
        for law in [
            LawId::Linear,
            LawId::Exponential,
            LawId::IncreasingLinear,
            LawId::Staircase,
        ] {
            assert_eq!(LawId::from_u8(law as u8), Some(law));
        }
        assert_eq!(LawId::from_u8(0), None);
        assert_eq!(LawId::from_u8(5), None);
    }
}
