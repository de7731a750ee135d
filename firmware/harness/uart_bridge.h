// uart_bridge.h - the far end of the simulated Mega's USART0: records what the
// firmware sends (trace, raw file, pseudo-terminal) and feeds it host bytes
// (scripted commands, pseudo-terminal input) at the line rate of 115200 8N1.

#ifndef HAPTICD_HARNESS_UART_BRIDGE_H
#define HAPTICD_HARNESS_UART_BRIDGE_H

#include <cstdint>
#include <cstdio>
#include <deque>
#include <string>
#include <vector>

#include "sim.h"

namespace harness {

class UartBridge {
 public:
  UartBridge(Sim& sim, uint32_t baud);
  ~UartBridge();

  // Hooks USART0 and turns off simavr's console echo and poll sleeping.
  void attach();

  // Also writes every byte the firmware sends to `path`.
  bool open_raw_output(const std::string& path);

  // Opens a pseudo-terminal whose slave end the host (hapticd) opens as its
  // serial port. Returns the slave's path, or "" on failure.
  std::string open_pty();

  // Queues bytes for the firmware; they go out one byte time apart.
  void send(const std::vector<uint8_t>& bytes);

  // Moves what the host wrote into the pseudo-terminal into the send queue.
  void poll_pty();

  uint64_t bytes_out() const { return bytes_out_; }
  uint64_t pty_dropped() const { return pty_dropped_; }

 private:
  static void on_output(struct avr_irq_t* irq, uint32_t value, void* param);
  static void on_xon(struct avr_irq_t* irq, uint32_t value, void* param);
  static void on_xoff(struct avr_irq_t* irq, uint32_t value, void* param);
  void pump();

  Sim& sim_;
  uint64_t byte_ns_;
  struct avr_irq_t* input_;
  std::deque<uint8_t> pending_;
  bool pumping_;
  bool xoff_;
  std::FILE* raw_;
  int pty_master_;
  int pty_slave_;
  uint64_t bytes_out_;
  uint64_t pty_dropped_;
};

}  // namespace harness

#endif  // HAPTICD_HARNESS_UART_BRIDGE_H
