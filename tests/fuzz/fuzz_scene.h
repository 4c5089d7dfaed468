/* The fixed scene and request of the tile fuzz target (fuzz_tile.c) and of
 * its seeds (make_seeds.c): the cornell-sphere level, the smallest shipped
 * level with a curved mirror, and a checked request for that mirror (the
 * leftSphere portal) seen from the level's `front` camera over a 256 x 192
 * target, its window the sphere's screen rectangle: lit with shadow rays,
 * lattice spacing 2, tolerance 0.5 (merging and refinement both happen). */
#ifndef MIRAGE_FUZZ_SCENE_H
#define MIRAGE_FUZZ_SCENE_H

#include <stddef.h>
#include <stdint.h>

#include "vob.h"

typedef struct fuzz_scene {
    scn_scene *s;
    vob_request req;          /* passes vob_request_check */
    uint32_t tiles;           /* vob_tile_count(&req) */
    vob_ctx mesh;             /* what vob_mesh_tile reads: the scene alone (no rays) */
} fuzz_scene;

/* 0, or an error with one line in err. */
int fuzz_scene_load(fuzz_scene *f, char *err, size_t err_size);
void fuzz_scene_free(fuzz_scene *f);

#endif
