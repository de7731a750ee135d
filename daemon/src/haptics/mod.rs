//! Haptics: the force law that turns the threat into a force, and the shaping that
//! keeps that force safe for the operator's hand (SPEC §8).

pub mod law;
pub mod shaping;

pub use law::Law;
pub use shaping::{Shaped, Shaper, device_force};
