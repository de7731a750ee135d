//! The driver's loop at `driver.rate_hz`: the newest force sample, plus the centring
//! spring, onto the device; the handle's position into the operator's command; the
//! watchdog, the lost device, the stop sequence; statistics once a second.
//!
//! Start-up is `dhdOpen` → `dhdGetSystemType` (refuse a non-Omega) → `dhdSetWatchdog`
//! → `dhdEnableForce(1)`: the device's firmware cuts the force by itself if this
//! process stops, so force is never enabled before the watchdog is set.
//!
//! In steady state a tick allocates nothing, takes no lock and logs nothing: it reads
//! the subscriber, makes three SDK calls, publishes the command every tenth tick at
//! 1 kHz, and sleeps to an absolute deadline. State changes (watchdog, device lost and
//! back) are logged once each.

use crate::config::{Config, DriverConfig};
use crate::ipc::{Ipc, IpcError, NotifyingPub, Pub, Sub, publish, receive_newest};
use crate::rate::{CommandGate, RateParams, Twist, hand_force};
use crate::rt::{self, monotonic_ns, secs_to_ns};
use crate::sdk::{Device, SdkError, WrongDevice, check_type, watchdog_units};
use crate::stats::{Collector, REPORT_EVERY_S};
use ipc_types::driver::{DRIVER_RT_FIFO, DRIVER_RT_MLOCK, DriverStats};
use ipc_types::force::{ForceSample, flags};
use ipc_types::services;
use ipc_types::twist::TwistSample;
use std::ffi::{c_char, c_int};
use std::sync::atomic::{AtomicBool, Ordering};

