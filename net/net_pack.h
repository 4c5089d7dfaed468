/* net_pack: a level as one byte string, and back into files.
 *
 * A pack holds every file a level was loaded from (scn_scene.files: JSON,
 * OBJ, MTL, textures), each with its path relative to the JSON's folder,
 * the JSON first; a file outside that folder is never packed. Its SHA-256 is the level's content hash
 * on the wire: a worker holds levels by it.
 *
 *   "MPK1"  u32 file count  { u16 path length, path, u64 size, bytes }...
 *
 * Unpacking trusts nothing: paths are relative, without "." or ".."
 * components or control characters, sizes add up to the pack. */
#ifndef MIRAGE_NET_PACK_H
#define MIRAGE_NET_PACK_H

#include <stddef.h>
#include <stdint.h>

#include "net_proto.h"
#include "scn.h"

#define NET_PACK_MAX_FILES 4096
#define NET_PACK_MAX_BYTES (1ull << 30)

typedef struct net_pack {
    uint8_t *bytes;            /* core_free */
    size_t size;
    uint8_t hash[NET_HASH_BYTES];
} net_pack;

/* Packs the files of loaded scene s (read again from disk). 0, or
 * CORE_EIO (unreadable, not a regular file) / CORE_EINVAL (outside the
 * level's folder) with one line naming the file in err. */
int net_pack_level(const scn_scene *s, net_pack *out, char *err, size_t err_size);
/* The SHA-256 of bytes. */
void net_pack_hash(const uint8_t *bytes, size_t size, uint8_t out[NET_HASH_BYTES]);
/* Hex of a hash's first bytes, for logs ("3fa2c1d0e9b8"). */
void net_hash_short(const uint8_t hash[NET_HASH_BYTES], char out[13]);
/* Writes a pack's files under dir (which exists) and the JSON's path into
 * json (json_size bytes). 0, or CORE_EINVAL (malformed pack) / CORE_EIO with
 * one line in err. */
int net_pack_unpack(const uint8_t *bytes, size_t size, const char *dir, char *json, size_t json_size, char *err,
                    size_t err_size);

#endif
