/* vob_mesh: a traced tile's hits -> its piece of the virtual object.
 *
 * Mirage's placement (the ray grid): a cell whose four corner rays lie on
 * one sheet becomes two triangles whose vertices are the hits themselves --
 * no snapping, nothing unreached, nothing at the origin. Smooth lattice
 * cells are merged into squares of 2, 4 or 8 cells where every lattice ray
 * inside lies within the tolerance of the square's triangles (vob_cell.c).
 * In a torn cell each corner that missed the portal takes the ray of the
 * nearest corner that met it; where those rays make one sheet the cell is
 * drawn smooth over them, where they pair on two sheets along its sides as
 * two halves, each interpolating its pair, and otherwise as four
 * quadrants, each carrying its corner's ray. Either way the sheets meet
 * without cracks and no triangle is stretched across a discontinuity. (A
 * torn one-pixel cell drawn as corner triangles around a diamond that
 * mixes its four rays -- it holds no pixel centre, so that saves vertices
 * -- made one frame of the funhouse walk take lavapipe 22 s: not kept.)
 * A refined cell is drawn as its one-pixel cells (each smooth or torn; one
 * whose corners all missed the portal shows the nearest coarse corner's
 * ray), with slivers along its border drawn over every tile's cells
 * (emit_skirt); no cell overlaps another.
 *
 * Meshes are indexed: a vertex that several triangles share (a ray's, used
 * by up to four cells) is stored once per tile, those on the tile's border
 * first (assembly finds them again in the next tile).
 *
 * Everything here is a function of the hits: no rays are cast.
 */
#include <math.h>
#include <string.h>

#include "core.h"
#include "core_math.h"
#include "vob_local.h"

/* A vertex that could not be packed (a non-finite hit) has a NaN length. */
static bool vertex_ok(const vob_vertex *v) { return isfinite(v->length); }

void vob__mesh_free(vob_mesh *m)
{
    core_free(m->v);
    core_free(m->edge);
    core_free(m->slot);
    core_free(m->idx[0]);
    core_free(m->idx[1]);
    memset(m, 0, sizeof *m);
}

static uint32_t vertex_hash(const vob_vertex *v)
{
    const uint32_t *w = (const uint32_t *)v;
    uint32_t h = 2166136261u;
    for (size_t i = 0; i < sizeof *v / 4; i++) h = (h ^ w[i]) * 16777619u;
    return h ^ (h >> 15);
}

static void mesh_rehash(vob_mesh *m)
{
    core_free(m->slot);
    m->slots = m->slots ? m->slots * 2 : 256;
    m->slot = core_calloc(m->slots, sizeof *m->slot);
    for (size_t i = 0; i < m->count; i++) {
        size_t h = vertex_hash(&m->v[i]) & (m->slots - 1);
        while (m->slot[h]) h = (h + 1) & (m->slots - 1);
        m->slot[h] = (uint32_t)i + 1;
    }
}

void vob__mesh_reserve(vob_mesh *m, size_t n)
{
    m->v = core_grow(m->v, sizeof *m->v, n ? n : 1, &m->cap);
    size_t want = 256;
    while (want < 2 * n) want *= 2;
    if (want <= m->slots) return;
    m->slots = want / 2; // mesh_rehash doubles it
    mesh_rehash(m);
}

uint32_t vob__mesh_vertex(vob_mesh *m, const vob_vertex *v)
{
    if (!vertex_ok(v)) return VOB_NO_VERTEX;
    if (2 * (m->count + 1) > m->slots) mesh_rehash(m);
    size_t h = vertex_hash(v) & (m->slots - 1);
    for (; m->slot[h]; h = (h + 1) & (m->slots - 1))
        if (!memcmp(&m->v[m->slot[h] - 1], v, sizeof *v)) return m->slot[h] - 1;
    m->v = core_grow(m->v, sizeof *m->v, m->count + 1, &m->cap);
    m->v[m->count] = *v;
    m->slot[h] = (uint32_t)m->count + 1;
    return (uint32_t)m->count++;
}

