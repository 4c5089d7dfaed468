/* libFuzzer target: a frame off the wire (net/net_proto.h).
 *
 * The input is what a peer sends: the first 4 bytes are the length prefix
 * (net_length_read), the rest the frame's body, cut to that length when
 * longer. The body is copied into a buffer of exactly its size, so that
 * AddressSanitizer sees any read past it, and goes to net_frame_check, which
 * must never crash, leak or read out of bounds whatever it is given. A body
 * that decodes must also round-trip: the messages whose decoders keep every
 * byte as it came (all but HELLO, which allows trailing bytes, and the text
 * of ERROR and BYE, whose control characters become '?') are encoded again
 * into a buffer of the payload's size, and the bytes must be the payload's;
 * abort() when they are not. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "core.h"
#include "net_proto.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

/* The payload p (n bytes) against what w wrote into out (n bytes). */
static void same(const char *what, const net_writer *w, const uint8_t *out, const uint8_t *p, size_t n)
{
    if (w->failed || (size_t)(w->p - out) != n || (n && memcmp(out, p, n))) {
        fprintf(stderr, "fuzz_frame: %s of %zu bytes decoded, but encodes to %s\n", what, n,
                w->failed ? "more bytes" : (size_t)(w->p - out) != n ? "fewer bytes" : "other bytes");
        abort();
    }
}

static void round_trip(const uint8_t *body, size_t len)
{
    net_header h;
    char err[256];
    if (net_header_read(body, len, &h, err, sizeof err)) abort(); // net_frame_check read it
    const uint8_t *p = body + NET_HEADER_BYTES;
    size_t n = len - NET_HEADER_BYTES;
    uint8_t *out = malloc(n ? n : 1);
    net_writer w = { out, out + n, false };
    int rc = 0;
    switch (h.type) {
    case NET_AUTH: {
        net_auth_msg m;
        if (!(rc = net_auth_read(p, n, &m, err, sizeof err))) net_auth_write(&w, &m);
        break;
    }
    case NET_PONG: {
        net_pong m;
        if (!(rc = net_pong_read(p, n, &m, err, sizeof err))) net_pong_write(&w, &m);
        break;
    }
    case NET_SCENE_HAVE: {
        net_scene_have m;
        if (!(rc = net_scene_have_read(p, n, &m, err, sizeof err))) net_scene_have_write(&w, &m);
        break;
    }
    case NET_SCENE_NEED:
    case NET_SCENE_READY: {
        net_scene_ref m;
        if (!(rc = net_scene_ref_read(p, n, &m, err, sizeof err))) net_scene_ref_write(&w, &m);
        break;
    }
    case NET_SCENE_CHUNK: {
        net_scene_chunk m;
        if (!(rc = net_scene_chunk_read(p, n, &m, err, sizeof err))) net_scene_chunk_write(&w, &m);
        break;
    }
    case NET_TILE_REQUEST: {
        net_tile_request m;
        if (!(rc = net_tile_request_read(p, n, &m, err, sizeof err))) {
            float *mat = malloc(((size_t)m.mover_count * 16 + 1) * sizeof *mat);
            net_tile_request_matrices(&m, mat);
            net_tile_request_write(&w, &m, mat);
            free(mat);
        }
        break;
    }
    case NET_TILE_RESULT: {
        net_tile_result m;
        if (!(rc = net_tile_result_read(p, n, &m, err, sizeof err))) net_tile_result_write(&w, &m);
        break;
    }
    case NET_CANCEL: {
        net_cancel m;
        if (!(rc = net_cancel_read(p, n, &m, err, sizeof err))) net_cancel_write(&w, &m);
        break;
    }
    default: // HELLO, ERROR, BYE (not byte-exact by design), PING (no payload)
        free(out);
        return;
    }
    if (rc) {
        fprintf(stderr, "fuzz_frame: net_frame_check took a %s its own decoder refuses: %s\n", net_type_name(h.type), err);
        abort();
    }
    same(net_type_name(h.type), &w, out, p, n);
    free(out);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size < NET_LENGTH_BYTES) return 0;
    uint32_t want;
    char err[256];
    int length_rc = net_length_read(data, &want, err, sizeof err);
    size_t len = size - NET_LENGTH_BYTES;
    // A length that passes is what the receiver reads; one that does not
    // drops the connection, but the body is checked anyway (any bytes).
    if (!length_rc && len > want) len = want;
    uint8_t *body = malloc(len ? len : 1);
    if (len) memcpy(body, data + NET_LENGTH_BYTES, len);
    if (net_frame_check(body, len, err, sizeof err) == CORE_OK) round_trip(body, len);
    free(body);
    return 0;
}
