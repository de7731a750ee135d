// mega2560_pcint.cpp - PCINT2 on port K for simavr's ATmega2560; see the header.

#include "mega2560_pcint.h"

#include <cstring>

#include "avr_ioport.h"
#include "sim_interrupts.h"
#include "sim_io.h"

namespace harness {

namespace {

// ATmega2560 datasheet, section 15 (data-space addresses).
constexpr avr_io_addr_t kPcicr = 0x68;
constexpr avr_io_addr_t kPcifr = 0x3B;  // I/O 0x1B
constexpr avr_io_addr_t kPcmsk0 = 0x6B;
constexpr avr_io_addr_t kPcmsk2 = 0x6D;
constexpr uint8_t kPcint0Vector = 9;
constexpr uint8_t kPcint2Vector = 11;

avr_ioport_t* find_port(avr_t* avr, char name) {
  for (avr_io_t* io = avr->io_port; io != nullptr; io = io->next) {
    if (io->kind != nullptr && std::strcmp(io->kind, "port") == 0) {
      avr_ioport_t* p = reinterpret_cast<avr_ioport_t*>(io);
      if (p->name == name) {
        return p;
      }
    }
  }
  return nullptr;
}

}  // namespace

std::string add_port_k_pcint(avr_t* avr) {
  avr_ioport_t* b = find_port(avr, 'B');
  avr_ioport_t* k = find_port(avr, 'K');
  if (b == nullptr || k == nullptr) {
    return "the simulated MCU has no port B or K (is it an atmega2560?)";
  }
  // Port B shows the layout this simavr uses; check it before writing port K.
  if (b->r_pcint != kPcmsk0 || b->pcint.vector != kPcint0Vector || b->pcint.enable.reg != kPcicr) {
    return "unexpected PCINT0 declaration in simavr's atmega2560 core";
  }
  if (k->r_pcint != 0) {
    return "";  // a newer simavr declares it already
  }
  k->r_pcint = kPcmsk2;
  k->pcint.vector = kPcint2Vector;
  k->pcint.enable.reg = kPcicr;
  k->pcint.enable.bit = 2;  // PCIE2
  k->pcint.enable.mask = 1;
  k->pcint.raised.reg = kPcifr;
  k->pcint.raised.bit = 2;  // PCIF2
  k->pcint.raised.mask = 1;
  avr_register_vector(avr, &k->pcint);
  return "";
}

}  // namespace harness
