// host_test.cpp - the firmware's wire codec and group logic, compiled natively
// with g++ and checked against the golden frames that the Rust codec test
// (ipc-types/tests/wire_golden.rs) pins too, so neither side can drift.
//
//   build/host_test ../ipc-types/tests/golden
//
// A failing golden check means the firmware and ipc-types disagree on the
// protocol: fix the firmware, or migrate the protocol on both sides.

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "sensors.h"
#include "wire_codec.h"

namespace {

int g_passed = 0;
int g_failed = 0;

void check(bool ok, const std::string& what) {
  if (ok) {
    ++g_passed;
  } else {
    ++g_failed;
    std::printf("FAIL: %s\n", what.c_str());
  }
}

using Bytes = std::vector<uint8_t>;

std::string hex(const Bytes& b) {
  std::string s;
  char buf[4];
  for (uint8_t v : b) {
    std::snprintf(buf, sizeof buf, "%02x ", v);
    s += buf;
  }
  return s;
}

// A golden file: '#' lines are comments, the rest is spaced hex.
Bytes load_golden(const std::string& dir, const std::string& name) {
  std::ifstream in(dir + "/" + name);
  if (!in) {
    std::printf("FAIL: cannot open %s/%s\n", dir.c_str(), name.c_str());
    std::exit(2);
  }
  Bytes out;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') {
      continue;
    }
    std::istringstream words(line);
    std::string word;
    while (words >> word) {
      out.push_back(static_cast<uint8_t>(std::stoul(word, nullptr, 16)));
    }
  }
  return out;
}

void check_bytes(const Bytes& got, const Bytes& want, const std::string& what) {
  check(got == want, what + "\n  got  " + hex(got) + "\n  want " + hex(want));
}

Bytes frame_of(uint8_t (*encode)(const void*, uint8_t*, uint8_t), const void* msg) {
  uint8_t buf[wire::kMaxFrameLen];
  const uint8_t n = encode(msg, buf, sizeof buf);
  return Bytes(buf, buf + n);
}

template <typename T, uint8_t (*F)(const T&, uint8_t*, uint8_t)>
uint8_t erase(const void* msg, uint8_t* out, uint8_t cap) {
  return F(*static_cast<const T*>(msg), out, cap);
}

Bytes command_frame(uint8_t type, uint16_t seq, const Bytes& body) {
  uint8_t buf[wire::kMaxFrameLen];
  const uint8_t n = wire::encode_command(type, seq, body.data(), static_cast<uint8_t>(body.size()),
                                         buf, sizeof buf);
  return Bytes(buf, buf + n);
}

// The golden RANGE frame of range_frame.hex (see wire_golden.rs).
wire::RangeFrame golden_range() {
  wire::RangeFrame f = {};
  f.seq = 0x1234;
  f.stamp_us = 0x89ABCDEF;
  f.group = 1;
  f.groups = 2;
  const uint8_t ids[] = {2, 4, 6, 8, 10, 12};
  const uint16_t widths[] = {882, 1470, 14700, 37338, 0, 2940};
  for (int i = 0; i < 6; ++i) {
    const uint16_t bit = static_cast<uint16_t>(1u << (ids[i] - 1));
    f.present_mask = static_cast<uint16_t>(f.present_mask | bit);
    if (ids[i] != 10) {
      f.valid_mask = static_cast<uint16_t>(f.valid_mask | bit);
    }
    f.width_us[ids[i] - 1] = widths[i];
  }
  return f;
}

void test_crc() {
  const uint8_t check_input[] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
  check(wire::crc16_xmodem(check_input, 9) == 0x31C3, "CRC-16/XMODEM check value 0x31C3");
  check(wire::crc16_xmodem(check_input, 0) == 0x0000, "CRC of nothing is 0");
}

void test_firmware_messages(const std::string& dir) {
  const wire::RangeFrame range = golden_range();
  check_bytes(frame_of(erase<wire::RangeFrame, wire::encode_range>, &range),
              load_golden(dir, "range_frame.hex"), "RANGE encodes to range_frame.hex");

  wire::Pong pong = {0x1235, 0x0042, 0x01020304, 1, 2, 3, 2, true};
  check_bytes(frame_of(erase<wire::Pong, wire::encode_pong>, &pong), load_golden(dir, "pong.hex"),
              "PONG encodes to pong.hex");

  wire::Ack ack = {0x1236, 0x0043, 0x81, wire::AckResult::kBadArgument};
  check_bytes(frame_of(erase<wire::Ack, wire::encode_ack>, &ack), load_golden(dir, "ack.hex"),
              "ACK encodes to ack.hex");

  wire::Status status = {0x1237, 0x0044, 0xDEADBEEF, 12, false, 1, 0x100, 0x10000, 0x1000000};
  check_bytes(frame_of(erase<wire::Status, wire::encode_status>, &status),
              load_golden(dir, "status.hex"), "STATUS encodes to status.hex");
}

struct GoldenCommand {
  const char* file;
  uint8_t type;
  uint16_t seq;
  Bytes body;
};

