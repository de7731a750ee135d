// wire_codec.h - the serial wire protocol of hapticd, firmware side: encodes the
// firmware's messages into frames and decodes the host's command frames.
//
// The frame layout is drawn once, in ipc-types/src/wire/mod.rs (section "Frame"
// and the table of bodies below it); this file implements it and must not
// drift from it. The host test (firmware/test/host_test.cpp) checks the same
// golden bytes as the Rust codec (ipc-types/tests/golden/*.hex). In short:
//
//   COBS( version u8 | type u8 | seq u16 | body | crc16 u16 ) 0x00
//
// little-endian fields, CRC-16/XMODEM (avr-libc _crc_xmodem_update from 0) over
// everything before the CRC.
//
// Plain C++11 with fixed-width types and no heap, so the same source builds for
// the AVR and natively for the host test and the simulator harness.

#ifndef HAPTICD_WIRE_CODEC_H
#define HAPTICD_WIRE_CODEC_H

#include <stdint.h>

namespace wire {

constexpr uint8_t kProtocolVersion = 1;
constexpr uint8_t kDelimiter = 0x00;
constexpr uint8_t kSensorCount = 12;
constexpr uint8_t kHeaderLen = 4;  // version, type, seq
constexpr uint8_t kCrcLen = 2;
constexpr uint8_t kMinPayloadLen = kHeaderLen + kCrcLen;
// A RANGE frame with all 12 sensors.
constexpr uint8_t kMaxPayloadLen = kHeaderLen + 10 + 2 * kSensorCount + kCrcLen;
// Below 254 bytes COBS adds exactly one byte; then the delimiter.
constexpr uint8_t kMaxEncodedLen = kMaxPayloadLen + 1;
constexpr uint8_t kMaxFrameLen = kMaxEncodedLen + 1;

static_assert(kMaxPayloadLen == 40, "payload layout of ipc-types/src/wire/mod.rs");

// The type byte; the high bit marks host -> firmware commands.
enum class MessageType : uint8_t {
  kRange = 0x01,
  kPong = 0x02,
  kAck = 0x03,
  kStatus = 0x04,
  kSetGroups = 0x81,
  kStart = 0x82,
  kStop = 0x83,
  kPing = 0x84,
  kGetStatus = 0x85,
};

// Exact payload lengths (header, body and CRC) of the fixed-size messages.
constexpr uint8_t kPongLen = 17;
constexpr uint8_t kAckLen = 10;
constexpr uint8_t kStatusLen = 30;
constexpr uint8_t kSetGroupsLen = 7;
constexpr uint8_t kBareCommandLen = 6;

// The payload length of a RANGE frame carrying `sensors` widths.
constexpr uint8_t range_payload_len(uint8_t sensors) {
  return static_cast<uint8_t>(16 + 2 * sensors);
}

// The frame length on the wire (COBS and delimiter) of a payload of `len` bytes.
constexpr uint8_t frame_len(uint8_t payload_len) {
  return static_cast<uint8_t>(payload_len + 2);
}

enum class AckResult : uint8_t {
  kOk = 0,
  kBadArgument = 1,
  kUnknownCommand = 2,
};

// RANGE: one group's pulse widths. width_us is indexed by sensor id - 1; only
// the sensors in present_mask go on the wire.
struct RangeFrame {
  uint16_t seq;
  uint32_t stamp_us;  // when the group was triggered
  uint8_t group;
  uint8_t groups;
  uint16_t present_mask;
  uint16_t valid_mask;
  uint16_t width_us[kSensorCount];
};

struct Pong {
  uint16_t seq;
  uint16_t ack_seq;
  uint32_t stamp_us;
  uint8_t major;
  uint8_t minor;
  uint8_t patch;
  uint8_t groups;
  bool running;
};

struct Ack {
  uint16_t seq;
  uint16_t ack_seq;
  uint8_t command;  // the raw type byte acknowledged
  AckResult result;
};

struct Status {
  uint16_t seq;
  uint16_t ack_seq;
  uint32_t stamp_us;
  uint8_t groups;
  bool running;
  uint32_t tx_dropped;
  uint32_t rx_overflows;
  uint32_t rx_rejects;
  uint32_t cycle_overruns;
};

// CRC-16/XMODEM of `len` bytes, as the trailer of every payload carries it.
uint16_t crc16_xmodem(const uint8_t* data, uint8_t len);

// COBS-encodes `len` (< 254) bytes into `out`, which must hold len + 1 bytes.
// Returns the encoded length; writes no delimiter.
uint8_t cobs_encode(const uint8_t* in, uint8_t len, uint8_t* out);

// Decodes COBS bytes (without the delimiter) into `out`. Returns the decoded
// length, or -1 if the bytes are not valid COBS or do not fit in `capacity`.
int16_t cobs_decode(const uint8_t* in, uint8_t len, uint8_t* out, uint8_t capacity);

// A payload under construction: header first, then the body, then finish().
class PayloadWriter {
 public:
  PayloadWriter(uint8_t type, uint16_t seq);
  void u8(uint8_t v);
  void u16(uint16_t v);
  void u32(uint32_t v);
  // Appends the CRC, COBS-encodes into `out` and adds the delimiter. Returns the
  // frame length, or 0 if the payload overflowed or `capacity` is too small.
  uint8_t finish(uint8_t* out, uint8_t capacity);

