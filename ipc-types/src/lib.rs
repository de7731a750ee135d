//! Types shared between `hapticd` and the processes that talk to it.
//!
//! This crate is a leaf: it depends on no other crate of the workspace, so the author
//! of a haptic-device driver links only this. It holds:
//! - the `#[repr(C)]` shared-memory payloads of the iceoryx2 services ([`force`],
//!   [`obstacles`], [`map`], [`stats`], [`twist`], [`driver`]) and their names
//!   ([`services`]);
//! - the serial wire codec of the sensor ring's firmware ([`wire`]);
//! - the real-time primitives that the daemon's haptic loop and a driver's loop both
//!   run with ([`rt`]: SCHED_FIFO, `mlockall`, affinity, the monotonic clock and the
//!   absolute-deadline sleep).
//!
//! It does no I/O but those system calls and one repair of iceoryx2's files that the
//! daemon and every driver make before opening a node
//! ([`services::remove_unfinished_shared_memory`]).

#![warn(missing_docs)]

pub mod driver;
pub mod force;
pub mod map;
pub mod obstacles;
pub mod rt;
pub mod services;
pub mod stats;
pub mod twist;
pub mod wire;
