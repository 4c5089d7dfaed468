/* net_auth: handshake, stream and key files (see net_auth.h). */
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "core.h"
#include "net_auth.h"

#define KDF_CONTEXT "MIRAGE-1"  /* crypto_kdf_CONTEXTBYTES = 8 */
enum { KDF_ENGINE_PROOF = 1, KDF_WORKER_PROOF, KDF_ENGINE_STREAM, KDF_WORKER_STREAM };

int net_crypto_init(void) { return sodium_init() < 0 ? CORE_EINVAL : CORE_OK; }

void net_hs_init(net_handshake *hs, net_role role, const uint8_t psk[NET_KEY_BYTES])
{
    memset(hs, 0, sizeof *hs);
    hs->role = role;
    memcpy(hs->psk, psk, NET_KEY_BYTES);
    crypto_kx_keypair(hs->pk, hs->sk);
    randombytes_buf(hs->nonce, sizeof hs->nonce);
    crypto_generichash_init(&hs->transcript, NULL, 0, sizeof hs->th);
}

void net_hs_absorb(net_handshake *hs, const uint8_t *body, size_t len)
{
    uint8_t n[8];
    for (int i = 0; i < 8; i++) n[i] = (uint8_t)((uint64_t)len >> (8 * i));
    crypto_generichash_update(&hs->transcript, n, sizeof n); // each message delimited
    crypto_generichash_update(&hs->transcript, body, len);
}

int net_hs_derive(net_handshake *hs, const uint8_t peer_pk[32])
{
    uint8_t rx[crypto_kx_SESSIONKEYBYTES], tx[crypto_kx_SESSIONKEYBYTES];
    int rc = hs->role == NET_ROLE_ENGINE ? crypto_kx_client_session_keys(rx, tx, hs->pk, hs->sk, peer_pk)
                                         : crypto_kx_server_session_keys(rx, tx, hs->pk, hs->sk, peer_pk);
    if (rc) return CORE_EINVAL;
    crypto_generichash_final(&hs->transcript, hs->th, sizeof hs->th);
    // master = BLAKE2b_psk(engine->worker key || worker->engine key || transcript)
    const uint8_t *e2w = hs->role == NET_ROLE_ENGINE ? tx : rx, *w2e = hs->role == NET_ROLE_ENGINE ? rx : tx;
    uint8_t master[crypto_kdf_KEYBYTES];
    crypto_generichash_state st;
    crypto_generichash_init(&st, hs->psk, NET_KEY_BYTES, sizeof master);
    crypto_generichash_update(&st, e2w, crypto_kx_SESSIONKEYBYTES);
    crypto_generichash_update(&st, w2e, crypto_kx_SESSIONKEYBYTES);
    crypto_generichash_update(&st, hs->th, sizeof hs->th);
    crypto_generichash_final(&st, master, sizeof master);
    bool engine = hs->role == NET_ROLE_ENGINE;
    crypto_kdf_derive_from_key(hs->mine, 32, engine ? KDF_ENGINE_PROOF : KDF_WORKER_PROOF, KDF_CONTEXT, master);
    crypto_kdf_derive_from_key(hs->theirs, 32, engine ? KDF_WORKER_PROOF : KDF_ENGINE_PROOF, KDF_CONTEXT, master);
    crypto_kdf_derive_from_key(hs->tx_key, 32, engine ? KDF_ENGINE_STREAM : KDF_WORKER_STREAM, KDF_CONTEXT, master);
    crypto_kdf_derive_from_key(hs->rx_key, 32, engine ? KDF_WORKER_STREAM : KDF_ENGINE_STREAM, KDF_CONTEXT, master);
    sodium_memzero(master, sizeof master);
    sodium_memzero(rx, sizeof rx);
    sodium_memzero(tx, sizeof tx);
    hs->derived = true;
    return CORE_OK;
}

void net_hs_proof(net_handshake *hs, net_stream *st, net_auth_msg *out)
{
    CORE_ASSERT(hs->derived);
    crypto_auth(out->mac, hs->th, sizeof hs->th, hs->mine);
    crypto_secretstream_xchacha20poly1305_init_push(&st->tx, out->header, hs->tx_key);
}

int net_hs_verify(net_handshake *hs, net_stream *st, const net_auth_msg *m)
{
    CORE_ASSERT(hs->derived);
    if (crypto_auth_verify(m->mac, hs->th, sizeof hs->th, hs->theirs)) return CORE_EINVAL;
    if (crypto_secretstream_xchacha20poly1305_init_pull(&st->rx, m->header, hs->rx_key)) return CORE_EINVAL;
    return CORE_OK;
}

