/* net_proto: frames and messages as bytes (see net_proto.h). */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "core.h"
#include "net_proto.h"

const char *net_type_name(uint16_t type)
{
    switch (type) {
    case NET_HELLO: return "hello";
    case NET_AUTH: return "auth";
    case NET_ERROR: return "error";
    case NET_BYE: return "bye";
    case NET_PING: return "ping";
    case NET_PONG: return "pong";
    case NET_SCENE_HAVE: return "scene-have";
    case NET_SCENE_NEED: return "scene-need";
    case NET_SCENE_CHUNK: return "scene-chunk";
    case NET_SCENE_READY: return "scene-ready";
    case NET_TILE_REQUEST: return "tile-request";
    case NET_TILE_RESULT: return "tile-result";
    case NET_CANCEL: return "cancel";
    default: return "unknown";
    }
}

/* ---- bytes ------------------------------------------------------------------------ */
static bool room(net_writer *w, size_t n)
{
    if (w->failed || (size_t)(w->end - w->p) < n) return !(w->failed = true);
    return true;
}

void net_put(net_writer *w, uint64_t v, int bytes)
{
    if (!room(w, (size_t)bytes)) return;
    for (int i = 0; i < bytes; i++) *w->p++ = (uint8_t)(v >> (8 * i));
}

void net_put_f32(net_writer *w, float f)
{
    uint32_t u;
    memcpy(&u, &f, 4);
    net_put(w, u, 4);
}

void net_put_f64(net_writer *w, double f)
{
    uint64_t u;
    memcpy(&u, &f, 8);
    net_put(w, u, 8);
}

void net_put_bytes(net_writer *w, const void *p, size_t n)
{
    if (!room(w, n)) return;
    if (n) memcpy(w->p, p, n);
    w->p += n;
}

void net_put_str(net_writer *w, const char *s, size_t max)
{
    size_t n = strnlen(s, max);
    net_put(w, n, 2);
    net_put_bytes(w, s, n);
}

const uint8_t *net_get_span(net_reader *r, size_t n)
{
    if (r->failed || (size_t)(r->end - r->p) < n) {
        r->failed = true;
        return NULL;
    }
    const uint8_t *p = r->p;
    r->p += n;
    return p;
}

uint64_t net_get(net_reader *r, int bytes)
{
    const uint8_t *p = net_get_span(r, (size_t)bytes);
    uint64_t v = 0;
    if (p)
        for (int i = 0; i < bytes; i++) v |= (uint64_t)p[i] << (8 * i);
    return v;
}

float net_get_f32(net_reader *r)
{
    uint32_t u = (uint32_t)net_get(r, 4);
    float f;
    memcpy(&f, &u, 4);
    return f;
}

double net_get_f64(net_reader *r)
{
    uint64_t u = net_get(r, 8);
    double f;
    memcpy(&f, &u, 8);
    return f;
}

void net_get_bytes(net_reader *r, void *out, size_t n)
{
    const uint8_t *p = net_get_span(r, n);
    if (p && n) memcpy(out, p, n);
    else if (n) memset(out, 0, n);
}

void net_get_str(net_reader *r, char *out, size_t out_size)
{
    size_t n = (size_t)net_get(r, 2);
    const uint8_t *p = n < out_size ? net_get_span(r, n) : NULL;
    if (!p) {
        r->failed = true;
        out[0] = 0;
        return;
    }
    memcpy(out, p, n);
    out[n] = 0;
    // Text for logs: anything unprintable becomes '?', so that a peer cannot
    // write escape sequences into an operator's terminal.
    for (size_t i = 0; i < n; i++)
        if ((unsigned char)out[i] < 0x20 || (unsigned char)out[i] == 0x7f) out[i] = '?';
}

