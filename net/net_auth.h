/* net_auth: the handshake's cryptography and the encrypted stream after it
 * (DESIGN §5), all of it libsodium's; no sockets.
 *
 *   engine -> worker  HELLO  ephemeral X25519 key, nonce, kernel fingerprint
 *   worker -> engine  HELLO  the same
 *   both              AUTH   proof of the pre-shared key, stream header
 *
 * Both HELLO frames, as sent, make the transcript. crypto_kx gives the two
 * directions' keys; hashed with the transcript under the pre-shared key
 * (BLAKE2b keyed) they make one master key, from which crypto_kdf derives
 * each role's proof key and each direction's stream key. A proof is
 * crypto_auth over the transcript with the sender's role key: a recorded
 * handshake replayed later meets the peer's fresh ephemeral key and nonce
 * and fails, and a proof reflected back to its sender fails because the
 * roles' keys differ. Without the pre-shared key neither proof can be
 * made, and nothing after it can be read. After AUTH every frame is one
 * crypto_secretstream message per direction (in order, 17 bytes more). */
#ifndef MIRAGE_NET_AUTH_H
#define MIRAGE_NET_AUTH_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include <sodium.h>

#include "net_proto.h"

#define NET_STREAM_ABYTES crypto_secretstream_xchacha20poly1305_ABYTES

typedef enum net_role { NET_ROLE_ENGINE = 0, NET_ROLE_WORKER = 1 } net_role;

typedef struct net_handshake {
    net_role role;
    uint8_t psk[NET_KEY_BYTES];
    uint8_t pk[crypto_kx_PUBLICKEYBYTES], sk[crypto_kx_SECRETKEYBYTES];
    uint8_t nonce[32];
    crypto_generichash_state transcript;
    uint8_t mine[32], theirs[32];           /* proof keys: this side's, the peer's */
    uint8_t tx_key[32], rx_key[32];         /* stream keys */
    uint8_t th[32];                          /* the transcript's hash */
    bool derived;
} net_handshake;

typedef struct net_stream {
    crypto_secretstream_xchacha20poly1305_state tx, rx;
} net_stream;

/* libsodium's sodium_init, once (any thread). Returns 0 or CORE_EINVAL. */
int net_crypto_init(void);

/* A fresh ephemeral key pair and nonce for one handshake. */
void net_hs_init(net_handshake *hs, net_role role, const uint8_t psk[NET_KEY_BYTES]);
/* Adds a HELLO frame's body (header and payload, as on the wire) to the
 * transcript: this side's and the peer's, engine's first. */
void net_hs_absorb(net_handshake *hs, const uint8_t *body, size_t len);
/* With both HELLOs absorbed and the peer's public key: the session's keys.
 * CORE_EINVAL for a key crypto_kx refuses. */
int net_hs_derive(net_handshake *hs, const uint8_t peer_pk[32]);
/* This side's AUTH: its proof, and the header of its sending stream (st->tx
 * starts here). */
void net_hs_proof(net_handshake *hs, net_stream *st, net_auth_msg *out);
/* Checks the peer's AUTH (its proof, constant time) and starts st->rx from
 * its header. CORE_EINVAL when the proof fails: another key, a replay or a
 * reflection. */
int net_hs_verify(net_handshake *hs, net_stream *st, const net_auth_msg *m);
/* Wipes the handshake's secrets. */
void net_hs_wipe(net_handshake *hs);

/* Encrypts n bytes into out (n + NET_STREAM_ABYTES; not over in). */
void net_stream_seal(net_stream *st, const uint8_t *in, size_t n, uint8_t *out);
/* Decrypts n bytes (at least NET_STREAM_ABYTES) into out (n - ABYTES; not
 * over in). CORE_EINVAL for a forged, reordered or damaged message. */
int net_stream_open(net_stream *st, const uint8_t *in, size_t n, uint8_t *out);

/* ---- keys -------------------------------------------------------------------------- */
/* Reads a key file: 64 hex digits (whitespace around them allowed). It must
 * be a regular file (a symbolic link is not followed), owned by the
 * effective uid or by root, and neither readable nor writable by group or
 * others (any of the bits 077 refuses it), as ssh refuses a key. Returns 0,
 * or CORE_EIO/EINVAL with one line "FILE: problem" in err. */
int net_key_read(const char *path, uint8_t key[NET_KEY_BYTES], char *err, size_t err_size);
/* Writes a fresh random key (mode 0600; an existing file is not replaced). */
int net_key_new(const char *path, char *err, size_t err_size);

#endif
