//! The messages of the serial link as Rust values: what the encoder writes and the
//! decoder yields. The byte layout is drawn in the [module doc](super).

use super::{SENSOR_COUNT, SENSOR_MASK_ALL};

/// The type byte (byte 1) of a payload. The high bit is set on host → firmware
/// commands.
#[repr(u8)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MessageType {
    /// One group's pulse widths (firmware → host).
    Range = 0x01,
    /// The reply to [`MessageType::Ping`]: firmware version and state.
    Pong = 0x02,
    /// The reply to SET_GROUPS, START, STOP and to any unknown command.
    Ack = 0x03,
    /// The reply to [`MessageType::GetStatus`]: state and overflow counters.
    Status = 0x04,
    /// Host → firmware: change the number of firing groups.
    SetGroups = 0x81,
    /// Host → firmware: start firing and streaming RANGE frames.
    Start = 0x82,
    /// Host → firmware: stop firing; replies still come.
    Stop = 0x83,
    /// Host → firmware: ask for a PONG.
    Ping = 0x84,
    /// Host → firmware: ask for a STATUS.
    GetStatus = 0x85,
}

impl MessageType {
    /// The type for a wire value, or `None` for an unknown one.
    pub const fn from_u8(value: u8) -> Option<Self> {
        match value {
            0x01 => Some(Self::Range),
            0x02 => Some(Self::Pong),
            0x03 => Some(Self::Ack),
            0x04 => Some(Self::Status),
            0x81 => Some(Self::SetGroups),
            0x82 => Some(Self::Start),
            0x83 => Some(Self::Stop),
            0x84 => Some(Self::Ping),
            0x85 => Some(Self::GetStatus),
            _ => None,
        }
    }

    /// Whether the host sends this type (the high bit of the type byte).
    pub const fn is_command(self) -> bool {
        self as u8 & 0x80 != 0
    }
}

/// The number of firing groups the firmware runs. Only divisors of 12 are
/// supported, so every group has the same number of sensors.
#[repr(u8)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum GroupCount {
    /// All 12 sensors fire at once.
    One = 1,
    /// Groups A and B of the sensor table; the default.
    #[default]
    Two = 2,
    /// Three groups of four.
    Three = 3,
    /// Four groups of three.
    Four = 4,
    /// Six groups of two.
    Six = 6,
    /// Fully sequential: one sensor at a time.
    Twelve = 12,
}

impl GroupCount {
    /// Every supported count, in increasing order.
    pub const ALL: [Self; 6] = [
        Self::One,
        Self::Two,
        Self::Three,
        Self::Four,
        Self::Six,
        Self::Twelve,
    ];

    /// The count for a wire value, or `None` for an unsupported one.
    pub const fn from_u8(value: u8) -> Option<Self> {
        match value {
            1 => Some(Self::One),
            2 => Some(Self::Two),
            3 => Some(Self::Three),
            4 => Some(Self::Four),
            6 => Some(Self::Six),
            12 => Some(Self::Twelve),
            _ => None,
        }
    }

    /// The number of groups.
    pub const fn get(self) -> u8 {
        self as u8
    }
}

/// Why a message's fields cannot be put on the wire, or were rejected coming off it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, thiserror::Error)]
pub enum FieldError {
    /// A sensor mask has a bit set above sensor 12.
    #[error("sensor mask {0:#06x} has bits above sensor {SENSOR_COUNT}")]
    SensorMask(u16),
    /// The valid mask names a sensor the present mask does not.
    #[error("valid mask {valid:#06x} is not a subset of present mask {present:#06x}")]
    ValidNotPresent {
        /// The present mask.
        present: u16,
        /// The valid mask.
        valid: u16,
    },
    /// The group index is not below the group count.
    #[error("group index {group} is not below the group count {count}")]
    GroupIndex {
        /// The 0-based group index.
        group: u8,
        /// The group count.
        count: u8,
    },
    /// A group count other than 1, 2, 3, 4, 6 or 12.
    #[error("group count {0} is not one of 1, 2, 3, 4, 6, 12")]
    GroupCount(u8),
    /// A boolean byte other than 0 or 1.
    #[error("flag byte {0} is neither 0 nor 1")]
    Flag(u8),
    /// An ACK result code this version does not define.
    #[error("unknown ACK result {0}")]
    AckResult(u8),
    /// A sensor id outside 1..=12.
    #[error("sensor id {0} is not in 1..={SENSOR_COUNT}")]
    SensorId(u8),
}

