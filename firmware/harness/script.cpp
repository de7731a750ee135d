// script.cpp - parsing and running timed actions; see script.h.

#include "script.h"

#include <fstream>
#include <sstream>
#include <stdexcept>

#include "wire_codec.h"

namespace harness {

namespace {

uint8_t parse_byte(const std::string& text, const std::string& source) {
  size_t used = 0;
  unsigned long v = 0;
  try {
    v = std::stoul(text, &used, 16);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != text.size() || v > 0xFF) {
    throw std::runtime_error(source + ": '" + text + "' is not a hex byte");
  }
  return static_cast<uint8_t>(v);
}

std::vector<uint8_t> parse_bytes(const std::vector<std::string>& args, size_t from,
                                 const std::string& source) {
  std::vector<uint8_t> out;
  for (size_t i = from; i < args.size(); ++i) {
    out.push_back(parse_byte(args[i], source));
  }
  return out;
}

void want_args(const Action& a, size_t n) {
  if (a.args.size() != n) {
    throw std::runtime_error(a.source + ": " + a.verb + " takes " + std::to_string(n) +
                             " argument(s)");
  }
}

}  // namespace

uint64_t parse_time_ns(const std::string& text) {
  std::string t = text.rfind("t=", 0) == 0 ? text.substr(2) : text;
  static const struct {
    const char* suffix;
    double ns;
  } units[] = {{"ns", 1.0}, {"us", 1e3}, {"ms", 1e6}, {"s", 1e9}};
  for (const auto& u : units) {
    const std::string suffix = u.suffix;
    if (t.size() > suffix.size() && t.compare(t.size() - suffix.size(), suffix.size(), suffix) == 0) {
      const std::string number = t.substr(0, t.size() - suffix.size());
      size_t used = 0;
      double v = -1.0;
      try {
        v = std::stod(number, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used == number.size() && v >= 0.0) {
        return static_cast<uint64_t>(v * u.ns + 0.5);
      }
      break;
    }
  }
  throw std::runtime_error("bad time '" + text + "' (want e.g. 500ms, 1.5s, 250us)");
}

bool parse_action(const std::string& line, const std::string& source, Action* out) {
  const std::string code = line.substr(0, line.find('#'));
  std::istringstream words(code);
  std::vector<std::string> w;
  for (std::string s; words >> s;) {
    w.push_back(s);
  }
  if (w.empty()) {
    return false;
  }
  if (w.size() < 2) {
    throw std::runtime_error(source + ": want TIME ACTION [ARGS]");
  }
  Action a;
  a.source = source;
  try {
    a.at_ns = parse_time_ns(w[0]);
  } catch (const std::runtime_error& e) {
    throw std::runtime_error(source + ": " + e.what());
  }
  a.verb = w[1];
  a.args.assign(w.begin() + 2, w.end());
  if (!a.args.empty() && a.args.back().size() > 1 && a.args.back()[0] == 'x') {
    const std::string n = a.args.back().substr(1);
    if (n.find_first_not_of("0123456789") == std::string::npos) {
      a.repeat = std::stoi(n);
      a.args.pop_back();
    }
  }
  // Check the arguments now, so a bad script fails before the run starts.
  if (a.verb == "set-groups") {
    want_args(a, 1);
    std::stoi(a.args[0]);
  } else if (a.verb == "start" || a.verb == "stop" || a.verb == "ping" || a.verb == "get-status") {
    want_args(a, 0);
  } else if (a.verb == "command") {
    if (a.args.empty()) {
      throw std::runtime_error(source + ": command takes TYPE [BYTE...]");
    }
    parse_bytes(a.args, 0, source);
    if (a.args.size() - 1 > wire::kMaxPayloadLen - wire::kMinPayloadLen) {
      throw std::runtime_error(source + ": a command body holds at most " +
                               std::to_string(wire::kMaxPayloadLen - wire::kMinPayloadLen) +
                               " bytes");
    }
  } else if (a.verb == "bytes") {
    parse_bytes(a.args, 0, source);
  } else if (a.verb == "distance") {
    want_args(a, 2);
    parse_echo(a.args[1]);
  } else {
    throw std::runtime_error(source + ": unknown action '" + a.verb + "'");
  }
  *out = a;
  return true;
}

std::vector<Action> load_script(const std::string& path) {
  std::ifstream in(path);
  if (!in) {
    throw std::runtime_error("cannot open script " + path);
  }
  std::vector<Action> out;
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) {
    Action a;
    if (parse_action(line, path + ":" + std::to_string(n), &a)) {
      out.push_back(a);
    }
  }
  return out;
}

Script::Script(Sim& sim, UartBridge& uart, SensorRing& sensors)
    : sim_(sim), uart_(uart), sensors_(sensors), seq_(0) {}

void Script::schedule(const std::vector<Action>& actions) {
  for (const Action& a : actions) {
    sim_.at_cycle(sim_.ns_to_cycles(a.at_ns), [this, a] {
      for (int i = 0; i < a.repeat; ++i) {
        run(a);
      }
    });
  }
}

void Script::run(const Action& a) {
  using wire::MessageType;
  if (a.verb == "set-groups") {
    const uint8_t n = static_cast<uint8_t>(std::stoi(a.args[0]));
    send_command(static_cast<uint8_t>(MessageType::kSetGroups), {n}, "set-groups " + a.args[0]);
  } else if (a.verb == "start") {
    send_command(static_cast<uint8_t>(MessageType::kStart), {}, a.verb);
  } else if (a.verb == "stop") {
    send_command(static_cast<uint8_t>(MessageType::kStop), {}, a.verb);
  } else if (a.verb == "ping") {
    send_command(static_cast<uint8_t>(MessageType::kPing), {}, a.verb);
  } else if (a.verb == "get-status") {
    send_command(static_cast<uint8_t>(MessageType::kGetStatus), {}, a.verb);
  } else if (a.verb == "command") {
    const std::vector<uint8_t> all = parse_bytes(a.args, 0, a.source);
    send_command(all[0], std::vector<uint8_t>(all.begin() + 1, all.end()), "command " + a.args[0]);
  } else if (a.verb == "bytes") {
    sim_.trace("cmd", 0, "bytes");
    uart_.send(parse_bytes(a.args, 0, a.source));
  } else if (a.verb == "distance") {
    const int id = std::stoi(a.args[0]);
    sensors_.set_echo(id, parse_echo(a.args[1]));
    sim_.trace("distance", id, a.args[1]);
  }
}

void Script::send_command(uint8_t type, const std::vector<uint8_t>& body, const std::string& name) {
  uint8_t frame[wire::kMaxFrameLen];
  const uint8_t n = wire::encode_command(type, seq_, body.data(), static_cast<uint8_t>(body.size()),
                                         frame, sizeof frame);
  sim_.trace("cmd", 0, name + " seq=" + std::to_string(seq_));
  ++seq_;
  uart_.send(std::vector<uint8_t>(frame, frame + n));
}

}  // namespace harness
