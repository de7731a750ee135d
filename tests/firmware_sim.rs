//! The Arduino Mega firmware (`firmware/`) end to end on a simulated ATmega2560.
//!
//! simavr runs the firmware's ELF; the harness (`firmware/harness/`) plays twelve
//! MB1000 sensors and the host end of USART0, and writes a trace of every RX, PW
//! and UART event; `ipc_types::wire::Decoder` reads what the firmware sent. Every
//! time here is simulated time (CPU cycles of the AVR), so the checks are
//! deterministic and nothing measures the wall clock.
//!
//! The firmware, its host test and the harness are built once with `make -C
//! firmware`, from Debian's gcc-avr, avr-libc, binutils-avr, libsimavr-dev and
//! arduino-core-avr, which `.ci/run` installs.

mod support;

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;
use std::sync::atomic::{AtomicUsize, Ordering};

use ipc_types::wire::{
    Ack, AckResult, Command as HostCommand, CommandKind, DecodeError, Decoder, GroupCount,
    MAX_FRAME_LEN, Message, Pong, RangeFrame, SENSOR_MASK_ALL, Status, encode_message, pulse,
};

/// What `make -C firmware` needs, as Debian packages.
const PACKAGES: &str = "make g++ gcc-avr avr-libc binutils-avr libsimavr-dev arduino-core-avr";

/// The ring's rate requirements (SPEC section 4): a full ring per this many
/// nanoseconds at most.
const TWO_GROUP_PERIOD_NS: f64 = 1e9 / 9.5;
const ONE_GROUP_PERIOD_NS: f64 = 1e9 / 19.0;

/// Distances across the MB1000's range, in inches.
const DISTANCES_IN: [f64; 12] = [
    6.0, 6.5, 12.0, 24.4, 37.3, 50.0, 75.5, 100.0, 150.6, 200.0, 253.5, 254.0,
];

struct Build {
    elf: PathBuf,
    ide_elf: PathBuf,
    harness: PathBuf,
}

fn firmware_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../firmware")
}

/// Builds the firmware (bare and as the Arduino IDE would) and the harness, once.
fn build() -> &'static Build {
    static BUILD: OnceLock<Build> = OnceLock::new();
    BUILD.get_or_init(|| {
        require_tools();
        let dir = firmware_dir();
        let out = Command::new("make")
            .arg("-C")
            .arg(&dir)
            .args(["all", "harness", "ide-check"])
            .output()
            .expect("make starts");
        assert!(
            out.status.success(),
            "make -C firmware all harness ide-check failed:\n{}\n{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        Build {
            elf: dir.join("build/hapticd_ring.elf"),
            ide_elf: dir.join("build/ide/hapticd_ring.elf"),
            harness: dir.join("build/harness"),
        }
    })
}

/// Fails, naming the Debian packages, when the firmware toolchain is missing.
fn require_tools() {
    let mut missing = Vec::new();
    for tool in [
        "make",
        "g++",
        "avr-g++",
        "avr-gcc",
        "avr-objcopy",
        "avr-size",
    ] {
        if Command::new(tool).arg("--version").output().is_err() {
            missing.push(tool);
        }
    }
    for file in [
        "/usr/lib/avr/include/avr/io.h",
        "/usr/include/simavr/sim_avr.h",
        "/usr/share/arduino/hardware/arduino/avr/cores/arduino/Arduino.h",
    ] {
        if !Path::new(file).exists() {
            missing.push(file);
        }
    }
    assert!(
        missing.is_empty(),
        "the firmware tests need {missing:?}; install them with: apt-get install -y {PACKAGES}"
    );
}

/// One line of the harness trace.
struct Event {
    t_ns: u64,
    kind: String,
    sensor: u8,
    value: String,
}

/// A message from the firmware, with the simulated time its delimiter was sent.
struct Received {
    t_ns: u64,
    message: Message,
}

/// What one harness run produced.
struct Run {
    events: Vec<Event>,
    received: Vec<Received>,
    rejects: Vec<DecodeError>,
}

