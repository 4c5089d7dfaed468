/* vob_cell: whether neighbouring hits make one smooth sheet, and how far a
 * cell's triangles are from a ray inside them. Pure functions of hits. */
#include <math.h>

#include "core_math.h"
#include "vob_local.h"

/* The same surface along the same path, and the same lights. */
static bool same_surface(const scn_scene *s, const vob_hit *a, const vob_hit *b)
{
    if (a->status != b->status || a->signature != b->signature) return false;
    if (a->status == VOB_BACKGROUND) return true;
    if (a->lights != b->lights) return false; // a shadow edge runs through: refined to the pixel
    return a->material == b->material && s->tri_object[a->tri] == s->tri_object[b->tri];
}

bool vob__same_sheet(const scn_scene *s, const vob_hit *a, const vob_hit *b)
{
    if (!same_surface(s, a, b)) return false;
    if (a->status == VOB_BACKGROUND) return true;
    float lo = fminf(a->length, b->length), hi = fmaxf(a->length, b->length);
    if (hi - lo > VOB_DEPTH_JUMP * lo) return false;
    return glm_vec3_dot((float *)a->normal, (float *)b->normal) >= VOB_CREASE_COS;
}

/* Receiver-space winding of (a, b, c) about the receiver normal. */
static float winding(const vob_hit *a, const vob_hit *b, const vob_hit *c)
{
    vec3 e1, e2, n;
    glm_vec3_sub((float *)b->pos, (float *)a->pos, e1);
    glm_vec3_sub((float *)c->pos, (float *)a->pos, e2);
    glm_vec3_cross(e1, e2, n);
    return glm_vec3_dot(n, (float *)a->normal);
}

vob_cell_kind vob__classify(const scn_scene *s, const vob_hit *const q[4])
{
    int inside = 0;
    for (int k = 0; k < 4; k++) inside += q[k]->status != VOB_OUTSIDE;
    if (inside == 0) return VOB_CELL_EMPTY;
    if (inside < 4) return VOB_CELL_TORN;
    for (int k = 1; k < 4; k++)
        if (!vob__same_sheet(s, q[0], q[k])) return VOB_CELL_TORN;
    if (q[0]->status == VOB_SURFACE) {
        float w1 = winding(q[0], q[1], q[2]), w2 = winding(q[0], q[2], q[3]);
        if ((w1 > 0 && w2 < 0) || (w1 < 0 && w2 > 0)) return VOB_CELL_TORN; // a fold runs through the cell
    }
    return VOB_CELL_SMOOTH;
}

void vob__fit(const scn_scene *s, const vob_hit *const q[4], float size, bool lit, bool colour, vob_fit *f)
{
    f->colour = colour;
    for (int k = 0; k < 4; k++) f->q[k] = q[k];
    f->size = size;
    f->surface = q[0]->status == VOB_SURFACE;
    const scn_material *m = f->surface ? &s->materials[q[0]->material] : NULL;
    f->highlights = lit && m && m->kind == SCN_MAT_DIFFUSE && fmaxf(m->ks[0], fmaxf(m->ks[1], m->ks[2])) > 0;
    f->ok = true;
    if (!f->surface) return;
    for (int k = 0; k < 3; k++) {
        f->ju[k] = (q[1]->pos[k] - q[0]->pos[k] + q[2]->pos[k] - q[3]->pos[k]) * 0.5f / size;
        f->jv[k] = (q[3]->pos[k] - q[0]->pos[k] + q[2]->pos[k] - q[1]->pos[k]) * 0.5f / size;
    }
    float a = glm_vec3_dot(f->ju, f->ju), b = glm_vec3_dot(f->ju, f->jv), c = glm_vec3_dot(f->jv, f->jv);
    float det = a * c - b * b;
    f->ok = det > 1e-12f * (a * c) && det > 0;
    if (f->ok) {
        f->inv[0] = c / det;
        f->inv[1] = -b / det;
        f->inv[2] = a / det;
        f->area = sqrtf(det);
    }
}

float vob__fit_error(const scn_scene *s, const vob_fit *f, float u, float v, const vob_hit *h)
{
    const vob_hit *const *q = f->q;
    // Neighbours' lengths and normals are compared with what the cell
    // interpolates here, not with a corner that may lie cells away.
    if (!same_surface(s, q[0], h)) return INFINITY;
    // The triangle (q0 q1 q2) holds u >= v, (q0 q2 q3) the rest.
    float w[4];
    if (u >= v) w[0] = 1 - u, w[1] = u - v, w[2] = v, w[3] = 0;
    else w[0] = 1 - v, w[1] = 0, w[2] = u, w[3] = v - u;
    float len = 0;
    for (int k = 0; k < 4; k++) len += w[k] * q[k]->length;
    if (fabsf(h->length - len) > VOB_DEPTH_JUMP * fminf(len, h->length)) return INFINITY;
    // What the path carries must interpolate too: its weight and own colour
    // (glass's Fresnel terms vary fast), and, where the receiver shows
    // highlights, the last segment's direction.
    float tv[3] = { 0, 0, 0 }, nv[3] = { 0, 0, 0 };
    for (int c = 0; c < 3; c++) {
        float wt = 0, add = 0;
        for (int k = 0; k < 4; k++) {
            wt += w[k] * q[k]->weight[c];
            add += w[k] * q[k]->add[c];
            tv[c] += w[k] * q[k]->to_viewer[c];
            nv[c] += w[k] * q[k]->normal[c];
        }
        if (f->colour && (fabsf(wt - h->weight[c]) > VOB_COLOUR_ERROR || fabsf(add - h->add[c]) > VOB_COLOUR_ERROR))
            return INFINITY;
    }
    float tn = sqrtf(tv[0] * tv[0] + tv[1] * tv[1] + tv[2] * tv[2]);
    if (f->colour && f->highlights && tn > 0 &&
        (tv[0] * h->to_viewer[0] + tv[1] * h->to_viewer[1] + tv[2] * h->to_viewer[2]) < VOB_TURN_COS * tn)
        return INFINITY;
    if (!f->surface) return 0; // the sky: one colour, any direction
    float nn = sqrtf(nv[0] * nv[0] + nv[1] * nv[1] + nv[2] * nv[2]);
    if (!(nv[0] * h->normal[0] + nv[1] * h->normal[1] + nv[2] * h->normal[2] >= VOB_CREASE_COS * nn)) return INFINITY;
    if (!f->ok) return INFINITY;
    float e[3];
    for (int k = 0; k < 3; k++)
        e[k] = h->pos[k] - (w[0] * q[0]->pos[k] + w[1] * q[1]->pos[k] + w[2] * q[2]->pos[k] + w[3] * q[3]->pos[k]);
    // Least squares: the screen offset whose receiver offset is nearest e.
    float r1 = glm_vec3_dot((float *)f->ju, e), r2 = glm_vec3_dot((float *)f->jv, e);
    float du = f->inv[0] * r1 + f->inv[1] * r2, dv = f->inv[1] * r1 + f->inv[2] * r2;
    // What is left off the cell's plane (a curved receiver), in pixels of
    // the cell's footprint there.
    float off2 = 0;
    for (int k = 0; k < 3; k++) {
        float o = e[k] - du * f->ju[k] - dv * f->jv[k];
        off2 += o * o;
    }
    float px = sqrtf(du * du + dv * dv + off2 / f->area);
    return isfinite(px) ? px : INFINITY;
}
