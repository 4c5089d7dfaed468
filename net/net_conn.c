/* net_conn: frames over libuv TCP (see net_conn.h). */
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/socket.h>

#include "core.h"
#include "net_conn.h"

typedef struct write_req {
    uv_write_t req;
    net_conn *conn;
    size_t n;
    uint8_t data[];
} write_req;

#define FRAME_ROOM (NET_LENGTH_BYTES + NET_HEADER_BYTES + NET_STREAM_ABYTES)

void net_peer_name(const uv_tcp_t *t, char *out, size_t n)
{
    struct sockaddr_storage sa;
    int len = sizeof sa;
    char host[64] = "?";
    int port = 0;
    if (uv_tcp_getpeername(t, (struct sockaddr *)&sa, &len) == 0) {
        if (sa.ss_family == AF_INET) {
            uv_ip4_name((struct sockaddr_in *)&sa, host, sizeof host);
            port = ntohs(((struct sockaddr_in *)&sa)->sin_port);
        } else if (sa.ss_family == AF_INET6) {
            uv_ip6_name((struct sockaddr_in6 *)&sa, host, sizeof host);
            port = ntohs(((struct sockaddr_in6 *)&sa)->sin6_port);
        }
    }
    snprintf(out, n, sa.ss_family == AF_INET6 ? "[%s]:%d" : "%s:%d", host, port);
}

void net_conn_init(net_conn *c, uv_loop_t *loop, net_frame_fn on_frame, net_close_fn on_close, void *user)
{
    memset(c, 0, sizeof *c);
    uv_tcp_init(loop, &c->tcp);
    c->tcp.data = c;
    c->on_frame = on_frame;
    c->on_close = on_close;
    c->user = user;
    snprintf(c->peer, sizeof c->peer, "?");
}

static void on_closed(uv_handle_t *h)
{
    net_conn *c = h->data;
    core_free(c->rbuf);
    c->rbuf = NULL;
    core_free(c->plain);
    c->plain = NULL;
    sodium_memzero(&c->stream, sizeof c->stream);
    if (c->on_close) c->on_close(c);
}

static void on_shut(uv_shutdown_t *req, int status)
{
    (void)status;
    net_conn *c = req->data;
    uv_close((uv_handle_t *)&c->tcp, on_closed);
}

static void close_with(net_conn *c, bool flush, const char *fmt, va_list ap)
{
    if (c->closing) return;
    c->closing = true;
    vsnprintf(c->why, sizeof c->why, fmt, ap);
    uv_read_stop((uv_stream_t *)&c->tcp);
    c->shutdown.data = c;
    if (!flush || c->queued == 0 || uv_shutdown(&c->shutdown, (uv_stream_t *)&c->tcp, on_shut))
        uv_close((uv_handle_t *)&c->tcp, on_closed); // pending writes end with UV_ECANCELED
}

void net_conn_close(net_conn *c, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    close_with(c, true, fmt, ap);
    va_end(ap);
}

void net_conn_abort(net_conn *c, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    close_with(c, false, fmt, ap);
    va_end(ap);
}

static void on_alloc(uv_handle_t *h, size_t suggested, uv_buf_t *buf);
static void on_read(uv_stream_t *s, ssize_t nread, const uv_buf_t *buf);

/* Reading stopped or started for the queue's sake (never while closing). */
static void set_paused(net_conn *c, bool paused)
{
    if (c->closing || c->paused == paused) return;
    c->paused = paused;
    if (paused) uv_read_stop((uv_stream_t *)&c->tcp);
    else if (uv_read_start((uv_stream_t *)&c->tcp, on_alloc, on_read)) {
        net_conn_abort(c, "cannot read again");
        return;
    }
    // What waited unread in the socket meanwhile was not the peer's silence.
    if (!paused) c->heard_ns = core_time_ns();
    if (c->on_flow) c->on_flow(c, paused);
}

static void on_written(uv_write_t *req, int status)
{
    write_req *w = (write_req *)req;
    net_conn *c = w->conn;
    c->queued -= w->n;
    c->wrote_ns = core_time_ns();
    core_free(w);
    if (status && status != UV_ECANCELED) net_conn_close(c, "write failed: %s", uv_strerror(status));
    else if (c->paused && c->queued < c->queue_low) set_paused(c, false);
}

