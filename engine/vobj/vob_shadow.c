/* vob_shadow: the lit and shadow pieces, looked up by receiver point.
 *
 * Each piece triangle is kept as the barycentrics of its corners in its
 * source triangle: barycentrics do not change when a mover moves the
 * triangle, so a hit's own (vob_hit.bary) finds its piece at any pose.
 * A triangle cut into many pieces (a floor under several lights) gets a
 * GRID x GRID grid over its barycentric square, each cell listing the
 * pieces whose bounds meet it. */
#include <math.h>
#include <string.h>

#include "core.h"
#include "shd.h"
#include "vob.h"

#define GRID 8
#define GRID_FROM 12 /* pieces in a triangle from which it gets a grid */

struct vob_shadow {
    uint64_t version, pose;
    uint32_t tri_count;
    uint32_t *first;              /* per loaded triangle: its pieces [first[t], first[t + 1]) */
    float (*bary)[6];             /* per piece: (b1, b2) of its three corners */
    uint64_t *lights;
    uint32_t *grid;               /* per triangle: its grid's first cell + 1 in cells (0: none) */
    uint32_t *cells;              /* per cell: [cells[c], cells[c + 1]) in cell_pieces */
    uint32_t *cell_pieces;
};

static uint64_t fnv(uint64_t h, const void *p, size_t n)
{
    const uint8_t *b = p;
    for (size_t i = 0; i < n; i++) h = (h ^ b[i]) * 1099511628211ull;
    return h;
}

/* Barycentrics (of corners 1 and 2) of point p in triangle (a, b, c). */
static void bary_of(const float a[3], const float b[3], const float c[3], const float p[3], float out[2])
{
    double e1[3], e2[3], q[3];
    for (int k = 0; k < 3; k++) e1[k] = b[k] - a[k], e2[k] = c[k] - a[k], q[k] = p[k] - a[k];
    double n[3] = { e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0] };
    double nn = n[0] * n[0] + n[1] * n[1] + n[2] * n[2];
    if (nn <= 0) {
        out[0] = out[1] = 0;
        return;
    }
    double t1[3] = { q[1] * e2[2] - q[2] * e2[1], q[2] * e2[0] - q[0] * e2[2], q[0] * e2[1] - q[1] * e2[0] };
    double t2[3] = { e1[1] * q[2] - e1[2] * q[1], e1[2] * q[0] - e1[0] * q[2], e1[0] * q[1] - e1[1] * q[0] };
    out[0] = (float)((t1[0] * n[0] + t1[1] * n[1] + t1[2] * n[2]) / nn);
    out[1] = (float)((t2[0] * n[0] + t2[1] * n[1] + t2[2] * n[2]) / nn);
}

static void build_grids(vob_shadow *sh)
{
    sh->grid = core_calloc((size_t)sh->tri_count + 1, sizeof *sh->grid);
    size_t ncell = 0, cap_cells = 0, npiece = 0, cap_pieces = 0;
    for (uint32_t t = 0; t < sh->tri_count; t++) {
        if (sh->first[t + 1] - sh->first[t] < GRID_FROM) continue;
        sh->grid[t] = (uint32_t)ncell + 1;
        for (int cy = 0; cy < GRID; cy++)
            for (int cx = 0; cx < GRID; cx++) {
                sh->cells = core_grow(sh->cells, sizeof *sh->cells, ncell + 2, &cap_cells);
                sh->cells[ncell++] = (uint32_t)npiece;
                float x0 = (float)cx / GRID, x1 = (float)(cx + 1) / GRID, y0 = (float)cy / GRID, y1 = (float)(cy + 1) / GRID;
                for (uint32_t p = sh->first[t]; p < sh->first[t + 1]; p++) {
                    const float *b = sh->bary[p];
                    float lx = fminf(b[0], fminf(b[2], b[4])), hx = fmaxf(b[0], fmaxf(b[2], b[4]));
                    float ly = fminf(b[1], fminf(b[3], b[5])), hy = fmaxf(b[1], fmaxf(b[3], b[5]));
                    const float e = 1e-4f; // rounding at a cell's border
                    if (hx < x0 - e || lx > x1 + e || hy < y0 - e || ly > y1 + e) continue;
                    sh->cell_pieces = core_grow(sh->cell_pieces, sizeof *sh->cell_pieces, npiece + 1, &cap_pieces);
                    sh->cell_pieces[npiece++] = p;
                }
            }
    }
    sh->cells = core_grow(sh->cells, sizeof *sh->cells, ncell + 1, &cap_cells);
    sh->cells[ncell] = (uint32_t)npiece;
}

