//! The latest reading of every sensor, optionally median-filtered, dropped once it is
//! older than `stale_after` (SPEC §5).

use super::reading::Reading;
use crate::config::{MAX_SENSORS_IN_RING, RangeFilter};
use ipc_types::wire::{RangeFrame, pulse::pulse_us_to_range_m};
use nalgebra::Isometry2;

/// Older readings kept per sensor as evidence of free space for the trim.
pub const HISTORY: usize = 4;
/// Most readings [`ReadingStore::history`] writes.
pub const MAX_HISTORY: usize = MAX_SENSORS_IN_RING * HISTORY;

/// One sensor's history.
#[derive(Debug, Clone, Copy, Default)]
struct Track {
    /// The last three valid raw ranges, newest at `next - 1`.
    raw: [f64; 3],
    count: u8,
    next: u8,
    latest: Option<Stored>,
    /// Earlier readings, at least `spacing` apart, newest at `older_next - 1`.
    older: [Option<Stored>; HISTORY],
    older_next: usize,
}

#[derive(Debug, Clone, Copy)]
struct Stored {
    range_m: f64,
    stamp_ns: u64,
    pose: Isometry2<f64>,
}

impl Stored {
    /// The reading of sensor `sensor`, carried into the current frame by `carry`.
    fn reading(&self, sensor: u8, carry: &impl Fn(&Isometry2<f64>) -> Isometry2<f64>) -> Reading {
        Reading {
            sensor,
            range_m: self.range_m,
            stamp_ns: self.stamp_ns,
            carried: carry(&self.pose),
        }
    }
}

impl Track {
    /// The latest reading, unless it is older than `stale_after_ns` at `now_ns`.
    fn current(&self, now_ns: u64, stale_after_ns: u64) -> Option<&Stored> {
        self.latest
            .as_ref()
            .filter(|s| now_ns.saturating_sub(s.stamp_ns) <= stale_after_ns)
    }

    fn push(&mut self, range_m: f64, filter: RangeFilter) -> f64 {
        self.raw[usize::from(self.next)] = range_m;
        self.next = (self.next + 1) % 3;
        self.count = (self.count + 1).min(3);
        match filter {
            RangeFilter::None => range_m,
            RangeFilter::Median3 => {
                let n = usize::from(self.count);
                let mut v = self.raw;
                let v = &mut v[..n];
                v.sort_by(f64::total_cmp);
                v[n / 2]
            }
        }
    }
}

/// Every sensor's latest valid reading.
#[derive(Debug, Clone)]
pub struct ReadingStore {
    tracks: [Track; MAX_SENSORS_IN_RING],
    filter: RangeFilter,
    stale_after_ns: u64,
    memory_ns: u64,
}

impl ReadingStore {
    /// An empty store: readings current for `stale_after_ns`, earlier ones kept for
    /// `memory_ns` (0: none).
    pub fn new(filter: RangeFilter, stale_after_ns: u64, memory_ns: u64) -> Self {
        Self {
            tracks: [Track::default(); MAX_SENSORS_IN_RING],
            filter,
            stale_after_ns,
            memory_ns,
        }
    }

    /// Changes the filter, the staleness limit and the memory (a reload); histories are
    /// kept.
    pub fn reconfigure(&mut self, filter: RangeFilter, stale_after_ns: u64, memory_ns: u64) {
        self.filter = filter;
        self.stale_after_ns = stale_after_ns;
        self.memory_ns = memory_ns;
    }

    /// Takes the valid readings of a frame, stamped `stamp_ns`, taken at odometry pose
    /// `pose`. A sensor present but invalid keeps its previous reading, which ages.
    pub fn take_frame(&mut self, frame: &RangeFrame, stamp_ns: u64, pose: Isometry2<f64>) {
        for (i, track) in self.tracks.iter_mut().enumerate() {
            let id = i as u8 + 1;
            let Some(width) = frame.valid_width_us(id) else {
                continue;
            };
            let range_m = track.push(pulse_us_to_range_m(width), self.filter);
            if let Some(prev) = track.latest.filter(|_| self.memory_ns > 0) {
                let spacing = self.memory_ns / HISTORY as u64;
                let last = (track.older_next + HISTORY - 1) % HISTORY;
                let due = track.older[last].is_none_or(|o| prev.stamp_ns >= o.stamp_ns + spacing);
                if due {
                    track.older[track.older_next] = Some(prev);
                    track.older_next = (track.older_next + 1) % HISTORY;
                }
            }
            track.latest = Some(Stored {
                range_m,
                stamp_ns,
                pose,
            });
        }
    }