void vob__mesh_tri(vob_mesh *m, int part, uint32_t a, uint32_t b, uint32_t c)
{
    if (a == VOB_NO_VERTEX || b == VOB_NO_VERTEX || c == VOB_NO_VERTEX) {
        m->dropped++;
        return;
    }
    m->idx[part] = core_grow(m->idx[part], sizeof(uint32_t), m->icount[part] + 3, &m->icap[part]);
    uint32_t *o = m->idx[part] + m->icount[part];
    o[0] = a;
    o[1] = b;
    o[2] = c;
    m->icount[part] += 3;
}

static uint32_t unorm(float v, float max)
{
    v = v > 0 ? (v < 1 ? v : 1) : 0; // NaN: 0
    return (uint32_t)lrintf(v * max);
}

static int16_t snorm16(float v)
{
    v = v > -1 ? (v < 1 ? v : 1) : -1;
    return (int16_t)lrintf(v * 32767.0f);
}

/* A unit vector, octahedral. */
static void oct_encode(const float n[3], int16_t out[2])
{
    float l1 = fabsf(n[0]) + fabsf(n[1]) + fabsf(n[2]);
    float x = l1 > 0 ? n[0] / l1 : 0, y = l1 > 0 ? n[1] / l1 : 0;
    if (n[2] < 0) {
        float ox = (1 - fabsf(y)) * (x >= 0 ? 1.0f : -1.0f), oy = (1 - fabsf(x)) * (y >= 0 ? 1.0f : -1.0f);
        x = ox, y = oy;
    }
    out[0] = snorm16(x);
    out[1] = snorm16(y);
}

static void oct_decode(const int16_t in[2], float n[3])
{
    float x = fmaxf((float)in[0] / 32767.0f, -1.0f), y = fmaxf((float)in[1] / 32767.0f, -1.0f);
    float z = 1 - fabsf(x) - fabsf(y);
    if (z < 0) {
        float ox = (1 - fabsf(y)) * (x >= 0 ? 1.0f : -1.0f), oy = (1 - fabsf(x)) * (y >= 0 ? 1.0f : -1.0f);
        x = ox, y = oy;
    }
    float l = sqrtf(x * x + y * y + z * z);
    n[0] = x / l, n[1] = y / l, n[2] = z / l;
}

/* Shared-exponent RGB (9-bit mantissas, 5-bit exponent, bias 15), as
 * VK_FORMAT_E5B9G9R9_UFLOAT_PACK32 lays it out. */
static uint32_t rgb9e5(const float c[3])
{
    const float max = 65408.0f; // (2^9 - 1) / 2^9 * 2^16
    float r = c[0] > 0 ? fminf(c[0], max) : 0, g = c[1] > 0 ? fminf(c[1], max) : 0, b = c[2] > 0 ? fminf(c[2], max) : 0;
    float m = fmaxf(r, fmaxf(g, b));
    if (m < 1e-9f) return 0;
    int e = (int)floorf(log2f(m)) + 1 + 15; // so that m / 2^(e - 15 - 9) < 512
    if (e < 0) e = 0;
    float scale = ldexpf(1.0f, 9 - (e - 15));
    if (lrintf(m * scale) >= 512) {
        e++;
        scale *= 0.5f;
    }
    if (e > 31) e = 31;
    uint32_t R = (uint32_t)lrintf(r * scale), G = (uint32_t)lrintf(g * scale), B = (uint32_t)lrintf(b * scale);
    return CORE_MIN(R, 511u) | CORE_MIN(G, 511u) << 9 | CORE_MIN(B, 511u) << 18 | (uint32_t)e << 27;
}

static void rgb9e5_decode(uint32_t v, float c[3])
{
    float scale = ldexpf(1.0f, (int)(v >> 27) - 15 - 9);
    c[0] = (float)(v & 511) * scale;
    c[1] = (float)(v >> 9 & 511) * scale;
    c[2] = (float)(v >> 18 & 511) * scale;
}