uint8_t *net_conn_begin(net_conn *c, size_t max, net_writer *w)
{
    write_req *r = core_malloc(sizeof *r + FRAME_ROOM + max);
    r->conn = c;
    uint8_t *payload = r->data + NET_LENGTH_BYTES + NET_HEADER_BYTES;
    *w = (net_writer){ payload, payload + max, false };
    return (uint8_t *)r;
}

int net_conn_finish(net_conn *c, uint8_t *frame, const net_writer *w, uint16_t type, uint64_t id)
{
    write_req *r = (write_req *)frame;
    if (w->failed) {
        core_free(r);
        return CORE_ERANGE;
    }
    if (c->closing) {
        core_free(r);
        return CORE_ECLOSED;
    }
    uint8_t *body = r->data + NET_LENGTH_BYTES;
    size_t n = (size_t)(w->p - body);  // header and payload
    net_header_write(body, type, id);
    if (c->secure) {
        // Sealed into a frame of its own (secretstream's output may not lie over its input).
        write_req *sealed = core_malloc(sizeof *sealed + NET_LENGTH_BYTES + n + NET_STREAM_ABYTES);
        sealed->conn = c;
        net_stream_seal(&c->stream, body, n, sealed->data + NET_LENGTH_BYTES);
        core_free(r);
        r = sealed;
        n += NET_STREAM_ABYTES;
    }
    CORE_ASSERT(n <= NET_MAX_FRAME);
    net_length_write(r->data, (uint32_t)n);
    r->n = n + NET_LENGTH_BYTES;
    c->queued += r->n;
    c->bytes_out += r->n;
    uv_buf_t b = uv_buf_init((char *)r->data, (unsigned)r->n);
    int rc = uv_write(&r->req, (uv_stream_t *)&c->tcp, &b, 1, on_written);
    if (rc) {
        c->queued -= r->n;
        core_free(r);
        net_conn_close(c, "write failed: %s", uv_strerror(rc));
        return CORE_ECLOSED;
    }
    if (c->queue_max && c->queued > c->queue_max) {
        net_conn_abort(c, "%.1f MiB queued for it, more than %.0f MiB: it does not read what it asked for",
                       (double)c->queued / (1 << 20), (double)c->queue_max / (1 << 20));
        return CORE_ECLOSED;
    }
    if (c->queue_high && c->queued > c->queue_high) set_paused(c, true);
    return CORE_OK;
}

int net_conn_send(net_conn *c, uint16_t type, uint64_t id, const uint8_t *payload, size_t n)
{
    net_writer w;
    uint8_t *f = net_conn_begin(c, n, &w);
    net_put_bytes(&w, payload, n);
    return net_conn_finish(c, f, &w, type, id);
}

void net_conn_send_text(net_conn *c, uint16_t type, uint32_t code, const char *fmt, ...)
{
    net_text_msg m = { .code = code };
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(m.text, sizeof m.text, fmt, ap);
    va_end(ap);
    net_writer w;
    uint8_t *f = net_conn_begin(c, 8 + NET_TEXT_MAX, &w);
    net_text_write(&w, &m);
    net_conn_finish(c, f, &w, type, 0);
}

static void on_alloc(uv_handle_t *h, size_t suggested, uv_buf_t *buf)
{
    net_conn *c = h->data;
    // Room for the frame being read (its length known) or 64 KiB more.
    size_t want = c->rlen + 65536;
    if (c->rlen >= NET_LENGTH_BYTES) {
        uint32_t len = (uint32_t)c->rbuf[0] | (uint32_t)c->rbuf[1] << 8 | (uint32_t)c->rbuf[2] << 16 |
                       (uint32_t)c->rbuf[3] << 24;
        if (len <= (c->secure ? NET_MAX_FRAME : NET_MAX_PLAIN_FRAME) && NET_LENGTH_BYTES + (size_t)len > c->rlen)
            want = CORE_MAX(want, NET_LENGTH_BYTES + (size_t)len);
    }
    want = CORE_MIN(want, (size_t)NET_LENGTH_BYTES + NET_MAX_FRAME + 65536);
    if (c->rcap < want) {
        c->rbuf = core_realloc(c->rbuf, want);
        c->rcap = want;
    }
    *buf = uv_buf_init((char *)c->rbuf + c->rlen, (unsigned)(c->rcap - c->rlen));
}

