// host_link.cpp - command decoding and dispatch; see host_link.h.

#include "host_link.h"

#include "config.h"
#include "outbox.h"
#include "ring.h"
#include "serial_link.h"
#include "timebase.h"
#include "wire_codec.h"

namespace host_link {

namespace {

// Bytes taken per poll(): at 115200 baud one arrives every 87 us, far slower
// than the loop turns.
constexpr uint8_t kBytesPerPoll = 8;

wire::CommandDecoder g_decoder;
uint32_t g_rx_rejects = 0;

void reply_pong(uint16_t ack_seq) {
  wire::Pong p;
  p.seq = 0;
  p.ack_seq = ack_seq;
  p.stamp_us = timebase::now().us;
  p.major = config::kVersionMajor;
  p.minor = config::kVersionMinor;
  p.patch = config::kVersionPatch;
  p.groups = ring::groups();
  p.running = ring::running();
  outbox::send_pong(p);
}

void reply_status(uint16_t ack_seq) {
  wire::Status s;
  s.seq = 0;
  s.ack_seq = ack_seq;
  s.stamp_us = timebase::now().us;
  s.groups = ring::groups();
  s.running = ring::running();
  s.tx_dropped = serial_link::tx_dropped();
  s.rx_overflows = serial_link::rx_overflows();
  s.rx_rejects = g_rx_rejects;
  s.cycle_overruns = ring::cycle_overruns();
  outbox::send_status(s);
}

void dispatch(const wire::Command& c) {
  switch (static_cast<wire::MessageType>(c.type)) {
    case wire::MessageType::kSetGroups:
      outbox::send_ack(c.seq, c.type, ring::set_groups(c.groups));
      break;
    case wire::MessageType::kStart:
      ring::start();
      outbox::send_ack(c.seq, c.type, wire::AckResult::kOk);
      break;
    case wire::MessageType::kStop:
      ring::stop();
      outbox::send_ack(c.seq, c.type, wire::AckResult::kOk);
      break;
    case wire::MessageType::kPing:
      reply_pong(c.seq);
      break;
    case wire::MessageType::kGetStatus:
      reply_status(c.seq);
      break;
    default:
      // Intact (its CRC held), so its seq can be trusted: say we do not know it.
      outbox::send_ack(c.seq, c.type, wire::AckResult::kUnknownCommand);
      break;
  }
}

}  // namespace

void poll() {
  for (uint8_t i = 0; i < kBytesPerPoll; ++i) {
    const int16_t byte = serial_link::read_byte();
    if (byte < 0) {
      return;
    }
    wire::Command command;
    switch (g_decoder.push(static_cast<uint8_t>(byte), &command)) {
      case wire::RxEvent::kCommand:
        dispatch(command);
        break;
      case wire::RxEvent::kRejected:
        ++g_rx_rejects;
        break;
      case wire::RxEvent::kNothing:
        break;
    }
  }
}

uint32_t rx_rejects() { return g_rx_rejects; }

}  // namespace host_link
