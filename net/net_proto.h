/* net_proto: Mirage's wire format between an engine and mirage-worker
 * daemons (DESIGN §5). Pure functions over bytes: no sockets, no state.
 *
 * A frame is a 4-byte little-endian length of what follows (checked against
 * NET_MAX_FRAME before anything is allocated), then a 16-byte header --
 * magic, protocol version major.minor, message type, request id -- and the
 * message's payload. The handshake's frames (HELLO, AUTH, and an ERROR
 * refusing one) are plain; every later frame's header and payload are one
 * crypto_secretstream message (net_auth.h), so only the length is seen on
 * the wire.
 *
 * Versions: a frame of another major is refused, naming both. Minors of
 * one major interoperate: a HELLO may grow at its end (its reader ignores
 * what follows the fields it knows), and each side learns the other's
 * minor from its HELLO's header; a later minor that adds a message or a
 * field sends it only to a peer of that minor or later, so that every
 * other message is read exactly (trailing bytes refused).
 *
 * Payloads are little-endian fields in a fixed order (net_put_* and
 * net_get_*). A reader that runs past the end marks itself failed instead of
 * reading out of bounds; each decoder then returns CORE_EPARSE with what was
 * wrong in err. Nothing decoded is trusted further than these checks: tiles
 * go on to vob_tile_read, requests to vob_request_check.
 */
#ifndef MIRAGE_NET_PROTO_H
#define MIRAGE_NET_PROTO_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "vob.h"

#define NET_DEFAULT_PORT 7878
#define NET_MAGIC 0x4752494du       /* "MIRG" */
#define NET_MAJOR 1                 /* an engine and a worker of other majors refuse each other */
#define NET_MINOR 0                 /* minors of one major interoperate (below) */
#define NET_LENGTH_BYTES 4
#define NET_HEADER_BYTES 16
#define NET_MAX_FRAME (8u << 20)    /* bytes after the length prefix, at most */
/* Before the handshake ends, a frame is a HELLO (281 bytes at this minor:
 * header 16, payload 265), an AUTH (72) or an ERROR (222) at most: 4 KiB
 * leaves a later minor's HELLO room to grow fourteenfold, and keeps what an
 * unauthenticated peer can make either side buffer that small. */
#define NET_MAX_PLAIN_FRAME 4096u
#define NET_CHUNK_BYTES (256u << 10) /* a level crosses in chunks of this many bytes at most */
#define NET_KEY_BYTES 32
#define NET_HASH_BYTES 32           /* a level's content hash: SHA-256 of its pack */
#define NET_TEXT_MAX 200            /* bytes of an ERROR's or BYE's text */
#define NET_ISA_MAX 16

typedef enum net_type {
    NET_HELLO = 1,        /* plain: ephemeral key, nonce, kernel fingerprint */
    NET_AUTH = 2,         /* plain: the proof of the key, the stream header */
    NET_ERROR = 3,        /* code and text (plain while the handshake runs) */
    NET_BYE = 4,          /* the peer closes: its tiles are re-issued at once */
    NET_PING = 5,
    NET_PONG = 6,         /* queue depth */
    NET_SCENE_HAVE = 10,  /* engine: do you hold this level? */
    NET_SCENE_NEED = 11,  /* worker: send it */
    NET_SCENE_CHUNK = 12, /* engine: a piece of the level's pack */
    NET_SCENE_READY = 13, /* worker: loaded, tiles may come */
    NET_TILE_REQUEST = 20,
    NET_TILE_RESULT = 21,
    NET_CANCEL = 22,      /* drop every tile of view epochs before N */
} net_type;

/* ERROR codes. */
typedef enum net_error_code {
    NET_ERR_PROTOCOL = 1, /* a malformed or unexpected frame */
    NET_ERR_VERSION = 2,  /* an incompatible major version */
    NET_ERR_AUTH = 3,     /* the key's proof failed */
    NET_ERR_KERNEL = 4,   /* the kernel fingerprints differ */
    NET_ERR_BUSY = 5,     /* too many connections */
    NET_ERR_SCENE = 6,    /* a level that cannot be taken (too big, broken, hash differs) */
    NET_ERR_TILE = 7,     /* a tile request that cannot be traced */
} net_error_code;

