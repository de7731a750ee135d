// pulses.h - time-stamps the PW pulses of the sensors with pin-change
// interrupts, all pins of a group at once (no pulseIn()).
//
// The interrupt handlers only time-stamp: each pin change queues the time and
// the levels of all twelve PW pins (both ports, so edges on the two ports at
// the same moment share one time stamp), a few microseconds of work. The main loop
// turns the queue into, per armed sensor, the time of its first rising edge
// and of the falling edge after it, then into widths and validity.

#ifndef HAPTICD_PULSES_H
#define HAPTICD_PULSES_H

#include <stdint.h>

#include "sensors.h"

namespace pulses {

// PW pins as inputs with pull-ups (an unplugged sensor reads high and never
// pulses, so it is reported invalid), pin-change interrupts on.
void begin();

// Forgets all edges and watches the sensors in `sensors` (a sensor mask) for
// their next pulse. Call just before triggering them.
void arm(uint16_t sensors);

// The armed sensors whose pulse has ended.
uint16_t completed();

// Groups in which the edge queue overflowed (noise far beyond anything a
// sensor sends) and edges were lost; the group's sensors are then all
// reported invalid. The wire protocol has no counter for it (STATUS v1),
// so it is kept here for a debugger.
uint32_t lossy_groups();

// The edges of the sensors armed, taken after disarming, so nothing changes
// while they are read.
struct Edges {
  uint16_t rose;
  uint16_t fell;
  uint16_t lost;  // sensors whose edges may be lost: their times are not to be trusted
  uint32_t rise_ticks[sensors::kCount];
  uint32_t fall_ticks[sensors::kCount];
};

// Stops watching and copies out the edges recorded since arm().
void disarm(Edges* out);

}  // namespace pulses

#endif  // HAPTICD_PULSES_H