/// Runs the harness on `elf` with `args` and decodes everything the firmware sent.
fn simulate(elf: &Path, args: &[&str]) -> Run {
    static RUNS: AtomicUsize = AtomicUsize::new(0);
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!(
        "firmware_sim-{}-{}",
        std::process::id(),
        RUNS.fetch_add(1, Ordering::Relaxed)
    ));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let trace = dir.join("trace.csv");
    let uart = dir.join("uart.bin");
    let out = Command::new(&build().harness)
        .arg(elf)
        .args(args)
        .arg("--trace")
        .arg(&trace)
        .arg("--uart")
        .arg(&uart)
        .output()
        .expect("harness starts");
    assert!(
        out.status.success(),
        "harness {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        out.stdout.is_empty(),
        "harness printed on stdout without --pty"
    );

    let events = parse_trace(&std::fs::read_to_string(&trace).expect("trace written"));
    let mut decoder = Decoder::new();
    let mut received = Vec::new();
    let mut rejects = Vec::new();
    let mut bytes = Vec::new();
    for e in events.iter().filter(|e| e.kind == "uart_out") {
        let byte = u8::from_str_radix(e.value.trim_start_matches("0x"), 16).expect("hex byte");
        bytes.push(byte);
        match decoder.push(byte) {
            Some(Ok(message)) => received.push(Received {
                t_ns: e.t_ns,
                message,
            }),
            Some(Err(err)) => rejects.push(err),
            None => {}
        }
    }
    assert_eq!(
        std::fs::read(&uart).expect("uart file written"),
        bytes,
        "the raw UART file and the trace disagree"
    );
    // Best effort: a leftover directory under the target dir harms nothing.
    let _ = std::fs::remove_dir_all(&dir);
    Run {
        events,
        received,
        rejects,
    }
}

fn parse_trace(text: &str) -> Vec<Event> {
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("t_ns,event,sensor,value"));
    lines
        .map(|line| {
            let mut cols = line.splitn(4, ',');
            let mut next = || cols.next().unwrap_or_else(|| panic!("short line {line}"));
            let t_ns = next().parse().expect("time");
            let kind = next().to_string();
            let sensor = next();
            let sensor = if sensor.is_empty() {
                0
            } else {
                sensor.parse().expect("sensor id")
            };
            Event {
                t_ns,
                kind,
                sensor,
                value: next().to_string(),
            }
        })
        .collect()
}

impl Run {
    fn ranges(&self) -> Vec<(u64, RangeFrame)> {
        self.received
            .iter()
            .filter_map(|r| match r.message {
                Message::Range(f) => Some((r.t_ns, f)),
                _ => None,
            })
            .collect()
    }

    fn acks(&self) -> Vec<(u64, Ack)> {
        self.received
            .iter()
            .filter_map(|r| match r.message {
                Message::Ack(a) => Some((r.t_ns, a)),
                _ => None,
            })
            .collect()
    }

    fn pongs(&self) -> Vec<Pong> {
        self.received
            .iter()
            .filter_map(|r| match r.message {
                Message::Pong(p) => Some(p),
                _ => None,
            })
            .collect()
    }

    fn statuses(&self) -> Vec<Status> {
        self.received
            .iter()
            .filter_map(|r| match r.message {
                Message::Status(s) => Some(s),
                _ => None,
            })
            .collect()
    }

    /// When each sensor accepted a trigger and started a reading.
    fn readings(&self) -> BTreeMap<u8, Vec<u64>> {
        let mut out: BTreeMap<u8, Vec<u64>> = BTreeMap::new();
        for e in self.events.iter().filter(|e| e.kind == "reading") {
            out.entry(e.sensor).or_default().push(e.t_ns);
        }
        out
    }

    /// When the firmware first drove every RX line low (until then they float
    /// high on the sensors' pull-ups, as after any reset).
    fn rx_settled_ns(&self) -> u64 {
        let mut high = 0u16;
        for e in self.events.iter().filter(|e| e.kind == "rx") {
            set_bit(&mut high, e.sensor, e.value == "1");
            if high == 0 {
                return e.t_ns;
            }
        }
        panic!("the RX lines never all went low");
    }

