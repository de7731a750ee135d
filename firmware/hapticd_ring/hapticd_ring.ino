// hapticd_ring.ino - the Arduino Mega 2560 firmware of hapticd.
//
// Fires the twelve MaxBotix MB1000 ultrasonic sensors of the ring in 1, 2
// (default), 3, 4, 6 or 12 groups, times all pulses of a group at once with
// pin-change interrupts, and sends one RANGE frame per group over USB serial
// (115200 8N1); answers the host's SET_GROUPS, START, STOP, PING and
// GET_STATUS commands.
//
//   wire protocol: ipc-types/src/wire/mod.rs (the one frame diagram)
//   pin map:       pins.h
//   timing:        config.h
//   build, tests:  ../README.md
//
// Builds in the Arduino IDE (board "Arduino Mega or Mega 2560") and with
// `make` from Debian's gcc-avr and avr-libc; it uses nothing of the Arduino
// core (no Serial, no millis(), no String, no heap).

#include "app.h"

void setup() { app::setup(); }

void loop() { app::loop(); }
