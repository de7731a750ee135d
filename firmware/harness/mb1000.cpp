// mb1000.cpp - the simulated sensors; see mb1000.h for the model.
//
// This emulates the MB1000's pins and pulse timing (147 us per inch) for the real
// firmware, with the ranges it is given. What range a sensor hears in a world -- beam
// patterns by target size, specular and rough surfaces, posts, edges, inner corners,
// crosstalk between sensors fired together, the datasheet and papers each rule comes
// from -- is modelled in daemon/src/sim/sensors.rs, which points back here.

#include "mb1000.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "avr_ioport.h"
#include "sim_io.h"

namespace harness {

namespace {

constexpr double kUsPerInch = 147.0;
constexpr double kMinInches = 6.0;
constexpr double kMaxInches = 254.0;
constexpr double kNoTargetUs = 37500.0;

constexpr char kRxPortName[2] = {'A', 'C'};
constexpr char kPwPortName[2] = {'K', 'B'};

// Sensor id -> (port index, bit): 1-8 on the first port, 9-12 on bits 0-3 of
// the second (pins.h).
int port_of(int id) { return id <= 8 ? 0 : 1; }
int bit_of(int id) { return id <= 8 ? id - 1 : id - 9; }

std::string format_us(double us) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f", us);
  return buf;
}

}  // namespace

Echo parse_echo(const std::string& text) {
  Echo e;
  e.text = text;
  if (text == "far") {
    e.width_us = kNoTargetUs;
    return e;
  }
  if (text == "none") {
    e.kind = Echo::Kind::kNone;
    return e;
  }
  if (text == "open") {
    e.kind = Echo::Kind::kOpen;
    return e;
  }
  try {
    size_t used = 0;
    if (text.rfind("us:", 0) == 0) {
      e.width_us = std::stod(text.substr(3), &used);
      if (used + 3 == text.size() && e.width_us >= 0.0) {
        return e;
      }
    } else {
      const double inches = std::stod(text, &used);
      if (used == text.size() && inches >= 0.0) {
        e.width_us = inches > kMaxInches ? kNoTargetUs
                                         : std::max(inches, kMinInches) * kUsPerInch;
        return e;
      }
    }
  } catch (const std::exception&) {
  }
  throw std::runtime_error("bad echo '" + text +
                           "' (want inches, far, none, open or us:WIDTH)");
}

SensorRing::SensorRing(Sim& sim, const SensorTiming& timing)
    : sim_(sim), timing_(timing), sensors_(), rx_ports_(), pw_driven_(), pw_levels_() {
  for (int i = 0; i < 2; ++i) {
    rx_ports_[i].ring = this;
    rx_ports_[i].index = i;
    rx_ports_[i].name = kRxPortName[i];
    pw_driven_[i] = 0;
    pw_levels_[i] = 0;
  }
  for (Sensor& s : sensors_) {
    s.echo = parse_echo("far");
  }
}

void SensorRing::attach() {
  avr_t* avr = sim_.avr();
  for (RxPort& p : rx_ports_) {
    avr_irq_register_notify(
        avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(p.name), IOPORT_IRQ_REG_PORT), &on_port, &p);
    avr_irq_register_notify(
        avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(p.name), IOPORT_IRQ_DIRECTION_ALL), &on_ddr,
        &p);
  }
  // At reset every RX pin is an input: it floats to the sensor's pull-up.
  for (int id = 1; id <= kCount; ++id) {
    sensors_[id - 1].rx = timing_.rx_floats_high;
    sim_.trace("rx", id, timing_.rx_floats_high ? "1" : "0");
    if (sensors_[id - 1].echo.kind != Echo::Kind::kOpen) {
      pw_driven_[port_of(id)] = static_cast<uint8_t>(pw_driven_[port_of(id)] | (1u << bit_of(id)));
    }
  }
  for (int i = 0; i < 2; ++i) {
    apply_external(i);
  }
  for (int id = 1; id <= kCount; ++id) {
    sim_.after_ns(timing_.startup_ns, [this, id] { power_up(id); });
  }
}

void SensorRing::set_echo(int id, const Echo& echo) {
  if (id < 1 || id > kCount) {
    throw std::runtime_error("sensor id " + std::to_string(id) + " is not in 1..12");
  }
  Sensor& s = sensors_[id - 1];
  const bool was_open = s.echo.kind == Echo::Kind::kOpen;
  s.echo = echo;
  const bool open = echo.kind == Echo::Kind::kOpen;
  if (was_open != open) {
    const uint8_t bit = static_cast<uint8_t>(1u << bit_of(id));
    uint8_t& driven = pw_driven_[port_of(id)];
    driven = static_cast<uint8_t>(open ? driven & ~bit : driven | bit);
    if (open) {
      s.pw = false;
    }
    apply_external(port_of(id));
  }
}

void SensorRing::on_port(struct avr_irq_t*, uint32_t value, void* param) {
  RxPort* p = static_cast<RxPort*>(param);
  p->port = static_cast<uint8_t>(value);
  p->ring->rx_port_changed(p->index, p->port, p->ddr);
}