/// Why the device could not be started.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// An SDK call failed.
    #[error(transparent)]
    Sdk(#[from] SdkError),
    /// The device is not an Omega.
    #[error(transparent)]
    WrongDevice(#[from] WrongDevice),
    /// `driver.watchdog` does not fit `dhdSetWatchdog`'s unsigned char of 125 µs.
    #[error("driver.watchdog: {0} s is not 1 to 255 units of 125 µs")]
    Watchdog(f64),
}

/// Why the driver stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// A service could not be opened.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// The device could not be started.
    #[error("cannot start the haptic device: {0}")]
    Start(#[from] StartError),
}

/// Opens the device and makes it ready: open, check the type, set the watchdog, then
/// enable the force, in this order. On a failure after the open, the device is closed.
/// Returns the device's ID and type.
pub fn start_device(
    dev: &mut dyn Device,
    d: &DriverConfig,
    any_device: bool,
) -> Result<(c_char, c_int), StartError> {
    // A validated driver.device is −1 or 0 to 127, a char on every platform.
    let wanted = (d.device >= 0).then_some(d.device as c_char);
    let id = dev.open(wanted)?;
    let mut ready = || -> Result<c_int, StartError> {
        let device_type = dev.system_type(id)?;
        check_type(device_type, any_device)?;
        let units = watchdog_units(d.watchdog).ok_or(StartError::Watchdog(d.watchdog))?;
        dev.set_watchdog(units, id)?;
        dev.set_force([0.0; 3], id)?;
        dev.enable_force(true, id)?;
        Ok(device_type)
    };
    match ready() {
        Ok(t) => Ok((id, t)),
        Err(e) => {
            let _ = dev.close(id);
            Err(e)
        }
    }
}

/// Where the device is.
#[derive(Debug, Clone, Copy)]
enum Link {
    /// Open, watchdog set, force enabled.
    Up { id: c_char },
    /// Lost; the next attempt to open it is at `next_try_ns`.
    Down { next_try_ns: u64, backoff_ns: u64 },
}

fn command_sample(stamp_ns: u64, t: Twist) -> TwistSample {
    TwistSample {
        stamp_ns,
        vx_mps: t.vx,
        vy_mps: t.vy,
        wz_radps: t.wz,
    }
}

/// Asks for what `[driver]` wants of the scheduler; every refusal is one warning.
fn real_time(d: &DriverConfig) -> u8 {
    let mut rt_bits = 0;
    if d.lock_memory {
        match rt::lock_memory() {
            Ok(()) => {
                rt_bits |= DRIVER_RT_MLOCK;
                // Pages are locked as they are touched: touch the loop's stack now.
                rt::prefault_stack();
            }
            Err(e) => tracing::warn!("mlockall refused ({e}); the loop may page-fault"),
        }
    }
    if d.priority > 0 {
        match rt::set_fifo(d.priority) {
            Ok(()) => rt_bits |= DRIVER_RT_FIFO,
            Err(e) => tracing::warn!(
                "SCHED_FIFO priority {} refused ({e}); the loop runs under the normal scheduler \
                 (driver.priority)",
                d.priority
            ),
        }
    }
    let _ = rt::minimal_timer_slack();
    rt_bits
}

/// Runs the driver on `dev` until `stop` is set: starts the device, loops, then zeroes
/// the force, waits one period, disables the force and closes the device, and
/// publishes a zero command. Returns the last statistics.
pub fn run(
    dev: &mut dyn Device,
    config: &Config,
    any_device: bool,
    stop: &AtomicBool,
) -> Result<DriverStats, RunError> {
    let d = &config.driver;
    let rt_bits = real_time(d);
    let ipc = Ipc::open(&config.ipc.prefix, &config.ipc.domain, "hapticd-omega")?;
    ipc.cleanup_dead_nodes();
    if let Some(warning) = services::exposure(&ipc.root()) {
        tracing::warn!("{warning}");
    }
    let force: Sub<ForceSample> = ipc.subscriber(services::FORCE, services::FORCE_QOS)?;
    let command: NotifyingPub<TwistSample> =
        ipc.notifying_publisher(services::COMMAND, services::COMMAND_QOS)?;
    let stats: Pub<DriverStats> =
        ipc.publisher(services::DRIVER_STATS, services::DRIVER_STATS_QOS)?;
    let (id, device_type) = start_device(dev, d, any_device)?;
    tracing::info!(
        "device {id} open: {} (type {device_type}); watchdog {:.3} ms; force enabled; \
         the command stays zero until the handle is held at its centre",
        check_type(device_type, true).unwrap_or("?"),
        d.watchdog * 1e3
    );
    let start = monotonic_ns();
    let mut tick = Tick::new(d, any_device, id, device_type, start);
    tick.stats.counters.rt = rt_bits;
    let period_ns = tick.period_ns;
    let mut deadline = start;
    while !stop.load(Ordering::Relaxed) {
        let now = monotonic_ns();
        let out = tick.step(dev, now, deadline, receive_newest(&force));
        if let Some(c) = out.command {
            command.send(c);
        }
        if let Some(s) = out.stats {
            publish(&stats, s);
        }
        deadline += period_ns;
        let after = monotonic_ns();
        if after > deadline + period_ns {
            let skipped = (after - deadline) / period_ns;
            tick.stats.counters.missed_ticks += skipped;
            deadline += skipped * period_ns;
        }
        rt::sleep_until(deadline);
    }
    let (last_command, last_stats) = tick.stop(dev, monotonic_ns());
    command.send(last_command);
    publish(&stats, last_stats);
    tracing::info!("stopped: force zeroed, then disabled; device closed; zero command published");
    Ok(last_stats)
}

/// What one tick asks to publish.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TickOut {
    /// A command, every `1 / driver.command_hz`.
    pub command: Option<TwistSample>,
    /// The statistics, once a second.
    pub stats: Option<DriverStats>,
}

