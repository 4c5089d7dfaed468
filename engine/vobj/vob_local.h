/* vob_local: what the virtual-object files share privately. */
#ifndef MIRAGE_VOB_LOCAL_H
#define MIRAGE_VOB_LOCAL_H

#include "vob.h"

typedef struct vob_scene_info {
    const scn_scene *scene;
    const uint32_t *tri_object;
} vob_scene_info;

/* The primary direction through screen position (px, py) of a request; inv
 * is the inverse of its view-projection. Any thread. */
void vob__direction(const vob_request *r, const float inv[16], float px, float py, float dir[3]);
/* Traces the ray through screen position (px, py); adds its casts to *rays. */
void vob__trace_at(const vob_ctx *c, const vob_request *r, const float inv[16], float px, float py, vob_hit *out,
                   uint64_t *rays);
/* Builds a traced tile's triangles: its cells, and its torn cells again at
 * one ray per pixel (vob_assemble.c). */
void vob__tile_mesh(const vob_ctx *c, const vob_request *r, const float inv[16], vob_tile *t);

#endif