std::vector<GoldenCommand> golden_commands() {
  return {
      {"set_groups.hex", 0x81, 0x0042, {3}},
      {"start.hex", 0x82, 0x0043, {}},
      {"stop.hex", 0x83, 0x0044, {}},
      {"ping.hex", 0x84, 0x0045, {}},
      {"get_status.hex", 0x85, 0x0046, {}},
  };
}

// Feeds a byte string; returns the events it produced, in order.
struct Fed {
  std::vector<wire::RxEvent> events;
  std::vector<wire::Command> commands;
  std::vector<wire::Reject> rejects;
};

Fed feed(wire::CommandDecoder& d, const Bytes& bytes) {
  Fed out;
  for (uint8_t b : bytes) {
    wire::Command c = {0, 0, 0};
    const wire::RxEvent e = d.push(b, &c);
    if (e == wire::RxEvent::kNothing) {
      continue;
    }
    out.events.push_back(e);
    if (e == wire::RxEvent::kCommand) {
      out.commands.push_back(c);
    } else {
      out.rejects.push_back(d.last_reject());
    }
  }
  return out;
}

void test_commands(const std::string& dir) {
  for (const GoldenCommand& g : golden_commands()) {
    const Bytes golden = load_golden(dir, g.file);
    check_bytes(command_frame(g.type, g.seq, g.body), golden,
                std::string("command encodes to ") + g.file);

    wire::CommandDecoder d;
    const Fed fed = feed(d, golden);
    const bool one = fed.commands.size() == 1 && fed.rejects.empty();
    check(one, std::string("decoder accepts ") + g.file);
    if (one) {
      const wire::Command& c = fed.commands[0];
      check(c.seq == g.seq && c.type == g.type &&
                c.groups == (g.type == 0x81 ? g.body[0] : 0),
            std::string("decoder reads the fields of ") + g.file);
    }
  }
}

// Encodes a payload given in full (header, body), appending its CRC, then COBS.
Bytes raw_frame(const Bytes& payload_without_crc, bool corrupt_crc = false) {
  Bytes p = payload_without_crc;
  uint16_t crc = wire::crc16_xmodem(p.data(), static_cast<uint8_t>(p.size()));
  if (corrupt_crc) {
    crc = static_cast<uint16_t>(crc ^ 0x0100);
  }
  p.push_back(static_cast<uint8_t>(crc));
  p.push_back(static_cast<uint8_t>(crc >> 8));
  Bytes out(p.size() + 2);
  const uint8_t n = wire::cobs_encode(p.data(), static_cast<uint8_t>(p.size()), out.data());
  out.resize(n);
  out.push_back(0);
  return out;
}

void expect_reject(const Bytes& bytes, wire::Reject want, const std::string& what) {
  wire::CommandDecoder d;
  const Fed fed = feed(d, bytes);
  check(fed.commands.empty() && fed.rejects.size() == 1 && fed.rejects[0] == want,
        "decoder rejects " + what);
}

void test_rejects() {
  expect_reject(raw_frame({1, 0x84, 5, 0}, true), wire::Reject::kCrc, "a bad CRC");
  expect_reject(raw_frame({2, 0x84, 5, 0}), wire::Reject::kVersion, "version 2");
  expect_reject(raw_frame({1, 0x81, 5, 0, 3, 0}), wire::Reject::kLength, "SET_GROUPS with 2 bytes");
  expect_reject(raw_frame({1, 0x81, 5, 0}), wire::Reject::kLength, "SET_GROUPS without argument");
  expect_reject(raw_frame({1, 0x82, 5, 0, 9}), wire::Reject::kLength, "START with a body");
  expect_reject({0x03, 0x01, 0x84, 0x00}, wire::Reject::kShort, "a 2-byte payload");
  expect_reject({0x05, 0x01, 0x84, 0x00}, wire::Reject::kCobs, "a COBS code past the end");

  // Overlong: the decoder skips to the next delimiter and then works again.
  Bytes noise(60, 0x55);
  noise.push_back(0);
  const Bytes ping = raw_frame({1, 0x84, 7, 0});
  Bytes stream = noise;
  stream.insert(stream.end(), ping.begin(), ping.end());
  wire::CommandDecoder d;
  const Fed fed = feed(d, stream);
  check(fed.rejects.size() == 1 && fed.rejects[0] == wire::Reject::kOverlong &&
            fed.commands.size() == 1 && fed.commands[0].seq == 7,
        "decoder rejects an overlong frame and resynchronises at the next 0x00");

  // Empty frames (0x00 0x00) are no frames at all.
  wire::CommandDecoder e;
  check(feed(e, {0, 0, 0}).events.empty(), "decoder ignores empty frames");

  // A type the firmware does not know arrives intact; it gets an UnknownCommand ACK.
  wire::CommandDecoder u;
  const Fed unknown = feed(u, raw_frame({1, 0x86, 9, 0, 1, 2, 3}));
  check(unknown.commands.size() == 1 && unknown.commands[0].type == 0x86 &&
            unknown.commands[0].seq == 9,
        "decoder passes an intact unknown type through");
}

