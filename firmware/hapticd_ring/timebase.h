// timebase.h - the firmware's clock: Timer5 free-running at 0.5 us per tick,
// extended by its overflow count. Replaces micros() (4 us steps, Timer0) so the
// sketch needs nothing of the Arduino core.

#ifndef HAPTICD_TIMEBASE_H
#define HAPTICD_TIMEBASE_H

#include <stdint.h>

#if defined(__AVR__)
#include <avr/io.h>
#endif

namespace timebase {

// Ticks per microsecond, and ticks in `us` microseconds.
constexpr uint8_t kTicksPerUs = 2;
constexpr uint32_t ticks_in(uint32_t us) { return us * kTicksPerUs; }

struct Instant {
  uint32_t ticks;  // 0.5 us, wraps every 2^32 ticks (35.8 min)
  uint32_t us;     // microseconds since begin(), wraps every 2^32 us (71.6 min)
};

// Starts Timer5 (normal mode, clk/8) and its overflow interrupt.
void begin();

// The current time. Safe in interrupt handlers and with interrupts enabled.
Instant now();

namespace detail {
// Timer5 overflows (every 32.768 ms) since begin(); written by its interrupt.
extern volatile uint32_t overflows;

// Reads the counter and its overflow count as one 48-bit value.
inline void read(uint32_t* high, uint16_t* low) __attribute__((always_inline));
inline void read(uint32_t* high, uint16_t* low) {
  const uint8_t sreg = SREG;
  __asm__ __volatile__("cli" ::: "memory");
  const uint16_t l = TCNT5;
  uint32_t h = overflows;
  // An overflow whose interrupt has not run yet: the counter has wrapped, so a
  // low reading belongs to the next period.
  if ((TIFR5 & _BV(TOV5)) && l < 0x8000u) {
    ++h;
  }
  SREG = sreg;
  *high = h;
  *low = l;
}
}  // namespace detail

// The current time in ticks only: cheaper, for polling deadlines, and inline
// so the pin-change handlers stay short.
inline uint32_t ticks() __attribute__((always_inline));
inline uint32_t ticks() {
  uint32_t high;
  uint16_t low;
  detail::read(&high, &low);
  return (high << 16) | low;
}

// Whether `deadline` has come at `now` (both in ticks, less than 2^31 apart).
inline bool reached(uint32_t now_ticks, uint32_t deadline_ticks) {
  return static_cast<int32_t>(now_ticks - deadline_ticks) >= 0;
}

}  // namespace timebase

#endif  // HAPTICD_TIMEBASE_H
