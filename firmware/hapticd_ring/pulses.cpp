// pulses.cpp - the pin-change interrupt handlers of the PW inputs and the edge
// bookkeeping behind them; see pulses.h and the pin map in pins.h.

#include "pulses.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>

#include "pins.h"
#include "timebase.h"

namespace {

// One pin change: when, and the levels of all twelve PW pins just after it
// (a sensor mask).
struct Event {
  uint32_t ticks;
  uint16_t levels;
};

// Changes queued between two turns of the main loop (a few us apart); a group
// makes at most two per sensor.
constexpr uint8_t kQueueSize = 32;
constexpr uint8_t kQueueMask = kQueueSize - 1;

// Filled by the handlers (head), drained by the main loop (tail).
volatile Event g_events[kQueueSize];
volatile uint8_t g_head = 0;
volatile uint8_t g_tail = 0;
volatile bool g_overflowed = false;  // set by a handler, cleared by arm()

// Main-loop state, by sensor mask.
uint16_t g_armed = 0;  // sensors whose next pulse is wanted
uint16_t g_last = 0;   // levels after the last event
uint16_t g_rose = 0;   // armed sensors that rose since arm()
uint16_t g_fell = 0;   // sensors that fell after rising
uint32_t g_rise_ticks[sensors::kCount];
uint32_t g_fall_ticks[sensors::kCount];
uint32_t g_lossy_groups = 0;

inline uint16_t read_levels() __attribute__((always_inline));
inline uint16_t read_levels() {
  return static_cast<uint16_t>(PINK | (static_cast<uint16_t>(PINB & pins::kHighMask) << 8));
}

// Both ports' handler: one time stamp for the levels of both ports, so edges
// on the two ports at the same moment get the same time whichever handler
// runs first (the other then queues no change).
inline void stamp() __attribute__((always_inline));
inline void stamp() {
  const uint32_t t = timebase::ticks();
  const uint16_t levels = read_levels();
  const uint8_t head = g_head;
  const uint8_t next = static_cast<uint8_t>((head + 1) & kQueueMask);
  if (next == g_tail) {
    g_overflowed = true;
    return;
  }
  g_events[head].ticks = t;
  g_events[head].levels = levels;
  g_head = next;
}

// Keeps the first rise of each armed sensor and the first fall after it; later
// edges (noise, a second pulse) are ignored until the next arm().
void record(uint16_t levels, uint32_t t) {
  const uint16_t changed = static_cast<uint16_t>(levels ^ g_last);
  g_last = levels;
  const uint16_t rising = static_cast<uint16_t>(changed & levels & g_armed & ~g_rose);
  const uint16_t falling = static_cast<uint16_t>(changed & ~levels & g_armed & g_rose & ~g_fell);
  if ((rising | falling) == 0) {
    return;
  }
  g_rose = static_cast<uint16_t>(g_rose | rising);
  g_fell = static_cast<uint16_t>(g_fell | falling);
  uint16_t bit = 1;
  for (uint8_t i = 0; i < sensors::kCount; ++i, bit = static_cast<uint16_t>(bit << 1)) {
    if (rising & bit) {
      g_rise_ticks[i] = t;
    }
    if (falling & bit) {
      g_fall_ticks[i] = t;
    }
  }
}

void drain() {
  for (;;) {
    const uint8_t tail = g_tail;
    if (tail == g_head) {
      return;
    }
    uint32_t t;
    uint16_t levels;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
      t = g_events[tail].ticks;
      levels = g_events[tail].levels;
    }
    g_tail = static_cast<uint8_t>((tail + 1) & kQueueMask);
    record(levels, t);
  }
}

}  // namespace

ISR(PCINT2_vect) { stamp(); }

// The same handler for port B. An alias, not a second copy: GCC would fold two
// identical handlers into one that calls the other, and the inner RETI would
// re-enable interrupts inside the outer handler.
ISR(PCINT0_vect, ISR_ALIASOF(PCINT2_vect));

namespace pulses {

void begin() {
  DDRK = 0;
  PORTK = pins::kLowMask;
  DDRB = static_cast<uint8_t>(DDRB & ~pins::kHighMask);
  PORTB = static_cast<uint8_t>(PORTB | pins::kHighMask);
  ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
    g_last = read_levels();
    PCMSK2 = pins::kLowMask;
    PCMSK0 = pins::kHighMask;
    PCIFR = _BV(PCIF2) | _BV(PCIF0);
    PCICR = static_cast<uint8_t>(PCICR | _BV(PCIE2) | _BV(PCIE0));
  }
}

void arm(uint16_t sensors) {
  drain();  // changes before now belong to no measurement
  ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { g_overflowed = false; }
  g_rose = 0;
  g_fell = 0;
  g_armed = sensors;
}

uint16_t completed() {
  drain();
  return g_fell;
}

void disarm(Edges* out) {
  drain();
  bool lost;
  ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { lost = g_overflowed; }
  out->rose = g_rose;
  out->fell = g_fell;
  out->lost = lost ? g_armed : 0;
  if (lost) {
    ++g_lossy_groups;
  }
  g_armed = 0;
  for (uint8_t i = 0; i < sensors::kCount; ++i) {
    out->rise_ticks[i] = g_rise_ticks[i];
    out->fall_ticks[i] = g_fall_ticks[i];
  }
}

uint32_t lossy_groups() { return g_lossy_groups; }

}  // namespace pulses
