/* net_conn: one TCP connection on a libuv loop, in frames (net_proto.h),
 * plain through the handshake and sealed after it (net_auth.h). Shared by
 * the engine's client and the worker daemon. Loop thread only.
 *
 * Reading reassembles frames in one buffer per connection that never holds
 * more than one frame (NET_MAX_FRAME) and what came after it: a length out
 * of bounds, a frame that does not open (forged, reordered) or a header of
 * another magic closes the connection with the reason. The owner's
 * on_frame may close it; on_close runs once, after libuv let go of it, and
 * is where the owner frees it. */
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
/* The peer's address of a connected handle ("10.0.0.2:51234"). */
void net_peer_name(const uv_tcp_t *t, char *out, size_t n);

#endif
