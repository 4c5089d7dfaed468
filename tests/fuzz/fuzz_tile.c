/* libFuzzer target: the tile-result validator, vob_tile_read
 * (engine/vobj/vob_blob.c), against one fixed scene and request
 * (fuzz_scene.h: cornell-sphere's curved mirror, loaded once).
 *
 * Input: a selector byte, then the blob. The selector's low 7 bits modulo
 * the request's tile count are the tile the blob must answer. Its top bit
 * set passes the blob as it came; clear (the seeds'), the harness first
 * writes the right checksum into its last 8 bytes, as a sender would, so
 * that mutations get past the checksum to the checks behind it instead of
 * all ending there. The blob is copied into a buffer of exactly its size
 * (AddressSanitizer sees any read past it).
 *
 * A blob the validator accepts must then be meshed (vob_mesh_tile trusts
 * what the validator accepts: it must survive any of them) and written
 * again by vob_tile_write to the very same bytes; abort() when not. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "core.h"
#include "fuzz_scene.h"

int LLVMFuzzerInitialize(int *argc, char ***argv);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static fuzz_scene g;

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    char err[1024];
    if (fuzz_scene_load(&g, err, sizeof err)) {
        fprintf(stderr, "fuzz_tile: %s\n", err);
        exit(1);
    }
    return 0;
}

/* vob_blob.c's checksum (FNV-1a, 64 bits) over all but the last 8 bytes, into them. */
static void reseal(uint8_t *b, size_t len)
{
    uint64_t h = 1469598103934665603ull;
    for (size_t i = 0; i + 8 < len; i++) h = (h ^ b[i]) * 1099511628211ull;
    for (int i = 0; i < 8; i++) b[len - 8 + i] = (uint8_t)(h >> (8 * i));
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size < 1) return 0;
    uint32_t index = (data[0] & 0x7fu) % g.tiles;
    size_t len = size - 1;
    uint8_t *blob = malloc(len ? len : 1);
    if (len) memcpy(blob, data + 1, len);
    if (!(data[0] & 0x80) && len >= 8) reseal(blob, len);
    vob_tile t;
    char err[256];
    if (vob_tile_read(g.s, &g.req, index, blob, len, &t, err, sizeof err) == CORE_OK) {
        vob_mesh_tile(&g.mesh, &g.req, &t);
        size_t n = vob_tile_blob_size(&t);
        uint8_t *again = malloc(n ? n : 1);
        size_t wrote = vob_tile_write(&t, again);
        if (n != len || wrote != n || memcmp(again, blob, len)) {
            fprintf(stderr, "fuzz_tile: tile %u: a blob of %zu bytes accepted, written again as %zu other bytes\n",
                    index, len, wrote);
            abort();
        }
        free(again);
        vob_tile_release(&t);
    }
    free(blob);
    return 0;
}
