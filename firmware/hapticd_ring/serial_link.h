// serial_link.h - USART0 with interrupt-driven receive and transmit rings.
//
// Frames are queued whole or not at all: when the transmit ring lacks room the
// frame is dropped and counted (tx_dropped), never sent in part and never
// waited for. Received bytes that find the receive ring full, and bytes the
// USART itself overran, are counted too (rx_overflows).

#ifndef HAPTICD_SERIAL_LINK_H
#define HAPTICD_SERIAL_LINK_H

#include <stdint.h>

namespace serial_link {

// Sizes of the rings (powers of two). The transmit ring holds three full RANGE
// frames; at 115200 baud one frame of 12 widths takes about 3.6 ms to send.
constexpr uint8_t kTxSize = 128;
constexpr uint8_t kRxSize = 64;

// 8N1 at `baud`, with the Arduino core's divisor (U2X; 115200 -> 117647, +2.1 %).
void begin(uint32_t baud);

// Room in the transmit ring, in bytes.
uint8_t tx_free();

// Queues `len` bytes if at least `len + keep_free` bytes are free; else drops
// them, counts one dropped frame and returns false.
bool send_frame(const uint8_t* frame, uint8_t len, uint8_t keep_free);

// The next received byte, or -1 if none is waiting.
int16_t read_byte();

// Counts a frame dropped before it reached the ring.
void count_dropped();

uint32_t tx_dropped();
uint32_t rx_overflows();

}  // namespace serial_link

#endif  // HAPTICD_SERIAL_LINK_H
