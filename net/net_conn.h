/* net_conn: one TCP connection on a libuv loop, in frames (net_proto.h),
 * plain through the handshake and sealed after it (net_auth.h). Shared by
 * the engine's client and the worker daemon. Loop thread only.
 *
 * Reading reassembles frames in one buffer per connection that never holds
 * more than one frame (NET_MAX_FRAME; NET_MAX_PLAIN_FRAME until the
 * handshake ends, so that a peer without the key makes neither side buffer
 * more than a handshake needs) and what came after it: a length out of
 * bounds, a frame that does not open (forged, reordered) or a header of
 * another magic closes the connection with the reason. The owner's
 * on_frame may close it; on_close runs once, after libuv let go of it, and
 * is where the owner frees it.
 *
 * Writing queues (queued counts the bytes libuv holds, not yet written):
 * an owner that sets queue_high stops reading the peer while more than that
 * is queued, and reads again once writes bring it below queue_low (a peer
 * that does not read what it asked for cannot have it ask for more); past
 * queue_max the connection is closed at once, what was queued dropped. */
#ifndef MIRAGE_NET_CONN_H
#define MIRAGE_NET_CONN_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include <uv.h>

#include "net_auth.h"
#include "net_proto.h"

typedef struct net_conn net_conn;
typedef void (*net_frame_fn)(net_conn *c, const net_header *h, const uint8_t *payload, size_t n,
                             const uint8_t *body, size_t body_len);
typedef void (*net_close_fn)(net_conn *c);
/* Reading stopped (paused) or started again for the queue's sake. */
typedef void (*net_flow_fn)(net_conn *c, bool paused);

struct net_conn {
    uv_tcp_t tcp;                  /* tcp.data is the connection */
    uv_shutdown_t shutdown;        /* closing: what was sent goes out first */
    char peer[64];                 /* "address:port", for every log line */
    net_frame_fn on_frame;
    net_close_fn on_close;
    void *user;
    uint8_t *rbuf;
    size_t rlen, rcap;
    uint8_t *plain;                /* a sealed frame opened */
    size_t plain_cap;
    bool secure;                   /* frames are sealed from now on */
    net_stream stream;
    bool closing;
    char why[256];                 /* why it closed (the first reason given) */
    uint64_t bytes_in, bytes_out;  /* on the wire */
    size_t queued;                 /* bytes handed to libuv, not yet written */
    size_t queue_high, queue_low;  /* reading pauses above high, resumes below low (0: never pauses) */
    size_t queue_max;              /* closed at once past this (0: no bound) */
    bool paused;                   /* reading stopped until the queue drains */
    net_flow_fn on_flow;           /* may be NULL */
    uint64_t heard_ns, wrote_ns;   /* core_time_ns of the last frame read, the last write done */
};

/* Sets up c on loop (tcp initialised, not connected); c is the caller's. */
void net_conn_init(net_conn *c, uv_loop_t *loop, net_frame_fn on_frame, net_close_fn on_close, void *user);
/* Starts reading (after connect or accept), TCP_NODELAY on, peer named. */
int net_conn_start(net_conn *c);
/* Sends one frame of payload n bytes (sealed when secure). Returns 0, or
 * CORE_ECLOSED when the connection is closing. */
int net_conn_send(net_conn *c, uint16_t type, uint64_t id, const uint8_t *payload, size_t n);
/* A frame whose payload the caller writes in place: *w spans max bytes of
 * it; net_conn_finish sends what was written (CORE_ERANGE if it overflowed). */
uint8_t *net_conn_begin(net_conn *c, size_t max, net_writer *w);
int net_conn_finish(net_conn *c, uint8_t *frame, const net_writer *w, uint16_t type, uint64_t id);
/* A plain ERROR or BYE frame (text), sealed when secure. */
void net_conn_send_text(net_conn *c, uint16_t type, uint32_t code, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));
/* Closes (once): reading stops, what was sent is flushed first (a refusal's
 * ERROR reaches the peer), then the handle closes; why is kept for on_close. */
void net_conn_close(net_conn *c, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
/* Closes (once) without flushing: what is queued is dropped (a peer that
 * reads nothing would hold a flush open for as long as TCP lets it). */
void net_conn_abort(net_conn *c, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
/* TCP keepalive and TCP_USER_TIMEOUT of timeout_ms on a connected handle:
 * a peer gone without a word (a cable pulled mid-write, a PC switched off)
 * is given up by the kernel too. */
void net_conn_keepalive(net_conn *c, unsigned timeout_ms);
/* The peer's address of a connected handle ("10.0.0.2:51234"). */
void net_peer_name(const uv_tcp_t *t, char *out, size_t n);

#endif