    /// Writes the readings that are not stale at `now_ns` into `out`, each carried into
    /// the current base frame by `carry(pose at reading)`, and returns how many.
    pub fn current(
        &self,
        now_ns: u64,
        carry: impl Fn(&Isometry2<f64>) -> Isometry2<f64>,
        out: &mut [Reading; MAX_SENSORS_IN_RING],
    ) -> usize {
        let mut n = 0;
        for (i, track) in self.tracks.iter().enumerate() {
            if let Some(s) = track.current(now_ns, self.stale_after_ns) {
                out[n] = s.reading(i as u8 + 1, &carry);
                n += 1;
            }
        }
        n
    }

    /// Writes the earlier readings younger than the memory at `now_ns` of every sensor
    /// that has a current one into `out`, carried like [`Self::current`], and returns
    /// how many.
    pub fn history(
        &self,
        now_ns: u64,
        carry: impl Fn(&Isometry2<f64>) -> Isometry2<f64>,
        out: &mut [Reading; MAX_HISTORY],
    ) -> usize {
        let mut n = 0;
        if self.memory_ns == 0 {
            return 0;
        }
        for (i, track) in self.tracks.iter().enumerate() {
            if track.current(now_ns, self.stale_after_ns).is_none() {
                continue;
            }
            // Newest first, which is the order the trim walks them in.
            let newest_first = (1..=HISTORY).map(|k| (track.older_next + HISTORY - k) % HISTORY);
            for s in newest_first.filter_map(|k| track.older[k].as_ref()) {
                if now_ns.saturating_sub(s.stamp_ns) <= self.memory_ns {
                    out[n] = s.reading(i as u8 + 1, &carry);
                    n += 1;
                }
            }
        }
        n
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::wire::GroupCount;

    fn frame(readings: &[(u8, u16, bool)]) -> RangeFrame {
        let mut f = RangeFrame::new(1, 0, 0, GroupCount::One);
        for &(id, width, valid) in readings {
            f.set_reading(id, width, valid).unwrap();
        }
        f
    }

    fn ranges(store: &ReadingStore, now: u64) -> Vec<(u8, f64)> {
        let mut out = [Reading::new(0, 0.0, 0); MAX_SENSORS_IN_RING];
        let n = store.current(now, |p| *p, &mut out);
        out[..n].iter().map(|r| (r.sensor, r.range_m)).collect()
    }

    #[test]
    fn valid_readings_are_kept_and_age_out() {
        let mut s = ReadingStore::new(RangeFilter::None, 300, 0);
        s.take_frame(
            &frame(&[(1, 1470, true), (2, 1470, false)]),
            1000,
            Isometry2::identity(),
        );
        assert_eq!(ranges(&s, 1100), vec![(1, 10.0 * 0.0254)]);
        assert!(ranges(&s, 1301).is_empty());
    }

    #[test]
    fn the_median_of_three_drops_a_jump() {
        let mut s = ReadingStore::new(RangeFilter::Median3, u64::MAX, 0);
        for (t, width) in [(1, 1470), (2, 14700), (3, 1617)] {
            s.take_frame(&frame(&[(4, width, true)]), t, Isometry2::identity());
        }
        let got = ranges(&s, 4)[0].1;
        assert!((got - 11.0 * 0.0254).abs() < 1e-12, "{got}");
    }

    fn history(store: &ReadingStore, now: u64) -> Vec<(u8, u64)> {
        let mut out = [Reading::new(0, 0.0, 0); MAX_HISTORY];
        let n = store.history(now, |p| *p, &mut out);
        let mut v: Vec<_> = out[..n].iter().map(|r| (r.sensor, r.stamp_ns)).collect();
        v.sort_unstable();
        v
    }

    #[test]
    fn earlier_readings_are_kept_spaced_for_the_memory() {
        const MS: u64 = 1_000_000;
        let mut s = ReadingStore::new(RangeFilter::None, 300 * MS, 1_000 * MS);
        // Sensor 1 reads every 100 ms for 2 s; sensor 2 only once, at 50 ms.
        s.take_frame(&frame(&[(2, 1470, true)]), 50 * MS, Isometry2::identity());
        for k in 1..=20 {
            s.take_frame(
                &frame(&[(1, 1470, true)]),
                k * 100 * MS,
                Isometry2::identity(),
            );
        }
        let now = 2_000 * MS;
        let h = history(&s, now);
        // Spaced at least 1 s / HISTORY apart, younger than 1 s, never the current one;
        // sensor 2's current reading is stale, so its history does not count.
        assert!(
            h.iter()
                .all(|&(id, t)| id == 1 && t >= now - 1_000 * MS && t < now),
            "{h:?}"
        );
        let spacing = 1_000 * MS / HISTORY as u64;
        assert!(h.windows(2).all(|w| w[1].1 - w[0].1 >= spacing), "{h:?}");
        assert_eq!(h.len(), HISTORY, "{h:?}");
        assert_eq!(h.last().unwrap().1, 1_900 * MS);
        // No memory, no history.
        s.reconfigure(RangeFilter::None, 300 * MS, 0);
        assert!(history(&s, now).is_empty());
    }
}
