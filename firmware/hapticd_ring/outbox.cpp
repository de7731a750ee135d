// outbox.cpp - sequence numbers and queueing of outgoing frames; see outbox.h.

#include "outbox.h"

#include "serial_link.h"

namespace outbox {

namespace {

uint16_t g_seq = 0;

constexpr uint8_t kReplyKeepFree = wire::kMaxFrameLen;

uint16_t take_seq() { return g_seq++; }

bool queue(const uint8_t* frame, uint8_t len, uint8_t keep_free) {
  // len == 0 means a field the wire cannot carry: a firmware bug, so the frame
  // is counted as dropped rather than sent malformed.
  if (len == 0) {
    serial_link::count_dropped();
    return false;
  }
  return serial_link::send_frame(frame, len, keep_free);
}

}  // namespace

bool send_range(wire::RangeFrame& frame) {
  frame.seq = take_seq();
  uint8_t buf[wire::kMaxFrameLen];
  return queue(buf, wire::encode_range(frame, buf, sizeof buf), 0);
}

bool send_pong(const wire::Pong& pong) {
  wire::Pong p = pong;
  p.seq = take_seq();
  uint8_t buf[wire::kMaxFrameLen];
  return queue(buf, wire::encode_pong(p, buf, sizeof buf), kReplyKeepFree);
}

bool send_ack(uint16_t ack_seq, uint8_t command, wire::AckResult result) {
  wire::Ack a;
  a.seq = take_seq();
  a.ack_seq = ack_seq;
  a.command = command;
  a.result = result;
  uint8_t buf[wire::kMaxFrameLen];
  return queue(buf, wire::encode_ack(a, buf, sizeof buf), kReplyKeepFree);
}

bool send_status(const wire::Status& status) {
  wire::Status s = status;
  s.seq = take_seq();
  uint8_t buf[wire::kMaxFrameLen];
  return queue(buf, wire::encode_status(s, buf, sizeof buf), kReplyKeepFree);
}

uint16_t next_seq() { return g_seq; }

}  // namespace outbox
