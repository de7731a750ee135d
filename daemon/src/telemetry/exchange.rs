//! The lock-free, allocation-free handoff of the 1 kHz loop's histograms to the
//! reporter thread: two preallocated sets swap places through two bounded channels,
//! so the loop records into one while the reporter reads the other.
//!
//! # Protocol
//!
//! Exactly two boxed [`HistogramSet`]s exist. The loop always owns one (its active
//! set); the other is the reporter's spare, or in flight between them.
//! 1. [`ReporterSide::request`] resets the spare and `try_send`s it to the loop.
//! 2. The next [`LoopRecorder::poll`] `try_recv`s it, swaps it with the active set,
//!    and `try_send`s the full one back.
//! 3. [`ReporterSide::collect`] `try_recv`s the full set; it becomes the next spare.
//!
//! # Why the reporter never blocks on these channels
//!
//! Both channels are `crossbeam_channel::bounded(1)`: the array flavour, whose
//! `try_send` and `try_recv` are a few atomic operations on a preallocated slot. They
//! take a lock only to wake a thread that is blocked on the channel (a registered
//! waker); with no blocked thread they neither lock nor allocate nor make a system
//! call. The loop only ever uses `try_*`, so the reporter must too: a blocking `recv`
//! or `select!` by the reporter would register a waker, and the loop's next
//! `try_send` would then take the channel's internal lock and make a futex call to
//! wake it, on the tick. The reporter therefore sleeps on its own clock and polls.

use crossbeam_channel::{Receiver, Sender, TryRecvError, TrySendError, bounded};

use super::histograms::{HistogramSet, Metric};

/// Builds the two ends of the handoff, allocating both histogram sets now.
///
/// Each set holds [`Metric::LOOP`]. The [`LoopRecorder`] goes to the 1 kHz loop
/// thread, the [`ReporterSide`] to the reporter (usually inside a
/// [`Reporter`](super::report::Reporter)).
pub fn exchange() -> (LoopRecorder, ReporterSide) {
    let (fresh_tx, fresh_rx) = bounded(1);
    let (full_tx, full_rx) = bounded(1);
    let recorder = LoopRecorder {
        active: Box::new(HistogramSet::new(&Metric::LOOP)),
        outgoing: None,
        fresh_rx,
        full_tx,
        swaps: 0,
    };
    let reporter = ReporterSide {
        spare: Some(Box::new(HistogramSet::new(&Metric::LOOP))),
        spare_dirty: false,
        fresh_tx,
        full_rx,
    };
    (recorder, reporter)
}

/// The 1 kHz loop's end: records into its active set and swaps it when asked.
///
/// Neither method allocates, frees, locks, logs or makes a system call.
#[derive(Debug)]
pub struct LoopRecorder {
    active: Box<HistogramSet>,
    /// A full set that could not be handed back yet; kept rather than dropped, so
    /// the loop never frees memory.
    outgoing: Option<Box<HistogramSet>>,
    fresh_rx: Receiver<Box<HistogramSet>>,
    full_tx: Sender<Box<HistogramSet>>,
    swaps: u64,
}

impl LoopRecorder {
    /// Records one value (ns) of a loop metric. A non-loop metric is counted in
    /// [`HistogramSet::unheld`].
    #[inline]
    pub fn record(&mut self, metric: Metric, ns: u64) {
        self.active.record(metric, ns);
    }

    /// Call once per tick: swaps the active set for a fresh one if the reporter
    /// sent one, and hands the full one back. Returns whether it swapped.
    pub fn poll(&mut self) -> bool {
        if let Some(full) = self.outgoing.take() {
            // Only under a broken protocol or a gone reporter; retry every tick.
            if let Err(e) = self.full_tx.try_send(full) {
                self.outgoing = Some(e.into_inner());
                return false;
            }
        }
        let Ok(mut fresh) = self.fresh_rx.try_recv() else {
            return false;
        };
        std::mem::swap(&mut self.active, &mut fresh);
        self.swaps += 1;
        if let Err(e) = self.full_tx.try_send(fresh) {
            self.outgoing = Some(e.into_inner());
        }
        true
    }

    /// The set being recorded into now.
    pub fn active(&self) -> &HistogramSet {
        &self.active
    }

    /// Swaps done since construction.
    pub fn swaps(&self) -> u64 {
        self.swaps
    }

    /// Ends the loop's part (after the loop thread stopped): the active set, and a
    /// full set that was never handed back, for the reporter's last interval.
    pub fn into_sets(self) -> (Box<HistogramSet>, Option<Box<HistogramSet>>) {
        (self.active, self.outgoing)
    }
}

