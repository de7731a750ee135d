// ring.h - fires the ring's sensor groups one after the other and sends one
// RANGE frame per group.
//
// Per group slot (config::kSlotUs): arm the pulse timing, hold the group's RX
// lines high for config::kTriggerHighUs, drop them, wait until every pulse of
// the group has ended or config::kWindowUs has passed, send the frame, and
// fire the next group when the slot is over.

#ifndef HAPTICD_RING_H
#define HAPTICD_RING_H

#include <stdint.h>

#include "wire_codec.h"

namespace ring {

// Drives every RX line low (silencing the sensors), sets the power-up state
// and schedules the first trigger after the sensors' power-up delay. Needs
// timebase::begin() first.
void begin();

// Advances the firing cycle; call it from loop().
void poll();

// Runs `groups` groups from the next slot on (the group in flight finishes
// first). BadArgument for a count other than 1, 2, 3, 4, 6, 12.
wire::AckResult set_groups(uint8_t groups);

// START: fire from now on (or after the power-up delay). Idempotent.
void start();

// STOP: fire no new group; the group in flight still sends its frame.
// Idempotent.
void stop();

// The group count in force (the one later frames carry).
uint8_t groups();
bool running();
uint32_t cycle_overruns();

}  // namespace ring

#endif  // HAPTICD_RING_H
