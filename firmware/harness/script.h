// script.h - timed actions for a harness run: host commands sent to the
// firmware, raw bytes, and changes of the scripted distances.
//
// One action per line (or per --at argument); '#' starts a comment:
//
//   TIME ACTION [ARGS] [xN]
//
//   TIME      500ms, 1.5s, 250us or 100000ns of simulated time, optionally
//             written t=500ms
//   ACTION    set-groups N | start | stop | ping | get-status
//             command TYPE [BYTE...]   any type byte and body, with a valid CRC
//             bytes BYTE...            raw bytes as they are (corrupt frames)
//             distance SENSOR ECHO     what the sensor hears from then on
//   xN        repeat N times, back to back
//
// Commands are encoded with the firmware's own codec and numbered from seq 0
// upwards; the trace logs each with its seq ("cmd" lines).

#ifndef HAPTICD_HARNESS_SCRIPT_H
#define HAPTICD_HARNESS_SCRIPT_H

#include <cstdint>
#include <string>
#include <vector>

#include "mb1000.h"
#include "sim.h"
#include "uart_bridge.h"

namespace harness {

struct Action {
  uint64_t at_ns = 0;
  std::string verb;
  std::vector<std::string> args;
  int repeat = 1;
  std::string source;  // file:line, for error messages
};

// Parses one line; returns false for a blank or comment line. Throws
// std::runtime_error naming `source` on a malformed one.
bool parse_action(const std::string& line, const std::string& source, Action* out);

// Reads a script file. Throws std::runtime_error on a malformed line.
std::vector<Action> load_script(const std::string& path);

// Parses a time such as 500ms (see above) into nanoseconds.
uint64_t parse_time_ns(const std::string& text);

class Script {
 public:
  Script(Sim& sim, UartBridge& uart, SensorRing& sensors);
  // Schedules every action at its time.
  void schedule(const std::vector<Action>& actions);

 private:
  void run(const Action& a);
  void send_command(uint8_t type, const std::vector<uint8_t>& body, const std::string& name);

  Sim& sim_;
  UartBridge& uart_;
  SensorRing& sensors_;
  uint16_t seq_;
};

}  // namespace harness

#endif  // HAPTICD_HARNESS_SCRIPT_H
