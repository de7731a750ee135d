// sensors.cpp - firing groups and pulse verdicts; see sensors.h.

#include "sensors.h"

namespace sensors {

bool is_supported_group_count(uint8_t groups) {
  switch (groups) {
    case 1:
    case 2:
    case 3:
    case 4:
    case 6:
    case 12:
      return true;
    default:
      return false;
  }
}

uint16_t group_mask(uint8_t groups, uint8_t group) {
  if (!is_supported_group_count(groups) || group >= groups) {
    return 0;
  }
  // Walks the sensors with (id - 1) mod groups kept as a counter: the AVR has
  // neither a divider nor a barrel shifter.
  uint16_t mask = 0;
  uint16_t bit = 1;
  uint8_t residue = 0;
  for (uint8_t i = 0; i < kCount; ++i, bit = static_cast<uint16_t>(bit << 1)) {
    if (residue == group) {
      mask = static_cast<uint16_t>(mask | bit);
    }
    if (++residue == groups) {
      residue = 0;
    }
  }
  return mask;
}

Reading classify(bool rose, bool fell, uint32_t rise_ticks, uint32_t fall_ticks, uint16_t min_us,
                 uint16_t max_us) {
  Reading r = {0, false};
  if (!rose || !fell) {
    return r;
  }
  // Round to the nearest microsecond; the subtraction wraps correctly.
  const uint32_t us = (fall_ticks - rise_ticks + kTicksPerUs / 2) / kTicksPerUs;
  r.width_us = us > 0xFFFFu ? 0xFFFFu : static_cast<uint16_t>(us);
  r.valid = us >= min_us && us <= max_us;
  return r;
}

}  // namespace sensors
