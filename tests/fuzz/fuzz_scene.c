/* The tile fuzz target's scene and request (see fuzz_scene.h). */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "core.h"
#include "core_math.h"
#include "fuzz_scene.h"
#include "lvl.h"

#define TARGET_W 256u
#define TARGET_H 192u

int fuzz_scene_load(fuzz_scene *f, char *err, size_t err_size)
{
    memset(f, 0, sizeof *f);
    char path[SCN_PATH_MAX];
    int rc = lvl_resolve("cornell-sphere", path, sizeof path, err, err_size);
    if (!rc) rc = lvl_load(path, &f->s, err, err_size);
    if (rc) return rc;
    const scn_scene *s = f->s;
    uint32_t portal = UINT32_MAX;
    for (uint32_t p = 0; p < s->portal_count; p++)
        if (!strcmp(s->objects[s->portals[p].object].name, "leftSphere")) portal = p;
    const scn_camera *cam = scn_find_camera(s, "front");
    if (portal == UINT32_MAX || !cam) {
        snprintf(err, err_size, "%s: no leftSphere portal or no front camera", path);
        return CORE_EINVAL;
    }
    scn_view view;
    scn_camera_view(cam, 0, &view);
    mat4 proj, look, vp;
    core_perspective(view.fov_deg, (float)TARGET_W / (float)TARGET_H, CORE_NEAR, CORE_FAR, proj);
    core_look_at(view.eye, view.at, view.up, look);
    glm_mat4_mul(proj, look, vp);
    // The window: the screen rectangle of the portal's bounds (one pixel
    // more each side, so that the border rays miss it and tear cells).
    const scn_portal *pt = &s->portals[portal];
    float x0 = INFINITY, y0 = INFINITY, x1 = -INFINITY, y1 = -INFINITY;
    for (int k = 0; k < 8; k++) {
        vec4 p = { k & 1 ? pt->bmax[0] : pt->bmin[0], k & 2 ? pt->bmax[1] : pt->bmin[1],
                   k & 4 ? pt->bmax[2] : pt->bmin[2], 1 }, q;
        glm_mat4_mulv(vp, p, q);
        float sx = (q[0] / q[3] * 0.5f + 0.5f) * (float)TARGET_W, sy = (q[1] / q[3] * 0.5f + 0.5f) * (float)TARGET_H;
        x0 = fminf(x0, sx), x1 = fmaxf(x1, sx), y0 = fminf(y0, sy), y1 = fmaxf(y1, sy);
    }
    vob_request r = { .id = 7, .window = 3, .scene_hash = s->content_hash, .portal = portal,
                      .x0 = (int32_t)fmaxf(0, floorf(x0) - 1), .y0 = (int32_t)fmaxf(0, floorf(y0) - 1),
                      .x1 = (int32_t)fminf((float)TARGET_W, ceilf(x1) + 1),
                      .y1 = (int32_t)fminf((float)TARGET_H, ceilf(y1) + 1),
                      .width = TARGET_W, .height = TARGET_H, .spacing = 2, .tolerance = 0.5f,
                      .depth = s->max_depth, .lit = true, .shadows = true, .method = VOB_MIRAGE };
    memcpy(r.eye, view.eye, sizeof r.eye);
    memcpy(r.viewproj, vp, sizeof r.viewproj);
    rc = vob_request_check(s, &r, err, err_size);
    if (rc) return rc;
    f->req = r;
    f->tiles = vob_tile_count(&r);
    f->mesh = (vob_ctx){ .scene = s };
    return CORE_OK;
}

void fuzz_scene_free(fuzz_scene *f)
{
    scn_destroy(f->s);
    memset(f, 0, sizeof *f);
}
