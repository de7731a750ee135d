//! Histograms recorded by the non-real-time threads (ingest, perception): frame
//! processing time and serial inter-frame interval, at frame rate (~10 Hz).
//!
//! A mutex is cheap here: the reporter holds it only to swap a pointer, never while
//! it merges or resets, so a recording thread waits at most a few nanoseconds.

use std::sync::{Mutex, MutexGuard, PoisonError};

use super::histograms::{HistogramSet, Metric};

/// A histogram set shared by the threads that record [`Metric::SHARED`]; put it in an
/// `Arc` and give each recording thread and the reporter a clone.
///
/// Not for the 1 kHz loop, which uses a [`LoopRecorder`](super::exchange::LoopRecorder).
#[derive(Debug)]
pub struct SharedRecorder {
    active: Mutex<Box<HistogramSet>>,
}

impl SharedRecorder {
    /// A recorder with its set allocated now.
    pub fn new() -> Self {
        Self {
            active: Mutex::new(Self::spare()),
        }
    }

    /// An empty set of the shape the recorder records into, for the reporter to
    /// [`swap`](SharedRecorder::swap) in.
    pub fn spare() -> Box<HistogramSet> {
        Box::new(HistogramSet::new(&Metric::SHARED))
    }

    /// Records one value (ns) of [`Metric::FrameProcessing`] or
    /// [`Metric::SerialInterval`]. Never allocates.
    pub fn record(&self, metric: Metric, ns: u64) {
        self.lock().record(metric, ns);
    }

    /// Reporter side: puts `spare` (which should be reset) in as the active set, and
    /// leaves the set recorded so far in `spare`.
    pub fn swap(&self, spare: &mut Box<HistogramSet>) {
        std::mem::swap(&mut *self.lock(), spare);
    }

    fn lock(&self) -> MutexGuard<'_, Box<HistogramSet>> {
        // Recording cannot panic while holding the lock, and a set left by a thread
        // that panicked elsewhere is still a valid set.
        self.active.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

impl Default for SharedRecorder {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    #[test]
    fn swap_hands_over_what_was_recorded() {
        let shared = Arc::new(SharedRecorder::new());
        let writer = Arc::clone(&shared);
        std::thread::spawn(move || {
            for ns in 1..=100 {
                writer.record(Metric::SerialInterval, ns * 1_000_000);
            }
            writer.record(Metric::FrameProcessing, 4_000);
        })
        .join()
        .expect("recording thread");

        let mut spare = SharedRecorder::spare();
        shared.swap(&mut spare);
        assert_eq!(
            spare.get(Metric::SerialInterval).map(|h| h.len()),
            Some(100)
        );
        assert_eq!(spare.get(Metric::FrameProcessing).map(|h| h.len()), Some(1));

        spare.reset();
        shared.swap(&mut spare);
        assert_eq!(spare.total_count(), 0);
    }
}
