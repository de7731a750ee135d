// serial_link.cpp - USART0 rings and their interrupt handlers; see serial_link.h.

#include "serial_link.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>

namespace {

static_assert((serial_link::kTxSize & (serial_link::kTxSize - 1)) == 0, "power of two");
static_assert((serial_link::kRxSize & (serial_link::kRxSize - 1)) == 0, "power of two");

constexpr uint8_t kTxMask = serial_link::kTxSize - 1;
constexpr uint8_t kRxMask = serial_link::kRxSize - 1;

// Single producer, single consumer: the main loop writes tx_head and reads
// rx_tail; the handlers write tx_tail and rx_head. One byte stays unused so
// head == tail means empty.
uint8_t g_tx[serial_link::kTxSize];
volatile uint8_t g_tx_head = 0;
volatile uint8_t g_tx_tail = 0;
uint8_t g_rx[serial_link::kRxSize];
volatile uint8_t g_rx_head = 0;
volatile uint8_t g_rx_tail = 0;

uint32_t g_tx_dropped = 0;  // main loop only
volatile uint32_t g_rx_overflows = 0;

}  // namespace

ISR(USART0_RX_vect) {
  const uint8_t status = UCSR0A;
  const uint8_t byte = UDR0;
  uint32_t lost = (status & _BV(DOR0)) ? 1 : 0;
  const uint8_t next = static_cast<uint8_t>((g_rx_head + 1) & kRxMask);
  if (next == g_rx_tail) {
    ++lost;
  } else {
    g_rx[g_rx_head] = byte;
    g_rx_head = next;
  }
  if (lost != 0) {
    g_rx_overflows = g_rx_overflows + lost;
  }
}

ISR(USART0_UDRE_vect) {
  const uint8_t tail = g_tx_tail;
  if (tail == g_tx_head) {
    UCSR0B = static_cast<uint8_t>(UCSR0B & ~_BV(UDRIE0));
    return;
  }
  UDR0 = g_tx[tail];
  g_tx_tail = static_cast<uint8_t>((tail + 1) & kTxMask);
}

namespace serial_link {

void begin(uint32_t baud) {
  const uint16_t divisor = static_cast<uint16_t>((F_CPU / 4 / baud - 1) / 2);
  UCSR0B = 0;
  UCSR0A = _BV(U2X0);
  UBRR0H = static_cast<uint8_t>(divisor >> 8);
  UBRR0L = static_cast<uint8_t>(divisor);
  UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);  // 8N1
  UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
}

uint8_t tx_free() {
  const uint8_t used = static_cast<uint8_t>((g_tx_head - g_tx_tail) & kTxMask);
  return static_cast<uint8_t>(kTxSize - 1 - used);
}

bool send_frame(const uint8_t* frame, uint8_t len, uint8_t keep_free) {
  if (static_cast<uint16_t>(len) + keep_free > tx_free()) {
    ++g_tx_dropped;
    return false;
  }
  uint8_t head = g_tx_head;
  for (uint8_t i = 0; i < len; ++i) {
    g_tx[head] = frame[i];
    head = static_cast<uint8_t>((head + 1) & kTxMask);
  }
  ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
    g_tx_head = head;
    UCSR0B = static_cast<uint8_t>(UCSR0B | _BV(UDRIE0));
  }
  return true;
}

int16_t read_byte() {
  const uint8_t tail = g_rx_tail;
  if (tail == g_rx_head) {
    return -1;
  }
  const uint8_t byte = g_rx[tail];
  g_rx_tail = static_cast<uint8_t>((tail + 1) & kRxMask);
  return byte;
}

void count_dropped() { ++g_tx_dropped; }

uint32_t tx_dropped() { return g_tx_dropped; }

uint32_t rx_overflows() {
  uint32_t n;
  ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { n = g_rx_overflows; }
  return n;
}

}  // namespace serial_link