/// The loop's state from one tick to the next, apart from the services and the sleep:
/// the device link, the watchdog, the deliberate start, the schedule of the command
/// and statistics, and the counters. [`Tick::step`] allocates nothing in steady state
/// (`driver/tests/tick_alloc.rs`).
pub struct Tick {
    d: DriverConfig,
    any_device: bool,
    params: RateParams,
    /// The loop's period (ns).
    pub period_ns: u64,
    timeout_ns: u64,
    command_ns: u64,
    report_ns: u64,
    reopen_min_ns: u64,
    reopen_max_ns: u64,
    link: Link,
    gate: CommandGate,
    last: ForceSample,
    /// Whether `last` is a sample received, not the zero sample of the start.
    have_sample: bool,
    last_fresh_ns: u64,
    tripped: bool,
    /// The handle's last position and velocity; None until the first after (re)opening.
    handle: Option<([f64; 3], [f64; 3])>,
    next_command: u64,
    next_report: u64,
    /// The counters and histograms.
    pub stats: Collector,
}

impl Tick {
    /// The state of a loop whose device `id` of `device_type` was just started, at
    /// `start_ns`. Until a first force sample arrives the force is zero; the watchdog
    /// trips `driver.timeout` after `start_ns` if none does.
    pub fn new(
        d: &DriverConfig,
        any_device: bool,
        id: c_char,
        device_type: c_int,
        start_ns: u64,
    ) -> Self {
        let reopen_min_ns = secs_to_ns(d.reopen_min).max(1);
        let report_ns = secs_to_ns(REPORT_EVERY_S);
        let mut stats = Collector::new();
        stats.counters.device_type = device_type;
        stats.counters.device_up = 1;
        Self {
            d: d.clone(),
            any_device,
            params: RateParams::from_config(d),
            period_ns: ((1e9 / d.rate_hz).round() as u64).max(1),
            timeout_ns: secs_to_ns(d.timeout).max(1),
            command_ns: ((1e9 / d.command_hz).round() as u64).max(1),
            report_ns,
            reopen_min_ns,
            reopen_max_ns: secs_to_ns(d.reopen_max).max(reopen_min_ns),
            link: Link::Up { id },
            gate: CommandGate::default(),
            last: ForceSample::default(),
            have_sample: false,
            last_fresh_ns: start_ns,
            tripped: false,
            handle: None,
            next_command: start_ns,
            next_report: start_ns + report_ns,
            stats,
        }
    }

    /// One tick at `now` (woken for `deadline`), with the newest force sample that came
    /// since the last tick, if any.
    pub fn step(
        &mut self,
        dev: &mut dyn Device,
        now: u64,
        deadline: u64,
        sample: Option<ForceSample>,
    ) -> TickOut {
        self.stats.jitter(now.saturating_sub(deadline));
        self.stats.counters.ticks += 1;
        if let Some(s) = sample {
            self.last = s;
            self.have_sample = true;
            self.last_fresh_ns = now;
        }
        self.watchdog(now);
        let stale = self.tripped || self.last.has(flags::STALE_LINK);
        self.stats.counters.stale = u8::from(stale);

        match self.link {
            Link::Up { id } => self.drive(dev, now, id),
            Link::Down {
                next_try_ns,
                backoff_ns,
            } if now >= next_try_ns => self.reopen(dev, backoff_ns),
            Link::Down { .. } => {}
        }

        let mut out = TickOut::default();
        if now >= self.next_command {
            let twist = match (self.link, self.handle) {
                (Link::Up { .. }, Some((p, _))) => self.gate.command(p, stale, &self.params),
                _ => Twist::ZERO,
            };
            out.command = Some(command_sample(now, twist));
            self.next_command += self.command_ns;
            if self.next_command <= now {
                self.next_command = now + self.command_ns;
            }
        }
        if now >= self.next_report {
            self.stats.counters.com_freq_hz = match self.link {
                Link::Up { id } => dev.com_freq_khz(id) * 1e3,
                Link::Down { .. } => 0.0,
            };
            self.stats.counters.armed = u8::from(self.gate.armed());
            out.stats = Some(self.stats.take(now));
            self.next_report += self.report_ns;
            if self.next_report <= now {
                self.next_report = now + self.report_ns;
            }
        }
        out
    }

