// uart_bridge.cpp - USART0 to trace, file and pseudo-terminal; see uart_bridge.h.

#include "uart_bridge.h"

#include <fcntl.h>
#include <pty.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>

#include "avr_uart.h"
#include "sim_io.h"

namespace harness {

UartBridge::UartBridge(Sim& sim, uint32_t baud)
    : sim_(sim),
      byte_ns_(10ull * 1000000000ull / baud),  // start, 8 data, stop
      input_(nullptr),
      pending_(),
      pumping_(false),
      xoff_(false),
      raw_(nullptr),
      pty_master_(-1),
      pty_slave_(-1),
      bytes_out_(0),
      pty_dropped_(0) {}

UartBridge::~UartBridge() {
  if (raw_ != nullptr) {
    std::fclose(raw_);
  }
  if (pty_master_ >= 0) {
    close(pty_master_);
  }
  if (pty_slave_ >= 0) {
    close(pty_slave_);
  }
}

void UartBridge::attach() {
  avr_t* avr = sim_.avr();
  uint32_t flags = 0;
  avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
  flags &= ~(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POLL_SLEEP);
  avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
  input_ = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                          &on_output, this);
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON),
                          &on_xon, this);
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF),
                          &on_xoff, this);
}

bool UartBridge::open_raw_output(const std::string& path) {
  raw_ = std::fopen(path.c_str(), "wb");
  return raw_ != nullptr;
}

std::string UartBridge::open_pty() {
  char name[256] = {0};
  if (openpty(&pty_master_, &pty_slave_, name, nullptr, nullptr) != 0) {
    return "";
  }
  // Raw bytes both ways, whatever the host sets later. The harness keeps the
  // slave open too, so the master never reports a hang-up while no host has it
  // open (the bytes then queue in the pseudo-terminal, as on a real port).
  struct termios tio;
  if (tcgetattr(pty_slave_, &tio) == 0) {
    cfmakeraw(&tio);
    tcsetattr(pty_slave_, TCSANOW, &tio);
  }
  fcntl(pty_master_, F_SETFL, fcntl(pty_master_, F_GETFL) | O_NONBLOCK);
  return name;
}

void UartBridge::send(const std::vector<uint8_t>& bytes) {
  pending_.insert(pending_.end(), bytes.begin(), bytes.end());
  if (!pumping_) {
    pumping_ = true;
    sim_.after_ns(0, [this] { pump(); });
  }
}

void UartBridge::poll_pty() {
  if (pty_master_ < 0) {
    return;
  }
  uint8_t buf[256];
  for (;;) {
    const ssize_t n = read(pty_master_, buf, sizeof buf);
    if (n <= 0) {
      return;
    }
    send(std::vector<uint8_t>(buf, buf + n));
  }
}

void UartBridge::pump() {
  if (pending_.empty()) {
    pumping_ = false;
    return;
  }
  if (!xoff_) {
    const uint8_t byte = pending_.front();
    pending_.pop_front();
    char hex[8];
    std::snprintf(hex, sizeof hex, "0x%02x", byte);
    sim_.trace("uart_in", 0, hex);
    avr_raise_irq(input_, byte);
  }
  // One byte time later: the next byte, or a retry if the USART was full.
  sim_.after_ns(byte_ns_, [this] { pump(); });
}

void UartBridge::on_output(struct avr_irq_t*, uint32_t value, void* param) {
  UartBridge* self = static_cast<UartBridge*>(param);
  const uint8_t byte = static_cast<uint8_t>(value);
  ++self->bytes_out_;
  char hex[8];
  std::snprintf(hex, sizeof hex, "0x%02x", byte);
  self->sim_.trace("uart_out", 0, hex);
  if (self->raw_ != nullptr) {
    std::fputc(byte, self->raw_);
  }
  if (self->pty_master_ >= 0 && write(self->pty_master_, &byte, 1) != 1) {
    ++self->pty_dropped_;  // the host is not reading and the queue is full
  }
}

void UartBridge::on_xon(struct avr_irq_t*, uint32_t value, void* param) {
  if (value != 0) {
    static_cast<UartBridge*>(param)->xoff_ = false;
  }
}

void UartBridge::on_xoff(struct avr_irq_t*, uint32_t value, void* param) {
  static_cast<UartBridge*>(param)->xoff_ = value != 0;
}

}  // namespace harness
