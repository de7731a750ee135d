// app.cpp - brings the firmware up and runs its main loop.

#include "app.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/wdt.h>

#include "config.h"
#include "host_link.h"
#include "pulses.h"
#include "ring.h"
#include "serial_link.h"
#include "timebase.h"

// After a watchdog reset the watchdog stays on at its shortest timeout, so it
// is switched off before the C runtime starts (avr-libc FAQ, "How do I
// perform a software reset").
extern "C" void early_watchdog_off() __attribute__((naked, used, section(".init3")));
extern "C" void early_watchdog_off() {
  MCUSR = 0;
  wdt_disable();
}

namespace app {

void setup() {
  cli();
  timebase::begin();
  ring::begin();  // RX lines low at once: a sensor ranges while its RX floats high
  pulses::begin();
  serial_link::begin(config::kBaudRate);
  // Nothing in the loop blocks for more than the 30 us trigger pulse.
  wdt_enable(WDTO_250MS);
  sei();
}

void loop() {
  wdt_reset();
  host_link::poll();
  ring::poll();
}

}  // namespace app
