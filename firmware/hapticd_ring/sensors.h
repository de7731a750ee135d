// sensors.h - the ring's firing groups and the verdict on one measured pulse.
// Pure logic with no hardware access, so the host test checks it natively.

#ifndef HAPTICD_SENSORS_H
#define HAPTICD_SENSORS_H

#include <stdint.h>

namespace sensors {

constexpr uint8_t kCount = 12;
constexpr uint16_t kAllMask = (1u << kCount) - 1;

// The free-running timer counts 0.5 us ticks (16 MHz / 8).
constexpr uint8_t kTicksPerUs = 2;

// 1, 2, 3, 4, 6 and 12: the divisors of 12, so every group has the same size.
bool is_supported_group_count(uint8_t groups);

// The sensors of group `group` (0-based) when the ring fires in `groups`
// groups: sensor s belongs to group (s - 1) mod groups. With 2 groups this is
// the split of SPEC section 3: group 0 (A) = 1, 3, ..., 11 and group 1 (B) =
// 2, 4, ..., 12, so neighbouring sensors never fire together.
uint16_t group_mask(uint8_t groups, uint8_t group);

// What the edges recorded for one sensor mean.
struct Reading {
  uint16_t width_us;  // the measured high time, 0 when no whole pulse came
  bool valid;
};

// `rose`/`fell`: whether a rising edge and then a falling edge were seen after
// the trigger; the ticks are their time stamps. A pulse that never started or
// never ended reads 0 and is invalid; one outside [min_us, max_us] keeps its
// width (saturated to 16 bits) and is invalid.
Reading classify(bool rose, bool fell, uint32_t rise_ticks, uint32_t fall_ticks, uint16_t min_us,
                 uint16_t max_us);

}  // namespace sensors

#endif  // HAPTICD_SENSORS_H