/// The mask bit of sensor `sensor_id` (1..=12): `1 << (sensor_id - 1)`, or 0 for an
/// id outside the ring.
pub const fn sensor_bit(sensor_id: u8) -> u16 {
    if sensor_id >= 1 && sensor_id as usize <= SENSOR_COUNT {
        1 << (sensor_id - 1)
    } else {
        0
    }
}

/// RANGE: the pulse widths of one firing group, as the firmware measured them.
///
/// `widths_us` is indexed by sensor id − 1. Only the entries of sensors in
/// `present_mask` go on the wire; the decoder sets the others to 0, so a frame
/// round-trips exactly when they are 0 (as [`RangeFrame::new`] leaves them).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct RangeFrame {
    /// Sequence number of the firmware → host direction.
    pub seq: u16,
    /// Firmware `micros()` when the group was triggered; wraps every ≈ 71.6 min.
    pub stamp_us: u32,
    /// 0-based index of the group, below `group_count`.
    pub group: u8,
    /// The group count the firmware is running.
    pub group_count: GroupCount,
    /// Bit i set: sensor i + 1 is in the frame.
    pub present_mask: u16,
    /// Bit i set: sensor i + 1 gave a usable pulse. A subset of `present_mask`.
    pub valid_mask: u16,
    /// Raw pulse high time in µs, by sensor id − 1 (147 µs per inch).
    pub widths_us: [u16; SENSOR_COUNT],
}

impl RangeFrame {
    /// A frame with no sensors in it yet.
    pub const fn new(seq: u16, stamp_us: u32, group: u8, group_count: GroupCount) -> Self {
        Self {
            seq,
            stamp_us,
            group,
            group_count,
            present_mask: 0,
            valid_mask: 0,
            widths_us: [0; SENSOR_COUNT],
        }
    }

    /// Puts sensor `sensor_id` (1..=12) in the frame with its raw width and validity.
    pub fn set_reading(
        &mut self,
        sensor_id: u8,
        width_us: u16,
        valid: bool,
    ) -> Result<(), FieldError> {
        let bit = sensor_bit(sensor_id);
        let slot = usize::from(sensor_id)
            .checked_sub(1)
            .and_then(|i| self.widths_us.get_mut(i))
            .filter(|_| bit != 0)
            .ok_or(FieldError::SensorId(sensor_id))?;
        *slot = width_us;
        self.present_mask |= bit;
        if valid {
            self.valid_mask |= bit;
        } else {
            self.valid_mask &= !bit;
        }
        Ok(())
    }

    /// Whether sensor `sensor_id` is in the frame.
    pub const fn is_present(&self, sensor_id: u8) -> bool {
        self.present_mask & sensor_bit(sensor_id) != 0
    }

    /// Whether sensor `sensor_id` is in the frame with a usable pulse.
    pub const fn is_valid(&self, sensor_id: u8) -> bool {
        self.valid_mask & sensor_bit(sensor_id) != 0
    }

    /// The pulse width of sensor `sensor_id` if it is valid in this frame.
    pub fn valid_width_us(&self, sensor_id: u8) -> Option<u16> {
        if self.is_valid(sensor_id) {
            self.widths_us.get(usize::from(sensor_id) - 1).copied()
        } else {
            None
        }
    }

    /// The number of sensors in the frame.
    pub const fn present_count(&self) -> usize {
        self.present_mask.count_ones() as usize
    }

    /// Checks what the wire requires: masks within the ring, `valid` ⊆ `present`,
    /// `group` below `group_count`.
    pub const fn validate(&self) -> Result<(), FieldError> {
        if self.present_mask & !SENSOR_MASK_ALL != 0 {
            return Err(FieldError::SensorMask(self.present_mask));
        }
        if self.valid_mask & !self.present_mask != 0 {
            return Err(FieldError::ValidNotPresent {
                present: self.present_mask,
                valid: self.valid_mask,
            });
        }
        if self.group >= self.group_count.get() {
            return Err(FieldError::GroupIndex {
                group: self.group,
                count: self.group_count.get(),
            });
        }
        Ok(())
    }
}