    /// The triggers after the RX lines settled: the sensors whose RX rose
    /// together (within 2 us), when, and when the last of them fell.
    fn triggers(&self) -> Vec<Trigger> {
        let settled = self.rx_settled_ns();
        let mut out: Vec<Trigger> = Vec::new();
        let mut high = 0u16;
        for e in self
            .events
            .iter()
            .filter(|e| e.kind == "rx" && e.t_ns > settled)
        {
            let rising = e.value == "1";
            set_bit(&mut high, e.sensor, rising);
            let bit = 1u16 << (e.sensor - 1);
            match out.last_mut() {
                Some(t) if rising && e.t_ns - t.start_ns <= 2_000 => t.mask |= bit,
                _ if rising => out.push(Trigger {
                    start_ns: e.t_ns,
                    end_ns: None,
                    mask: bit,
                }),
                Some(t) => {
                    assert!(t.mask & bit != 0, "RX {} fell outside a trigger", e.sensor);
                    if high == 0 {
                        t.end_ns = Some(e.t_ns);
                    }
                }
                None => panic!("RX {} fell before any trigger", e.sensor),
            }
        }
        out
    }

    /// Every message's seq follows the previous one's: nothing was lost and the
    /// firmware did not restart.
    fn assert_seq_continuous(&self) {
        for pair in self.received.windows(2) {
            assert_eq!(
                pair[1].message.seq(),
                pair[0].message.seq().wrapping_add(1),
                "seq jumps at {} ns",
                pair[1].t_ns
            );
        }
    }
}

struct Trigger {
    start_ns: u64,
    end_ns: Option<u64>,
    mask: u16,
}

fn set_bit(mask: &mut u16, sensor: u8, on: bool) {
    let bit = 1u16 << (sensor - 1);
    if on {
        *mask |= bit;
    } else {
        *mask &= !bit;
    }
}

/// Sensor s fires in group (s - 1) mod groups.
fn group_mask(groups: u8, group: u8) -> u16 {
    (1..=12u8)
        .filter(|s| (s - 1) % groups == group)
        .fold(0, |m, s| m | 1 << (s - 1))
}

fn inches(width_us: u16) -> f64 {
    pulse::pulse_us_to_range_m(width_us) / pulse::M_PER_INCH
}

/// A command as the Rust codec encodes it: the frame on the wire.
fn rust_command(seq: u16, kind: CommandKind) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = encode_message(&HostCommand { seq, kind }.into(), &mut buf).expect("encodes");
    buf[..n].to_vec()
}

/// Bytes as the harness's `bytes` action takes them.
fn hex(bytes: &[u8]) -> String {
    bytes
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect::<Vec<_>>()
        .join(" ")
}

/// `--distances` for sensor s at `script[s - 1]` inches, or no pulse for `None`.
fn distances_arg(script: &[Option<f64>; 12]) -> String {
    script
        .iter()
        .enumerate()
        .map(|(i, d)| match d {
            Some(d) => format!("{}:{d}", i + 1),
            None => format!("{}:none", i + 1),
        })
        .collect::<Vec<_>>()
        .join(",")
}

/// Every sensor's reading in every RANGE frame matches its scripted distance
/// within 1 inch, and a sensor with no pulse is invalid with width 0. Returns the
/// largest error in inches.
fn check_ranges(run: &Run, script: &[Option<f64>; 12], groups: u8) -> f64 {
    let ranges = run.ranges();
    assert!(ranges.len() >= 8, "only {} RANGE frames", ranges.len());
    let mut worst: f64 = 0.0;
    let mut seen = [0usize; 12];
    for (t, f) in &ranges {
        assert_eq!(f.group_count.get(), groups, "frame at {t} ns");
        assert_eq!(f.present_mask, group_mask(groups, f.group));
        for s in 1..=12u8 {
            if !f.is_present(s) {
                continue;
            }
            seen[usize::from(s - 1)] += 1;
            let width = f.widths_us[usize::from(s - 1)];
            match script[usize::from(s - 1)] {
                Some(d) => {
                    let got = inches(width);
                    assert!(
                        f.is_valid(s),
                        "sensor {s} at {d} in reads invalid ({width} us) at {t} ns"
                    );
                    assert!(
                        (got - d).abs() <= 1.0,
                        "sensor {s} at {d} in reads {got:.2} in at {t} ns"
                    );
                    worst = worst.max((got - d).abs());
                }
                None => {
                    assert!(!f.is_valid(s), "sensor {s} without a pulse reads valid");
                    assert_eq!(width, 0, "sensor {s} without a pulse");
                }
            }
        }
    }
    assert!(
        seen.iter().all(|&n| n >= 4),
        "readings per sensor: {seen:?}"
    );
    assert!(run.rejects.is_empty(), "decoder rejects: {:?}", run.rejects);
    worst
}

