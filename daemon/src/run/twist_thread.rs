//! The twist thread: waits on `<prefix>/twist` and hands each new twist to the
//! perception thread, so that thread sleeps until there is work.
//!
//! A base controller that notifies the event service of the same name after each
//! sample (as [`crate::ipc::TwistOut`] does) wakes it at once; one that only publishes
//! is found within [`FALLBACK`], so any iceoryx2 publisher works. Once twists come with
//! notifications the thread looks without one only every [`NOTIFIED_FALLBACK`]. While
//! the service has no publisher at all (`<prefix>/command` on the simulator, where
//! nothing publishes commands) it waits [`crate::ipc::IDLE_WAIT`], since nothing can
//! come but a notification: a publisher that connects and does not notify is found
//! within that.
//!
//! Every twist passes [`TwistLimits`] here, where it enters (issue 11, item 8): a
//! refused one is counted in `twists_refused`, logged once per run of refusals, and
//! handed on only as "refused", so the dead reckoning never sees it and the loop says
//! FAULT until an accepted twist comes.
//!
//! The same thread, a second time, reads the operator's intended twist on
//! `<prefix>/command` ([`TwistService::Command`], issue 12 §2), with the same wake-up
//! and limits, counted apart in `commands_refused`; a refused command only stops the
//! intent from predicting.

use crate::collision::Twist;
use crate::config::Config;
use crate::ingest::twist::TwistLimits;
use crate::ipc::{Ipc, IpcError};
use crate::run::start_gate::Ready;
use crate::telemetry::Counters;
use crate::time::monotonic_ns;
use crossbeam_channel::Sender;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// Longest wait for a notification before the subscriber is looked at anyway.
pub const FALLBACK: Duration = Duration::from_millis(5);
/// The same while the twists come with notifications.
pub const NOTIFIED_FALLBACK: Duration = Duration::from_millis(250);

/// A twist as it was received.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Received {
    /// The twist.
    pub twist: Twist,
    /// When it was received (CLOCK_MONOTONIC ns).
    pub received_ns: u64,
    /// Refused by [`TwistLimits`]: `twist` must not be used.
    pub refused: bool,
}

/// Which twist service the thread reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TwistService {
    /// `<prefix>/twist`: the measured twist, from the base controller.
    Twist,
    /// `<prefix>/command`: the operator's intended twist.
    Command,
}

impl TwistService {
    /// What the log calls it.
    fn what(self) -> &'static str {
        match self {
            Self::Twist => "twist",
            Self::Command => "command",
        }
    }
}

/// Everything the thread needs, moved into it.
pub struct TwistThread {
    /// The service it reads.
    pub service: TwistService,
    /// The configuration at start (`[ipc]`).
    pub config: Config,
    /// Where the twists go.
    pub twists: Sender<Received>,
    /// The daemon's counters (`twists_refused`, `commands_refused`).
    pub counters: Arc<Counters>,
    /// Set to stop.
    pub shutdown: Arc<AtomicBool>,
    /// Signalled once the subscriber is open (the haptic loop's start barrier).
    pub ready: Ready,
}

impl TwistThread {
    /// Runs until shutdown or until the perception thread is gone.
    pub fn run(mut self) -> Result<(), IpcError> {
        let ipc = Ipc::open(
            &self.config.ipc.prefix,
            &self.config.ipc.domain,
            match self.service {
                TwistService::Twist => "hapticd-twist",
                TwistService::Command => "hapticd-command",
            },
        )?;
        let input = match self.service {
            TwistService::Twist => ipc.twist_in()?,
            TwistService::Command => ipc.command_in()?,
        };
        let what = self.service.what();
        self.ready.signal();
        let limits = TwistLimits::from_config(&self.config);
        let mut timeout = FALLBACK;
        let mut refusing = false;
        while !self.shutdown.load(Ordering::Relaxed) {
            let (twist, notified) = input.wait(timeout)?;
            let Some(t) = twist else {
                continue;
            };
            // A twist found without a notification: its publisher does not notify.
            timeout = if notified {
                NOTIFIED_FALLBACK
            } else {
                FALLBACK
            };
            let twist = Twist::new(t.vx_mps, t.vy_mps, t.wz_radps);
            let verdict = limits.check(&twist);
            match (&verdict, refusing) {
                (Err(why), false) => match self.service {
                    TwistService::Twist => tracing::warn!(
                        "twist refused: {why}; the force says FAULT until a sane one"
                    ),
                    TwistService::Command => tracing::warn!(
                        "command refused: {why}; the measured twist predicts until a sane one"
                    ),
                },
                (Ok(()), true) => tracing::info!("{what}s are sane again"),
                _ => {}
            }
            refusing = verdict.is_err();
            if refusing {
                Counters::bump(match self.service {
                    TwistService::Twist => &self.counters.twists_refused,
                    TwistService::Command => &self.counters.commands_refused,
                });
            }
            let received = Received {
                twist: if refusing { Twist::default() } else { twist },
                received_ns: monotonic_ns(),
                refused: refusing,
            };
            // The newest twist is what counts: when the perception thread is behind,
            // one that cannot be queued is dropped.
            if let Err(crossbeam_channel::TrySendError::Disconnected(_)) =
                self.twists.try_send(received)
            {
                break;
            }
        }
        Ok(())
    }
}
