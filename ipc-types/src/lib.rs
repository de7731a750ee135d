//! Types shared between `hapticd` and the processes that talk to it.
//!
//! This crate is a leaf: it depends on no other crate of the workspace, so the author
//! of a haptic-device driver links only this. It holds the identifiers that appear in
//! published samples. It does no I/O.

#![warn(missing_docs)]

pub mod force;
pub mod wire;
