// config.h - compile-time settings of the hapticd ring firmware: version, serial
// link, and the timing of the MaxBotix MB1000 (LV-MaxSonar-EZ0) firing cycle.
//
// Timing figures are from the MB1000 datasheet; SPEC section 4 repeats them.

#ifndef HAPTICD_CONFIG_H
#define HAPTICD_CONFIG_H

#include <stdint.h>

namespace config {

// Firmware version, reported in PONG.
constexpr uint8_t kVersionMajor = 0;
constexpr uint8_t kVersionMinor = 1;
constexpr uint8_t kVersionPatch = 0;

// USART0 (the USB serial of the Mega), 8N1.
constexpr uint32_t kBaudRate = 115200;

// The sensor's own cycle is 49 ms, and it only looks at RX again at the end of
// it. One slot per group is 1 ms longer, so a sensor whose clock runs up to 2 %
// slow still sees the next trigger. 2 groups: 10 Hz ring, 1 group: 20 Hz.
constexpr uint32_t kSlotUs = 50000;

// RX must be held high for at least 20 us to command a reading.
constexpr uint32_t kTriggerHighUs = 30;

// How long after the trigger the pulses of a group are awaited. The longest
// pulse ("no target") is 37.5 ms, and it starts after the 13-cycle 42 kHz burst
// (~0.3 ms). A frame goes out as soon as every pulse has ended, or at this time.
constexpr uint32_t kWindowUs = 40000;

// Pulse widths accepted as readings. The sensor reports 6 in (882 us) for
// anything nearer, and 37.5 ms when it sees nothing (a valid "far" reading).
// The margins allow for the sensor's clock tolerance; anything outside is not
// an MB1000 reading and is marked invalid.
constexpr uint16_t kMinPulseUs = 5 * 147;  // 735 us
constexpr uint16_t kMaxPulseUs = 38000;

// The sensors need 250 ms after power-up before they accept RX; the board and
// the sensors share the supply, so the first trigger waits this long.
constexpr uint32_t kPowerUpHoldoffUs = 300000;

// A slot whose trigger fires later than this after its scheduled time counts
// as a cycle overrun, and the schedule restarts from the late trigger.
constexpr uint32_t kOverrunToleranceUs = 1000;

// Power-up state. The host sends SET_GROUPS and START on connecting anyway.
constexpr uint8_t kDefaultGroups = 2;
constexpr bool kRunAtPowerUp = true;

}  // namespace config

#endif  // HAPTICD_CONFIG_H
