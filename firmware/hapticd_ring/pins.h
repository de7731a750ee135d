// pins.h - which Arduino Mega 2560 pin each MB1000 is wired to.
//
//   sensor | RX (trigger, output)  | PW (pulse, input)        | interrupt
//   -------+-----------------------+--------------------------+----------
//     1    | D22  PA0              | A8   PK0                 | PCINT16
//     2    | D23  PA1              | A9   PK1                 | PCINT17
//     3    | D24  PA2              | A10  PK2                 | PCINT18
//     4    | D25  PA3              | A11  PK3                 | PCINT19
//     5    | D26  PA4              | A12  PK4                 | PCINT20
//     6    | D27  PA5              | A13  PK5                 | PCINT21
//     7    | D28  PA6              | A14  PK6                 | PCINT22
//     8    | D29  PA7              | A15  PK7                 | PCINT23
//     9    | D37  PC0              | D53  PB0                 | PCINT0
//    10    | D36  PC1              | D52  PB1                 | PCINT1
//    11    | D35  PC2              | D51  PB2                 | PCINT2
//    12    | D34  PC3              | D50  PB3                 | PCINT3
//
//   heartbeat LED: D13 PB7 (toggles once per full ring while firing)
//
// Sensor s is bit s-1 of a 16-bit sensor mask; bits 0-7 map to port A (RX) and
// port K (PW), bits 8-11 to bits 0-3 of port C (RX) and port B (PW). So one
// port write raises or drops the RX lines of a whole group, and each PW port
// has one pin-change vector.
//
// The MB1000 pulls its RX pin high internally and ranges continuously while RX
// is high or open. The Mega's pins float during reset and in the bootloader, so
// an external 10 k pull-down on each RX line keeps the sensors quiet then.

#ifndef HAPTICD_PINS_H
#define HAPTICD_PINS_H

#include <stdint.h>

namespace pins {

// Sensors 1-8: RX on port A, PW on port K.
constexpr uint8_t kLowMask = 0xFF;
// Sensors 9-12: RX on port C bits 0-3, PW on port B bits 0-3.
constexpr uint8_t kHighMask = 0x0F;
// D13 on port B.
constexpr uint8_t kLedBit = 7;

// The port-A/K byte of a sensor mask.
constexpr uint8_t low_byte_of(uint16_t sensors) {
  return static_cast<uint8_t>(sensors & kLowMask);
}

// The port-C/B nibble of a sensor mask.
constexpr uint8_t high_nibble_of(uint16_t sensors) {
  return static_cast<uint8_t>((sensors >> 8) & kHighMask);
}

}  // namespace pins

#endif  // HAPTICD_PINS_H
