//! Helpers for the end-to-end tests: find the `hapticd` binary and run it.

#![allow(dead_code)]

pub mod daemon;
/// The driver's test helpers (the fake SDK built, its scene and call log, the driver
/// in its own process), shared with `driver/tests/`.
#[path = "../../driver/tests/support/mod.rs"]
pub mod driver;
pub mod remote;
pub mod station;

use std::path::PathBuf;
use std::process::{Command, Output};

/// The `hapticd` binary of this build, built by cargo for these tests.
pub fn hapticd_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_hapticd-under-test"))
}

/// Runs `hapticd` with `args` and returns what it did.
pub fn hapticd(args: &[&str]) -> Output {
    Command::new(hapticd_bin())
        .args(args)
        .output()
        .expect("hapticd starts")
}

/// Runs a `hapticd` command that must succeed and print one JSON object.
pub fn hapticd_json(args: &[&str]) -> serde_json::Value {
    let out = hapticd(args);
    assert!(
        out.status.success(),
        "hapticd {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "hapticd {args:?} printed no JSON ({e}): {}",
            String::from_utf8_lossy(&out.stdout)
        )
    })
}

/// Reports that the calling test is skipped, and why, where nobody can miss it: on the
/// process's own standard error (fd 2), written with `write(2)` straight to the file
/// descriptor. libtest captures what `print!`/`eprint!` (and `std::io::stderr()`) write
/// from a test thread and shows it only for a failed test, so a skip said that way
/// would look like a plain `ok`. The test then returns: the machine refused what it
/// needs, which is not a failure of hapticd. With `HAPTICD_TESTS_NO_SKIP=1` in the
/// environment a skip fails the test instead, for a machine that must run everything.
pub fn skip(reason: &str) {
    let test = std::thread::current()
        .name()
        .unwrap_or("<unnamed test>")
        .to_owned();
    let line = format!("\n*** SKIPPED {test}: {reason}\n");
    assert!(
        std::env::var_os("HAPTICD_TESTS_NO_SKIP").is_none_or(|v| v.is_empty() || v == "0"),
        "HAPTICD_TESTS_NO_SKIP is set, so this skip is a failure: {reason}"
    );
    let mut rest = line.as_bytes();
    while !rest.is_empty() {
        // SAFETY: plain FFI; the pointer and length are of a live byte slice.
        let n = unsafe { libc::write(2, rest.as_ptr().cast(), rest.len()) };
        if n <= 0 {
            if n < 0 && std::io::Error::last_os_error().kind() == std::io::ErrorKind::Interrupted {
                continue;
            }
            return;
        }
        rest = &rest[n as usize..];
    }
}

/// A number field of a JSON object.
pub fn field(v: &serde_json::Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} is not a number in {v}"))
}