const char *net_type_name(uint16_t type);

/* ---- bytes ------------------------------------------------------------------------ */
typedef struct net_writer {
    uint8_t *p, *end;
    bool failed;          /* it would have run past end */
} net_writer;
typedef struct net_reader {
    const uint8_t *p, *end;
    bool failed;          /* it ran past end (then every get returns 0) */
} net_reader;

void net_put(net_writer *w, uint64_t v, int bytes);
void net_put_f32(net_writer *w, float f);
void net_put_f64(net_writer *w, double f);
void net_put_bytes(net_writer *w, const void *p, size_t n);
/* A string as a 16-bit length and its bytes (at most max of them). */
void net_put_str(net_writer *w, const char *s, size_t max);
uint64_t net_get(net_reader *r, int bytes);
float net_get_f32(net_reader *r);
double net_get_f64(net_reader *r);
void net_get_bytes(net_reader *r, void *out, size_t n);
/* Points at the next n bytes (NULL, failed, if fewer are left). */
const uint8_t *net_get_span(net_reader *r, size_t n);
/* A string into out (NUL-terminated); longer than out_size - 1 fails. */
void net_get_str(net_reader *r, char *out, size_t out_size);

/* ---- frames ----------------------------------------------------------------------- */
typedef struct net_header {
    uint32_t magic;
    uint8_t major, minor;
    uint16_t type;
    uint64_t id;          /* the request a message belongs to (0: none) */
} net_header;

/* The length prefix: 0 and *len, or CORE_EPARSE for 0, less than a header,
 * or more than NET_MAX_FRAME (before any allocation). */
int net_length_read(const uint8_t p[NET_LENGTH_BYTES], uint32_t *len, char *err, size_t err_size);
void net_length_write(uint8_t p[NET_LENGTH_BYTES], uint32_t len);
void net_header_write(uint8_t p[NET_HEADER_BYTES], uint16_t type, uint64_t id);
/* A frame's body (after the length): its header into *h, and where the
 * payload starts. CORE_EPARSE for a short body or a wrong magic;
 * CORE_EINVAL for another major version (h filled: the message names both). */
int net_header_read(const uint8_t *body, size_t len, net_header *h, char *err, size_t err_size);

/* ---- messages --------------------------------------------------------------------- */
/* What makes two tracers agree bit for bit (DESIGN §5). */
typedef struct net_kernel {
    uint32_t trace_version;   /* NET_TRACE_VERSION: the tracing code's own */
    uint32_t blob_format;     /* the tile blob's */
    char embree[32];          /* Embree's version */
    char fp[64];              /* the floating-point build flags */
    char isa[NET_ISA_MAX];    /* the ISA Embree runs (asked by the engine, answered by the worker) */
    uint64_t test_tile;       /* hash of the fixed test tile traced at that ISA */
} net_kernel;

typedef struct net_hello {
    uint8_t role;             /* 0 engine, 1 worker */
    uint8_t pk[32];           /* ephemeral X25519 key */
    uint8_t nonce[32];
    net_kernel kernel;
    uint32_t threads;         /* worker: tracing threads */
    char name[64];            /* the program and version, for logs */
} net_hello;

typedef struct net_auth_msg {
    uint8_t mac[32];          /* the sender's proof over the transcript */
    uint8_t header[24];       /* its crypto_secretstream header */
} net_auth_msg;

typedef struct net_text_msg {
    uint32_t code;            /* NET_ERR_* (ERROR), 0 (BYE) */
    char text[NET_TEXT_MAX + 1];
} net_text_msg;

typedef struct net_pong {
    uint32_t queued;          /* tiles waiting at the worker (all engines) */
    uint32_t threads;
} net_pong;

