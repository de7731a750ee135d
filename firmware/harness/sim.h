// sim.h - what every part of the harness shares: the simulated MCU, simulated
// time, the event queue that schedules the harness's own actions on it, and
// the trace file.
//
// All times are simulated: CPU cycles of the AVR, shown as nanoseconds since
// reset. Nothing here looks at the wall clock except the real-time pacing in
// main.cpp.

#ifndef HAPTICD_HARNESS_SIM_H
#define HAPTICD_HARNESS_SIM_H

#include <cstdint>
#include <cstdio>
#include <functional>
#include <map>
#include <string>

#include "sim_avr.h"

namespace harness {

class Sim {
 public:
  Sim(avr_t* avr, std::FILE* trace);

  avr_t* avr() const { return avr_; }
  uint64_t now_cycles() const { return avr_->cycle; }
  uint64_t now_ns() const { return cycles_to_ns(avr_->cycle); }
  uint64_t ns_to_cycles(uint64_t ns) const;
  uint64_t cycles_to_ns(uint64_t cycles) const;

  // Runs `fn` when the simulation reaches `cycle` (at once if it has passed).
  void at_cycle(uint64_t cycle, std::function<void()> fn);
  void after_ns(uint64_t ns, std::function<void()> fn) {
    at_cycle(now_cycles() + ns_to_cycles(ns), std::move(fn));
  }

  // One line of the trace: t_ns,event,sensor,value. sensor 0 is left empty.
  void trace(const char* event, int sensor, const std::string& value);

 private:
  static avr_cycle_count_t on_timer(avr_t* avr, avr_cycle_count_t when, void* param);
  void arm(uint64_t cycle);

  avr_t* avr_;
  std::FILE* trace_;
  // Due cycle -> actions, in the order they were scheduled. One simavr cycle
  // timer serves them all (simavr has only 64 timer slots).
  std::multimap<uint64_t, std::function<void()>> queue_;
  bool dispatching_;
  uint64_t armed_;  // cycle the simavr timer is set for, 0 if none
};

}  // namespace harness

#endif  // HAPTICD_HARNESS_SIM_H
