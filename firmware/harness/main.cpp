// main.cpp - the hapticd firmware harness: runs the firmware ELF on simavr's
// ATmega2560 with twelve simulated MB1000 sensors, and bridges USART0 to a
// trace, a file or a pseudo-terminal. See firmware/README.md.
//
//   harness FIRMWARE.elf [options]
//
//   --distances SPEC   what each sensor hears: all:ECHO,ID:ECHO,... where ECHO
//                      is inches (6-254), far, none (no pulse), open (no
//                      sensor) or us:WIDTH (raw, out of range allowed);
//                      default all:far
//   --startup-ms N     sensor start-up delay after power-up (250)
//   --cycle-ms N       sensor reading cycle (49)
//   --pw-delay-us N    from confirmed trigger to the rising PW edge (0)
//   --rx-float high|low  level of an RX line the Mega does not drive (high:
//                      the sensor's own pull-up; low: a board pull-down)
//   --run-ms N         stop after N ms of simulated time (default 2000; with
//                      --pty, 0 = until SIGINT or SIGTERM)
//   --script FILE      timed actions (see script.h); --at "TIME ACTION ..."
//                      adds one, and may repeat
//   --trace FILE       CSV of every RX, PW and UART event in simulated time
//   --uart FILE        the raw bytes the firmware sends
//   --pty              bridge USART0 to a pseudo-terminal and print the path of
//                      its slave end on stdout (the only thing on stdout)
//   --realtime | --fast  pace simulated time to the wall clock, or run as fast
//                      as possible (default: realtime with --pty, else fast)
//
// A summary goes to stderr at the end; simavr's own chatter goes to stderr too.

#include <signal.h>
#include <time.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "mb1000.h"
#include "mega2560_pcint.h"
#include "script.h"
#include "sim.h"
#include "sim_avr.h"
#include "sim_elf.h"
#include "uart_bridge.h"

namespace {

volatile sig_atomic_t g_stop = 0;

void on_signal(int) { g_stop = 1; }

struct Options {
  std::string elf;
  std::string distances = "all:far";
  harness::SensorTiming timing;
  int64_t run_ms = -1;
  std::vector<std::string> script_files;
  std::vector<std::string> at;
  std::string trace;
  std::string uart;
  bool pty = false;
  int realtime = -1;  // -1: default
};

[[noreturn]] void usage(const std::string& why) {
  std::fprintf(stderr, "harness: %s\nusage: harness FIRMWARE.elf [--distances SPEC] "
               "[--startup-ms N] [--cycle-ms N] [--pw-delay-us N] [--rx-float high|low] "
               "[--run-ms N] [--script FILE] [--at 'TIME ACTION'] [--trace FILE] "
               "[--uart FILE] [--pty] [--realtime|--fast]\n(see firmware/README.md)\n",
               why.c_str());
  std::exit(2);
}

uint64_t number(const std::string& flag, const std::string& v) {
  size_t used = 0;
  unsigned long long n = 0;
  try {
    n = std::stoull(v, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != v.size()) {
    usage(flag + " wants a whole number, not '" + v + "'");
  }
  return n;
}

Options parse_options(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) {
        usage(a + " needs a value");
      }
      return argv[++i];
    };
    if (a == "--distances") {
      o.distances = value();
    } else if (a == "--startup-ms") {
      o.timing.startup_ns = number(a, value()) * 1000000ull;
    } else if (a == "--cycle-ms") {
      o.timing.cycle_ns = number(a, value()) * 1000000ull;
    } else if (a == "--pw-delay-us") {
      o.timing.pw_delay_ns = number(a, value()) * 1000ull;
    } else if (a == "--rx-float") {
      const std::string v = value();
      if (v != "high" && v != "low") {
        usage("--rx-float is high or low");
      }
      o.timing.rx_floats_high = v == "high";
    } else if (a == "--run-ms") {
      o.run_ms = static_cast<int64_t>(number(a, value()));
    } else if (a == "--script") {
      o.script_files.push_back(value());
    } else if (a == "--at") {
      o.at.push_back(value());
    } else if (a == "--trace") {
      o.trace = value();
    } else if (a == "--uart") {
      o.uart = value();
    } else if (a == "--pty") {
      o.pty = true;
    } else if (a == "--realtime") {
      o.realtime = 1;
    } else if (a == "--fast") {
      o.realtime = 0;
    } else if (a == "-h" || a == "--help") {
      usage("help");
    } else if (!a.empty() && a[0] == '-') {
      usage("unknown option " + a);
    } else if (o.elf.empty()) {
      o.elf = a;
    } else {
      usage("one firmware ELF only");
    }
  }
  if (o.elf.empty()) {
    usage("no firmware ELF given");
  }
  if (o.run_ms < 0) {
    o.run_ms = o.pty ? 0 : 2000;
  }
  if (o.run_ms == 0 && !o.pty) {
    usage("--run-ms 0 (run forever) needs --pty");
  }
  if (o.realtime < 0) {
    o.realtime = o.pty ? 1 : 0;
  }
  return o;
}

