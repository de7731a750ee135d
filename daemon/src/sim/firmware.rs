//! The simulated firmware's timing (SPEC §4): one firing group every `group_period`
//! (49 ms), sensor s in group (s − 1) mod N; the group's ranges are taken at its
//! trigger instant, and its RANGE frame goes out at the end of the 49 ms window and
//! reaches the host after its bytes have crossed the serial line. Frames are encoded
//! with the real codec ([`encode_range_frame`]); `seq` counts up from 0 and `stamp_us`
//! is the trigger time, at the AVR's 4 µs resolution.
//!
//! The firmware keeps its own time, as the Arduino's oscillator does: its periods and
//! stamps are its own, and the host sees them stretched by the clock error
//! ([`Firmware::with_clock_error_ppm`]), so the frames drift against the host's tick.

use super::sensors::Echo;
use ipc_types::wire::{GroupCount, MAX_FRAME_LEN, RangeFrame, encode_range_frame};

/// Frames triggered but not yet sent; a frame waits at most about two periods.
const QUEUE: usize = 4;

/// Bits per byte on an 8N1 line: start, eight data, stop.
const BITS_PER_BYTE: u64 = 10;

/// One RANGE frame as it leaves the simulated firmware.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EmittedFrame {
    /// When its last byte (the 0x00 delimiter) reaches the host (simulated ns).
    pub at_ns: u64,
    /// When its group was triggered and its ranges taken (simulated ns).
    pub trigger_ns: u64,
    /// The frame as sent.
    pub frame: RangeFrame,
    len: usize,
    bytes: [u8; MAX_FRAME_LEN],
}

impl EmittedFrame {
    /// The wire bytes: COBS-encoded payload and the 0x00 delimiter.
    pub fn bytes(&self) -> &[u8] {
        &self.bytes[..self.len]
    }
}

/// The group scheduler and frame encoder.
#[derive(Debug, Clone, PartialEq)]
pub struct Firmware {
    groups: GroupCount,
    requested: Option<GroupCount>,
    period_ns: u64,
    ns_per_byte: u64,
    /// Host ns per firmware ns: 1 + clock error.
    clock_scale: f64,
    seq: u16,
    /// The next trigger on the firmware's own clock.
    next_trigger_own_ns: u64,
    next_group: u8,
    queue: [Option<EmittedFrame>; QUEUE],
    last_emit_ns: u64,
    overruns: u64,
}

