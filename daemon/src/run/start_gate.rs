//! The start barrier of the haptic loop, as ros2_control's controller manager has
//! one: the loop's first tick comes after every thread of the daemon is set up, so
//! the first second's iceoryx2 service and port creation (shared-memory segments,
//! files, a joining node's discovery) never runs beside the ticking loop.
//!
//! Each thread holds a [`Ready`] and signals it when its setup is done. A thread
//! whose setup fails drops its `Ready`, which signals too, so a failed thread never
//! holds the loop back; the daemon then shuts down as it always did.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, PoisonError};
use std::time::{Duration, Instant};

/// How often a waiting loop looks at the shutdown flag.
const LOOK_EVERY: Duration = Duration::from_millis(10);

#[derive(Debug, Default)]
struct Pending {
    count: Mutex<usize>,
    changed: Condvar,
}

impl Pending {
    fn done(&self) {
        let mut n = self.count.lock().unwrap_or_else(PoisonError::into_inner);
        *n = n.saturating_sub(1);
        self.changed.notify_all();
    }
}

/// The gate: opens when every [`Ready`] made from it has been signalled or dropped.
#[derive(Debug, Clone, Default)]
pub struct StartGate {
    pending: Arc<Pending>,
}

/// One thread's promise to say when it is set up; signals on [`Ready::signal`] or
/// when dropped, whichever comes first.
#[derive(Debug, Default)]
pub struct Ready {
    pending: Option<Arc<Pending>>,
}

impl Ready {
    /// This thread is set up. Later calls do nothing.
    pub fn signal(&mut self) {
        if let Some(p) = self.pending.take() {
            p.done();
        }
    }
}

impl Drop for Ready {
    fn drop(&mut self) {
        self.signal();
    }
}

/// How a wait at the gate ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Opened {
    /// Every thread is set up.
    AllReady,
    /// `pending` threads were still setting up when the wait gave up.
    TimedOut {
        /// Threads not yet set up.
        pending: usize,
    },
    /// The daemon is shutting down.
    Shutdown,
}

impl StartGate {
    /// A gate with nobody to wait for yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// One more thread to wait for.
    pub fn ready(&self) -> Ready {
        *self
            .pending
            .count
            .lock()
            .unwrap_or_else(PoisonError::into_inner) += 1;
        Ready {
            pending: Some(Arc::clone(&self.pending)),
        }
    }

    /// Threads not set up yet.
    pub fn pending(&self) -> usize {
        *self
            .pending
            .count
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
    }

    /// Waits until every thread is set up, the daemon shuts down, or `patience` has
    /// passed (a thread stuck in its setup must not keep the force from the driver
    /// for ever).
    pub fn wait(&self, shutdown: &AtomicBool, patience: Duration) -> Opened {
        let until = Instant::now() + patience;
        let mut n = self
            .pending
            .count
            .lock()
            .unwrap_or_else(PoisonError::into_inner);
        loop {
            if *n == 0 {
                return Opened::AllReady;
            }
            if shutdown.load(Ordering::Relaxed) {
                return Opened::Shutdown;
            }
            let now = Instant::now();
            if now >= until {
                return Opened::TimedOut { pending: *n };
            }
            n = self
                .pending
                .changed
                .wait_timeout(n, LOOK_EVERY.min(until - now))
                .unwrap_or_else(PoisonError::into_inner)
                .0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn opens_only_when_every_thread_is_set_up() {
        let gate = StartGate::new();
        let mut a = gate.ready();
        let b = gate.ready();
        assert_eq!(gate.pending(), 2);
        a.signal();
        a.signal();
        assert_eq!(gate.pending(), 1, "a second signal counts once");
        let no = AtomicBool::new(false);
        assert_eq!(
            gate.wait(&no, Duration::ZERO),
            Opened::TimedOut { pending: 1 }
        );
        let waiter = {
            let gate = gate.clone();
            std::thread::spawn(move || gate.wait(&AtomicBool::new(false), Duration::from_secs(60)))
        };
        drop(b);
        assert_eq!(waiter.join().unwrap(), Opened::AllReady);
    }

    #[test]
    fn a_thread_that_fails_its_setup_does_not_hold_the_loop() {
        let gate = StartGate::new();
        let failing = std::thread::spawn({
            let ready = gate.ready();
            move || -> Result<(), &'static str> {
                let _ready = ready;
                Err("setup failed")
            }
        });
        assert!(failing.join().unwrap().is_err());
        assert_eq!(
            gate.wait(&AtomicBool::new(false), Duration::from_secs(60)),
            Opened::AllReady
        );
    }

    #[test]
    fn shutdown_ends_the_wait() {
        let gate = StartGate::new();
        let _stuck = gate.ready();
        assert_eq!(
            gate.wait(&AtomicBool::new(true), Duration::from_secs(60)),
            Opened::Shutdown
        );
    }
}