void vob__vertex_of(const vob_request *r, const vob_hit *h, float px, float py, vob_vertex *out)
{
    memset(out, 0, sizeof *out);
    out->x = (uint16_t)lrintf(((px - (float)r->x0) * VOB_SUBPIXEL));
    out->y = (uint16_t)lrintf(((py - (float)r->y0) * VOB_SUBPIXEL));
    out->length = h->length;
    bool finite = core_vec3_finite(h->to_viewer) && core_vec3_finite(h->weight) && core_vec3_finite(h->add) &&
                  core_finite_n(h->bary, 2) && isfinite(px) && isfinite(py);
    if (!finite) out->length = NAN;
    out->tri = h->status == VOB_SURFACE ? h->tri : VOB_SKY;
    out->bary[0] = (uint16_t)unorm(h->bary[0], 65535.0f);
    out->bary[1] = (uint16_t)unorm(h->bary[1], 65535.0f);
    oct_encode(h->to_viewer, out->to_viewer);
    out->weight = unorm(h->weight[0], 1023.0f) | unorm(h->weight[1], 1023.0f) << 10 | unorm(h->weight[2], 1023.0f) << 20;
    out->add = rgb9e5(h->add);
    out->lights = (uint32_t)h->lights;
}

void vob_vertex_decode(const vob_request *r, const vob_vertex *v, vob_vertex_info *out)
{
    out->px = (float)r->x0 + (float)v->x / VOB_SUBPIXEL;
    out->py = (float)r->y0 + (float)v->y / VOB_SUBPIXEL;
    mat4 inv;
    float dir[3], tmin;
    vob_request_inverse(r, (float *)inv);
    vob_request_ray(r, (float *)inv, out->px, out->py, dir, &tmin);
    out->length = v->length;
    for (int k = 0; k < 3; k++) out->vpos[k] = r->eye[k] + dir[k] * v->length;
    out->tri = v->tri;
    out->bary[0] = (float)v->bary[0] / 65535.0f;
    out->bary[1] = (float)v->bary[1] / 65535.0f;
    oct_decode(v->to_viewer, out->to_viewer);
    for (int k = 0; k < 3; k++) out->weight[k] = (float)(v->weight >> (10 * k) & 1023) / 1023.0f;
    rgb9e5_decode(v->add, out->add);
    out->lights = v->lights;
}

/* The index of hit h's vertex at screen position (px, py), marked where it
 * lies on the tile's border (the next tile holds the same rays there). */
static uint32_t mesh_vertex_at(vob_mesh *m, const vob_request *r, const vob_hit *h, float px, float py)
{
    vob_vertex v;
    vob__vertex_of(r, h, px, py, &v);
    uint32_t i = vob__mesh_vertex(m, &v);
    if (i == VOB_NO_VERTEX) return i;
    m->edge = core_grow(m->edge, 1, m->count, &m->edge_cap);
    if (i + 1 == m->count) m->edge[i] = 0; // new
    m->edge[i] |= px == m->ex0 || px == m->ex1 || py == m->ey0 || py == m->ey1;
    return i;
}

/* Two triangles, (0 1 2) and (0 2 3), over hits h at screen positions (px, py). */
static void mesh_quad(vob_mesh *m, const vob_request *r, int part, const vob_hit *const h[4], const float px[4],
                      const float py[4])
{
    uint32_t i[4];
    for (int k = 0; k < 4; k++) i[k] = mesh_vertex_at(m, r, h[k], px[k], py[k]);
    vob__mesh_tri(m, part, i[0], i[1], i[2]);
    vob__mesh_tri(m, part, i[0], i[2], i[3]);
}

/* Two triangles whose vertices are the four rays (cell corners (x, y), s pixels apart). */
static void emit_smooth(const vob_request *r, const vob_hit *const q[4], float x, float y, float s, vob_mesh *m,
                        int part)
{
    const float px[4] = { x, x + s, x + s, x }, py[4] = { y, y, y + s, y + s };
    mesh_quad(m, r, part, q, px, py);
}

/* A quad of screen positions (px, py) all showing hit `own`. */
static void emit_flat(const vob_request *r, const vob_hit *own, const float px[4], const float py[4], vob_mesh *m,
                      int part)
{
    const vob_hit *h[4] = { own, own, own, own };
    mesh_quad(m, r, part, h, px, py);
}

/* Each corner's ray, or where it missed the portal the nearest corner's
 * that met it (the next, the previous, the opposite). */