void apply_distances(const std::string& spec, harness::SensorRing& ring) {
  std::stringstream items(spec);
  for (std::string item; std::getline(items, item, ',');) {
    const size_t colon = item.find(':');
    if (colon == std::string::npos) {
      throw std::runtime_error("--distances item '" + item + "' is not ID:ECHO");
    }
    const std::string who = item.substr(0, colon);
    const harness::Echo echo = harness::parse_echo(item.substr(colon + 1));
    if (who == "all") {
      for (int id = 1; id <= harness::SensorRing::kCount; ++id) {
        ring.set_echo(id, echo);
      }
    } else {
      size_t used = 0;
      int id = 0;
      try {
        id = std::stoi(who, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used == 0 || used != who.size()) {
        throw std::runtime_error("--distances item '" + item + "': bad sensor id");
      }
      ring.set_echo(id, echo);
    }
  }
}

uint64_t wall_ns() {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<uint64_t>(ts.tv_sec) * 1000000000ull + static_cast<uint64_t>(ts.tv_nsec);
}

// In fast mode a sleeping AVR skips to its next event instead of sleeping.
void no_sleep(avr_t*, avr_cycle_count_t) {}

int run(const Options& o, std::FILE* out) {
  static elf_firmware_t firmware;  // large; simavr keeps pointers into it
  std::memset(&firmware, 0, sizeof firmware);
  if (elf_read_firmware(o.elf.c_str(), &firmware) != 0) {
    std::fprintf(stderr, "harness: cannot read firmware %s\n", o.elf.c_str());
    return 1;
  }
  avr_t* avr = avr_make_mcu_by_name("atmega2560");
  if (avr == nullptr) {
    std::fprintf(stderr, "harness: this libsimavr has no atmega2560 core\n");
    return 1;
  }
  avr_init(avr);
  firmware.frequency = 16000000;  // the Mega's crystal
  avr_load_firmware(avr, &firmware);
  avr->frequency = firmware.frequency;
  avr->log = LOG_ERROR;
  if (!o.realtime) {
    avr->sleep = no_sleep;
  }
  const std::string pcint = harness::add_port_k_pcint(avr);
  if (!pcint.empty()) {
    std::fprintf(stderr, "harness: %s\n", pcint.c_str());
    return 1;
  }

  std::FILE* trace = nullptr;
  if (!o.trace.empty()) {
    trace = std::fopen(o.trace.c_str(), "w");
    if (trace == nullptr) {
      std::fprintf(stderr, "harness: cannot write %s\n", o.trace.c_str());
      return 1;
    }
    static char buf[1 << 16];
    std::setvbuf(trace, buf, _IOFBF, sizeof buf);
  }
  harness::Sim sim(avr, trace);
  harness::SensorRing sensors(sim, o.timing);
  harness::UartBridge uart(sim, 115200);
  harness::Script script(sim, uart, sensors);
  std::vector<harness::Action> actions;
  try {
    apply_distances(o.distances, sensors);
    for (const std::string& f : o.script_files) {
      const std::vector<harness::Action> more = harness::load_script(f);
      actions.insert(actions.end(), more.begin(), more.end());
    }
    for (size_t i = 0; i < o.at.size(); ++i) {
      harness::Action a;
      if (harness::parse_action(o.at[i], "--at #" + std::to_string(i + 1), &a)) {
        actions.push_back(a);
      }
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "harness: %s\n", e.what());
    return 2;
  }
  sensors.attach();
  uart.attach();
  script.schedule(actions);
  if (!o.uart.empty() && !uart.open_raw_output(o.uart)) {
    std::fprintf(stderr, "harness: cannot write %s\n", o.uart.c_str());
    return 1;
  }
  if (o.pty) {
    const std::string path = uart.open_pty();
    if (path.empty()) {
      std::fprintf(stderr, "harness: cannot open a pseudo-terminal\n");
      return 1;
    }
    std::fprintf(out, "%s\n", path.c_str());
    std::fflush(out);
  }

  const uint64_t end_cycle =
      o.run_ms > 0 ? sim.ns_to_cycles(static_cast<uint64_t>(o.run_ms) * 1000000ull) : 0;
  const uint64_t wall_start = wall_ns();
  int state = cpu_Running;
  uint32_t turns = 0;
  while (!g_stop) {
    state = avr_run(avr);
    if (state == cpu_Done || state == cpu_Crashed) {
      break;
    }
    if (end_cycle != 0 && avr->cycle >= end_cycle) {
      break;
    }
    if ((++turns & 0x3FF) == 0) {
      uart.poll_pty();
      if (o.realtime) {
        const uint64_t sim_ns = sim.now_ns();
        const uint64_t wall = wall_ns() - wall_start;
        if (sim_ns > wall + 1000000ull) {
          const uint64_t ahead = sim_ns - wall;
          struct timespec ts = {static_cast<time_t>(ahead / 1000000000ull),
                                static_cast<long>(ahead % 1000000000ull)};
          nanosleep(&ts, nullptr);
        }
      }
    }
  }
  const double wall_s = static_cast<double>(wall_ns() - wall_start) / 1e9;
  const double sim_s = static_cast<double>(sim.now_ns()) / 1e9;
  if (trace != nullptr) {
    std::fclose(trace);
  }
  std::fprintf(stderr,
               "harness: simulated %.3f s in %.3f s of wall time; firmware sent %llu bytes%s\n",
               sim_s, wall_s, static_cast<unsigned long long>(uart.bytes_out()),
               state == cpu_Crashed ? "; THE FIRMWARE CRASHED" : "");
  if (uart.pty_dropped() != 0) {
    std::fprintf(stderr, "harness: %llu bytes dropped: nobody read the pseudo-terminal\n",
                 static_cast<unsigned long long>(uart.pty_dropped()));
  }
  return state == cpu_Crashed ? 3 : 0;
}

}  // namespace

int main(int argc, char** argv) {
  const Options o = parse_options(argc, argv);
  // stdout carries only the pseudo-terminal path; simavr prints to stdout, so
  // its output is sent to stderr.
  const int out_fd = dup(STDOUT_FILENO);
  std::FILE* out = fdopen(out_fd, "w");
  dup2(STDERR_FILENO, STDOUT_FILENO);
  struct sigaction sa;
  std::memset(&sa, 0, sizeof sa);
  sa.sa_handler = on_signal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  signal(SIGPIPE, SIG_IGN);
  return run(o, out);
}
