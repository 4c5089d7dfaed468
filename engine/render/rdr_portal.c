/* rdr_portal: which mirrors are seen from where, breadth-first. */
#include "rdr_portal.h"

#include <math.h>
#include <string.h>

#include "core.h"

#define EYE_ON_PLANE 1e-7f /* metres: an eye this close to a mirror's plane sees it edge-on */
#define W_MIN 1e-6f        /* clip-space w below which a point counts as behind the eye */

static void mat4_rows_plane(const mat4 m, const vec4 k, vec4 out)
{
    for (int j = 0; j < 4; j++) out[j] = k[0] * m[j][0] + k[1] * m[j][1] + k[2] * m[j][2] + k[3] * m[j][3];
}

uint32_t rdr_node_planes(const rdr_node *n, uint32_t width, uint32_t height, vec4 planes[6])
{
    float nx0 = 2.0f * (float)n->rect.x0 / (float)width - 1.0f;
    float nx1 = 2.0f * (float)n->rect.x1 / (float)width - 1.0f;
    float ny0 = 2.0f * (float)n->rect.y0 / (float)height - 1.0f;
    float ny1 = 2.0f * (float)n->rect.y1 / (float)height - 1.0f;
    const vec4 k[5] = {
        { 1, 0, 0, -nx0 }, { -1, 0, 0, nx1 }, { 0, 1, 0, -ny0 }, { 0, -1, 0, ny1 }, { 0, 0, -1, 1 },
    };
    uint32_t count = 0;
    for (int i = 0; i < 5; i++) mat4_rows_plane(n->viewproj, k[i], planes[count++]);
    if (n->clip_plane[0] != 0 || n->clip_plane[1] != 0 || n->clip_plane[2] != 0)
        glm_vec4_copy((float *)n->clip_plane, planes[count++]);
    return count;
}

bool rdr_box_visible(const vec4 *planes, uint32_t count, const float bmin[3], const float bmax[3])
{
    for (uint32_t i = 0; i < count; i++) {
        const float *p = planes[i];
        float x = p[0] > 0 ? bmax[0] : bmin[0];
        float y = p[1] > 0 ? bmax[1] : bmin[1];
        float z = p[2] > 0 ? bmax[2] : bmin[2];
        if (p[0] * x + p[1] * y + p[2] * z + p[3] < 0) return false;
    }
    return true;
}

/* Sutherland-Hodgman against one plane given as a dot-product callback on
 * 4-vectors; polygons hold at most 3 + planes vertices. */
static uint32_t clip_poly(vec4 *in, uint32_t n, vec4 *out, const vec4 plane)
{
    uint32_t m = 0;
    for (uint32_t i = 0; i < n; i++) {
        float *a = in[i], *b = in[(i + 1) % n];
        float da = glm_vec4_dot(a, (float *)plane), db = glm_vec4_dot(b, (float *)plane);
        if (da >= 0) glm_vec4_copy(a, out[m++]);
        if ((da >= 0) != (db >= 0)) {
            float t = da / (da - db);
            glm_vec4_lerp(a, b, t, out[m++]);
        }
    }
    return m;
}

/* The screen rectangle of a set of world triangles seen from n, within n's rect. */
static bool tris_rect(const rdr_node *n, const float *tris, uint32_t tri_count, uint32_t width, uint32_t height,
                      rdr_rect *out)
{
    bool has_clip = n->clip_plane[0] != 0 || n->clip_plane[1] != 0 || n->clip_plane[2] != 0;
    float x0 = INFINITY, y0 = INFINITY, x1 = -INFINITY, y1 = -INFINITY;
    for (uint32_t t = 0; t < tri_count; t++) {
        vec4 a[8], b[8];
        uint32_t cnt = 3;
        for (int k = 0; k < 3; k++) {
            const float *p = &tris[t * 9 + k * 3];
            glm_vec4_copy((vec4){ p[0], p[1], p[2], 1.0f }, a[k]);
        }
        if (has_clip) {
            cnt = clip_poly(a, cnt, b, n->clip_plane);
            memcpy(a, b, sizeof(vec4) * cnt);
        }
        for (uint32_t k = 0; k < cnt; k++) glm_mat4_mulv((vec4 *)n->viewproj, a[k], b[k]);
        cnt = clip_poly(b, cnt, a, (vec4){ 0, 0, 0, 1 }); // w >= 0 ...
        for (uint32_t k = 0; k < cnt; k++) {
            float w = fmaxf(a[k][3], W_MIN); // ... and strictly in front of the eye
            float px = (a[k][0] / w * 0.5f + 0.5f) * (float)width;
            float py = (a[k][1] / w * 0.5f + 0.5f) * (float)height;
            x0 = fminf(x0, px);
            y0 = fminf(y0, py);
            x1 = fmaxf(x1, px);
            y1 = fmaxf(y1, py);
        }
    }
    if (!(x0 < x1) || !(y0 < y1)) return false;
    // Conservative by one pixel: rasterisation rounds, the scissor must not.
    rdr_rect r = {
        .x0 = (int32_t)fmaxf(floorf(x0) - 1.0f, (float)n->rect.x0),
        .y0 = (int32_t)fmaxf(floorf(y0) - 1.0f, (float)n->rect.y0),
        .x1 = (int32_t)fminf(ceilf(x1) + 1.0f, (float)n->rect.x1),
        .y1 = (int32_t)fminf(ceilf(y1) + 1.0f, (float)n->rect.y1),
    };
    if (r.x0 >= r.x1 || r.y0 >= r.y1) return false;
    *out = r;
    return true;
}