 private:
  uint8_t buf_[kMaxPayloadLen];
  uint8_t len_;
  bool overflow_;
};

// Each encoder writes one whole frame (COBS bytes and the 0x00) into `out` and
// returns its length, or 0 if it does not fit in `capacity` (kMaxFrameLen
// always fits) or a field cannot go on the wire (a RANGE frame with mask bits
// above sensor 12, valid not within present, or group >= groups).
uint8_t encode_range(const RangeFrame& frame, uint8_t* out, uint8_t capacity);
uint8_t encode_pong(const Pong& pong, uint8_t* out, uint8_t capacity);
uint8_t encode_ack(const Ack& ack, uint8_t* out, uint8_t capacity);
uint8_t encode_status(const Status& status, uint8_t* out, uint8_t capacity);
// A host command, for the host test and the simulator harness: any type byte,
// with `body_len` body bytes.
uint8_t encode_command(uint8_t type, uint16_t seq, const uint8_t* body, uint8_t body_len,
                       uint8_t* out, uint8_t capacity);

// A command frame that arrived intact.
struct Command {
  uint16_t seq;
  uint8_t type;    // raw; may be a type this firmware does not know
  uint8_t groups;  // the argument of SET_GROUPS, else 0
};

// Why a command frame was rejected, in the order the checks run (the same order
// as the Rust decoder).
enum class Reject : uint8_t {
  kNone = 0,
  kOverlong,  // more than kMaxEncodedLen bytes before the delimiter
  kCobs,
  kShort,     // payload below kMinPayloadLen
  kCrc,
  kVersion,
  kLength,    // wrong length for a known command type
};

enum class RxEvent : uint8_t {
  kNothing,   // the byte did not end a frame (or ended an empty one)
  kCommand,   // a command arrived intact; see the Command
  kRejected,  // a frame was dropped; see last_reject()
};

// Splits the host's byte stream at 0x00 and checks each frame. Feed it every
// received byte; it never blocks and holds at most one frame.
class CommandDecoder {
 public:
  CommandDecoder();
  RxEvent push(uint8_t byte, Command* out);
  Reject last_reject() const { return last_reject_; }

 private:
  enum class State : uint8_t {
    kCollecting,  // storing the bytes of a frame
    kDiscarding,  // the frame ran past the buffer; skip to the next 0x00
  };

  RxEvent finish_frame(Command* out);
  RxEvent reject(Reject why);

  State state_;
  uint8_t len_;
  Reject last_reject_;
  uint8_t buf_[kMaxEncodedLen];
};

}  // namespace wire

#endif  // HAPTICD_WIRE_CODEC_H