static void corner_owners(const vob_hit *const q[4], const vob_hit *own[4])
{
    for (int k = 0; k < 4; k++) {
        own[k] = q[k];
        const int order[3] = { (k + 1) % 4, (k + 3) % 4, (k + 2) % 4 };
        for (int o = 0; o < 3 && own[k]->status == VOB_OUTSIDE; o++) own[k] = q[order[o]];
    }
}

/* Four quadrants, each of one ray: its corner's owner. */
static void emit_quadrants(const vob_request *r, const vob_hit *const own[4], float x, float y, float s, vob_mesh *m,
                           int part)
{
    const float px[4] = { x, x + s, x + s, x }, py[4] = { y, y, y + s, y + s };
    float cx = x + s * 0.5f, cy = y + s * 0.5f;
    for (int k = 0; k < 4; k++) {
        int kn = (k + 1) % 4, kp = (k + 3) % 4;
        float qx[4] = { px[k], (px[k] + px[kn]) * 0.5f, cx, (px[k] + px[kp]) * 0.5f };
        float qy[4] = { py[k], (py[k] + py[kn]) * 0.5f, cy, (py[k] + py[kp]) * 0.5f };
        emit_flat(r, own[k], qx, qy, m, part);
    }
}

/* A torn cell whose corners' owners pair on two sheets along its sides (a
 * tear or shadow edge across it, not a fold): two halves, each
 * interpolating its pair of rays as a smooth cell would, meeting in the
 * middle. False where they do not pair so. */
static bool emit_halves(const scn_scene *sc, const vob_request *r, const vob_hit *const q[4], float x, float y,
                        float s, vob_mesh *m, int part)
{
    bool across = vob__same_sheet(sc, q[0], q[1]) && vob__same_sheet(sc, q[3], q[2]);
    bool down = vob__same_sheet(sc, q[0], q[3]) && vob__same_sheet(sc, q[1], q[2]);
    if (across == down) return false; // one sheet folded, or no pairs
    float h = s * 0.5f;
    for (int half = 0; half < 2; half++) {
        // across: the top (q0 q1) and bottom (q3 q2) halves; down: the left (q0 q3) and right (q1 q2).
        float o = half ? h : 0;
        float px[4], py[4];
        const vob_hit *own[4];
        if (across) {
            const vob_hit *a = q[half ? 3 : 0], *b = q[half ? 2 : 1];
            px[0] = px[3] = x, px[1] = px[2] = x + s;
            py[0] = py[1] = y + o, py[2] = py[3] = y + o + h;
            own[0] = own[3] = a, own[1] = own[2] = b;
        } else {
            const vob_hit *a = q[half], *b = q[half ? 2 : 3];
            px[0] = px[3] = x + o, px[1] = px[2] = x + o + h;
            py[0] = py[1] = y, py[2] = py[3] = y + s;
            own[0] = own[1] = a, own[2] = own[3] = b;
        }
        mesh_quad(m, r, part, own, px, py);
    }
    return true;
}

static void emit_cell(const scn_scene *sc, const vob_request *r, const vob_hit *const q[4], vob_cell_kind kind,
                      float x, float y, float s, vob_mesh *m, int part)
{
    if (kind == VOB_CELL_TORN) {
        // Corners that missed the portal (the window's raster holds pixels
        // its exact surface does not) take their owners' rays: where those
        // make one sheet, the cell is drawn smooth over them.
        const vob_hit *own[4];
        corner_owners(q, own);
        if (vob__classify(sc, own) == VOB_CELL_SMOOTH) emit_smooth(r, own, x, y, s, m, part);
        else if (!emit_halves(sc, r, own, x, y, s, m, part)) emit_quadrants(r, own, x, y, s, m, part);
    } else if (kind != VOB_CELL_EMPTY) {
        emit_smooth(r, q, x, y, s, m, part);
    }
}

#define SKIRT_PX (1.0f / VOB_SUBPIXEL) /* the finest step a vertex's position has */