/// The reporter's end: sends a fresh set to the loop and collects the full one.
///
/// Only ever polls (see the module docs for why it must never block).
#[derive(Debug)]
pub struct ReporterSide {
    /// The set not in the loop's hands: `None` while a request is in flight.
    spare: Option<Box<HistogramSet>>,
    /// Whether `spare` holds collected data that must be reset before reuse.
    spare_dirty: bool,
    fresh_tx: Sender<Box<HistogramSet>>,
    full_rx: Receiver<Box<HistogramSet>>,
}

impl ReporterSide {
    /// Asks the loop to swap at its next tick: resets the spare set and sends it.
    ///
    /// Returns `false`, and does nothing, if a request is already in flight (the
    /// loop has not swapped, or its set was not collected yet) or the loop is gone.
    pub fn request(&mut self) -> bool {
        let Some(mut spare) = self.spare.take() else {
            return false;
        };
        if self.spare_dirty {
            spare.reset();
            self.spare_dirty = false;
        }
        match self.fresh_tx.try_send(spare) {
            Ok(()) => true,
            Err(TrySendError::Full(s) | TrySendError::Disconnected(s)) => {
                self.spare = Some(s);
                false
            }
        }
    }

    /// The set the loop handed back since the last request, if it has; it stays
    /// readable until the next [`ReporterSide::request`] resets it.
    pub fn collect(&mut self) -> Option<&HistogramSet> {
        match self.full_rx.try_recv() {
            Ok(full) => {
                debug_assert!(self.spare.is_none(), "only two sets exist");
                self.spare = Some(full);
                self.spare_dirty = true;
                self.spare.as_deref()
            }
            Err(TryRecvError::Empty | TryRecvError::Disconnected) => None,
        }
    }

    /// Whether a request is in flight (sent, and its full set not yet collected).
    pub fn pending(&self) -> bool {
        self.spare.is_none()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn count(set: &HistogramSet, m: Metric) -> u64 {
        set.get(m).map_or(0, |h| h.len())
    }

    #[test]
    fn nothing_swaps_until_requested() {
        let (mut rec, mut rep) = exchange();
        rec.record(Metric::TickJitter, 10);
        assert!(!rec.poll());
        assert!(rep.collect().is_none());
        assert!(!rep.pending());
        assert_eq!(count(rec.active(), Metric::TickJitter), 1);
    }

    #[test]
    fn a_request_hands_over_what_was_recorded() {
        let (mut rec, mut rep) = exchange();
        for ns in [10, 20, 30] {
            rec.record(Metric::TickWork, ns);
        }
        assert!(rep.request());
        assert!(rep.pending());
        assert!(!rep.request(), "one request at a time");
        assert!(rep.collect().is_none(), "the loop has not swapped yet");

        assert!(rec.poll());
        assert_eq!(rec.swaps(), 1);
        assert_eq!(count(rec.active(), Metric::TickWork), 0);
        rec.record(Metric::TickWork, 40);

        let full = rep.collect().expect("handed back");
        assert_eq!(count(full, Metric::TickWork), 3);
        assert!(!rep.pending());

        // The collected set comes back reset on the next round.
        assert!(rep.request());
        assert!(rec.poll());
        assert_eq!(count(rec.active(), Metric::TickWork), 0);
        let full = rep.collect().expect("handed back");
        assert_eq!(count(full, Metric::TickWork), 1);
    }

    #[test]
    fn many_rounds_lose_nothing() {
        let (mut rec, mut rep) = exchange();
        let mut seen = 0;
        for tick in 0..10_000u64 {
            rec.record(Metric::TickJitter, tick);
            rec.poll();
            if tick.is_multiple_of(97) {
                if let Some(full) = rep.collect() {
                    seen += count(full, Metric::TickJitter);
                }
                rep.request();
            }
        }
        if let Some(full) = rep.collect() {
            seen += count(full, Metric::TickJitter);
        }
        let (active, outgoing) = rec.into_sets();
        assert!(outgoing.is_none());
        seen += count(&active, Metric::TickJitter);
        assert_eq!(seen, 10_000);
    }

    #[test]
    fn a_gone_reporter_never_makes_the_loop_free_its_set() {
        let (mut rec, mut rep) = exchange();
        rec.record(Metric::FrameToForce, 5);
        assert!(rep.request());
        drop(rep);
        assert!(rec.poll(), "the fresh set was still in the channel");
        assert!(!rec.poll());
        let (_, outgoing) = rec.into_sets();
        let parked = outgoing.expect("the full set is kept, not dropped");
        assert_eq!(count(&parked, Metric::FrameToForce), 1);
    }

    #[test]
    fn a_gone_loop_leaves_the_reporter_polling_harmlessly() {
        let (rec, mut rep) = exchange();
        drop(rec);
        assert!(!rep.request());
        assert!(rep.collect().is_none());
        assert!(!rep.pending());
    }
}
