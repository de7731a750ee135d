//! The commands the host sends on connecting, SET_GROUPS then START, and what the
//! firmware's ACKs say about them.
//!
//! The ACKs are checked when they come but never required: a plain byte source, such
//! as a test's pseudo-terminal or a replayed capture, never answers. The pair is sent
//! again every [`RETRY_AFTER`], at most [`MAX_TRIES`] times in all, until the firmware
//! shows it is running: an ACK of START, or any RANGE frame. That covers commands
//! lost to the Arduino's reset-on-open and to line noise (a corrupt command gets no
//! reply, see the wire module).

use ipc_types::wire::{Ack, AckResult, Command, CommandKind, GroupCount, MessageType};
use std::time::{Duration, Instant};
use tracing::{debug, warn};

/// How long to wait for a sign of life before sending SET_GROUPS and START again.
/// An Arduino Mega's bootloader runs for about a second after the reset that opening
/// the port causes.
pub const RETRY_AFTER: Duration = Duration::from_secs(1);

/// How many times the pair is sent on one connection, the first time included.
pub const MAX_TRIES: u32 = 5;

/// The host side of the connect handshake; it also owns the host → firmware
/// sequence number, which runs on across reconnects.
#[derive(Debug, Clone)]
pub(crate) struct Handshake {
    groups: GroupCount,
    next_seq: u16,
    tries: u32,
    last_sent: Option<Instant>,
    confirmed: bool,
    gave_up_logged: bool,
}

impl Handshake {
    pub(crate) const fn new(groups: GroupCount) -> Self {
        Self {
            groups,
            next_seq: 0,
            tries: 0,
            last_sent: None,
            confirmed: false,
            gave_up_logged: false,
        }
    }

    /// Starts over for a new connection: the pair is due at once.
    pub(crate) fn restart(&mut self) {
        self.tries = 0;
        self.last_sent = None;
        self.confirmed = false;
        self.gave_up_logged = false;
    }

    /// The SET_GROUPS and START to send now, if they are due; marks them sent.
    pub(crate) fn due(&mut self, now: Instant) -> Option<[Command; 2]> {
        if self.confirmed {
            return None;
        }
        let waited_enough = self
            .last_sent
            .is_none_or(|t| now.saturating_duration_since(t) >= RETRY_AFTER);
        if !waited_enough {
            return None;
        }
        if self.tries >= MAX_TRIES {
            if !self.gave_up_logged {
                self.gave_up_logged = true;
                debug!(
                    tries = self.tries,
                    "no ACK of START and no RANGE frame yet; not resending (a plain byte \
                     source never answers)"
                );
            }
            return None;
        }
        self.tries += 1;
        self.last_sent = Some(now);
        if self.tries > 1 {
            debug!(try_ = self.tries, "resending SET_GROUPS and START");
        }
        Some([
            self.command(CommandKind::SetGroups(self.groups)),
            self.command(CommandKind::Start),
        ])
    }

    /// A RANGE frame came: the firmware is running, stop resending.
    pub(crate) fn on_range(&mut self) {
        self.confirmed = true;
    }

    /// Checks an ACK against what was asked, and logs what it says.
    pub(crate) fn on_ack(&mut self, ack: &Ack) {
        let command = MessageType::from_u8(ack.command);
        if command == Some(MessageType::Start) {
            self.confirmed = true;
        }
        match (command, ack.result) {
            (Some(MessageType::SetGroups), AckResult::Ok) => {
                debug!(
                    ack_seq = ack.ack_seq,
                    groups = self.groups.get(),
                    "firmware set the groups"
                );
            }
            (Some(MessageType::Start), AckResult::Ok) => {
                debug!(ack_seq = ack.ack_seq, "firmware started");
            }
            (Some(MessageType::SetGroups), result) => warn!(
                ack_seq = ack.ack_seq,
                "firmware refused SET_GROUPS({}): {result:?}; it keeps its own group count",
                self.groups.get()
            ),
            (command, result) => debug!(
                ack_seq = ack.ack_seq,
                command = ack.command,
                "firmware ACK of {command:?}: {result:?}"
            ),
        }
    }

    /// Whether the firmware has shown it is running on this connection.
    #[cfg(test)]
    pub(crate) const fn confirmed(&self) -> bool {
        self.confirmed
    }

    fn command(&mut self, kind: CommandKind) -> Command {
        let seq = self.next_seq;
        self.next_seq = self.next_seq.wrapping_add(1);
        Command { seq, kind }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ack(command: MessageType, result: AckResult) -> Ack {
        Ack {
            seq: 0,
            ack_seq: 0,
            command: command as u8,
            result,
        }
    }

    #[test]
    fn sends_set_groups_then_start_with_consecutive_seqs() {
        let mut h = Handshake::new(GroupCount::Three);
        let t0 = Instant::now();
        let [a, b] = h.due(t0).expect("due at once");
        assert_eq!(a.kind, CommandKind::SetGroups(GroupCount::Three));
        assert_eq!(b.kind, CommandKind::Start);
        assert_eq!((a.seq, b.seq), (0, 1));
        assert!(h.due(t0).is_none(), "not again before RETRY_AFTER");
    }

    #[test]
    fn resends_until_the_firmware_answers_at_most_max_tries() {
        let mut h = Handshake::new(GroupCount::Two);
        let t0 = Instant::now();
        let sent = (0..MAX_TRIES + 3)
            .filter(|&i| h.due(t0 + RETRY_AFTER * i).is_some())
            .count();
        assert_eq!(sent, MAX_TRIES as usize);

        // A new connection sends again, and the sequence runs on.
        h.restart();
        let [a, _] = h.due(t0).expect("due after restart");
        assert_eq!(a.seq, 2 * MAX_TRIES as u16);
    }

    #[test]
    fn a_range_frame_or_start_ack_stops_the_resending() {
        let t0 = Instant::now();
        let mut h = Handshake::new(GroupCount::Two);
        h.due(t0);
        h.on_range();
        assert!(h.confirmed());
        assert!(h.due(t0 + RETRY_AFTER).is_none());

        let mut h = Handshake::new(GroupCount::Two);
        h.due(t0);
        h.on_ack(&ack(MessageType::SetGroups, AckResult::BadArgument));
        assert!(
            !h.confirmed(),
            "an ACK of SET_GROUPS says nothing about START"
        );
        h.on_ack(&ack(MessageType::Start, AckResult::Ok));
        assert!(h.confirmed());
        assert!(h.due(t0 + RETRY_AFTER).is_none());
    }

    #[test]
    fn odd_acks_are_only_logged() {
        let mut h = Handshake::new(GroupCount::Two);
        for command in [0x00, 0x01, 0x83, 0xFF] {
            h.on_ack(&Ack {
                seq: 1,
                ack_seq: 77,
                command,
                result: AckResult::UnknownCommand,
            });
        }
        assert!(!h.confirmed());
    }

    #[test]
    fn sequence_wraps() {
        let mut h = Handshake::new(GroupCount::Two);
        h.next_seq = u16::MAX;
        let [a, b] = h.due(Instant::now()).expect("due");
        assert_eq!((a.seq, b.seq), (u16::MAX, 0));
    }
}