/// The firmware's own version, reported in PONG.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub struct FirmwareVersion {
    /// Major version.
    pub major: u8,
    /// Minor version.
    pub minor: u8,
    /// Patch version.
    pub patch: u8,
}

/// PONG: the reply to PING.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Pong {
    /// Sequence number of the firmware → host direction.
    pub seq: u16,
    /// The `seq` of the PING answered.
    pub ack_seq: u16,
    /// Firmware `micros()` when the reply was built.
    pub stamp_us: u32,
    /// The firmware's version.
    pub firmware: FirmwareVersion,
    /// The group count in force.
    pub group_count: GroupCount,
    /// Whether the firmware is firing (after START, until STOP).
    pub running: bool,
}

/// The outcome of a command, in an ACK.
#[repr(u8)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum AckResult {
    /// Done (or will be, from the next group cycle).
    Ok = 0,
    /// The command's argument is not supported (e.g. 5 groups); nothing changed.
    BadArgument = 1,
    /// The firmware does not know the command's type.
    UnknownCommand = 2,
}

impl AckResult {
    /// The result for a wire value, or `None` for an unknown one.
    pub const fn from_u8(value: u8) -> Option<Self> {
        match value {
            0 => Some(Self::Ok),
            1 => Some(Self::BadArgument),
            2 => Some(Self::UnknownCommand),
            _ => None,
        }
    }
}

/// ACK: the reply to SET_GROUPS, START, STOP and to any command of unknown type.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Ack {
    /// Sequence number of the firmware → host direction.
    pub seq: u16,
    /// The `seq` of the command answered.
    pub ack_seq: u16,
    /// The type byte of the command answered, kept raw because it may be one the
    /// firmware does not know.
    pub command: u8,
    /// What came of it.
    pub result: AckResult,
}

/// STATUS: the reply to GET_STATUS, with the firmware's counters.
///
/// The counters start at 0 at power-up and wrap; compare two with `wrapping_sub`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Status {
    /// Sequence number of the firmware → host direction.
    pub seq: u16,
    /// The `seq` of the GET_STATUS answered.
    pub ack_seq: u16,
    /// Firmware `micros()` when the reply was built.
    pub stamp_us: u32,
    /// The group count in force.
    pub group_count: GroupCount,
    /// Whether the firmware is firing.
    pub running: bool,
    /// Frames the firmware dropped because its transmit buffer was full.
    pub tx_dropped: u32,
    /// Received bytes lost because its receive buffer was full.
    pub rx_overflows: u32,
    /// Command frames it dropped as corrupt (COBS, CRC, version or length).
    pub rx_rejects: u32,
    /// Group cycles that overran their time slot.
    pub cycle_overruns: u32,
}

/// What a host command asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CommandKind {
    /// SET_GROUPS: run this many firing groups.
    SetGroups(GroupCount),
    /// START firing and streaming.
    Start,
    /// STOP firing.
    Stop,
    /// PING: ask for a PONG.
    Ping,
    /// GET_STATUS: ask for a STATUS.
    GetStatus,
}

impl CommandKind {
    /// The type byte of this command.
    pub const fn message_type(self) -> MessageType {
        match self {
            Self::SetGroups(_) => MessageType::SetGroups,
            Self::Start => MessageType::Start,
            Self::Stop => MessageType::Stop,
            Self::Ping => MessageType::Ping,
            Self::GetStatus => MessageType::GetStatus,
        }
    }
}

/// A host → firmware command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Command {
    /// Sequence number of the host → firmware direction; the reply echoes it in
    /// `ack_seq`.
    pub seq: u16,
    /// What is asked.
    pub kind: CommandKind,
}

/// Any message of the link, in either direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Message {
    /// RANGE (firmware → host).
    Range(RangeFrame),
    /// PONG (firmware → host).
    Pong(Pong),
    /// ACK (firmware → host).
    Ack(Ack),
    /// STATUS (firmware → host).
    Status(Status),
    /// A command (host → firmware).
    Command(Command),
}