    /// Trips the watchdog after `driver.timeout` without a fresh sample, and clears it
    /// when one comes; each said once.
    fn watchdog(&mut self, now: u64) {
        let fresh = now.saturating_sub(self.last_fresh_ns) <= self.timeout_ns;
        if !fresh && !self.tripped {
            self.tripped = true;
            self.stats.counters.watchdog_trips += 1;
            tracing::warn!(
                "watchdog: no fresh force sample for {:.1} ms (driver.timeout {:.1} ms): \
                 commanding zero force",
                (now - self.last_fresh_ns) as f64 / 1e6,
                self.d.timeout * 1e3
            );
        } else if fresh && self.tripped {
            self.tripped = false;
            tracing::info!("watchdog: force samples are back (seq {})", self.last.seq);
        }
    }

    /// Applies the force and reads the handle; a failed call loses the device.
    fn drive(&mut self, dev: &mut dyn Device, now: u64, id: c_char) {
        let force = if self.tripped {
            [0.0; 3]
        } else {
            if self.have_sample {
                self.stats.age(now.saturating_sub(self.last.stamp_ns));
            }
            let (p, v) = self.handle.unwrap_or((self.params.centre, [0.0; 3]));
            hand_force(self.last.force_n, p, v, &self.params)
        };
        let stats = &mut self.stats;
        let mut step = || -> Result<([f64; 3], [f64; 3]), SdkError> {
            stats.status(dev.set_force(force, id)?);
            let (p, s) = dev.position(id)?;
            stats.status(s);
            let (v, s) = dev.linear_velocity(id)?;
            stats.status(s);
            Ok((p, v))
        };
        match step() {
            Ok(reading) => self.handle = Some(reading),
            Err(e) => {
                self.stats.counters.errors += 1;
                tracing::warn!(
                    "device lost: {e}; force zeroed, reopening every {:.2} to {:.2} s",
                    self.d.reopen_min,
                    self.d.reopen_max
                );
                let _ = dev.set_force([0.0; 3], id);
                let _ = dev.close(id);
                self.link = Link::Down {
                    next_try_ns: now + self.reopen_min_ns,
                    backoff_ns: self.reopen_min_ns,
                };
                self.handle = None;
                self.gate.disarm();
                self.stats.counters.device_up = 0;
            }
        }
    }

    /// One attempt to start the lost device again; a failure doubles the wait.
    fn reopen(&mut self, dev: &mut dyn Device, backoff_ns: u64) {
        match start_device(dev, &self.d, self.any_device) {
            Ok((id, t)) => {
                self.stats.counters.reopens += 1;
                self.stats.counters.device_type = t;
                self.stats.counters.device_up = 1;
                self.link = Link::Up { id };
                tracing::info!(
                    "device back: {id} open again (type {t}), watchdog set, force enabled; \
                     centre the handle to command again"
                );
            }
            Err(e) => {
                self.stats.counters.errors += 1;
                tracing::debug!("reopening the device failed: {e}");
                let backoff_ns = (backoff_ns * 2).min(self.reopen_max_ns);
                // Opening may block: the next attempt counts from after it.
                self.link = Link::Down {
                    next_try_ns: monotonic_ns() + backoff_ns,
                    backoff_ns,
                };
            }
        }
    }