/// Why a frame could not be made; never expected with a valid ring.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FirmwareError {
    /// The codec refused the frame.
    #[error("cannot encode a RANGE frame: {0}")]
    Encode(#[from] ipc_types::wire::EncodeError),
    /// A sensor id outside the ring.
    #[error("cannot put a reading in a frame: {0}")]
    Field(#[from] ipc_types::wire::FieldError),
}

impl Firmware {
    /// A firmware running `groups` groups of `period_ns` each, sending at `baud`
    /// (8N1), with its first trigger at time 0 and a clock in step with the host's.
    pub fn new(groups: GroupCount, period_ns: u64, baud: u32) -> Self {
        Self {
            groups,
            requested: None,
            period_ns: period_ns.max(1),
            ns_per_byte: BITS_PER_BYTE * 1_000_000_000 / u64::from(baud.max(1)),
            clock_scale: 1.0,
            seq: 0,
            next_trigger_own_ns: 0,
            next_group: 0,
            queue: [None; QUEUE],
            last_emit_ns: 0,
            overruns: 0,
        }
    }

    /// The same firmware with its oscillator `ppm` parts per million off the host's
    /// clock (positive: slow). Its periods, stamps and baud rate are its own; on the
    /// host each lasts `1 + ppm·10⁻⁶` times as long. A value that is not finite or not
    /// above −10⁶ keeps the clocks in step.
    pub fn with_clock_error_ppm(mut self, ppm: f64) -> Self {
        let scale = 1.0 + ppm * 1e-6;
        self.clock_scale = if scale.is_finite() && scale > 0.0 {
            scale
        } else {
            1.0
        };
        self
    }

    /// The host time of an instant of the firmware's clock (ns).
    fn host_ns(&self, own_ns: u64) -> u64 {
        if self.clock_scale == 1.0 {
            own_ns
        } else {
            (own_ns as f64 * self.clock_scale).round() as u64
        }
    }

    /// The next trigger on the host's clock (ns).
    fn next_trigger_ns(&self) -> u64 {
        self.host_ns(self.next_trigger_own_ns)
    }

    /// The group count in force.
    pub fn groups(&self) -> GroupCount {
        self.groups
    }

    /// Asks for another group count, as SET_GROUPS does; it applies from the next
    /// group cycle.
    pub fn set_groups(&mut self, groups: GroupCount) {
        self.requested = Some(groups);
    }

    /// The group sensor `id` fires in: (id − 1) mod N.
    pub fn group_of(&self, id: u8) -> u8 {
        id.wrapping_sub(1) % self.groups.get()
    }

    /// One group's cycle on the firmware's own clock (ns).
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// Frames dropped because too many were waiting (never with a sane period).
    pub fn overruns(&self) -> u64 {
        self.overruns
    }

    /// The next instant anything happens: a trigger or a frame reaching the host.
    pub fn next_event_ns(&self) -> u64 {
        self.queue
            .iter()
            .flatten()
            .map(|f| f.at_ns)
            .fold(self.next_trigger_ns(), u64::min)
    }

    /// The sensors of the group that fires next, as a mask (bit k − 1 for sensor k):
    /// they ping at the same instant, so each may hear the others' pings (crosstalk,
    /// `sim/sensors.rs`).
    pub fn next_group_mask(&self) -> u16 {
        let groups = if self.next_group == 0 {
            self.requested.unwrap_or(self.groups)
        } else {
            self.groups
        };
        (1..=ipc_types::wire::SENSOR_COUNT as u8)
            .filter(|id| id.wrapping_sub(1) % groups.get() == self.next_group)
            .fold(0u16, |m, id| m | 1 << (id - 1))
    }

    /// Whether a group is due to fire at `now_ns`.
    pub fn trigger_due(&self, now_ns: u64) -> bool {
        self.next_trigger_ns() <= now_ns
    }

    /// Fires the group that is due: `fire(id)` for each of its sensors in increasing
    /// id (`None` for a sensor the ring lacks), and queues its frame.
    pub fn trigger(
        &mut self,
        mut fire: impl FnMut(u8) -> Option<Echo>,
    ) -> Result<(), FirmwareError> {
        let now = self.next_trigger_ns();
        let own = self.next_trigger_own_ns;
        if self.next_group == 0
            && let Some(g) = self.requested.take()
        {
            self.groups = g;
        }
        let group = self.next_group;
        let seq = self.seq;
        // The schedule moves on first, so a frame that cannot be made is lost like one
        // the line dropped, and the next group still fires on time.
        self.seq = seq.wrapping_add(1);
        self.next_group = (group + 1) % self.groups.get();
        self.next_trigger_own_ns = own + self.period_ns;
        let mut frame = RangeFrame::new(seq, (own / 1000) as u32 & !3, group, self.groups);
        for id in 1..=ipc_types::wire::SENSOR_COUNT as u8 {
            if self.group_of(id) != group {
                continue;
            }
            if let Some(echo) = fire(id) {
                frame.set_reading(id, echo.width_us, echo.valid)?;
            }
        }
        let mut bytes = [0u8; MAX_FRAME_LEN];
        let len = encode_range_frame(&frame, &mut bytes)?;
        // Sent at the end of the window; the line runs at the firmware's baud rate.
        let sent_own = self.next_trigger_own_ns + len as u64 * self.ns_per_byte;
        let at = self.host_ns(sent_own).max(self.last_emit_ns);
        self.last_emit_ns = at;
        let emitted = EmittedFrame {
            at_ns: at,
            trigger_ns: now,
            frame,
            len,
            bytes,
        };
        match self.queue.iter_mut().find(|s| s.is_none()) {
            Some(slot) => *slot = Some(emitted),
            None => self.overruns += 1,
        }
        Ok(())
    }

    /// Whether a queued frame has reached the host by `now_ns`.
    pub fn has_due(&self, now_ns: u64) -> bool {
        self.queue.iter().flatten().any(|f| f.at_ns <= now_ns)
    }

    /// The earliest queued frame that has reached the host by `now_ns`, taken off the
    /// queue.
    pub fn pop_due(&mut self, now_ns: u64) -> Option<EmittedFrame> {
        let slot = self
            .queue
            .iter_mut()
            .filter(|s| s.is_some_and(|f| f.at_ns <= now_ns))
            .min_by_key(|s| s.map_or((u64::MAX, 0), |f| (f.at_ns, f.frame.seq)))?;
        slot.take()
    }
}