void SensorRing::on_ddr(struct avr_irq_t*, uint32_t value, void* param) {
  RxPort* p = static_cast<RxPort*>(param);
  p->ddr = static_cast<uint8_t>(value);
  p->ring->rx_port_changed(p->index, p->port, p->ddr);
}

void SensorRing::rx_port_changed(int port_index, uint8_t port, uint8_t ddr) {
  // An output drives its PORT bit; an input floats to the pull-up (or down).
  const uint8_t floating = timing_.rx_floats_high ? static_cast<uint8_t>(~ddr) : 0;
  const uint8_t levels = static_cast<uint8_t>((port & ddr) | floating);
  const int first = port_index == 0 ? 1 : 9;
  const int count = port_index == 0 ? 8 : 4;
  for (int id = first; id < first + count; ++id) {
    const bool level = (levels >> bit_of(id)) & 1;
    if (level != sensors_[id - 1].rx) {
      rx_changed(id, level);
    }
  }
}

void SensorRing::rx_changed(int id, bool level) {
  Sensor& s = sensors_[id - 1];
  s.rx = level;
  ++s.rx_gen;
  sim_.trace("rx", id, level ? "1" : "0");
  if (level) {
    s.rx_rise_cycle = sim_.now_cycles();
    const uint32_t gen = s.rx_gen;
    sim_.after_ns(timing_.hold_ns, [this, id, gen] { hold_check(id, gen); });
  } else if (sim_.cycles_to_ns(sim_.now_cycles() - s.rx_rise_cycle) < timing_.hold_ns) {
    sim_.trace("ignored", id, "short");
  }
}

void SensorRing::hold_check(int id, uint32_t gen) {
  Sensor& s = sensors_[id - 1];
  if (gen != s.rx_gen || !s.rx) {
    return;  // RX fell before the hold time
  }
  if (!s.ready) {
    sim_.trace("ignored", id, "startup");
  } else if (s.busy) {
    sim_.trace("ignored", id, "busy");
  } else {
    start_reading(id);
  }
}

void SensorRing::start_reading(int id) {
  Sensor& s = sensors_[id - 1];
  s.busy = true;
  const Echo& e = s.echo;
  switch (e.kind) {
    case Echo::Kind::kPulse: {
      sim_.trace("reading", id, format_us(e.width_us));
      const uint64_t rise = sim_.now_cycles() + sim_.ns_to_cycles(timing_.pw_delay_ns);
      const uint64_t fall =
          rise + sim_.ns_to_cycles(static_cast<uint64_t>(std::llround(e.width_us * 1000.0)));
      sim_.at_cycle(rise, [this, id] { drive_pw(id, true); });
      sim_.at_cycle(fall, [this, id] { drive_pw(id, false); });
      break;
    }
    case Echo::Kind::kNone:
    case Echo::Kind::kOpen:
      sim_.trace("reading", id, e.text);
      break;
  }
  sim_.after_ns(timing_.cycle_ns, [this, id] { end_cycle(id); });
}

void SensorRing::end_cycle(int id) {
  Sensor& s = sensors_[id - 1];
  s.busy = false;
  if (s.rx) {
    start_reading(id);  // RX held high or floating: range again at once
  }
}

void SensorRing::power_up(int id) {
  Sensor& s = sensors_[id - 1];
  s.ready = true;
  sim_.trace("ready", id, "");
  if (s.rx && !s.busy) {
    start_reading(id);
  }
}

void SensorRing::drive_pw(int id, bool level) {
  Sensor& s = sensors_[id - 1];
  if (s.echo.kind == Echo::Kind::kOpen) {
    return;  // unplugged since the reading started
  }
  s.pw = level;
  const int p = port_of(id);
  const uint8_t bit = static_cast<uint8_t>(1u << bit_of(id));
  pw_levels_[p] = static_cast<uint8_t>(level ? pw_levels_[p] | bit : pw_levels_[p] & ~bit);
  apply_external(p);
  sim_.trace("pw", id, level ? "1" : "0");
  avr_raise_irq(avr_io_getirq(sim_.avr(), AVR_IOCTL_IOPORT_GETIRQ(kPwPortName[p]), bit_of(id)),
                level ? 1 : 0);
}

// The sensor's PW output is push-pull: it overrides the Mega's pull-up, which
// simavr would otherwise apply whenever the firmware writes the PORT register.
void SensorRing::apply_external(int port_index) {
  avr_ioport_external_t ext;
  ext.name = static_cast<unsigned long>(kPwPortName[port_index]);
  ext.mask = pw_driven_[port_index];
  ext.value = static_cast<unsigned long>(pw_levels_[port_index] & pw_driven_[port_index]);
  avr_ioctl(sim_.avr(), AVR_IOCTL_IOPORT_SET_EXTERNAL(kPwPortName[port_index]), &ext);
}

}  // namespace harness
