// wire_codec.cpp - payload writer, CRC, COBS and the command decoder. The layout
// is the one of ipc-types/src/wire/mod.rs; see wire_codec.h.

#include "wire_codec.h"

#if defined(__AVR__)
#include <util/crc16.h>
#endif

namespace wire {

namespace {

uint16_t crc_update(uint16_t crc, uint8_t data) {
#if defined(__AVR__)
  return _crc_xmodem_update(crc, data);
#else
  // The C equivalent that avr-libc documents for _crc_xmodem_update().
  crc = static_cast<uint16_t>(crc ^ (static_cast<uint16_t>(data) << 8));
  for (uint8_t i = 0; i < 8; ++i) {
    if (crc & 0x8000) {
      crc = static_cast<uint16_t>((crc << 1) ^ 0x1021);
    } else {
      crc = static_cast<uint16_t>(crc << 1);
    }
  }
  return crc;
#endif
}

uint16_t read_u16(const uint8_t* p) {
  return static_cast<uint16_t>(p[0] | (static_cast<uint16_t>(p[1]) << 8));
}

bool is_known_command(uint8_t type) {
  return type >= static_cast<uint8_t>(MessageType::kSetGroups) &&
         type <= static_cast<uint8_t>(MessageType::kGetStatus);
}

constexpr uint16_t kSensorMaskAll = (1u << kSensorCount) - 1;

}  // namespace

uint16_t crc16_xmodem(const uint8_t* data, uint8_t len) {
  uint16_t crc = 0;
  for (uint8_t i = 0; i < len; ++i) {
    crc = crc_update(crc, data[i]);
  }
  return crc;
}

uint8_t cobs_encode(const uint8_t* in, uint8_t len, uint8_t* out) {
  uint8_t code_at = 0;
  uint8_t code = 1;
  uint8_t o = 1;
  for (uint8_t i = 0; i < len; ++i) {
    if (in[i] == 0) {
      out[code_at] = code;
      code_at = o++;
      code = 1;
    } else {
      out[o++] = in[i];
      ++code;
      if (code == 0xFF) {
        out[code_at] = code;
        code_at = o++;
        code = 1;
      }
    }
  }
  out[code_at] = code;
  return o;
}

int16_t cobs_decode(const uint8_t* in, uint8_t len, uint8_t* out, uint8_t capacity) {
  uint8_t i = 0;
  uint8_t o = 0;
  while (i < len) {
    const uint8_t code = in[i++];
    if (code == 0) {
      return -1;
    }
    for (uint8_t j = 1; j < code; ++j) {
      if (i >= len || in[i] == 0 || o >= capacity) {
        return -1;
      }
      out[o++] = in[i++];
    }
    if (code != 0xFF && i < len) {
      if (o >= capacity) {
        return -1;
      }
      out[o++] = 0;
    }
  }
  return o;
}

PayloadWriter::PayloadWriter(uint8_t type, uint16_t seq) : buf_(), len_(0), overflow_(false) {
  u8(kProtocolVersion);
  u8(type);
  u16(seq);
}

void PayloadWriter::u8(uint8_t v) {
  if (len_ >= kMaxPayloadLen) {
    overflow_ = true;
    return;
  }
  buf_[len_++] = v;
}

void PayloadWriter::u16(uint16_t v) {
  u8(static_cast<uint8_t>(v));
  u8(static_cast<uint8_t>(v >> 8));
}

void PayloadWriter::u32(uint32_t v) {
  u16(static_cast<uint16_t>(v));
  u16(static_cast<uint16_t>(v >> 16));
}

uint8_t PayloadWriter::finish(uint8_t* out, uint8_t capacity) {
  u16(crc16_xmodem(buf_, static_cast<uint8_t>(len_)));
  if (overflow_ || capacity < frame_len(len_)) {
    return 0;
  }
  const uint8_t n = cobs_encode(buf_, len_, out);
  out[n] = kDelimiter;
  return static_cast<uint8_t>(n + 1);
}

uint8_t encode_range(const RangeFrame& f, uint8_t* out, uint8_t capacity) {
  if ((f.present_mask & ~kSensorMaskAll) != 0 || (f.valid_mask & ~f.present_mask) != 0 ||
      f.group >= f.groups) {
    return 0;
  }
  PayloadWriter w(static_cast<uint8_t>(MessageType::kRange), f.seq);
  w.u32(f.stamp_us);
  w.u8(f.group);
  w.u8(f.groups);
  w.u16(f.present_mask);
  w.u16(f.valid_mask);
  for (uint8_t i = 0; i < kSensorCount; ++i) {
    if (f.present_mask & (1u << i)) {
      w.u16(f.width_us[i]);
    }
  }
  return w.finish(out, capacity);
}

uint8_t encode_pong(const Pong& p, uint8_t* out, uint8_t capacity) {
  PayloadWriter w(static_cast<uint8_t>(MessageType::kPong), p.seq);
  w.u16(p.ack_seq);
  w.u32(p.stamp_us);
  w.u8(p.major);
  w.u8(p.minor);
  w.u8(p.patch);
  w.u8(p.groups);
  w.u8(p.running ? 1 : 0);
  return w.finish(out, capacity);
}

uint8_t encode_ack(const Ack& a, uint8_t* out, uint8_t capacity) {
  PayloadWriter w(static_cast<uint8_t>(MessageType::kAck), a.seq);
  w.u16(a.ack_seq);
  w.u8(a.command);
  w.u8(static_cast<uint8_t>(a.result));
  return w.finish(out, capacity);
}

uint8_t encode_status(const Status& s, uint8_t* out, uint8_t capacity) {
  PayloadWriter w(static_cast<uint8_t>(MessageType::kStatus), s.seq);
  w.u16(s.ack_seq);
  w.u32(s.stamp_us);
  w.u8(s.groups);
  w.u8(s.running ? 1 : 0);
  w.u32(s.tx_dropped);
  w.u32(s.rx_overflows);
  w.u32(s.rx_rejects);
  w.u32(s.cycle_overruns);
  return w.finish(out, capacity);
}

uint8_t encode_command(uint8_t type, uint16_t seq, const uint8_t* body, uint8_t body_len,
                       uint8_t* out, uint8_t capacity) {
  PayloadWriter w(type, seq);
  for (uint8_t i = 0; i < body_len; ++i) {
    w.u8(body[i]);
  }
  return w.finish(out, capacity);
}

CommandDecoder::CommandDecoder()
    : state_(State::kCollecting), len_(0), last_reject_(Reject::kNone), buf_() {}

RxEvent CommandDecoder::push(uint8_t byte, Command* out) {
  if (byte == kDelimiter) {
    const State ended = state_;
    state_ = State::kCollecting;
    if (ended == State::kDiscarding) {
      len_ = 0;
      return reject(Reject::kOverlong);
    }
    return finish_frame(out);
  }
  switch (state_) {
    case State::kCollecting:
      if (len_ < kMaxEncodedLen) {
        buf_[len_++] = byte;
      } else {
        state_ = State::kDiscarding;
      }
      break;
    case State::kDiscarding:
      break;
  }
  return RxEvent::kNothing;
}

RxEvent CommandDecoder::finish_frame(Command* out) {
  const uint8_t encoded_len = len_;
  len_ = 0;
  if (encoded_len == 0) {
    return RxEvent::kNothing;  // two delimiters in a row: nothing to check
  }
  uint8_t payload[kMaxPayloadLen];
  const int16_t n = cobs_decode(buf_, encoded_len, payload, sizeof payload);
  if (n < 0) {
    return reject(Reject::kCobs);
  }
  const uint8_t len = static_cast<uint8_t>(n);
  if (len < kMinPayloadLen) {
    return reject(Reject::kShort);
  }
  const uint8_t body_end = static_cast<uint8_t>(len - kCrcLen);
  if (crc16_xmodem(payload, body_end) != read_u16(payload + body_end)) {
    return reject(Reject::kCrc);
  }
  if (payload[0] != kProtocolVersion) {
    return reject(Reject::kVersion);
  }
  const uint8_t type = payload[1];
  if (is_known_command(type)) {
    const uint8_t expected =
        type == static_cast<uint8_t>(MessageType::kSetGroups) ? kSetGroupsLen : kBareCommandLen;
    if (len != expected) {
      return reject(Reject::kLength);
    }
  }
  out->seq = read_u16(payload + 2);
  out->type = type;
  out->groups = type == static_cast<uint8_t>(MessageType::kSetGroups) ? payload[kHeaderLen] : 0;
  last_reject_ = Reject::kNone;
  return RxEvent::kCommand;
}

RxEvent CommandDecoder::reject(Reject why) {
  last_reject_ = why;
  return RxEvent::kRejected;
}

}  // namespace wire