#[test]
fn host_test_checks_the_encoder_against_the_rust_golden_bytes() {
    build();
    let out = Command::new("make")
        .arg("-C")
        .arg(firmware_dir())
        .arg("host-test")
        .output()
        .expect("make starts");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "make -C firmware host-test failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains(" passed, 0 failed"), "{stdout}");
}

#[test]
fn ranges_match_the_scripted_distances_across_the_sensor_range() {
    // Three assignments, so every sensor sees several distances and each port
    // (PW on port K for 1-8, port B for 9-12) has a sensor without a pulse.
    for (rotation, silent) in [(0usize, 3u8), (5, 10), (9, 7)] {
        let mut script = [None; 12];
        for (i, d) in script.iter_mut().enumerate() {
            *d = Some(DISTANCES_IN[(i + rotation) % 12]);
        }
        script[usize::from(silent - 1)] = None;
        let run = simulate(
            &build().elf,
            &["--distances", &distances_arg(&script), "--run-ms", "900"],
        );
        let worst = check_ranges(&run, &script, 2);
        println!("2 groups, rotation {rotation}: worst error {worst:.3} in");
    }
}

#[test]
fn ranges_match_with_all_twelve_pulses_at_once() {
    // One group: twelve rising edges at the same moment on both PW ports, and a
    // pulse that starts 310 us after the trigger (the 13-cycle 42 kHz burst).
    let mut script = [None; 12];
    for (d, want) in script.iter_mut().zip(DISTANCES_IN) {
        *d = Some(want);
    }
    script[10] = None;
    let run = simulate(
        &build().elf,
        &[
            "--distances",
            &distances_arg(&script),
            "--pw-delay-us",
            "310",
            "--at",
            "10ms set-groups 1",
            "--run-ms",
            "800",
        ],
    );
    let worst = check_ranges(&run, &script, 1);
    println!("1 group: worst error {worst:.3} in");
}

#[test]
fn the_arduino_ide_build_measures_the_same() {
    // The sketch linked against the Arduino core, its init() and Timer0 interrupt.
    let mut script = [None; 12];
    for (d, want) in script.iter_mut().zip(DISTANCES_IN) {
        *d = Some(want);
    }
    script[1] = None;
    let run = simulate(
        &build().ide_elf,
        &["--distances", &distances_arg(&script), "--run-ms", "900"],
    );
    check_ranges(&run, &script, 2);
}

#[test]
fn missing_and_out_of_range_pulses_are_invalid() {
    let run = simulate(
        &build().elf,
        &[
            "--distances",
            "all:100,1:us:300,2:us:39000,3:us:45000,4:open,5:none,6:far,7:3,8:300",
            "--at",
            "10ms set-groups 1",
            "--run-ms",
            "800",
        ],
    );
    let ranges = run.ranges();
    assert!(ranges.len() >= 8);
    for (_, f) in &ranges {
        let w = |s: u8| f.widths_us[usize::from(s - 1)];
        // Too short for an MB1000 reading: invalid, its width reported.
        assert!(!f.is_valid(1) && w(1).abs_diff(300) <= 2, "{f:?}");
        // Longer than "no target": invalid, its width reported.
        assert!(!f.is_valid(2) && w(2).abs_diff(39_000) <= 2, "{f:?}");
        // Still high when the window closed: no whole pulse, width 0.
        assert!(!f.is_valid(3) && w(3) == 0, "{f:?}");
        // Unplugged (the pull-up holds PW high) and silent: no pulse, width 0.
        assert!(!f.is_valid(4) && w(4) == 0, "{f:?}");
        assert!(!f.is_valid(5) && w(5) == 0, "{f:?}");
        // Nothing seen (37.5 ms) is a valid far reading; nearer than 6 in reads 6 in.
        assert!(f.is_valid(6) && w(6).abs_diff(37_500) <= 2, "{f:?}");
        assert!(f.is_valid(7) && (inches(w(7)) - 6.0).abs() <= 1.0, "{f:?}");
        assert!(f.is_valid(8) && w(8).abs_diff(37_500) <= 2, "{f:?}");
        for s in 9..=12 {
            assert!(f.is_valid(s) && (inches(w(s)) - 100.0).abs() <= 1.0);
        }
    }
}