typedef struct net_scene_have {
    uint8_t hash[NET_HASH_BYTES];
    uint64_t bytes;           /* the pack's size */
    uint64_t content_hash;    /* scn_scene.content_hash the loaded level must have */
} net_scene_have;

typedef struct net_scene_chunk {
    uint8_t hash[NET_HASH_BYTES];
    uint64_t offset;
    const uint8_t *data;      /* into the decoded payload */
    uint32_t len;
} net_scene_chunk;

/* NEED and READY: the level named. */
typedef struct net_scene_ref {
    uint8_t hash[NET_HASH_BYTES];
} net_scene_ref;

#define NET_MAX_MOVERS 4096
typedef struct net_tile_request {
    uint8_t scene[NET_HASH_BYTES];
    uint32_t attempt;
    uint64_t epoch;           /* the view epoch (NET_CANCEL) */
    uint32_t tile;
    uint32_t deadline_ms;     /* the engine re-issues the tile after this long */
    vob_request req;
    double pose_time;
    uint64_t pose_version;
    uint32_t mover_count;
    const uint8_t *matrices;  /* mover_count * 16 little-endian floats, into the payload */
} net_tile_request;

typedef struct net_tile_result {
    uint32_t attempt, tile;
    uint64_t rays;            /* casts it took (the worker's count, for stats) */
    const uint8_t *blob;      /* vob_tile_write's bytes, into the payload */
    uint32_t len;
} net_tile_result;

typedef struct net_cancel {
    uint64_t epoch;
} net_cancel;

/* Each encoder writes a payload into w (w->failed when it did not fit);
 * each decoder reads a whole payload: 0, or CORE_EPARSE with the problem in
 * err (short, trailing bytes, a field out of range). */
void net_hello_write(net_writer *w, const net_hello *m);
int net_hello_read(const uint8_t *p, size_t n, net_hello *m, char *err, size_t err_size);
void net_auth_write(net_writer *w, const net_auth_msg *m);
int net_auth_read(const uint8_t *p, size_t n, net_auth_msg *m, char *err, size_t err_size);
void net_text_write(net_writer *w, const net_text_msg *m);
int net_text_read(const uint8_t *p, size_t n, net_text_msg *m, char *err, size_t err_size);
void net_pong_write(net_writer *w, const net_pong *m);
int net_pong_read(const uint8_t *p, size_t n, net_pong *m, char *err, size_t err_size);
void net_scene_have_write(net_writer *w, const net_scene_have *m);
int net_scene_have_read(const uint8_t *p, size_t n, net_scene_have *m, char *err, size_t err_size);
void net_scene_ref_write(net_writer *w, const net_scene_ref *m);
int net_scene_ref_read(const uint8_t *p, size_t n, net_scene_ref *m, char *err, size_t err_size);
void net_scene_chunk_write(net_writer *w, const net_scene_chunk *m);
int net_scene_chunk_read(const uint8_t *p, size_t n, net_scene_chunk *m, char *err, size_t err_size);
/* matrices: mover_count * 16 floats (native), written little-endian. */
void net_tile_request_write(net_writer *w, const net_tile_request *m, const float *matrices);
int net_tile_request_read(const uint8_t *p, size_t n, net_tile_request *m, char *err, size_t err_size);
/* The request's mover matrices as floats (out: m->mover_count * 16). */
void net_tile_request_matrices(const net_tile_request *m, float *out);
void net_tile_result_write(net_writer *w, const net_tile_result *m);
int net_tile_result_read(const uint8_t *p, size_t n, net_tile_result *m, char *err, size_t err_size);
void net_cancel_write(net_writer *w, const net_cancel *m);
int net_cancel_read(const uint8_t *p, size_t n, net_cancel *m, char *err, size_t err_size);

/* Decodes one frame body (after the length prefix) of any type as far as
 * its header and payload's own checks go: what the fuzz target drives, and
 * the one switch that says which types exist. 0 or CORE_EPARSE/EINVAL. */
int net_frame_check(const uint8_t *body, size_t len, char *err, size_t err_size);

#endif