    /// The stop sequence: zero force, one period's wait, force disabled, device closed.
    /// Returns the zero command and the last statistics to publish.
    pub fn stop(&mut self, dev: &mut dyn Device, now: u64) -> (TwistSample, DriverStats) {
        if let Link::Up { id } = self.link {
            let _ = dev.set_force([0.0; 3], id);
            rt::sleep_until(monotonic_ns() + self.period_ns);
            let _ = dev.enable_force(false, id);
            let _ = dev.close(id);
            self.stats.counters.device_up = 0;
        }
        self.stats.counters.armed = u8::from(self.gate.armed());
        (command_sample(now, Twist::ZERO), self.stats.take(now))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sdk::Status;

    /// A device that works until `gone` is set, then fails every call, opening too.
    #[derive(Default)]
    struct Vanishing {
        gone: bool,
        opens: u32,
    }

    impl Vanishing {
        fn result<T>(&self, call: &'static str, ok: T) -> Result<T, SdkError> {
            if self.gone {
                Err(SdkError {
                    call,
                    code: -1,
                    message: "gone".into(),
                })
            } else {
                Ok(ok)
            }
        }
    }

    impl Device for Vanishing {
        fn open(&mut self, _id: Option<c_char>) -> Result<c_char, SdkError> {
            self.opens += 1;
            self.result("dhdOpen", 0)
        }
        fn system_type(&mut self, _id: c_char) -> Result<c_int, SdkError> {
            self.result("dhdGetSystemType", 33)
        }
        fn set_watchdog(&mut self, _units: u8, _id: c_char) -> Result<Status, SdkError> {
            self.result("dhdSetWatchdog", Status::Done)
        }
        fn enable_force(&mut self, _on: bool, _id: c_char) -> Result<Status, SdkError> {
            self.result("dhdEnableForce", Status::Done)
        }
        fn set_force(&mut self, _f: [f64; 3], _id: c_char) -> Result<Status, SdkError> {
            self.result("dhdSetForce", Status::Done)
        }
        fn position(&mut self, _id: c_char) -> Result<([f64; 3], Status), SdkError> {
            self.result("dhdGetPosition", ([0.0; 3], Status::Done))
        }
        fn linear_velocity(&mut self, _id: c_char) -> Result<([f64; 3], Status), SdkError> {
            self.result("dhdGetLinearVelocity", ([0.0; 3], Status::Done))
        }
        fn com_freq_khz(&mut self, _id: c_char) -> f64 {
            0.0
        }
        fn close(&mut self, _id: c_char) -> Result<Status, SdkError> {
            self.result("dhdClose", Status::Done)
        }
    }

    fn down(tick: &Tick) -> (u64, u64) {
        match tick.link {
            Link::Down {
                next_try_ns,
                backoff_ns,
            } => (next_try_ns, backoff_ns),
            Link::Up { .. } => panic!("the device is up"),
        }
    }

    #[test]
    fn the_reopen_backoff_doubles_from_reopen_min_up_to_reopen_max() {
        // The shipped defaults: 50 ms, doubling, at most 1 s.
        let d = DriverConfig::default();
        assert_eq!((d.reopen_min, d.reopen_max), (0.05, 1.0));
        let mut dev = Vanishing::default();
        let start = monotonic_ns();
        let mut tick = Tick::new(&d, false, 0, 33, start);
        tick.step(&mut dev, start, start, None);
        assert!(matches!(tick.link, Link::Up { .. }));

        dev.gone = true;
        let lost_at = start + 1_000_000;
        tick.step(&mut dev, lost_at, lost_at, None);
        let (mut next_try, backoff) = down(&tick);
        assert_eq!((next_try, backoff), (lost_at + 50_000_000, 50_000_000));
        // Before the wait is over, no attempt.
        let opens = dev.opens;
        tick.step(&mut dev, next_try - 1, next_try - 1, None);
        assert_eq!(dev.opens, opens);

        let mut waits_ms = Vec::new();
        for _ in 0..7 {
            let before = monotonic_ns();
            tick.step(&mut dev, next_try, next_try, None);
            let after = monotonic_ns();
            let (next, backoff) = down(&tick);
            // Counted from after the failed attempt.
            assert!(
                (before + backoff..=after + backoff).contains(&next),
                "next try {next}, backoff {backoff}, attempt {before}..{after}"
            );
            waits_ms.push(backoff / 1_000_000);
            next_try = next;
        }
        assert_eq!(dev.opens, opens + 7);
        assert_eq!(waits_ms, [100, 200, 400, 800, 1000, 1000, 1000]);

        // Back: up again, and a later loss starts from reopen_min again.
        dev.gone = false;
        tick.step(&mut dev, next_try, next_try, None);
        assert!(matches!(tick.link, Link::Up { .. }));
        assert_eq!(tick.stats.counters.reopens, 1);
        dev.gone = true;
        tick.step(&mut dev, next_try + 1, next_try + 1, None);
        assert_eq!(down(&tick).1, 50_000_000);
    }
}