#[test]
fn sensors_still_starting_up_read_invalid_then_valid() {
    let run = simulate(
        &build().elf,
        &[
            "--distances",
            "all:80",
            "--startup-ms",
            "1000",
            "--run-ms",
            "1600",
        ],
    );
    let ranges = run.ranges();
    let (before, after): (Vec<_>, Vec<_>) = ranges.iter().partition(|(t, _)| *t < 1_000_000_000);
    assert!(before.len() >= 10 && after.len() >= 10);
    for (_, f) in before {
        assert_eq!(f.valid_mask, 0, "a sensor still starting up answered");
    }
    for (_, f) in after {
        assert_eq!(f.valid_mask, f.present_mask);
    }
    let ignored = run
        .events
        .iter()
        .filter(|e| e.kind == "ignored" && e.value == "startup")
        .count();
    assert!(
        ignored >= 12 * 7,
        "{ignored} triggers ignored during start-up"
    );
}

#[test]
fn two_groups_update_the_ring_at_ten_hertz_and_never_fire_neighbours_together() {
    let run = simulate(
        &build().elf,
        &[
            "--distances",
            "all:120,3:6,8:254,11:far",
            "--run-ms",
            "3000",
        ],
    );
    // The RX lines float high only until the firmware's first instructions, long
    // before the sensors finish starting up (250 ms).
    assert!(
        run.rx_settled_ns() < 1_000_000,
        "RX floated until {} ns",
        run.rx_settled_ns()
    );

    // Group A (odd ids) and group B (even ids, SPEC section 3) take turns, and
    // each trigger's lines are all low before the next trigger raises any.
    let triggers = run.triggers();
    assert!(triggers.len() >= 50);
    for (i, t) in triggers.iter().enumerate() {
        assert_eq!(t.mask, group_mask(2, (i % 2) as u8), "trigger {i}");
        let end = t.end_ns.expect("RX fell");
        assert!(
            end - t.start_ns >= 20_000,
            "RX held only {} ns",
            end - t.start_ns
        );
        if let Some(next) = triggers.get(i + 1) {
            assert!(end < next.start_ns, "triggers {i} and {} overlap", i + 1);
        }
    }

    // Every sensor starts a reading at least every 1/9.5 s.
    for (sensor, times) in run.readings() {
        for pair in times.windows(2) {
            let gap = (pair[1] - pair[0]) as f64;
            assert!(gap <= TWO_GROUP_PERIOD_NS, "sensor {sensor}: {gap} ns");
        }
    }
    let rate = ring_rate_hz(&run, 2, 0);
    println!("2 groups: full ring at {rate:.3} Hz (simulated time)");
    assert!(rate >= 9.5);
    run.assert_seq_continuous();
}

/// Full rings per second from the RANGE frames received after `from_ns`: the
/// frames of group 0 of a count, one per ring.
fn ring_rate_hz(run: &Run, groups: u8, from_ns: u64) -> f64 {
    let times: Vec<u64> = run
        .ranges()
        .iter()
        .filter(|(t, f)| *t > from_ns && f.group_count.get() == groups && f.group == 0)
        .map(|(t, _)| *t)
        .collect();
    assert!(times.len() >= 5, "only {} rings", times.len());
    let period = (times[times.len() - 1] - times[0]) as f64 / (times.len() - 1) as f64;
    let max_gap = times.windows(2).map(|p| p[1] - p[0]).max().unwrap_or(0);
    let limit = if groups == 1 {
        ONE_GROUP_PERIOD_NS
    } else {
        TWO_GROUP_PERIOD_NS
    };
    assert!(
        (max_gap as f64) <= limit,
        "a ring took {max_gap} ns with {groups} groups"
    );
    1e9 / period
}