/* Hands every whole frame in the buffer over. */
static void drain(net_conn *c)
{
    size_t off = 0;
    while (!c->closing && c->rlen - off >= NET_LENGTH_BYTES) {
        uint32_t len;
        char err[160];
        if (net_length_read(c->rbuf + off, &len, err, sizeof err)) {
            net_conn_close(c, "%s", err);
            return;
        }
        if (!c->secure && len > NET_MAX_PLAIN_FRAME) {
            net_conn_close(c, "frame length %u before the handshake ended (at most %u until then)", len,
                           NET_MAX_PLAIN_FRAME);
            return;
        }
        if (c->rlen - off < NET_LENGTH_BYTES + (size_t)len) break;
        uint8_t *body = c->rbuf + off + NET_LENGTH_BYTES;
        off += NET_LENGTH_BYTES + (size_t)len;
        size_t n = len;
        if (c->secure) {
            if (n < NET_STREAM_ABYTES + NET_HEADER_BYTES) {
                net_conn_close(c, "a sealed frame of %zu bytes: shorter than its header", n);
                return;
            }
            if (c->plain_cap < n) {
                c->plain = core_realloc(c->plain, n);
                c->plain_cap = n;
            }
            if (net_stream_open(&c->stream, body, n, c->plain)) {
                net_conn_close(c, "a frame that does not authenticate (forged, damaged or out of order)");
                return;
            }
            body = c->plain;
            n -= NET_STREAM_ABYTES;
        }
        net_header h;
        int rc = net_header_read(body, n, &h, err, sizeof err);
        if (rc == CORE_EINVAL && !c->secure) {
            net_conn_send_text(c, NET_ERROR, NET_ERR_VERSION, "%s", err);
            net_conn_close(c, "%s", err);
            return;
        }
        if (rc) {
            net_conn_close(c, "%s", err);
            return;
        }
        c->heard_ns = core_time_ns();
        c->on_frame(c, &h, body + NET_HEADER_BYTES, n - NET_HEADER_BYTES, body, n);
    }
    if (c->closing) return;
    memmove(c->rbuf, c->rbuf + off, c->rlen - off);
    c->rlen -= off;
    // A large buffer (a level chunk, a big tile) goes back once it is empty.
    if (c->rlen == 0 && c->rcap > (1u << 20)) {
        core_free(c->rbuf);
        c->rbuf = NULL;
        c->rcap = 0;
    }
    if (c->plain_cap > (1u << 20)) {
        core_free(c->plain);
        c->plain = NULL;
        c->plain_cap = 0;
    }
}

static void on_read(uv_stream_t *s, ssize_t nread, const uv_buf_t *buf)
{
    net_conn *c = s->data;
    if (nread < 0) {
        if (nread != UV_EOF) net_conn_close(c, "%s", uv_strerror((int)nread));
        else if (c->rlen >= NET_LENGTH_BYTES)
            net_conn_close(c, "closed by the peer %zu bytes into a frame of %u", c->rlen - NET_LENGTH_BYTES,
                           (uint32_t)c->rbuf[0] | (uint32_t)c->rbuf[1] << 8 | (uint32_t)c->rbuf[2] << 16 |
                               (uint32_t)c->rbuf[3] << 24);
        else if (c->rlen) net_conn_close(c, "closed by the peer within a frame's length");
        else net_conn_close(c, "closed by the peer");
        return;
    }
    c->rlen += (size_t)nread;
    c->bytes_in += (uint64_t)nread;
    drain(c);
}

int net_conn_start(net_conn *c)
{
    net_peer_name(&c->tcp, c->peer, sizeof c->peer);
    uv_tcp_nodelay(&c->tcp, 1);
    c->heard_ns = c->wrote_ns = core_time_ns();
    int rc = uv_read_start((uv_stream_t *)&c->tcp, on_alloc, on_read);
    return rc ? CORE_EIO : CORE_OK;
}

void net_conn_keepalive(net_conn *c, unsigned timeout_ms)
{
    uv_os_fd_t fd;
    if (uv_fileno((uv_handle_t *)&c->tcp, &fd) == 0)
        setsockopt(fd, IPPROTO_TCP, TCP_USER_TIMEOUT, &timeout_ms, sizeof timeout_ms);
    uv_tcp_keepalive(&c->tcp, 1, 1);
}