void test_encoder_refuses_bad_fields() {
  uint8_t buf[wire::kMaxFrameLen];
  wire::RangeFrame f = golden_range();
  f.valid_mask = static_cast<uint16_t>(f.valid_mask | 1);  // sensor 1 not present
  check(wire::encode_range(f, buf, sizeof buf) == 0, "RANGE with valid outside present");
  f = golden_range();
  f.group = 2;
  check(wire::encode_range(f, buf, sizeof buf) == 0, "RANGE with group >= groups");
  f = golden_range();
  f.present_mask = static_cast<uint16_t>(f.present_mask | 0x1000);
  check(wire::encode_range(f, buf, sizeof buf) == 0, "RANGE with a 13th sensor");
  f = golden_range();
  check(wire::encode_range(f, buf, 10) == 0, "RANGE into a short buffer");

  // Twelve widths of 0xFFFF: the longest frame fits kMaxFrameLen exactly.
  wire::RangeFrame full = {};
  full.groups = 1;
  full.present_mask = sensors::kAllMask;
  full.valid_mask = sensors::kAllMask;
  for (uint16_t& w : full.width_us) {
    w = 0xFFFF;
  }
  check(wire::encode_range(full, buf, sizeof buf) == wire::kMaxFrameLen,
        "a full RANGE frame is kMaxFrameLen bytes");
}

void test_groups() {
  // SPEC section 3, group column for sensors 1..12.
  const char spec_groups[] = "ABABABABABAB";
  for (uint8_t s = 1; s <= 12; ++s) {
    const uint8_t g = spec_groups[s - 1] == 'A' ? 0 : 1;
    check((sensors::group_mask(2, g) >> (s - 1)) & 1, "2-group split matches SPEC section 3");
  }
  for (uint8_t n = 0; n <= 13; ++n) {
    const bool supported = n == 1 || n == 2 || n == 3 || n == 4 || n == 6 || n == 12;
    check(sensors::is_supported_group_count(n) == supported, "supported group counts");
    if (!supported) {
      check(sensors::group_mask(n, 0) == 0, "no mask for an unsupported count");
      continue;
    }
    uint16_t all = 0;
    for (uint8_t g = 0; g < n; ++g) {
      const uint16_t m = sensors::group_mask(n, g);
      check((all & m) == 0, "groups are disjoint");
      all = static_cast<uint16_t>(all | m);
      int count = 0;
      for (uint8_t s = 1; s <= 12; ++s) {
        const bool in = (m >> (s - 1)) & 1;
        check(in == ((s - 1) % n == g), "sensor s is in group (s-1) mod N");
        count += in;
      }
      check(count == 12 / n, "every group has 12/N sensors");
    }
    check(all == sensors::kAllMask, "groups cover the ring");
    check(sensors::group_mask(n, n) == 0, "no group past the count");
  }
}

void test_classify() {
  const uint16_t lo = 735;
  const uint16_t hi = 38000;
  auto r = sensors::classify(false, false, 0, 0, lo, hi);
  check(r.width_us == 0 && !r.valid, "no pulse: width 0, invalid");
  r = sensors::classify(true, false, 100, 0, lo, hi);
  check(r.width_us == 0 && !r.valid, "pulse that never ended: width 0, invalid");
  r = sensors::classify(true, true, 1000, 1000 + 2 * 882, lo, hi);
  check(r.width_us == 882 && r.valid, "6 in is valid");
  r = sensors::classify(true, true, 1000, 1000 + 2 * 37338, lo, hi);
  check(r.width_us == 37338 && r.valid, "254 in is valid");
  r = sensors::classify(true, true, 1000, 1000 + 2 * 37500, lo, hi);
  check(r.width_us == 37500 && r.valid, "37.5 ms (no target) is valid");
  r = sensors::classify(true, true, 1000, 1000 + 2 * 300, lo, hi);
  check(r.width_us == 300 && !r.valid, "300 us is too short");
  r = sensors::classify(true, true, 1000, 1000 + 2 * 45000, lo, hi);
  check(r.width_us == 45000 && !r.valid, "45 ms is too long");
  r = sensors::classify(true, true, 0, 2 * 70000, lo, hi);
  check(r.width_us == 0xFFFF && !r.valid, "widths above 16 bits saturate");
  r = sensors::classify(true, true, 0xFFFFFF00u, 0xFFFFFF00u + 2 * 1470, lo, hi);
  check(r.width_us == 1470 && r.valid, "the tick counter may wrap inside a pulse");
  r = sensors::classify(true, true, 10, 10 + 2 * 1470 + 1, lo, hi);
  check(r.width_us == 1471, "half microseconds round up");
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::printf("usage: %s GOLDEN_DIR\n", argv[0]);
    return 2;
  }
  const std::string dir = argv[1];
  test_crc();
  test_firmware_messages(dir);
  test_commands(dir);
  test_rejects();
  test_encoder_refuses_bad_fields();
  test_groups();
  test_classify();
  std::printf("host_test: %d passed, %d failed\n", g_passed, g_failed);
  return g_failed == 0 ? 0 : 1;
}
