//! Haptics: the force law that turns the threat into a force, the shaping that keeps
//! that force safe for the operator's hand, and the loop's tick that ties them to the
//! newest threat (SPEC §8).

pub mod law;
pub mod shaping;
pub mod tick;

pub use law::Law;
pub use shaping::{Shaped, Shaper};
