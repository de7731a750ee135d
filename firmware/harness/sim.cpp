// sim.cpp - simulated time, the event queue and the trace; see sim.h.

#include "sim.h"

#include <utility>

#include "sim_cycle_timers.h"

namespace harness {

Sim::Sim(avr_t* avr, std::FILE* trace) : avr_(avr), trace_(trace), dispatching_(false), armed_(0) {
  if (trace_ != nullptr) {
    std::fputs("t_ns,event,sensor,value\n", trace_);
  }
}

uint64_t Sim::ns_to_cycles(uint64_t ns) const {
  const uint64_t f = avr_->frequency;
  return ns / 1000000000ull * f + ns % 1000000000ull * f / 1000000000ull;
}

uint64_t Sim::cycles_to_ns(uint64_t cycles) const {
  const uint64_t f = avr_->frequency;
  return cycles / f * 1000000000ull + cycles % f * 1000000000ull / f;
}

void Sim::at_cycle(uint64_t cycle, std::function<void()> fn) {
  queue_.emplace(cycle, std::move(fn));
  if (!dispatching_ && (armed_ == 0 || cycle < armed_)) {
    arm(cycle);
  }
}

void Sim::arm(uint64_t cycle) {
  armed_ = cycle;
  const uint64_t now = avr_->cycle;
  avr_cycle_timer_register(avr_, cycle > now ? cycle - now : 0, &Sim::on_timer, this);
}

avr_cycle_count_t Sim::on_timer(avr_t* avr, avr_cycle_count_t, void* param) {
  Sim* self = static_cast<Sim*>(param);
  self->dispatching_ = true;
  while (!self->queue_.empty() && self->queue_.begin()->first <= avr->cycle) {
    auto due = self->queue_.begin();
    std::function<void()> fn = std::move(due->second);
    self->queue_.erase(due);
    fn();
  }
  self->dispatching_ = false;
  if (self->queue_.empty()) {
    self->armed_ = 0;
    return 0;
  }
  // simavr re-arms this timer at the absolute cycle returned.
  self->armed_ = self->queue_.begin()->first;
  return self->armed_;
}

void Sim::trace(const char* event, int sensor, const std::string& value) {
  if (trace_ == nullptr) {
    return;
  }
  if (sensor > 0) {
    std::fprintf(trace_, "%llu,%s,%d,%s\n", static_cast<unsigned long long>(now_ns()), event,
                 sensor, value.c_str());
  } else {
    std::fprintf(trace_, "%llu,%s,,%s\n", static_cast<unsigned long long>(now_ns()), event,
                 value.c_str());
  }
}

}  // namespace harness