/* A refined cell's border, from fine corner a to b (pixel coordinates),
 * as a sliver just outside it (ox, oy: the outward axis), drawn over the
 * neighbour. A pixel centre on the border is one of those corners; the
 * rasteriser's edge rules may hand it to the coarser neighbour, whose
 * triangles only interpolate there, so the sliver makes it show the
 * corner's own ray. Corners on one sheet share one quad; across a tear
 * each corner gets the half on its side, carrying its own ray (or its
 * neighbour's where it missed the portal). */
static void emit_skirt(const scn_scene *s, const vob_request *r, const vob_hit *ha, const vob_hit *hb,
                       float ax, float ay, float bx, float by, float ox, float oy, vob_mesh *m)
{
    const float dx = ox * SKIRT_PX, dy = oy * SKIRT_PX;
    if (ha->status != VOB_OUTSIDE && vob__same_sheet(s, ha, hb)) {
        const float px[4] = { ax, bx, bx + dx, ax + dx }, py[4] = { ay, by, by + dy, ay + dy };
        const vob_hit *own[4] = { ha, hb, hb, ha };
        mesh_quad(m, r, VOB_PART_OVER, own, px, py);
        return;
    }
    float mx = (ax + bx) * 0.5f, my = (ay + by) * 0.5f;
    const float end[2][2] = { { ax, ay }, { bx, by } };
    const vob_hit *h[2] = { ha, hb };
    for (int e = 0; e < 2; e++) {
        const vob_hit *own = h[e]->status == VOB_OUTSIDE ? h[1 - e] : h[e];
        if (own->status == VOB_OUTSIDE) continue;
        float px[4] = { end[e][0], mx, mx + dx, end[e][0] + dx };
        float py[4] = { end[e][1], my, my + dy, end[e][1] + dy };
        emit_flat(r, own, px, py, m, VOB_PART_OVER);
    }
}

#define LEVELS 4 /* squares of 1, 2, 4 and 8 lattice cells */
#define HIT(t, i, j) (&(t)->hits[(j) * (VOB_TILE + 1) + (i)])

/* Whether the square of n = 2^k cells at cell (i, j) may be drawn as one
 * cell: inside the tile, smooth, and every lattice ray in it within tau. */
static bool square_fits(const vob_ctx *c, const vob_request *r, const vob_tile *t, uint32_t i, uint32_t j, uint32_t n)
{
    if (i + n >= t->ni || j + n >= t->nj) return false;
    const vob_hit *q[4] = { HIT(t, i, j), HIT(t, i + n, j), HIT(t, i + n, j + n), HIT(t, i, j + n) };
    if (vob__classify(c->scene, q) != VOB_CELL_SMOOTH) return false;
    vob_fit f;
    vob__fit(c->scene, q, (float)(n * r->spacing), r->lit, true, &f);
    for (uint32_t b = 0; b <= n; b++)
        for (uint32_t a = 0; a <= n; a++) {
            if ((a == 0 || a == n) && (b == 0 || b == n)) continue;
            float u = (float)a / (float)n, v = (float)b / (float)n;
            if (!(vob__fit_error(c->scene, &f, u, v, HIT(t, i + a, j + b)) <= r->tolerance)) return false;
        }
    return true;
}

/* A refined cell's one-pixel cells, with slivers along its border drawn
 * over every tile's cells. cq: the cell's lattice rays; fine: per fine
 * position its hit + 1. */