#[test]
fn a_group_change_takes_effect_without_a_reset() {
    let run = simulate(
        &build().elf,
        &[
            "--distances",
            "all:60",
            "--at",
            "1000ms set-groups 1",
            "--run-ms",
            "2500",
        ],
    );
    let acks = run.acks();
    assert_eq!(acks.len(), 1);
    let (ack_ns, ack) = acks[0];
    assert_eq!(
        (ack.ack_seq, ack.command, ack.result),
        (0, 0x81, AckResult::Ok)
    );
    let ranges = run.ranges();
    assert!(
        ranges
            .iter()
            .filter(|(t, _)| *t < ack_ns)
            .all(|(_, f)| f.group_count == GroupCount::Two)
    );
    // At most the group in flight finishes in the old count.
    let after: Vec<_> = ranges.iter().filter(|(t, _)| *t > ack_ns).collect();
    let old = after
        .iter()
        .take_while(|(_, f)| f.group_count == GroupCount::Two)
        .count();
    assert!(old <= 1, "{old} frames in the old count after the ACK");
    for (_, f) in after.iter().skip(old) {
        assert_eq!(f.group_count, GroupCount::One);
        assert_eq!(
            (f.group, f.present_mask, f.valid_mask),
            (0, SENSOR_MASK_ALL, SENSOR_MASK_ALL)
        );
    }
    let rate = ring_rate_hz(&run, 1, ack_ns);
    println!("1 group: full ring at {rate:.3} Hz (simulated time)");
    assert!(rate >= 19.0);
    for (sensor, times) in run.readings() {
        for pair in times.windows(2).filter(|p| p[0] > ack_ns + 100_000_000) {
            let gap = (pair[1] - pair[0]) as f64;
            assert!(gap <= ONE_GROUP_PERIOD_NS, "sensor {sensor}: {gap} ns");
        }
    }
    // No reset: one seq run from 0, time stamps rising throughout.
    assert_eq!(run.received[0].message.seq(), 0);
    run.assert_seq_continuous();
    assert!(ranges.windows(2).all(|p| p[1].1.stamp_us > p[0].1.stamp_us));
}

#[test]
fn every_group_count_fires_exactly_its_own_sensors() {
    let run = simulate(
        &build().elf,
        &[
            "--distances",
            "all:90",
            "--at",
            "10ms set-groups 3",
            "--at",
            "700ms set-groups 4",
            "--at",
            "1600ms set-groups 6",
            "--at",
            "2900ms set-groups 12",
            "--run-ms",
            "5400",
        ],
    );
    let ranges = run.ranges();
    let mut counts_seen = Vec::new();
    for pair in ranges.windows(2) {
        let (a, b) = (&pair[0].1, &pair[1].1);
        if a.group_count == b.group_count {
            assert_eq!(b.group, (a.group + 1) % b.group_count.get());
        } else {
            assert_eq!(b.group, 0, "a new count starts at group 0");
        }
    }
    for (_, f) in &ranges {
        assert_eq!(f.present_mask, group_mask(f.group_count.get(), f.group));
        assert_eq!(f.valid_mask, f.present_mask);
        if counts_seen.last() != Some(&f.group_count.get()) {
            counts_seen.push(f.group_count.get());
        }
    }
    assert_eq!(counts_seen, [3, 4, 6, 12]);
    // The sensors whose RX rose together are exactly those of the next frame,
    // and no two triggers overlap.
    let triggers = run.triggers();
    assert!(triggers.len() >= ranges.len());
    for (i, (t, (_, f))) in triggers.iter().zip(&ranges).enumerate() {
        assert_eq!(t.mask, f.present_mask, "trigger {i}");
        if let (Some(end), Some(next)) = (t.end_ns, triggers.get(i + 1)) {
            assert!(end < next.start_ns);
        }
    }
    run.assert_seq_continuous();
}

