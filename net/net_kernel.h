/* net_kernel: what must agree between two machines for their tiles to agree
 * bit for bit (DESIGN §5): the tracing code's version, the tile blob's
 * format, Embree's version, the floating-point build flags, the ISA Embree
 * runs, and the hash of one fixed test tile traced at that ISA here. */
#ifndef MIRAGE_NET_KERNEL_H
#define MIRAGE_NET_KERNEL_H

#include "net_proto.h"

/* Bump whenever vob_trace, trc or ray change what a tile holds. */
#define NET_TRACE_VERSION 1u

/* This machine's fingerprint at isa (ray_isa_supported). Traces the test
 * tile (a few milliseconds); any thread. 0, or CORE_EEMBREE with one line. */
int net_kernel_local(const char *isa, net_kernel *out, char *err, size_t err_size);
/* Whether a peer's fingerprint matches ours: 0, or CORE_EINVAL with what
 * differs ("test tile 9f.. here, 3c.. at the worker"). */
int net_kernel_compare(const net_kernel *mine, const net_kernel *theirs, char *err, size_t err_size);

#endif
