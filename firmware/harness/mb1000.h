// mb1000.h - twelve simulated MaxBotix LV-MaxSonar-EZ0 (MB1000) sensors wired
// to the simulated Mega as firmware/hapticd_ring/pins.h says.
//
// The model follows the datasheet:
// - RX held high for at least 20 us (`hold`) commands a reading; a shorter
//   pulse is ignored. The sensor pulls RX high itself, so an RX line the Mega
//   does not drive (an input, as during reset) reads high unless the board has
//   a pull-down (--rx-float low).
// - A reading starts when the hold is confirmed: after `pw_delay` the PW pin
//   goes high for 147 us per inch of the scripted distance. Nearer than 6 in
//   reads 6 in; beyond 254 in (or "far") reads 37.5 ms, "nothing seen".
// - A reading cycle lasts `cycle` (49 ms). RX is looked at again only at its
//   end: a trigger during a cycle is ignored, and RX still high at its end
//   starts the next reading at once (free-running).
// - Nothing happens before the start-up delay after power-up (250 ms); RX
//   high at that moment starts free-running.

#ifndef HAPTICD_HARNESS_MB1000_H
#define HAPTICD_HARNESS_MB1000_H

#include <array>
#include <cstdint>
#include <string>

#include "sim.h"

namespace harness {

// What a sensor hears: an echo at some distance, or no pulse at all.
struct Echo {
  enum class Kind {
    kPulse,  // PW goes high for width_us
    kNone,   // the sensor answers no trigger with a pulse; PW stays low
    kOpen,   // no sensor on the pins: PW is not driven (the Mega's pull-up decides)
  };
  Kind kind = Kind::kPulse;
  double width_us = 37500.0;
  std::string text = "far";  // as scripted, for the trace
};

// Parses a scripted echo: inches ("100", "37.5"), "far", "none", "open", or a
// raw width "us:N" that bypasses the sensor's range limits. Throws
// std::runtime_error on anything else.
Echo parse_echo(const std::string& text);

struct SensorTiming {
  uint64_t startup_ns = 250000000;
  uint64_t cycle_ns = 49000000;
  uint64_t hold_ns = 20000;
  uint64_t pw_delay_ns = 0;
  bool rx_floats_high = true;
};

class SensorRing {
 public:
  static constexpr int kCount = 12;

  SensorRing(Sim& sim, const SensorTiming& timing);

  // Hooks the RX and PW pins and schedules power-up. Call before the run.
  void attach();

  // Changes what sensor `id` (1..12) hears from its next reading on.
  void set_echo(int id, const Echo& echo);

 private:
  struct Sensor {
    Echo echo;
    bool rx = false;     // RX level as the sensor sees it
    uint32_t rx_gen = 0; // bumped on every RX change, to cancel a pending hold check
    uint64_t rx_rise_cycle = 0;
    bool ready = false;  // start-up delay over
    bool busy = false;   // in a reading cycle
    bool pw = false;     // PW level driven
  };

  static void on_port(struct avr_irq_t* irq, uint32_t value, void* param);
  static void on_ddr(struct avr_irq_t* irq, uint32_t value, void* param);
  void rx_port_changed(int port_index, uint8_t port, uint8_t ddr);
  void rx_changed(int id, bool level);
  void hold_check(int id, uint32_t gen);
  void start_reading(int id);
  void end_cycle(int id);
  void power_up(int id);
  void drive_pw(int id, bool level);
  void apply_external(int port_index);

  Sim& sim_;
  SensorTiming timing_;
  std::array<Sensor, kCount> sensors_;
  // RX ports A (sensors 1-8) and C (9-12); PW ports K (1-8) and B (9-12).
  struct RxPort {
    SensorRing* ring;
    int index;
    char name;
    uint8_t port = 0;
    uint8_t ddr = 0;
  };
  std::array<RxPort, 2> rx_ports_;
  // Pins the sensors drive on each PW port, and the levels they drive.
  std::array<uint8_t, 2> pw_driven_;
  std::array<uint8_t, 2> pw_levels_;
};

}  // namespace harness

#endif  // HAPTICD_HARNESS_MB1000_H