/* ---- frames ----------------------------------------------------------------------- */
int net_length_read(const uint8_t p[NET_LENGTH_BYTES], uint32_t *len, char *err, size_t err_size)
{
    uint32_t n = (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
    *len = n;
    if (n < NET_HEADER_BYTES || n > NET_MAX_FRAME) {
        snprintf(err, err_size, "frame length %u outside %u..%u", n, NET_HEADER_BYTES, NET_MAX_FRAME);
        return CORE_EPARSE;
    }
    return CORE_OK;
}

void net_length_write(uint8_t p[NET_LENGTH_BYTES], uint32_t len)
{
    for (int i = 0; i < 4; i++) p[i] = (uint8_t)(len >> (8 * i));
}

void net_header_write(uint8_t p[NET_HEADER_BYTES], uint16_t type, uint64_t id)
{
    net_writer w = { p, p + NET_HEADER_BYTES, false };
    net_put(&w, NET_MAGIC, 4);
    net_put(&w, NET_MAJOR, 1);
    net_put(&w, NET_MINOR, 1);
    net_put(&w, type, 2);
    net_put(&w, id, 8);
}

int net_header_read(const uint8_t *body, size_t len, net_header *h, char *err, size_t err_size)
{
    memset(h, 0, sizeof *h);
    if (len < NET_HEADER_BYTES) {
        snprintf(err, err_size, "frame of %zu bytes: shorter than its header", len);
        return CORE_EPARSE;
    }
    net_reader r = { body, body + NET_HEADER_BYTES, false };
    h->magic = (uint32_t)net_get(&r, 4);
    h->major = (uint8_t)net_get(&r, 1);
    h->minor = (uint8_t)net_get(&r, 1);
    h->type = (uint16_t)net_get(&r, 2);
    h->id = net_get(&r, 8);
    if (h->magic != NET_MAGIC) {
        snprintf(err, err_size, "not a Mirage frame (magic 0x%08x)", h->magic);
        return CORE_EPARSE;
    }
    if (h->major != NET_MAJOR) {
        snprintf(err, err_size, "protocol %u.%u, this side speaks %u.%u", h->major, h->minor, NET_MAJOR, NET_MINOR);
        return CORE_EINVAL;
    }
    return CORE_OK;
}

/* ---- messages --------------------------------------------------------------------- */
static int finish(net_reader *r, const char *what, char *err, size_t err_size)
{
    if (r->failed) {
        snprintf(err, err_size, "%s: payload short or a field too long", what);
        return CORE_EPARSE;
    }
    if (r->p != r->end) {
        snprintf(err, err_size, "%s: %zu bytes after the last field", what, (size_t)(r->end - r->p));
        return CORE_EPARSE;
    }
    return CORE_OK;
}

static int fail(const char *what, const char *why, char *err, size_t err_size)
{
    snprintf(err, err_size, "%s: %s", what, why);
    return CORE_EPARSE;
}

#define READER(p, n) { (p), (p) + (n), false }

/* A HELLO at its longest (every string full), header included. */
#define HELLO_MAX_BYTES                                                                                        \
    (NET_HEADER_BYTES + 1 + 32 + 32 + 4 + 4 + (2 + sizeof(((net_kernel *)0)->embree) - 1) +                     \
     (2 + sizeof(((net_kernel *)0)->fp) - 1) + (2 + NET_ISA_MAX - 1) + 8 + 4 + (2 + sizeof(((net_hello *)0)->name) - 1))
_Static_assert(HELLO_MAX_BYTES * 8 <= NET_MAX_PLAIN_FRAME, "a later minor's hello needs room within NET_MAX_PLAIN_FRAME");
_Static_assert(NET_HEADER_BYTES + 6 + NET_TEXT_MAX <= NET_MAX_PLAIN_FRAME, "a plain ERROR must fit NET_MAX_PLAIN_FRAME");

void net_hello_write(net_writer *w, const net_hello *m)
{
    net_put(w, m->role, 1);
    net_put_bytes(w, m->pk, 32);
    net_put_bytes(w, m->nonce, 32);
    net_put(w, m->kernel.trace_version, 4);
    net_put(w, m->kernel.blob_format, 4);
    net_put_str(w, m->kernel.embree, sizeof m->kernel.embree - 1);
    net_put_str(w, m->kernel.fp, sizeof m->kernel.fp - 1);
    net_put_str(w, m->kernel.isa, sizeof m->kernel.isa - 1);
    net_put(w, m->kernel.test_tile, 8);
    net_put(w, m->threads, 4);
    net_put_str(w, m->name, sizeof m->name - 1);
}

int net_hello_read(const uint8_t *p, size_t n, net_hello *m, char *err, size_t err_size)
{
    memset(m, 0, sizeof *m);
    net_reader r = READER(p, n);
    m->role = (uint8_t)net_get(&r, 1);
    net_get_bytes(&r, m->pk, 32);
    net_get_bytes(&r, m->nonce, 32);
    m->kernel.trace_version = (uint32_t)net_get(&r, 4);
    m->kernel.blob_format = (uint32_t)net_get(&r, 4);
    net_get_str(&r, m->kernel.embree, sizeof m->kernel.embree);
    net_get_str(&r, m->kernel.fp, sizeof m->kernel.fp);
    net_get_str(&r, m->kernel.isa, sizeof m->kernel.isa);
    m->kernel.test_tile = net_get(&r, 8);
    m->threads = (uint32_t)net_get(&r, 4);
    net_get_str(&r, m->name, sizeof m->name);
    // A later minor may append fields: a hello is the one message read
    // with trailing bytes allowed.
    if (r.failed) return fail("hello", "payload short or a field too long", err, err_size);
    if (m->role > 1) return fail("hello", "unknown role", err, err_size);
    return CORE_OK;
}

void net_auth_write(net_writer *w, const net_auth_msg *m)
{
    net_put_bytes(w, m->mac, sizeof m->mac);
    net_put_bytes(w, m->header, sizeof m->header);
}

int net_auth_read(const uint8_t *p, size_t n, net_auth_msg *m, char *err, size_t err_size)
{
    net_reader r = READER(p, n);
    net_get_bytes(&r, m->mac, sizeof m->mac);
    net_get_bytes(&r, m->header, sizeof m->header);
    return finish(&r, "auth", err, err_size);
}

void net_text_write(net_writer *w, const net_text_msg *m)
{
    net_put(w, m->code, 4);
    net_put_str(w, m->text, NET_TEXT_MAX);
}

int net_text_read(const uint8_t *p, size_t n, net_text_msg *m, char *err, size_t err_size)
{
    net_reader r = READER(p, n);
    m->code = (uint32_t)net_get(&r, 4);
    net_get_str(&r, m->text, sizeof m->text);
    return finish(&r, "error", err, err_size);
}

void net_pong_write(net_writer *w, const net_pong *m)
{
    net_put(w, m->queued, 4);
    net_put(w, m->threads, 4);
}

int net_pong_read(const uint8_t *p, size_t n, net_pong *m, char *err, size_t err_size)
{
    net_reader r = READER(p, n);
    m->queued = (uint32_t)net_get(&r, 4);
    m->threads = (uint32_t)net_get(&r, 4);
    return finish(&r, "pong", err, err_size);
}

void net_scene_have_write(net_writer *w, const net_scene_have *m)
{
    net_put_bytes(w, m->hash, NET_HASH_BYTES);
    net_put(w, m->bytes, 8);
    net_put(w, m->content_hash, 8);
}

int net_scene_have_read(const uint8_t *p, size_t n, net_scene_have *m, char *err, size_t err_size)
{
    net_reader r = READER(p, n);
    net_get_bytes(&r, m->hash, NET_HASH_BYTES);
    m->bytes = net_get(&r, 8);
    m->content_hash = net_get(&r, 8);
    return finish(&r, "scene-have", err, err_size);
}

void net_scene_ref_write(net_writer *w, const net_scene_ref *m) { net_put_bytes(w, m->hash, NET_HASH_BYTES); }

int net_scene_ref_read(const uint8_t *p, size_t n, net_scene_ref *m, char *err, size_t err_size)
{
    net_reader r = READER(p, n);
    net_get_bytes(&r, m->hash, NET_HASH_BYTES);
    return finish(&r, "scene", err, err_size);
}

void net_scene_chunk_write(net_writer *w, const net_scene_chunk *m)
{
    net_put_bytes(w, m->hash, NET_HASH_BYTES);
    net_put(w, m->offset, 8);
    net_put(w, m->len, 4);
    net_put_bytes(w, m->data, m->len);
}

int net_scene_chunk_read(const uint8_t *p, size_t n, net_scene_chunk *m, char *err, size_t err_size)
{
    net_reader r = READER(p, n);
    net_get_bytes(&r, m->hash, NET_HASH_BYTES);
    m->offset = net_get(&r, 8);
    m->len = (uint32_t)net_get(&r, 4);
    if (m->len > NET_CHUNK_BYTES) return fail("scene-chunk", "longer than a chunk", err, err_size);
    m->data = net_get_span(&r, m->len);
    return finish(&r, "scene-chunk", err, err_size);
}

static void put_request(net_writer *w, const vob_request *q)
{
    net_put(w, q->id, 8);
    net_put(w, q->window, 8);
    net_put(w, q->scene_hash, 8);
    net_put(w, q->pose_version, 8);
    net_put(w, q->portal, 4);
    for (int i = 0; i < 3; i++) net_put_f32(w, q->eye[i]);
    for (int i = 0; i < 16; i++) net_put_f32(w, q->viewproj[i]);
    for (int i = 0; i < 4; i++) net_put_f32(w, q->clip_plane[i]);
    net_put(w, (uint32_t)q->x0, 4);
    net_put(w, (uint32_t)q->y0, 4);
    net_put(w, (uint32_t)q->x1, 4);
    net_put(w, (uint32_t)q->y1, 4);
    net_put(w, q->width, 4);
    net_put(w, q->height, 4);
    net_put(w, q->spacing, 4);
    net_put_f32(w, q->tolerance);
    net_put(w, q->shadow_version, 8);
    net_put(w, q->max_rays, 4);
    net_put(w, (uint32_t)q->depth, 4);
    net_put(w, q->lit, 1);
    net_put(w, q->shadows, 1);
    net_put(w, (uint32_t)q->method, 1);
    net_put(w, (uint32_t)q->layer, 1);
}

static void get_request(net_reader *r, vob_request *q)
{
    memset(q, 0, sizeof *q);
    q->id = net_get(r, 8);
    q->window = net_get(r, 8);
    q->scene_hash = net_get(r, 8);
    q->pose_version = net_get(r, 8);
    q->portal = (uint32_t)net_get(r, 4);
    for (int i = 0; i < 3; i++) q->eye[i] = net_get_f32(r);
    for (int i = 0; i < 16; i++) q->viewproj[i] = net_get_f32(r);
    for (int i = 0; i < 4; i++) q->clip_plane[i] = net_get_f32(r);
    q->x0 = (int32_t)(uint32_t)net_get(r, 4);
    q->y0 = (int32_t)(uint32_t)net_get(r, 4);
    q->x1 = (int32_t)(uint32_t)net_get(r, 4);
    q->y1 = (int32_t)(uint32_t)net_get(r, 4);
    q->width = (uint32_t)net_get(r, 4);
    q->height = (uint32_t)net_get(r, 4);
    q->spacing = (uint32_t)net_get(r, 4);
    q->tolerance = net_get_f32(r);
    q->shadow_version = net_get(r, 8);
    q->max_rays = (uint32_t)net_get(r, 4);
    q->depth = (int32_t)(uint32_t)net_get(r, 4);
    uint64_t lit = net_get(r, 1), shadows = net_get(r, 1), method = net_get(r, 1), layer = net_get(r, 1);
    // Enumerations and flags out of range are refused here; the rest is
    // vob_request_check's (against the scene).
    if (lit > 1 || shadows > 1 || method > VOB_PAPER || layer > VOB_LAYER_REFLECTION) r->failed = true;
    q->lit = lit;
    q->shadows = shadows;
    q->method = (vob_method)method;
    q->layer = (vob_layer)layer;
}

void net_tile_request_write(net_writer *w, const net_tile_request *m, const float *matrices)
{
    net_put_bytes(w, m->scene, NET_HASH_BYTES);
    net_put(w, m->attempt, 4);
    net_put(w, m->epoch, 8);
    net_put(w, m->tile, 4);
    net_put(w, m->deadline_ms, 4);
    put_request(w, &m->req);
    net_put_f64(w, m->pose_time);
    net_put(w, m->pose_version, 8);
    net_put(w, m->mover_count, 4);
    for (uint32_t i = 0; i < m->mover_count * 16; i++) net_put_f32(w, matrices[i]);
}

int net_tile_request_read(const uint8_t *p, size_t n, net_tile_request *m, char *err, size_t err_size)
{
    net_reader r = READER(p, n);
    net_get_bytes(&r, m->scene, NET_HASH_BYTES);
    m->attempt = (uint32_t)net_get(&r, 4);
    m->epoch = net_get(&r, 8);
    m->tile = (uint32_t)net_get(&r, 4);
    m->deadline_ms = (uint32_t)net_get(&r, 4);
    get_request(&r, &m->req);
    m->pose_time = net_get_f64(&r);
    m->pose_version = net_get(&r, 8);
    m->mover_count = (uint32_t)net_get(&r, 4);
    if (m->mover_count > NET_MAX_MOVERS) return fail("tile-request", "too many movers", err, err_size);
    m->matrices = net_get_span(&r, (size_t)m->mover_count * 64);
    int rc = finish(&r, "tile-request", err, err_size);
    if (rc) return rc;
    if (!isfinite(m->pose_time)) return fail("tile-request", "pose time not finite", err, err_size);
    for (uint32_t i = 0; i < m->mover_count * 16; i++) {
        net_reader mr = READER(m->matrices + 4 * i, 4);
        if (!isfinite(net_get_f32(&mr))) return fail("tile-request", "a mover matrix not finite", err, err_size);
    }
    return CORE_OK;
}

void net_tile_request_matrices(const net_tile_request *m, float *out)
{
    net_reader r = READER(m->matrices, (size_t)m->mover_count * 64);
    for (uint32_t i = 0; i < m->mover_count * 16; i++) out[i] = net_get_f32(&r);
}

void net_tile_result_write(net_writer *w, const net_tile_result *m)
{
    net_put(w, m->attempt, 4);
    net_put(w, m->tile, 4);
    net_put(w, m->rays, 8);
    net_put(w, m->len, 4);
    net_put_bytes(w, m->blob, m->len);
}

int net_tile_result_read(const uint8_t *p, size_t n, net_tile_result *m, char *err, size_t err_size)
{
    net_reader r = READER(p, n);
    m->attempt = (uint32_t)net_get(&r, 4);
    m->tile = (uint32_t)net_get(&r, 4);
    m->rays = net_get(&r, 8);
    m->len = (uint32_t)net_get(&r, 4);
    m->blob = net_get_span(&r, m->len);
    return finish(&r, "tile-result", err, err_size);
}

void net_cancel_write(net_writer *w, const net_cancel *m) { net_put(w, m->epoch, 8); }

int net_cancel_read(const uint8_t *p, size_t n, net_cancel *m, char *err, size_t err_size)
{
    net_reader r = READER(p, n);
    m->epoch = net_get(&r, 8);
    return finish(&r, "cancel", err, err_size);
}

int net_frame_check(const uint8_t *body, size_t len, char *err, size_t err_size)
{
    net_header h;
    int rc = net_header_read(body, len, &h, err, err_size);
    if (rc) return rc;
    const uint8_t *p = body + NET_HEADER_BYTES;
    size_t n = len - NET_HEADER_BYTES;
    switch (h.type) {
    case NET_HELLO: { net_hello m; return net_hello_read(p, n, &m, err, err_size); }
    case NET_AUTH: { net_auth_msg m; return net_auth_read(p, n, &m, err, err_size); }
    case NET_ERROR:
    case NET_BYE: { net_text_msg m; return net_text_read(p, n, &m, err, err_size); }
    case NET_PING:
        if (n) return fail("ping", "payload where none belongs", err, err_size);
        return CORE_OK;
    case NET_PONG: { net_pong m; return net_pong_read(p, n, &m, err, err_size); }
    case NET_SCENE_HAVE: { net_scene_have m; return net_scene_have_read(p, n, &m, err, err_size); }
    case NET_SCENE_NEED:
    case NET_SCENE_READY: { net_scene_ref m; return net_scene_ref_read(p, n, &m, err, err_size); }
    case NET_SCENE_CHUNK: { net_scene_chunk m; return net_scene_chunk_read(p, n, &m, err, err_size); }
    case NET_TILE_REQUEST: { net_tile_request m; return net_tile_request_read(p, n, &m, err, err_size); }
    case NET_TILE_RESULT: { net_tile_result m; return net_tile_result_read(p, n, &m, err, err_size); }
    case NET_CANCEL: { net_cancel m; return net_cancel_read(p, n, &m, err, err_size); }
    default:
        snprintf(err, err_size, "unknown message type %u", h.type);
        return CORE_EPARSE;
    }
}