#[test]
fn every_intact_command_gets_exactly_one_reply() {
    // PING with its type byte turned into GET_STATUS: the CRC no longer holds.
    let mut corrupt = rust_command(0x4002, CommandKind::Ping);
    assert_eq!(corrupt[2], 0x84);
    corrupt[2] = 0x85;
    let corrupt = hex(&corrupt);
    let overlong = hex(&[0x55; 60]) + " 00";
    let get_status = hex(&rust_command(0x4001, CommandKind::GetStatus));
    let start = hex(&rust_command(0x4003, CommandKind::Start));
    let at = [
        "100ms ping".to_string(),
        format!("150ms bytes {get_status}"),
        "200ms set-groups 5".to_string(),
        "250ms command 86 01 02".to_string(),
        format!("300ms bytes {corrupt}"),
        format!("320ms bytes {overlong}"),
        "400ms get-status".to_string(),
        "600ms stop".to_string(),
        "700ms ping".to_string(),
        format!("900ms bytes {start}"),
        "1000ms stop x2".to_string(),
        "1100ms start x2".to_string(),
    ];
    let mut args = vec!["--distances", "all:100", "--run-ms", "1300"];
    for a in &at {
        args.extend(["--at", a.as_str()]);
    }
    let run = simulate(&build().elf, &args);
    assert!(run.rejects.is_empty(), "{:?}", run.rejects);
    run.assert_seq_continuous();

    // One reply per intact command, none for the corrupt ones.
    let mut replies: BTreeMap<u16, usize> = BTreeMap::new();
    for r in &run.received {
        let ack_seq = match r.message {
            Message::Ack(a) => a.ack_seq,
            Message::Pong(p) => p.ack_seq,
            Message::Status(s) => s.ack_seq,
            _ => continue,
        };
        *replies.entry(ack_seq).or_default() += 1;
    }
    let expected: BTreeMap<u16, usize> = (0..10u16)
        .chain([0x4001, 0x4003])
        .map(|seq| (seq, 1))
        .collect();
    assert_eq!(replies, expected);

    let pongs = run.pongs();
    assert_eq!(pongs.len(), 2);
    assert_eq!(
        (
            pongs[0].ack_seq,
            pongs[0].firmware.major,
            pongs[0].firmware.minor,
            pongs[0].firmware.patch
        ),
        (0, 0, 1, 0)
    );
    assert_eq!(
        (pongs[0].group_count, pongs[0].running),
        (GroupCount::Two, true)
    );
    assert_eq!((pongs[1].ack_seq, pongs[1].running), (5, false));

    let statuses = run.statuses();
    assert_eq!(statuses.len(), 2);
    let (first, second) = (statuses[0], statuses[1]);
    assert_eq!(first.ack_seq, 0x4001);
    assert_eq!(
        (
            first.tx_dropped,
            first.rx_overflows,
            first.rx_rejects,
            first.cycle_overruns
        ),
        (0, 0, 0, 0)
    );
    // The CRC failure and the overlong frame, counted and not answered.
    assert_eq!(second.ack_seq, 3);
    assert_eq!(
        (
            second.tx_dropped,
            second.rx_overflows,
            second.rx_rejects,
            second.cycle_overruns
        ),
        (0, 0, 2, 0)
    );

    let acks = run.acks();
    let result_of = |seq: u16| {
        acks.iter()
            .filter(|(_, a)| a.ack_seq == seq)
            .map(|(t, a)| (*t, a.command, a.result))
            .next()
            .unwrap_or_else(|| panic!("no ACK for seq {seq}"))
    };
    assert_eq!(
        (result_of(1).1, result_of(1).2),
        (0x81, AckResult::BadArgument)
    );
    assert_eq!(
        (result_of(2).1, result_of(2).2),
        (0x86, AckResult::UnknownCommand)
    );
    let (stop_ns, _, stop_result) = result_of(4);
    let (start_ack_ns, _, start_result) = result_of(0x4003);
    assert_eq!((stop_result, start_result), (AckResult::Ok, AckResult::Ok));
    for seq in 6..10 {
        assert_eq!(result_of(seq).2, AckResult::Ok, "repeated STOP/START");
    }

    // Stopped: no trigger from the STOP (the group in flight may finish) until
    // the START, sent at 900 ms; then firing resumes at once, while its ACK is
    // still on the wire.
    let triggers = run.triggers();
    let resumed = triggers
        .iter()
        .find(|t| t.start_ns > stop_ns)
        .expect("firing resumed");
    assert!(resumed.start_ns > 900_000_000, "a trigger while stopped");
    assert!(resumed.start_ns.abs_diff(start_ack_ns) < 1_000_000);
}

#[test]
fn a_flood_of_commands_loses_replies_counted_and_never_readings() {
    let run = simulate(
        &build().elf,
        &[
            "--distances",
            "all:150",
            "--at",
            "500ms ping x60",
            "--at",
            "1500ms get-status",
            "--run-ms",
            "1700",
        ],
    );
    let pongs = run.pongs().len() as u32;
    let status = *run.statuses().last().expect("STATUS");
    println!("60 PINGs: {pongs} PONGs, tx_dropped {}", status.tx_dropped);
    assert!(status.tx_dropped > 0, "the flood overflowed nothing");
    assert_eq!(pongs + status.tx_dropped, 60);
    // Each dropped reply shows as a gap in seq.
    let gaps: u32 = run
        .received
        .windows(2)
        .map(|p| u32::from(p[1].message.seq().wrapping_sub(p[0].message.seq()) - 1))
        .sum();
    assert_eq!(gaps, status.tx_dropped);
    // Every trigger still got its RANGE frame.
    let triggers = run.triggers();
    let ranges = run.ranges();
    let completed = triggers
        .iter()
        .filter(|t| t.start_ns + 45_000_000 < 1_700_000_000)
        .count();
    assert_eq!(ranges.len(), completed);
    for (t, (_, f)) in triggers.iter().zip(&ranges) {
        assert_eq!(t.mask, f.present_mask);
    }
}

