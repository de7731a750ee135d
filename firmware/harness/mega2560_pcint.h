// mega2560_pcint.h - completes simavr's ATmega2560 model with pin-change
// interrupt 2 (PCINT16-23 on port K, the Mega's A8-A15).
//
// simavr 1.6 (Debian's libsimavr) declares only PCINT0 (port B) for the
// atmega2560 core; port K is modelled without its pin-change interrupt. The
// harness declares it the same way simavr declares PCINT0, with the
// datasheet's registers: PCICR bit PCIE2, PCIFR bit PCIF2, mask PCMSK2,
// vector 11.

#ifndef HAPTICD_HARNESS_MEGA2560_PCINT_H
#define HAPTICD_HARNESS_MEGA2560_PCINT_H

#include <string>

#include "sim_avr.h"

namespace harness {

// Returns "" on success, else what is wrong with the simulated MCU.
std::string add_port_k_pcint(avr_t* avr);

}  // namespace harness

#endif  // HAPTICD_HARNESS_MEGA2560_PCINT_H
