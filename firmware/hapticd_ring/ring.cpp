// ring.cpp - the group firing state machine; see ring.h.

#include "ring.h"

#include <avr/io.h>
#include <util/atomic.h>

#include "config.h"
#include "outbox.h"
#include "pins.h"
#include "pulses.h"
#include "sensors.h"
#include "timebase.h"

namespace ring {

namespace {

enum class Phase : uint8_t {
  kWaiting,    // for the next slot (or for START)
  kMeasuring,  // a group was triggered; its pulses are being timed
};

struct State {
  Phase phase;
  bool running;
  uint8_t groups;          // in force
  uint8_t pending_groups;  // from the next slot on
  uint8_t group;           // measuring, or next to fire
  uint16_t mask;           // sensors of the group measuring
  bool triggered_once;
  uint32_t boot_ticks;
  uint32_t last_trigger_ticks;
  uint32_t next_slot_ticks;
  uint32_t window_end_ticks;
  uint32_t trigger_us;
  uint32_t cycle_overruns;
};

State g;

void raise_rx(uint16_t sensors) {
  PORTA = static_cast<uint8_t>(PORTA | pins::low_byte_of(sensors));
  PORTC = static_cast<uint8_t>(PORTC | pins::high_nibble_of(sensors));
}

void drop_all_rx() {
  PORTA = 0;
  PORTC = static_cast<uint8_t>(PORTC & ~pins::kHighMask);
}

// Kept out of poll() so its idle path stays short (a few microseconds).
__attribute__((noinline)) void fire(uint32_t now_ticks) {
  if (g.pending_groups != g.groups) {
    g.groups = g.pending_groups;
    g.group = 0;
  }
  if (now_ticks - g.next_slot_ticks > timebase::ticks_in(config::kOverrunToleranceUs)) {
    ++g.cycle_overruns;
    g.next_slot_ticks = now_ticks;
  }
  g.next_slot_ticks += timebase::ticks_in(config::kSlotUs);
  g.mask = sensors::group_mask(g.groups, g.group);

  pulses::arm(g.mask);
  // Raise and time-stamp with interrupts off, so the stamp is the moment the
  // lines went high and the hold below counts from there: an interrupt
  // between the two would shorten the trigger pulse.
  timebase::Instant trigger;
  ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
    raise_rx(g.mask);
    trigger = timebase::now();
  }
  const uint32_t drop_at = trigger.ticks + timebase::ticks_in(config::kTriggerHighUs);
  while (!timebase::reached(timebase::ticks(), drop_at)) {
  }
  drop_all_rx();

  g.triggered_once = true;
  g.last_trigger_ticks = trigger.ticks;
  g.trigger_us = trigger.us;
  g.window_end_ticks = trigger.ticks + timebase::ticks_in(config::kWindowUs);
  g.phase = Phase::kMeasuring;
}

__attribute__((noinline)) void finish() {
  pulses::Edges edges;
  pulses::disarm(&edges);

  wire::RangeFrame frame = {};
  frame.stamp_us = g.trigger_us;
  frame.group = g.group;
  frame.groups = g.groups;
  frame.present_mask = g.mask;
  for (uint8_t i = 0; i < sensors::kCount; ++i) {
    const uint16_t bit = static_cast<uint16_t>(1u << i);
    if ((g.mask & bit) == 0) {
      continue;
    }
    const sensors::Reading r =
        sensors::classify((edges.rose & bit) != 0, (edges.fell & bit) != 0, edges.rise_ticks[i],
                          edges.fall_ticks[i], config::kMinPulseUs, config::kMaxPulseUs);
    frame.width_us[i] = r.width_us;
    if (r.valid && (edges.lost & bit) == 0) {
      frame.valid_mask = static_cast<uint16_t>(frame.valid_mask | bit);
    }
  }
  outbox::send_range(frame);

  g.group = static_cast<uint8_t>((g.group + 1) % g.groups);
  if (g.group == 0) {
    PINB = _BV(pins::kLedBit);  // writing PIN toggles: one blink per ring
  }
  g.phase = Phase::kWaiting;
}

}  // namespace

void begin() {
  drop_all_rx();
  DDRA = pins::kLowMask;
  DDRC = static_cast<uint8_t>(DDRC | pins::kHighMask);
  DDRB = static_cast<uint8_t>(DDRB | _BV(pins::kLedBit));
  PORTB = static_cast<uint8_t>(PORTB & ~_BV(pins::kLedBit));

  g.phase = Phase::kWaiting;
  g.running = config::kRunAtPowerUp;
  g.groups = config::kDefaultGroups;
  g.pending_groups = config::kDefaultGroups;
  g.group = 0;
  g.mask = 0;
  g.triggered_once = false;
  g.boot_ticks = timebase::ticks();
  g.last_trigger_ticks = 0;
  g.next_slot_ticks = g.boot_ticks + timebase::ticks_in(config::kPowerUpHoldoffUs);
  g.window_end_ticks = 0;
  g.trigger_us = 0;
  g.cycle_overruns = 0;
}

void poll() {
  const uint32_t now_ticks = timebase::ticks();
  switch (g.phase) {
    case Phase::kWaiting:
      if (g.running && timebase::reached(now_ticks, g.next_slot_ticks)) {
        fire(now_ticks);
      }
      break;
    case Phase::kMeasuring:
      if ((pulses::completed() & g.mask) == g.mask ||
          timebase::reached(now_ticks, g.window_end_ticks)) {
        finish();
      }
      break;
  }
}

wire::AckResult set_groups(uint8_t groups) {
  if (!sensors::is_supported_group_count(groups)) {
    return wire::AckResult::kBadArgument;
  }
  g.pending_groups = groups;
  return wire::AckResult::kOk;
}

void start() {
  if (g.running) {
    return;
  }
  g.running = true;
  // Fire now, unless the sensors are still in their power-up delay or in the
  // cycle of the last trigger. Elapsed times, not deadlines, so a stop of any
  // length works (past 2^32 ticks, 35.8 min, at worst one slot is waited).
  const uint32_t now_ticks = timebase::ticks();
  const uint32_t since = g.triggered_once ? g.last_trigger_ticks : g.boot_ticks;
  const uint32_t wait = timebase::ticks_in(g.triggered_once ? config::kSlotUs
                                                            : config::kPowerUpHoldoffUs);
  g.next_slot_ticks = now_ticks - since >= wait ? now_ticks : since + wait;
}

void stop() {
  g.running = false;
  PORTB = static_cast<uint8_t>(PORTB & ~_BV(pins::kLedBit));
}

uint8_t groups() { return g.groups; }

bool running() { return g.running; }

uint32_t cycle_overruns() { return g.cycle_overruns; }

}  // namespace ring