static void emit_refined(const vob_ctx *c, const vob_request *r, const vob_tile *t, const vob_hit *const cq[4],
                         const uint32_t *fine, uint32_t fw, uint32_t i, uint32_t j, float x, float y, vob_mesh *m)
{
    uint32_t s = r->spacing;
    const vob_hit *cown[4];
    corner_owners(cq, cown);
    for (uint32_t b = 0; b < s; b++)
        for (uint32_t a = 0; a < s; a++) {
            const vob_hit *sq[4];
            static const uint8_t corner[4][2] = { { 0, 0 }, { 1, 0 }, { 1, 1 }, { 0, 1 } };
            for (int k = 0; k < 4; k++) {
                uint32_t fa = i * s + a + corner[k][0], fb = j * s + b + corner[k][1];
                if (fa % s == 0 && fb % s == 0) sq[k] = HIT(t, fa / s, fb / s);
                else sq[k] = &t->fine[fine[(size_t)fb * fw + fa] - 1].hit;
            }
            float fx = x + (float)a, fy = y + (float)b;
            vob_cell_kind kind = vob__classify(c->scene, sq);
            if (kind == VOB_CELL_EMPTY && r->layer != VOB_LAYER_REFLECTION) {
                // Pixels the window holds whose rays missed the portal: the
                // ray of the cell's nearest corner that met it.
                int k = (2 * b + 1 < s ? (2 * a + 1 < s ? 0 : 1) : (2 * a + 1 < s ? 3 : 2));
                const float px[4] = { fx, fx + 1, fx + 1, fx }, py[4] = { fy, fy, fy + 1, fy + 1 };
                emit_flat(r, cown[k], px, py, m, VOB_PART_BASE);
            } else {
                emit_cell(c->scene, r, sq, kind, fx, fy, 1.0f, m, VOB_PART_BASE);
            }
            // Slivers over the neighbours that are not refined (within the
            // tile; across its border the neighbour may be either, and a
            // sliver over a refined one shows the same rays). An added
            // layer (glass's reflection) must not cover a pixel twice.
            if (r->layer == VOB_LAYER_REFLECTION) continue;
            bool left = i > 0 && (t->refined >> (j * VOB_TILE + i - 1) & 1);
            bool right = i + 2 < t->ni && (t->refined >> (j * VOB_TILE + i + 1) & 1);
            bool up = j > 0 && (t->refined >> ((j - 1) * VOB_TILE + i) & 1);
            bool down = j + 2 < t->nj && (t->refined >> ((j + 1) * VOB_TILE + i) & 1);
            if (a == 0 && !left) emit_skirt(c->scene, r, sq[0], sq[3], fx, fy, fx, fy + 1, -1, 0, m);
            if (a + 1 == s && !right) emit_skirt(c->scene, r, sq[1], sq[2], fx + 1, fy, fx + 1, fy + 1, 1, 0, m);
            if (b == 0 && !up) emit_skirt(c->scene, r, sq[0], sq[1], fx, fy, fx + 1, fy, 0, -1, m);
            if (b + 1 == s && !down) emit_skirt(c->scene, r, sq[3], sq[2], fx, fy + 1, fx + 1, fy + 1, 0, 1, m);
        }
}