vob_shadow *vob_shadow_create(const scn_scene *s, const shd_mesh *m)
{
    if (!m) return NULL;
    vob_shadow *sh = core_calloc(1, sizeof *sh);
    sh->pose = m->pose_version;
    sh->tri_count = s->tri_count;
    sh->first = core_calloc((size_t)s->tri_count + 1, sizeof *sh->first);
    sh->bary = core_malloc((m->tri_count ? m->tri_count : 1) * sizeof *sh->bary);
    sh->lights = core_malloc((m->tri_count ? m->tri_count : 1) * sizeof *sh->lights);
    // Draw order -> loaded order, the pieces regrouped by loaded triangle.
    uint32_t *draw_of = core_malloc((s->tri_count ? s->tri_count : 1) * sizeof *draw_of);
    for (uint32_t d = 0; d < s->tri_count; d++) draw_of[s->draw_tri[d]] = d;
    uint32_t n = 0;
    for (uint32_t t = 0; t < s->tri_count; t++) {
        sh->first[t] = n;
        const uint32_t *ix = &s->indices[t * 3];
        const float *a = s->vertices[ix[0]].pos, *b = s->vertices[ix[1]].pos, *c = s->vertices[ix[2]].pos;
        uint32_t d = draw_of[t];
        for (uint32_t p = m->first_piece[d]; p < m->first_piece[d + 1]; p++, n++) {
            for (int k = 0; k < 3; k++) bary_of(a, b, c, m->vertices[m->indices[p * 3 + k]].pos, &sh->bary[n][2 * k]);
            sh->lights[n] = m->tri_lights[p];
        }
    }
    sh->first[s->tri_count] = n;
    core_free(draw_of);
    build_grids(sh);
    uint64_t h = fnv(1469598103934665603ull, &sh->pose, sizeof sh->pose);
    h = fnv(h, sh->first, ((size_t)s->tri_count + 1) * sizeof *sh->first);
    h = fnv(h, sh->bary, (size_t)n * sizeof *sh->bary);
    h = fnv(h, sh->lights, (size_t)n * sizeof *sh->lights);
    sh->version = h ? h : 1;
    return sh;
}

void vob_shadow_free(vob_shadow *sh)
{
    if (!sh) return;
    core_free(sh->first);
    core_free(sh->bary);
    core_free(sh->lights);
    core_free(sh->grid);
    core_free(sh->cells);
    core_free(sh->cell_pieces);
    core_free(sh);
}

uint64_t vob_shadow_version(const vob_shadow *sh) { return sh ? sh->version : 0; }
uint64_t vob_shadow_pose(const vob_shadow *sh) { return sh ? sh->pose : 0; }

/* How far inside piece triangle b (six barycentrics) point (x, y) lies: the
 * least of its three edge functions, each scaled by its edge's length. */
static float inside(const float b[6], float x, float y)
{
    float area = (b[2] - b[0]) * (b[5] - b[1]) - (b[3] - b[1]) * (b[4] - b[0]);
    float sgn = area < 0 ? -1.0f : 1.0f, least = INFINITY;
    for (int k = 0; k < 3; k++) {
        const float *p = &b[2 * k], *q = &b[2 * ((k + 1) % 3)];
        float ex = q[0] - p[0], ey = q[1] - p[1], len = sqrtf(ex * ex + ey * ey);
        float e = sgn * (ex * (y - p[1]) - ey * (x - p[0]));
        least = fminf(least, len > 0 ? e / len : e);
    }
    return least;
}

uint64_t vob_shadow_lights(const vob_shadow *sh, uint32_t tri, float b1, float b2)
{
    if (tri >= sh->tri_count || sh->first[tri] == sh->first[tri + 1]) return ~0ull;
    if (sh->grid[tri]) {
        int cx = (int)floorf(b1 * GRID), cy = (int)floorf(b2 * GRID);
        cx = cx < 0 ? 0 : cx >= GRID ? GRID - 1 : cx;
        cy = cy < 0 ? 0 : cy >= GRID ? GRID - 1 : cy;
        uint32_t c = sh->grid[tri] - 1 + (uint32_t)(cy * GRID + cx);
        for (uint32_t k = sh->cells[c]; k < sh->cells[c + 1]; k++) {
            uint32_t p = sh->cell_pieces[k];
            if (inside(sh->bary[p], b1, b2) >= 0) return sh->lights[p];
        }
    }
    // The piece holding the point; rounding at a shared edge: the one it is most inside.
    uint32_t best = sh->first[tri];
    float most = -INFINITY;
    for (uint32_t p = sh->first[tri]; p < sh->first[tri + 1]; p++) {
        float in = inside(sh->bary[p], b1, b2);
        if (in >= 0) return sh->lights[p];
        if (in > most) most = in, best = p;
    }
    return sh->lights[best];
}