bool rdr_mirror_rect(const rdr_node *n, const rdr_mirror *m, uint32_t width, uint32_t height,
                     rdr_rect *out)
{
    if (fabsf(core_plane_dist(m->plane, n->eye)) < EYE_ON_PLANE) return false;
    return tris_rect(n, m->tris, m->tri_count, width, height, out);
}

bool rdr_box_rect(const rdr_node *n, const float bmin[3], const float bmax[3], uint32_t width, uint32_t height,
                  rdr_rect *out)
{
    // The box's six faces as twelve triangles.
    float c[8][3];
    for (int i = 0; i < 8; i++) {
        c[i][0] = (i & 1) ? bmax[0] : bmin[0];
        c[i][1] = (i & 2) ? bmax[1] : bmin[1];
        c[i][2] = (i & 4) ? bmax[2] : bmin[2];
    }
    static const int f[6][4] = { { 0, 1, 3, 2 }, { 4, 5, 7, 6 }, { 0, 1, 5, 4 },
                                 { 2, 3, 7, 6 }, { 0, 2, 6, 4 }, { 1, 3, 7, 5 } };
    float tris[12 * 9];
    for (int k = 0; k < 6; k++) {
        const int q[6] = { f[k][0], f[k][1], f[k][2], f[k][0], f[k][2], f[k][3] };
        for (int v = 0; v < 6; v++) memcpy(&tris[(k * 6 + v) * 3], c[q[v]], 3 * sizeof(float));
    }
    return tris_rect(n, tris, 12, width, height, out);
}

static uint64_t mix(uint64_t h, uint64_t v)
{
    h ^= v + 0x9E3779B97F4A7C15ull + (h << 6) + (h >> 2);
    return h * 0xff51afd7ed558ccdull;
}

void rdr_tree_build(rdr_tree *t, const rdr_tree_desc *d, const rdr_mirror *mirrors, uint32_t mirror_count,
                    const rdr_curved *curved, uint32_t curved_count)
{
    uint32_t max_nodes = d->max_nodes && d->max_nodes < RDR_TREE_MAX ? d->max_nodes : RDR_TREE_MAX;
    uint32_t min_pixels = d->min_pixels ? d->min_pixels : 1;
    t->count = 1;
    t->truncated = false;
    rdr_node *root = &t->nodes[0];
    memset(root, 0, sizeof *root);
    root->kind = RDR_NODE_VIEW;
    root->parent = -1;
    root->mirror = -1;
    root->curved = -1;
    root->key = 0x6d69726167650000ull; // "mirage"
    mat4 proj;
    core_perspective(d->fov_deg, (float)d->width / (float)d->height, CORE_NEAR, CORE_FAR, proj);
    core_look_at(d->eye, d->at, d->up, root->view);
    glm_mat4_mul(proj, root->view, root->viewproj);
    glm_vec3_copy((float *)d->eye, root->eye);
    root->rect = (rdr_rect){ 0, 0, (int32_t)d->width, (int32_t)d->height };

    // Breadth-first: nodes are appended in level order, children contiguous.
    for (uint32_t i = 0; i < t->count; i++) {
        rdr_node *n = &t->nodes[i];
        n->first_child = t->count;
        n->child_count = 0;
        if (n->kind != RDR_NODE_VIEW || n->level >= d->max_depth) continue;
        for (uint32_t mi = 0; mi < mirror_count; mi++) {
            if ((int32_t)mi == n->mirror) continue; // the mirror we look out of
            const rdr_mirror *m = &mirrors[mi];
            rdr_rect r;
            if (!rdr_mirror_rect(n, m, d->width, d->height, &r)) continue;
            if ((uint64_t)(r.x1 - r.x0) * (uint64_t)(r.y1 - r.y0) < min_pixels ||
                t->count >= max_nodes) {
                t->truncated = true;
                continue;
            }
            rdr_node *c = &t->nodes[t->count++];
            memset(c, 0, sizeof *c);
            c->kind = RDR_NODE_VIEW;
            c->parent = (int32_t)i;
            c->mirror = (int32_t)mi;
            c->curved = -1;
            c->key = mix(n->key, mi + 1);
            c->level = n->level + 1;
            c->rect = r;
            c->flipped = !n->flipped;
            mat4 refl;
            core_reflection(m->plane, refl);
            glm_mat4_mul(n->view, refl, c->view);
            glm_mat4_mul(proj, c->view, c->viewproj);
            glm_mat4_mulv3(refl, n->eye, 1.0f, c->eye);
            float side = core_plane_dist(m->plane, n->eye) >= 0 ? 1.0f : -1.0f;
            glm_vec4_scale((float *)m->plane, side, c->clip_plane);
            n->child_count++;
        }
        // Curved portals seen from this view: leaves, drawn with virtual objects.
        for (uint32_t ci = 0; ci < curved_count; ci++) {
            rdr_rect r;
            if (!rdr_box_rect(n, curved[ci].bmin, curved[ci].bmax, d->width, d->height, &r)) continue;
            if ((uint64_t)(r.x1 - r.x0) * (uint64_t)(r.y1 - r.y0) < min_pixels || t->count >= max_nodes) {
                t->truncated = true;
                continue;
            }
            rdr_node *c = &t->nodes[t->count++];
            *c = *n;
            c->kind = RDR_NODE_VOBJ;
            c->parent = (int32_t)i;
            c->mirror = -1;
            c->curved = (int32_t)ci;
            c->key = mix(n->key, 0x100000000ull + curved[ci].portal);
            c->level = n->level + 1;
            c->rect = r;
            c->first_child = c->child_count = 0;
            n->child_count++;
        }
    }
}