void vob_mesh_tile(const vob_ctx *c, const vob_request *r, vob_tile *t)
{
    if (r->method != VOB_MIRAGE || t->ni < 2 || t->nj < 2) return;
    uint32_t s = r->spacing;
    vob_mesh m = { 0 };
    m.ex0 = (float)r->x0 + 0.5f + (float)(t->i0 * s);
    m.ex1 = m.ex0 + (float)((t->ni - 1) * s);
    m.ey0 = (float)r->y0 + 0.5f + (float)(t->j0 * s);
    m.ey1 = m.ey0 + (float)((t->nj - 1) * s);
    uint32_t fw = (t->ni - 1) * s + 1, fh = (t->nj - 1) * s + 1;
    uint32_t *fine = NULL;
    if (t->fine_count) {
        fine = core_calloc((size_t)fw * fh, sizeof *fine);
        for (uint32_t k = 0; k < t->fine_count; k++) fine[(size_t)t->fine[k].b * fw + t->fine[k].a] = k + 1;
    }
    // Which squares are drawn whole: bottom-up, a square of 2n cells when its
    // four squares of n are and it fits as one.
    bool whole[LEVELS][VOB_TILE][VOB_TILE] = { { { false } } };
    vob_cell_kind kinds[VOB_TILE][VOB_TILE];
    for (uint32_t j = 0; j + 1 < t->nj; j++)
        for (uint32_t i = 0; i + 1 < t->ni; i++) {
            const vob_hit *q[4] = { HIT(t, i, j), HIT(t, i + 1, j), HIT(t, i + 1, j + 1), HIT(t, i, j + 1) };
            kinds[j][i] = vob__classify(c->scene, q);
            whole[0][j][i] = !(t->refined >> (j * VOB_TILE + i) & 1) && kinds[j][i] == VOB_CELL_SMOOTH;
        }
    for (uint32_t k = 1; k < LEVELS && r->tolerance > 0; k++) {
        uint32_t n = 1u << k, h = n / 2;
        for (uint32_t j = 0; j + n < t->nj; j += n)
            for (uint32_t i = 0; i + n < t->ni; i += n)
                whole[k][j][i] = whole[k - 1][j][i] && whole[k - 1][j][i + h] && whole[k - 1][j + h][i] &&
                                 whole[k - 1][j + h][i + h] && square_fits(c, r, t, i, j, n);
    }
    // Draw the largest whole squares, then what is left cell by cell.
    uint64_t covered = 0;
    for (uint32_t k = LEVELS - 1; k >= 1; k--) {
        uint32_t n = 1u << k;
        for (uint32_t j = 0; j + n < t->nj; j += n)
            for (uint32_t i = 0; i + n < t->ni; i += n) {
                if (!whole[k][j][i] || (covered >> (j * VOB_TILE + i) & 1)) continue;
                const vob_hit *q[4] = { HIT(t, i, j), HIT(t, i + n, j), HIT(t, i + n, j + n), HIT(t, i, j + n) };
                emit_smooth(r, q, m.ex0 + (float)(i * s), m.ey0 + (float)(j * s), (float)(n * s), &m, VOB_PART_BASE);
                t->leaves++;
                for (uint32_t b = 0; b < n; b++)
                    for (uint32_t a = 0; a < n; a++) covered |= 1ull << ((j + b) * VOB_TILE + i + a);
            }
    }
    for (uint32_t j = 0; j + 1 < t->nj; j++)
        for (uint32_t i = 0; i + 1 < t->ni; i++) {
            if (covered >> (j * VOB_TILE + i) & 1) continue;
            float x = m.ex0 + (float)(i * s), y = m.ey0 + (float)(j * s);
            const vob_hit *q[4] = { HIT(t, i, j), HIT(t, i + 1, j), HIT(t, i + 1, j + 1), HIT(t, i, j + 1) };
            vob_cell_kind kind = kinds[j][i];
            if (kind == VOB_CELL_EMPTY) continue;
            t->leaves++;
            if (t->refined >> (j * VOB_TILE + i) & 1) emit_refined(c, r, t, q, fine, fw, i, j, x, y, &m);
            else emit_cell(c->scene, r, q, kind, x, y, (float)s, &m, VOB_PART_BASE);
        }
    core_free(fine);
    // The vertices on the tile's border first, then the rest.
    uint32_t *order = core_malloc((m.count ? m.count : 1) * sizeof *order);
    t->vertices = core_malloc((m.count ? m.count : 1) * sizeof *t->vertices);
    t->vertex_count = (uint32_t)m.count;
    t->edge_vertices = 0;
    uint32_t next = 0;
    for (int pass = 0; pass < 2; pass++)
        for (size_t k = 0; k < m.count; k++)
            if (m.edge[k] == !pass) {
                order[k] = next++;
                t->vertices[order[k]] = m.v[k];
                t->edge_vertices += !pass;
            }
    size_t nb = m.icount[VOB_PART_BASE], no = m.icount[VOB_PART_OVER];
    t->indices = core_malloc((nb + no ? nb + no : 1) * sizeof *t->indices);
    for (size_t k = 0; k < nb; k++) t->indices[k] = order[m.idx[VOB_PART_BASE][k]];
    for (size_t k = 0; k < no; k++) t->indices[nb + k] = order[m.idx[VOB_PART_OVER][k]];
    t->index_count = (uint32_t)(nb + no);
    t->over_first = (uint32_t)nb;
    t->dropped = m.dropped;
    core_free(order);
    vob__mesh_free(&m);
}

void vob_tile_release(vob_tile *t)
{
    core_free(t->fine);
    core_free(t->vertices);
    core_free(t->indices);
    t->fine = NULL;
    t->vertices = NULL;
    t->indices = NULL;
    t->fine_count = t->vertex_count = t->edge_vertices = t->index_count = t->over_first = t->leaves = t->dropped = 0;
}
