// outbox.h - everything the firmware sends: numbers each message (seq, +1 per
// message, also for one that is dropped, so the host sees the gap), encodes it
// and queues it on the serial link.

#ifndef HAPTICD_OUTBOX_H
#define HAPTICD_OUTBOX_H

#include <stdint.h>

#include "wire_codec.h"

namespace outbox {

// Sends a RANGE frame; its seq is filled in. False if it was dropped.
bool send_range(wire::RangeFrame& frame);

// Replies leave room for one full RANGE frame in the transmit ring, so a host
// that floods the firmware with commands loses replies, never readings.
bool send_pong(const wire::Pong& pong);
bool send_ack(uint16_t ack_seq, uint8_t command, wire::AckResult result);
bool send_status(const wire::Status& status);

// The seq the next message will carry.
uint16_t next_seq();

}  // namespace outbox

#endif  // HAPTICD_OUTBOX_H