#[test]
fn the_harness_bridges_the_serial_link_to_a_pseudo_terminal() {
    // The way `hapticd run` will be tested: the harness prints the slave path on
    // stdout and the host opens it as its serial port. Paced to the wall clock, so
    // this takes as long as it simulates; nothing here measures time.
    let mut child = Command::new(&build().harness)
        .arg(&build().elf)
        .args(["--distances", "all:100", "--pty", "--run-ms", "1500"])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("harness starts");
    let mut path = String::new();
    BufReader::new(child.stdout.take().expect("stdout"))
        .read_line(&mut path)
        .expect("slave path");
    let mut port = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(path.trim())
        .unwrap_or_else(|e| panic!("open {path:?}: {e}"));
    let mut decoder = Decoder::new();
    let mut ranges = 0;
    let mut pong = None;
    let mut buf = [0u8; 256];
    // Reads until the harness ends the run (the read then fails) or has shown
    // enough. The PING goes out once a frame shows the firmware is up: bytes sent
    // before it enables its receiver are lost, as on the real board.
    while ranges < 4 || pong.is_none() {
        let n = match port.read(&mut buf) {
            Ok(0) | Err(_) => break,
            Ok(n) => n,
        };
        let before = ranges;
        decoder.feed(&buf[..n], |result| match result {
            Ok(Message::Range(f)) => {
                assert_eq!(f.valid_mask, f.present_mask);
                ranges += 1;
            }
            Ok(Message::Pong(p)) => pong = Some(p),
            other => panic!("unexpected {other:?}"),
        });
        if before == 0 && ranges > 0 {
            port.write_all(&rust_command(0x0777, CommandKind::Ping))
                .expect("write PING");
        }
    }
    drop(port);
    let status = child.wait().expect("harness ends");
    assert!(status.success());
    assert!(
        ranges >= 4,
        "{ranges} RANGE frames through the pseudo-terminal"
    );
    assert_eq!(pong.map(|p| p.ack_seq), Some(0x0777));
}

#[test]
fn the_firmware_in_simavr_feeds_hapticd_run_and_a_force_appears() {
    use support::daemon::{Scene, TwistSource};
    // Sensors 8 and 9 look ahead and see an obstacle 40 in (1.016 m) out; the rest of
    // the ring sees nothing. The harness runs in real time behind a pseudo-terminal.
    let mut harness = Command::new(&build().harness)
        .arg(&build().elf)
        .args([
            "--distances",
            "all:far,8:40,9:40",
            "--pty",
            "--run-ms",
            "60000",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("harness starts");
    let mut path = String::new();
    BufReader::new(harness.stdout.take().expect("stdout"))
        .read_line(&mut path)
        .expect("slave path");
    let scene = Scene::new("fw");
    // The daemon commands the firmware's default, two groups.
    let config = scene.config(Path::new(path.trim()), "");
    let text = std::fs::read_to_string(&config)
        .unwrap()
        .replace("groups = 1", "groups = 2");
    std::fs::write(&config, text).unwrap();
    let _twist = TwistSource::start(&scene.prefix, &scene.domain, 0.3, 0.0, 0.0);
    let daemon = scene.daemon(&config, &[]);
    let listener = scene.listener(0.05);
    let samples = listener.until("pushing back from the obstacle ahead", |v| {
        let flags = v["flags"].as_u64().unwrap() as u16;
        let fresh = flags
            & (ipc_types::force::flags::NO_THREAT | ipc_types::force::flags::STALE_RANGES)
            == 0;
        fresh && v["magnitude"].as_f64().unwrap() > 1.0 && (v["sensor"] == 8 || v["sensor"] == 9)
    });
    let last = samples.last().unwrap();
    // About 1 m ahead of a sensor that sits at the front edge.
    let path_m = last["path_length"].as_f64().unwrap();
    assert!((0.5..1.1).contains(&path_m), "{last}");
    daemon.log.wait_for("a report with accepted frames", |l| {
        l.contains("stats #") && !l.contains("frames_ok=0 ")
    });
    let _ = harness.kill();
    let _ = harness.wait();
}