void net_hs_wipe(net_handshake *hs) { sodium_memzero(hs, sizeof *hs); }

void net_stream_seal(net_stream *st, const uint8_t *in, size_t n, uint8_t *out)
{
    crypto_secretstream_xchacha20poly1305_push(&st->tx, out, NULL, in, n, NULL, 0, 0);
}

int net_stream_open(net_stream *st, const uint8_t *in, size_t n, uint8_t *out)
{
    unsigned char tag;
    if (n < NET_STREAM_ABYTES) return CORE_EINVAL;
    if (crypto_secretstream_xchacha20poly1305_pull(&st->rx, out, NULL, &tag, in, n, NULL, 0)) return CORE_EINVAL;
    return tag == 0 ? CORE_OK : CORE_EINVAL;
}

/* ---- keys -------------------------------------------------------------------------- */
int net_key_read(const char *path, uint8_t key[NET_KEY_BYTES], char *err, size_t err_size)
{
    int fd = open(path, O_RDONLY | O_NOFOLLOW | O_CLOEXEC);
    if (fd < 0) {
        snprintf(err, err_size, "%s: cannot open the key file: %s", path, strerror(errno));
        return CORE_EIO;
    }
    struct stat sb;
    if (fstat(fd, &sb) || !S_ISREG(sb.st_mode)) {
        snprintf(err, err_size, "%s: not a regular file", path);
        close(fd);
        return CORE_EIO;
    }
    // Another user's key (root's aside, as systemd's credentials may be)
    // could be replaced or read by that user.
    if (sb.st_uid != geteuid() && sb.st_uid != 0) {
        snprintf(err, err_size, "%s: owned by uid %u: a key must belong to the user running this (uid %u) or to root",
                 path, (unsigned)sb.st_uid, (unsigned)geteuid());
        close(fd);
        return CORE_EINVAL;
    }
    if (sb.st_mode & 077) {
        snprintf(err, err_size, "%s: permissions %04o are too open: a key must be readable by its owner only (chmod 600)",
                 path, (unsigned)(sb.st_mode & 07777));
        close(fd);
        return CORE_EINVAL;
    }
    char text[256];
    ssize_t n = read(fd, text, sizeof text - 1);
    close(fd);
    if (n < 0) {
        snprintf(err, err_size, "%s: cannot read the key file: %s", path, strerror(errno));
        return CORE_EIO;
    }
    text[n] = 0;
    const char *end = NULL;
    size_t bin = 0;
    const char *p = text;
    while (*p == ' ' || *p == '\t' || *p == '\n' || *p == '\r') p++;
    if (sodium_hex2bin(key, NET_KEY_BYTES, p, strlen(p), NULL, &bin, &end) || bin != NET_KEY_BYTES) {
        snprintf(err, err_size, "%s: not a key (64 hex digits, as mirage-worker --new-key writes)", path);
        sodium_memzero(text, sizeof text);
        return CORE_EINVAL;
    }
    while (*end == ' ' || *end == '\t' || *end == '\n' || *end == '\r') end++;
    bool trailing = *end != 0;
    sodium_memzero(text, sizeof text);
    if (trailing) {
        sodium_memzero(key, NET_KEY_BYTES);
        snprintf(err, err_size, "%s: not a key (64 hex digits, as mirage-worker --new-key writes)", path);
        return CORE_EINVAL;
    }
    return CORE_OK;
}

int net_key_new(const char *path, char *err, size_t err_size)
{
    int fd = open(path, O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
    if (fd < 0) {
        snprintf(err, err_size, "%s: cannot create the key file: %s", path, strerror(errno));
        return CORE_EIO;
    }
    uint8_t key[NET_KEY_BYTES];
    char hex[2 * NET_KEY_BYTES + 2];
    randombytes_buf(key, sizeof key);
    sodium_bin2hex(hex, sizeof hex, key, sizeof key);
    size_t n = strlen(hex);
    hex[n++] = '\n';
    bool ok = fchmod(fd, 0600) == 0 && write(fd, hex, n) == (ssize_t)n;
    ok = (close(fd) == 0) && ok;
    sodium_memzero(key, sizeof key);
    sodium_memzero(hex, sizeof hex);
    if (!ok) {
        snprintf(err, err_size, "%s: cannot write the key file: %s", path, strerror(errno));
        unlink(path);
        return CORE_EIO;
    }
    return CORE_OK;
}