impl Message {
    /// The type byte this message is sent with.
    pub const fn message_type(&self) -> MessageType {
        match self {
            Self::Range(_) => MessageType::Range,
            Self::Pong(_) => MessageType::Pong,
            Self::Ack(_) => MessageType::Ack,
            Self::Status(_) => MessageType::Status,
            Self::Command(c) => c.kind.message_type(),
        }
    }

    /// The message's sequence number.
    pub const fn seq(&self) -> u16 {
        match self {
            Self::Range(m) => m.seq,
            Self::Pong(m) => m.seq,
            Self::Ack(m) => m.seq,
            Self::Status(m) => m.seq,
            Self::Command(m) => m.seq,
        }
    }
}

impl From<RangeFrame> for Message {
    fn from(m: RangeFrame) -> Self {
        Self::Range(m)
    }
}

impl From<Pong> for Message {
    fn from(m: Pong) -> Self {
        Self::Pong(m)
    }
}

impl From<Ack> for Message {
    fn from(m: Ack) -> Self {
        Self::Ack(m)
    }
}

impl From<Status> for Message {
    fn from(m: Status) -> Self {
        Self::Status(m)
    }
}

impl From<Command> for Message {
    fn from(m: Command) -> Self {
        Self::Command(m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn type_bytes_round_trip() {
        for ty in [
            MessageType::Range,
            MessageType::Pong,
            MessageType::Ack,
            MessageType::Status,
            MessageType::SetGroups,
            MessageType::Start,
            MessageType::Stop,
            MessageType::Ping,
            MessageType::GetStatus,
        ] {
            assert_eq!(MessageType::from_u8(ty as u8), Some(ty));
            assert_eq!(ty.is_command(), ty as u8 >= 0x80);
        }
        assert_eq!(MessageType::from_u8(0), None);
        assert_eq!(MessageType::from_u8(0x80), None);
    }

    #[test]
    fn group_counts_are_the_divisors_of_12() {
        for n in 0..=255u8 {
            let divides = n != 0
                && usize::from(n) <= SENSOR_COUNT
                && SENSOR_COUNT.is_multiple_of(usize::from(n));
            assert_eq!(GroupCount::from_u8(n).is_some(), divides, "{n}");
        }
        for g in GroupCount::ALL {
            assert_eq!(GroupCount::from_u8(g.get()), Some(g));
        }
    }

    #[test]
    fn sensor_bits() {
        assert_eq!(sensor_bit(1), 0x0001);
        assert_eq!(sensor_bit(12), 0x0800);
        assert_eq!(sensor_bit(0), 0);
        assert_eq!(sensor_bit(13), 0);
    }

    #[test]
    fn set_reading_and_accessors() {
        let mut f = RangeFrame::new(1, 2, 1, GroupCount::Two);
        f.set_reading(2, 1470, true).unwrap();
        f.set_reading(4, 0, false).unwrap();
        assert_eq!(f.set_reading(0, 1, true), Err(FieldError::SensorId(0)));
        assert_eq!(f.set_reading(13, 1, true), Err(FieldError::SensorId(13)));
        assert_eq!(f.present_mask, 0b1010);
        assert_eq!(f.valid_mask, 0b0010);
        assert_eq!(f.valid_width_us(2), Some(1470));
        assert_eq!(f.valid_width_us(4), None);
        assert_eq!(f.valid_width_us(0), None);
        assert!(f.is_present(4) && !f.is_valid(4));
        assert_eq!(f.present_count(), 2);
        assert_eq!(f.validate(), Ok(()));
        // Marking a sensor invalid again clears its valid bit.
        f.set_reading(2, 1470, false).unwrap();
        assert_eq!(f.valid_mask, 0);
    }

    #[test]
    fn validate_rejects_what_the_wire_cannot_carry() {
        let mut f = RangeFrame::new(0, 0, 2, GroupCount::Two);
        assert_eq!(
            f.validate(),
            Err(FieldError::GroupIndex { group: 2, count: 2 })
        );
        f.group = 0;
        f.present_mask = 0x1000;
        assert_eq!(f.validate(), Err(FieldError::SensorMask(0x1000)));
        f.present_mask = 0x0001;
        f.valid_mask = 0x0003;
        assert_eq!(
            f.validate(),
            Err(FieldError::ValidNotPresent {
                present: 1,
                valid: 3
            })
        );
    }
}
