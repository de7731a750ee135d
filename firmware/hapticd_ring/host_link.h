// host_link.h - reads the host's command frames from the serial link and
// answers each intact one with exactly one reply (see "Commands and replies"
// in ipc-types/src/wire/mod.rs).

#ifndef HAPTICD_HOST_LINK_H
#define HAPTICD_HOST_LINK_H

#include <stdint.h>

namespace host_link {

// Handles the bytes received since the last call (at most a few per call, so
// the firing cycle is never held up).
void poll();

// Command frames dropped as corrupt: overlong, COBS, length, CRC or version.
uint32_t rx_rejects();

}  // namespace host_link

#endif  // HAPTICD_HOST_LINK_H
