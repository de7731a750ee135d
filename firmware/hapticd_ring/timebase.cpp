// timebase.cpp - Timer5 and its overflow count; see timebase.h.

#include "timebase.h"

#include <avr/interrupt.h>
#include <avr/io.h>

namespace timebase {
namespace detail {

volatile uint32_t overflows = 0;

}  // namespace detail
}  // namespace timebase

ISR(TIMER5_OVF_vect) { timebase::detail::overflows = timebase::detail::overflows + 1; }

namespace timebase {

void begin() {
  TCCR5B = 0;  // stop it while setting up (the Arduino core starts it for PWM)
  TCCR5A = 0;
  TCNT5 = 0;
  TIFR5 = _BV(TOV5);
  TIMSK5 = _BV(TOIE5);
  TCCR5B = _BV(CS51);  // clk/8: 0.5 us per tick at 16 MHz
}

Instant now() {
  uint32_t high;
  uint16_t low;
  detail::read(&high, &low);
  Instant t;
  t.ticks = (high << 16) | low;
  // us = (high:low) >> 1, kept to 32 bits; written so no shift loop is needed.
  t.us = t.ticks >> 1;
  if (high & 0x10000ul) {
    t.us |= 0x80000000ul;
  }
  return t;
}

}  // namespace timebase
