/* shd: lit and shadow pieces, split along the projected silhouettes of the
 * occluders and classified by rays from each light. */
#include "shd.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <threads.h>

#include "core.h"
#include "core_math.h"
#include "ray.h"

#define PLANE_EPS 1e-5   /* metres: an occluder this close to the receiver's plane lies in it */
#define AREA_EPS 1e-14   /* relative to the receiver's area: pieces smaller are dropped */
#define ON_EDGE_EPS 1e-9 /* relative: a vertex this close to a piece's edge lies on it */
#define MAX_POLY 24      /* vertices of a convex piece, at most (a triangle cut by lines gains one per cut) */
#define MAX_PIECES 1024  /* pieces of one receiver, at most: past it, pieces are no longer cut */

/* ---- bounding-volume hierarchy over boxes ------------------------------------------------- */
typedef struct bvh_node {
    float lo[3], hi[3];
    uint32_t first, count; /* leaf: items [first, first + count) of the order; inner: count 0 */
    uint32_t left, right;  /* inner: children */
} bvh_node;

typedef struct bvh {
    bvh_node *nodes;
    uint32_t node_count, node_cap;
    uint32_t *order;       /* item ids */
    const float (*lo)[3], (*hi)[3];
} bvh;

static _Thread_local const bvh *g_sort_bvh;
static _Thread_local int g_sort_axis;

static int cmp_centroid(const void *a, const void *b)
{
    uint32_t ia = *(const uint32_t *)a, ib = *(const uint32_t *)b;
    float ca = g_sort_bvh->lo[ia][g_sort_axis] + g_sort_bvh->hi[ia][g_sort_axis];
    float cb = g_sort_bvh->lo[ib][g_sort_axis] + g_sort_bvh->hi[ib][g_sort_axis];
    return ca < cb ? -1 : ca > cb;
}

/* One build at a time per thread (qsort's comparator reads g_sort_*). */
static uint32_t bvh_build(bvh *b, uint32_t first, uint32_t count)
{
    uint32_t idx = b->node_count;
    size_t cap = b->node_cap;
    b->nodes = core_grow(b->nodes, sizeof *b->nodes, b->node_count + 1, &cap);
    b->node_cap = (uint32_t)cap;
    b->node_count++;
    bvh_node n = { .lo = { INFINITY, INFINITY, INFINITY }, .hi = { -INFINITY, -INFINITY, -INFINITY } };
    for (uint32_t i = first; i < first + count; i++)
        for (int k = 0; k < 3; k++) {
            n.lo[k] = fminf(n.lo[k], b->lo[b->order[i]][k]);
            n.hi[k] = fmaxf(n.hi[k], b->hi[b->order[i]][k]);
        }
    if (count <= 4) {
        n.first = first;
        n.count = count;
        b->nodes[idx] = n;
        return idx;
    }
    int axis = 0;
    for (int k = 1; k < 3; k++)
        if (n.hi[k] - n.lo[k] > n.hi[axis] - n.lo[axis]) axis = k;
    g_sort_bvh = b;
    g_sort_axis = axis;
    qsort(b->order + first, count, sizeof *b->order, cmp_centroid);
    uint32_t half = count / 2;
    n.left = bvh_build(b, first, half);
    n.right = bvh_build(b, first + half, count - half);
    n.count = 0;
    b->nodes[idx] = n; // b->nodes may have moved while the children were built
    return idx;
}

static void bvh_free(bvh *b)
{
    core_free(b->nodes);
    core_free(b->order);
}

static bool box_outside(const float lo[3], const float hi[3], const double (*planes)[4], int np)
{
    for (int p = 0; p < np; p++) {
        const double *pl = planes[p];
        double x = pl[0] > 0 ? hi[0] : lo[0], y = pl[1] > 0 ? hi[1] : lo[1], z = pl[2] > 0 ? hi[2] : lo[2];
        if (pl[0] * x + pl[1] * y + pl[2] * z + pl[3] < 0) return true;
    }
    return false;
}

static void bvh_query(const bvh *b, uint32_t node, const double (*planes)[4], int np, uint32_t **out,
                      uint32_t *count, size_t *cap)
{
    const bvh_node *n = &b->nodes[node];
    if (box_outside(n->lo, n->hi, planes, np)) return;
    if (n->count) {
        *out = core_grow(*out, sizeof **out, *count + n->count, cap);
        for (uint32_t i = 0; i < n->count; i++) (*out)[(*count)++] = b->order[n->first + i];
        return;
    }
    bvh_query(b, n->left, planes, np, out, count, cap);
    bvh_query(b, n->right, planes, np, out, count, cap);
}

/* ---- convex polygons in a receiver's plane --------------------------------------------- */
typedef struct poly {
    double x[MAX_POLY], y[MAX_POLY];
    int n;
} poly;

static double poly_area(const poly *p)
{
    double a = 0;
    for (int i = 0; i < p->n; i++) {
        int j = (i + 1) % p->n;
        a += p->x[i] * p->y[j] - p->x[j] * p->y[i];
    }
    return a * 0.5;
}

/* Keeps the part of p where a x + b y + c >= 0 (exact on the line). */
static void clip_half(const poly *p, double a, double b, double c, poly *out)
{
    out->n = 0;
    for (int i = 0; i < p->n; i++) {
        int j = (i + 1) % p->n;
        double di = a * p->x[i] + b * p->y[i] + c, dj = a * p->x[j] + b * p->y[j] + c;
        if (di >= 0 && out->n < MAX_POLY) {
            out->x[out->n] = p->x[i];
            out->y[out->n++] = p->y[i];
        }
        if (((di > 0 && dj < 0) || (di < 0 && dj > 0)) && out->n < MAX_POLY) {
            double t = di / (di - dj);
            out->x[out->n] = p->x[i] + t * (p->x[j] - p->x[i]);
            out->y[out->n++] = p->y[i] + t * (p->y[j] - p->y[i]);
        }
    }
}

typedef struct piece {
    poly p;
    uint64_t lights;
} piece;

typedef struct pieces {
    piece *v;
    uint32_t n;
    size_t cap;
} pieces;

static void pieces_add(pieces *ps, const poly *p, uint64_t lights)
{
    ps->v = core_grow(ps->v, sizeof *ps->v, ps->n + 1, &ps->cap);
    ps->v[ps->n].p = *p;
    ps->v[ps->n].lights = lights;
    ps->n++;
}

/* Two convex pieces with the same lights that share an edge become one when
 * their union is convex: a cut runs along a whole line through a piece, so
 * past the shadow edge that caused it, it only splits like from like. Fewer
 * pieces draw faster and change nothing of the shading. */
static bool merge_two(const poly *a, const poly *b, poly *out)
{
    for (int i = 0; i < a->n; i++) {
        int i1 = (i + 1) % a->n;
        for (int j = 0; j < b->n; j++) {
            int j1 = (j + 1) % b->n;
            // a's edge i -> i1 is b's edge j1 -> j (opposite ways round).
            if (a->x[i] != b->x[j1] || a->y[i] != b->y[j1] || a->x[i1] != b->x[j] || a->y[i1] != b->y[j]) continue;
            if (a->n + b->n - 2 > MAX_POLY - 2) return false;
            poly m = { .n = 0 };
            for (int k = 0; k < a->n - 1; k++) { // a from i1 round to i
                m.x[m.n] = a->x[(i1 + k) % a->n];
                m.y[m.n++] = a->y[(i1 + k) % a->n];
            }
            for (int k = 0; k < b->n - 1; k++) { // b from j1 (= a's i) round to j (= a's i1), i1 left out
                m.x[m.n] = b->x[(j1 + k) % b->n];
                m.y[m.n++] = b->y[(j1 + k) % b->n];
            }
            // Convex: every turn the same way (straight ones dropped).
            double sgn = poly_area(a) > 0 ? 1.0 : -1.0, scale = fabs(poly_area(a)) + fabs(poly_area(b));
            poly c = { .n = 0 };
            for (int k = 0; k < m.n; k++) {
                int kp = (k + m.n - 1) % m.n, kn = (k + 1) % m.n;
                double cr = (m.x[k] - m.x[kp]) * (m.y[kn] - m.y[k]) - (m.y[k] - m.y[kp]) * (m.x[kn] - m.x[k]);
                if (cr * sgn < -1e-12 * scale) return false;
                if (fabs(cr) <= 1e-12 * scale) continue;
                c.x[c.n] = m.x[k];
                c.y[c.n++] = m.y[k];
            }
            if (c.n < 3) return false;
            *out = c;
            return true;
        }
    }
    return false;
}

static void merge_pieces(pieces *ps)
{
    if (ps->n < 2 || ps->n > 256) return; // quadratic: the many-piece receivers keep theirs
    for (bool again = true; again;) {
        again = false;
        for (uint32_t i = 0; i < ps->n; i++)
            for (uint32_t j = i + 1; j < ps->n; j++) {
                poly m;
                if (ps->v[i].lights != ps->v[j].lights || !merge_two(&ps->v[i].p, &ps->v[j].p, &m)) continue;
                ps->v[i].p = m;
                ps->v[j] = ps->v[--ps->n];
                again = true;
                j = i; // i changed: try every other piece with it again
            }
    }
}

/* ---- one receiver, one light ------------------------------------------------------------------ */
typedef struct frame2d {
    double o[3], u[3], v[3], n[3], d; /* plane n.x + d = 0, 2D basis u, v at o */
} frame2d;

static double dot3(const double *a, const double *b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

static void to2d(const frame2d *f, const double p[3], double *x, double *y)
{
    double q[3] = { p[0] - f->o[0], p[1] - f->o[1], p[2] - f->o[2] };
    *x = dot3(q, f->u);
    *y = dot3(q, f->v);
}

/* The part of segment (a, b) strictly between the receiver's plane and the
 * light, projected from the light onto the plane, in its frame. Returns
 * false when no part lies there. */
static bool project_segment(const frame2d *f, const double l[3], double dl, const double a[3], const double b[3],
                            double out[2][2])
{
    double s = dl > 0 ? 1.0 : -1.0;
    double da = s * (dot3(f->n, a) + f->d), db = s * (dot3(f->n, b) + f->d), top = s * dl;
    double t0 = 0, t1 = 1;
    // keep -PLANE_EPS < dist < top - PLANE_EPS along a + t (b - a): an edge lying
    // in the plane (an occluder standing on the receiver) casts its shadow from there
    const double lim[2] = { -PLANE_EPS, top - PLANE_EPS };
    for (int k = 0; k < 2; k++) {
        double fa = k == 0 ? da - lim[0] : lim[1] - da, fb = k == 0 ? db - lim[0] : lim[1] - db;
        if (fa < 0 && fb < 0) return false;
        if (fa < 0) t0 = fmax(t0, fa / (fa - fb));
        else if (fb < 0) t1 = fmin(t1, fa / (fa - fb));
    }
    if (t1 - t0 <= 1e-12) return false;
    for (int e = 0; e < 2; e++) {
        double t = e ? t1 : t0, p[3], q[3];
        for (int k = 0; k < 3; k++) p[k] = a[k] + t * (b[k] - a[k]);
        double dp = dot3(f->n, p) + f->d, kk = dl / (dl - dp);
        for (int k = 0; k < 3; k++) q[k] = l[k] + (p[k] - l[k]) * kk;
        to2d(f, q, &out[e][0], &out[e][1]);
    }
    return true;
}

/* Splits convex p by the line through segment (s0, s1) if the segment
 * crosses p's interior. Returns true and both halves when it does. */
static bool split_by_segment(const poly *p, const double s0[2], const double s1[2], double area, poly *l, poly *r,
                             double *seg_t0, double *seg_t1)
{
    double a = s0[1] - s1[1], b = s1[0] - s0[0], c = -(a * s0[0] + b * s0[1]);
    double nrm = sqrt(a * a + b * b);
    if (nrm <= 0) return false;
    a /= nrm;
    b /= nrm;
    c /= nrm;
    double tol = 1e-9 * sqrt(area) + 1e-12;
    bool pos = false, neg = false;
    for (int i = 0; i < p->n; i++) {
        double d = a * p->x[i] + b * p->y[i] + c;
        pos |= d > tol;
        neg |= d < -tol;
    }
    if (!pos || !neg) return false;
    // Does the segment itself reach into the polygon? Clip it by p's edges.
    double t0 = 0, t1 = 1, dx = s1[0] - s0[0], dy = s1[1] - s0[1];
    double orient = poly_area(p) > 0 ? 1.0 : -1.0;
    for (int i = 0; i < p->n && t0 < t1; i++) {
        int j = (i + 1) % p->n;
        double ea = -(p->y[j] - p->y[i]) * orient, eb = (p->x[j] - p->x[i]) * orient; // inward normal
        double f0 = ea * (s0[0] - p->x[i]) + eb * (s0[1] - p->y[i]);
        double fd = ea * dx + eb * dy;
        if (fabs(fd) < 1e-300) {
            if (f0 < 0) return false;
            continue;
        }
        double t = -f0 / fd;
        if (fd > 0) t0 = fmax(t0, t);
        else t1 = fmin(t1, t);
    }
    if (t1 - t0 <= 1e-9) return false;
    *seg_t0 = t0;
    *seg_t1 = t1;
    clip_half(p, a, b, c, l);
    clip_half(p, -a, -b, -c, r);
    return l->n >= 3 && r->n >= 3 && fabs(poly_area(l)) > AREA_EPS * area && fabs(poly_area(r)) > AREA_EPS * area;
}

/* What split_all needs to ask the light. */
typedef struct cutter {
    const ray_world *rays;
    const frame2d *f;
    float light[3];
    double side;               /* +-1: the light's side of the receiver's plane */
    double area;
    const double (*segs)[2][2];
    uint32_t ns;
    uint32_t *capped;
    uint64_t *rays_cast;
} cutter;

static bool lit_at(const cutter *c, double x, double y)
{
    float org[3], dir[3];
    for (int k = 0; k < 3; k++)
        org[k] = (float)(c->f->o[k] + x * c->f->u[k] + y * c->f->v[k] + c->side * c->f->n[k] * 2e-5);
    glm_vec3_sub((float *)c->light, org, dir);
    float dist = glm_vec3_norm(dir);
    if (dist <= 1e-4f) return true;
    glm_vec3_scale(dir, 1.0f / dist, dir);
    (*c->rays_cast)++;
    return !ray_occluded(c->rays, org, dir, 0.0f, dist - 1e-4f);
}

/* Whether a silhouette's projection is a shadow edge inside p: the light's
 * verdict differs on its two sides somewhere along it (sampled every 2 cm,
 * at most 256 times: a shadow edge showing along less than that, through a
 * gap between other shadows, can be missed). A projection lying inside some
 * other shadow, or inside light, would only cut p into pieces of one class. */
static bool separates(const cutter *c, const poly *p, const double s0[2], const double s1[2], double t0, double t1)
{
    double dx = s1[0] - s0[0], dy = s1[1] - s0[1], len = sqrt(dx * dx + dy * dy) * (t1 - t0);
    if (len <= 0) return false;
    double nx = -dy / sqrt(dx * dx + dy * dy), ny = dx / sqrt(dx * dx + dy * dy);
    // A millimetre each side (less on a short segment): far enough that the
    // shadow rays' start just off the surface, which shifts a boundary cast
    // by a near occluder, cannot put both samples on one side.
    double off = fmin(1e-3, 0.05 * len);
    int n = (int)CORE_CLAMP(len / 0.02, 2.0, 256.0);
    for (int k = 0; k < n; k++) {
        double t = t0 + (t1 - t0) * ((double)k + 0.5) / (double)n;
        double mx = s0[0] + t * dx, my = s0[1] + t * dy;
        if (lit_at(c, mx + nx * off, my + ny * off) != lit_at(c, mx - nx * off, my - ny * off)) return true;
    }
    (void)p;
    return false;
}

/* Cuts p along every segment from index q on that crosses it where it
 * separates light from shadow, depth first, and appends the final pieces. */
static void split_all(const cutter *c, const poly *p, uint64_t lights, uint32_t q, pieces *out)
{
    for (; q < c->ns; q++) {
        if (out->n >= MAX_PIECES) {
            (*c->capped)++;
            break;
        }
        if (p->n >= MAX_POLY - 1) {
            // A piece as many-sided as a piece gets (it follows a round
            // shadow): halve it along a diagonal and go on cutting both.
            poly l = { .n = 0 }, r = { .n = 0 };
            int h = p->n / 2;
            for (int i = 0; i <= h; i++) {
                l.x[l.n] = p->x[i];
                l.y[l.n++] = p->y[i];
            }
            for (int i = h; i <= p->n; i++) {
                r.x[r.n] = p->x[i % p->n];
                r.y[r.n++] = p->y[i % p->n];
            }
            split_all(c, &l, lights, q, out);
            split_all(c, &r, lights, q, out);
            return;
        }
        poly l, r;
        double t0, t1;
        if (split_by_segment(p, c->segs[q][0], c->segs[q][1], c->area, &l, &r, &t0, &t1) &&
            separates(c, p, c->segs[q][0], c->segs[q][1], t0, t1)) {
            split_all(c, &l, lights, q + 1, out);
            split_all(c, &r, lights, q + 1, out);
            return;
        }
    }
    pieces_add(out, p, lights);
}

/* ---- the whole scene ------------------------------------------------------------------------------ */
void shd_mesh_free(shd_mesh *m)
{
    if (!m) return;
    core_free(m->vertices);
    core_free(m->indices);
    core_free(m->tri_source);
    core_free(m->tri_lights);
    core_free(m->first_piece);
    memset(m, 0, sizeof *m);
}

void shd_unshadowed(const scn_scene *s, shd_mesh *out)
{
    memset(out, 0, sizeof *out);
    out->vertex_count = s->vertex_count;
    out->vertices = core_malloc((s->vertex_count ? s->vertex_count : 1) * sizeof *out->vertices);
    memcpy(out->vertices, s->vertices, s->vertex_count * sizeof *out->vertices);
    out->tri_count = s->tri_count;
    out->indices = core_malloc((size_t)s->tri_count * 3 * sizeof(uint32_t));
    memcpy(out->indices, s->draw_indices, (size_t)s->tri_count * 3 * sizeof(uint32_t));
    out->tri_source = core_malloc(s->tri_count * sizeof(uint32_t));
    memcpy(out->tri_source, s->draw_tri, s->tri_count * sizeof(uint32_t));
    out->tri_lights = core_malloc(s->tri_count * sizeof(uint64_t));
    for (uint32_t t = 0; t < s->tri_count; t++) out->tri_lights[t] = ~0ull;
    out->first_piece = core_malloc((s->tri_count + 1) * sizeof(uint32_t));
    for (uint32_t t = 0; t <= s->tri_count; t++) out->first_piece[t] = t;
}

typedef struct out_mesh {
    scn_vertex *v;
    size_t vn, vcap;
    uint32_t *idx;
    size_t in, icap;
    uint32_t *src;
    uint64_t *lights;
    size_t tn, tcap, lcap;
} out_mesh;

/* The attributes at barycentric b of object-space triangle (a, b, c): linear,
 * unnormalised, so that the pieces interpolate exactly as the whole did. */
static uint32_t lerp_vertex(out_mesh *m, const scn_vertex *tv[3], const double b[3])
{
    scn_vertex v;
    for (int k = 0; k < 3; k++) {
        v.pos[k] = (float)(b[0] * tv[0]->pos[k] + b[1] * tv[1]->pos[k] + b[2] * tv[2]->pos[k]);
        v.normal[k] = (float)(b[0] * tv[0]->normal[k] + b[1] * tv[1]->normal[k] + b[2] * tv[2]->normal[k]);
    }
    for (int k = 0; k < 2; k++) v.uv[k] = (float)(b[0] * tv[0]->uv[k] + b[1] * tv[1]->uv[k] + b[2] * tv[2]->uv[k]);
    m->v = core_grow(m->v, sizeof *m->v, m->vn + 1, &m->vcap);
    m->v[m->vn] = v;
    return (uint32_t)m->vn++;
}

static void emit_tri(out_mesh *m, uint32_t a, uint32_t b, uint32_t c, uint32_t src, uint64_t lights)
{
    m->idx = core_grow(m->idx, sizeof *m->idx, m->in + 3, &m->icap);
    m->idx[m->in++] = a;
    m->idx[m->in++] = b;
    m->idx[m->in++] = c;
    size_t cap = m->tcap;
    m->src = core_grow(m->src, sizeof *m->src, m->tn + 1, &cap);
    m->lights = core_grow(m->lights, sizeof *m->lights, m->tn + 1, &m->lcap);
    m->tcap = cap;
    m->src[m->tn] = src;
    m->lights[m->tn++] = lights;
}

/* Points on a receiver's boundary edges, from its own pieces and its
 * neighbours': shared so both sides split the edge at the same places. */
typedef struct edge_point {
    uint64_t edge; /* welded endpoint ids, low first */
    double t;      /* 0 at the low endpoint */
} edge_point;

static int cmp_edge_point(const void *a, const void *b)
{
    const edge_point *x = a, *y = b;
    if (x->edge != y->edge) return x->edge < y->edge ? -1 : 1;
    return x->t < y->t ? -1 : x->t > y->t;
}

typedef struct receiver {
    frame2d f;
    double p2[3][2];           /* its corners in the frame */
    double area;               /* 0: degenerate */
    pieces ps;
    uint32_t full_pieces;      /* pieces after its last classification for every light */
} receiver;

typedef struct edge_rec {
    uint64_t key;              /* welded endpoints */
    uint32_t slot;             /* triangle * 3 + edge */
} edge_rec;

static int cmp_edge_rec(const void *a, const void *b)
{
    const edge_rec *x = a, *y = b;
    if (x->key != y->key) return x->key < y->key ? -1 : 1;
    return x->slot < y->slot ? -1 : x->slot > y->slot;
}

static uint64_t edge_key(uint32_t a, uint32_t b) { return a < b ? ((uint64_t)a << 32) | b : ((uint64_t)b << 32) | a; }

/* A light's silhouette edges (where it passes from one side of the surface
 * to the other, or open edges), with a hierarchy over them. */
typedef struct silhouettes {
    double (*seg)[2][3];
    float (*lo)[3], (*hi)[3];
    uint32_t count;
    bvh bb;
} silhouettes;

/* A receiver to classify for some lights (bit i: light i). */
typedef struct redo_item {
    uint32_t t;
    uint64_t lights;
} redo_item;

/* What the classification of every receiver shares (read only). */
typedef struct shared {
    const scn_scene *s;
    const double (*tri)[3][3];
    receiver *rc;
    const silhouettes *sil;    /* per light */
    const int8_t *facing;      /* per light, per triangle: the light's side, 0 in the plane */
    const bvh *tris;           /* over every triangle's box */
    const ray_world *rays;
    uint32_t nt, nl;
    const struct redo_item *todo; /* the receivers to classify, and for which lights */
    uint32_t todo_count;
} shared;

/* A thread's scratch. */
typedef struct scratch {
    uint32_t *cand;
    size_t cand_cap;
    double (*segs)[2][2];
    size_t segs_cap;
    /* where other triangles pierce the current receiver (same for every light) */
    uint32_t cross_for;        /* receiver + 1, 0 none */
    double (*cross)[2][2];
    uint32_t cross_count;
    size_t cross_cap;
} scratch;

/* The lines along which other triangles pass through receiver t, in its
 * frame: an occluder that pierces the receiver (a frame set into a wall, a
 * post sunk into a floor) casts its shadow from there, and no silhouette
 * edge in front of the receiver marks it. */
static void crossings(const shared *sh, scratch *ws, uint32_t t)
{
    if (ws->cross_for == t + 1) return;
    ws->cross_for = t + 1;
    ws->cross_count = 0;
    const receiver *r = &sh->rc[t];
    // The receiver's prism: a thin slab about its plane, walled by its edges.
    double planes[5][4];
    for (int k = 0; k < 3; k++) {
        planes[0][k] = r->f.n[k];
        planes[1][k] = -r->f.n[k];
    }
    planes[0][3] = r->f.d + 1e-4;
    planes[1][3] = -r->f.d + 1e-4;
    for (int e = 0; e < 3; e++) {
        const double *pa = sh->tri[t][e], *pb = sh->tri[t][(e + 1) % 3], *pc = sh->tri[t][(e + 2) % 3];
        double ed[3] = { pb[0] - pa[0], pb[1] - pa[1], pb[2] - pa[2] };
        double pn[3] = { r->f.n[1] * ed[2] - r->f.n[2] * ed[1], r->f.n[2] * ed[0] - r->f.n[0] * ed[2],
                         r->f.n[0] * ed[1] - r->f.n[1] * ed[0] };
        double pl = sqrt(dot3(pn, pn));
        if (pl <= 0) return;
        for (int k = 0; k < 3; k++) pn[k] /= pl;
        double pd = -dot3(pn, pa);
        if (dot3(pn, pc) + pd < 0) {
            for (int k = 0; k < 3; k++) pn[k] = -pn[k];
            pd = -pd;
        }
        memcpy(planes[2 + e], pn, sizeof pn);
        planes[2 + e][3] = pd + 1e-4;
    }
    uint32_t nc = 0;
    bvh_query(sh->tris, 0, (const double (*)[4])planes, 5, &ws->cand, &nc, &ws->cand_cap);
    for (uint32_t k = 0; k < nc; k++) {
        uint32_t o = ws->cand[k];
        if (o == t) continue;
        double d[3];
        int below = 0, above = 0;
        for (int c = 0; c < 3; c++) {
            d[c] = dot3(r->f.n, sh->tri[o][c]) + r->f.d;
            below += d[c] < -PLANE_EPS;
            above += d[c] > PLANE_EPS;
        }
        if (!below || !above) continue; // touching or beside the plane: its edges do the cutting
        double q[2][3];
        int nq = 0;
        for (int c = 0; c < 3 && nq < 2; c++) {
            int c2 = (c + 1) % 3;
            if ((d[c] < 0) == (d[c2] < 0)) continue;
            double u = d[c] / (d[c] - d[c2]);
            for (int j = 0; j < 3; j++) q[nq][j] = sh->tri[o][c][j] + u * (sh->tri[o][c2][j] - sh->tri[o][c][j]);
            nq++;
        }
        if (nq < 2) continue;
        ws->cross = core_grow(ws->cross, sizeof *ws->cross, ws->cross_count + 1, &ws->cross_cap);
        to2d(&r->f, q[0], &ws->cross[ws->cross_count][0][0], &ws->cross[ws->cross_count][0][1]);
        to2d(&r->f, q[1], &ws->cross[ws->cross_count][1][0], &ws->cross[ws->cross_count][1][1]);
        ws->cross_count++;
    }
}

/* The volume through which light L reaches a receiver (corners tri): the
 * receiver's plane, facing the light, and the three planes through L and its
 * edges, each keeping dot(n, x) + d >= 0 (slightly widened). Returns the
 * light's side of the receiver's plane (+-1). */
static double light_volume(const receiver *r, const double tri[3][3], const double L[3], double planes[4][4])
{
    double sgn = dot3(r->f.n, L) + r->f.d > 0 ? 1.0 : -1.0;
    for (int k = 0; k < 3; k++) planes[0][k] = sgn * r->f.n[k];
    planes[0][3] = sgn * r->f.d + PLANE_EPS;
    for (int e = 0; e < 3; e++) {
        const double *pa = tri[e], *pb = tri[(e + 1) % 3], *pc = tri[(e + 2) % 3];
        double da[3] = { pa[0] - L[0], pa[1] - L[1], pa[2] - L[2] }, db[3] = { pb[0] - L[0], pb[1] - L[1], pb[2] - L[2] };
        double pn[3] = { da[1] * db[2] - da[2] * db[1], da[2] * db[0] - da[0] * db[2], da[0] * db[1] - da[1] * db[0] };
        double pd = -dot3(pn, L);
        if (dot3(pn, pc) + pd < 0) {
            for (int k = 0; k < 3; k++) pn[k] = -pn[k];
            pd = -pd;
        }
        double pl = sqrt(dot3(pn, pn));
        for (int k = 0; k < 3; k++) planes[1 + e][k] = pn[k] / (pl > 0 ? pl : 1);
        planes[1 + e][3] = pd / (pl > 0 ? pl : 1) + 1e-4;
    }
    return sgn;
}

/* Whether one occluder triangle hides all of receiver t from the light: the
 * rays from its three corners meet the same triangle first. The points of
 * the receiver's plane whose ray to the light meets a triangle (between the
 * plane and the light) form a convex set, the triangle's projection; it
 * holds the three corners, so it holds the receiver. Most receivers are in
 * rooms a light does not see, and this settles them with three rays. */
static bool wholly_shadowed(const shared *sh, const receiver *r, uint32_t t, const float L[3], double side,
                            shd_stats *st)
{
    uint32_t first = UINT32_MAX;
    for (int c = 0; c < 3; c++) {
        float org[3], dir[3];
        for (int k = 0; k < 3; k++) org[k] = (float)(sh->tri[t][c][k] + side * r->f.n[k] * 1e-4);
        glm_vec3_sub((float *)L, org, dir);
        float dist = glm_vec3_norm(dir);
        if (dist <= 1e-3f) return false;
        glm_vec3_scale(dir, 1.0f / dist, dir);
        ray_hit h;
        st->rays++;
        // A hit right at the corner may be a neighbour grazed: let the cutting decide.
        if (!ray_cast(sh->rays, org, dir, 0.0f, dist - 1e-4f, &h) || h.t < 1e-3f) return false;
        if (first == UINT32_MAX) first = h.tri;
        else if (h.tri != first) return false;
    }
    return true;
}

/* Light li on receiver t: cut its pieces along the shadow edges, ask about each. */
static void classify(const shared *sh, scratch *ws, uint32_t t, uint32_t li, shd_stats *st)
{
    const scn_scene *s = sh->s;
    double L[3] = { s->lights[li].position[0], s->lights[li].position[1], s->lights[li].position[2] };
    float Lf[3] = { s->lights[li].position[0], s->lights[li].position[1], s->lights[li].position[2] };
    uint64_t bit = 1ull << li;
    receiver *r = &sh->rc[t];
    if (r->area <= 0) return;
    st->receivers++;
    for (uint32_t pi = 0; pi < r->ps.n; pi++) r->ps.v[pi].lights &= ~bit; // classified afresh for this light
    double dl = dot3(r->f.n, L) + r->f.d;
    if (sh->facing[(size_t)li * sh->nt + t] == 0) {
        st->shadowed++;
        return; // the light grazes the plane: n.l = 0, it reaches nothing here
    }
    if (wholly_shadowed(sh, r, t, Lf, dl > 0 ? 1.0 : -1.0, st)) {
        st->shadowed++;
        return;
    }
    // The volume the light reaches the receiver through.
    double planes[4][4];
    double sgn = light_volume(r, sh->tri[t], L, planes);
    // The light's silhouette edges in that volume, projected onto the
    // receiver's plane: the only places a shadow edge can run.
    const silhouettes *sil = &sh->sil[li];
    uint32_t nc = 0;
    if (sil->count) bvh_query(&sil->bb, 0, (const double (*)[4])planes, 4, &ws->cand, &nc, &ws->cand_cap);
    uint32_t ns = 0;
    for (uint32_t k = 0; k < nc; k++) {
        st->occluder_tests++;
        ws->segs = core_grow(ws->segs, sizeof *ws->segs, ns + 1, &ws->segs_cap);
        const double (*e)[3] = (const double (*)[3])sil->seg[ws->cand[k]];
        if (project_segment(&r->f, L, dl, e[0], e[1], ws->segs[ns])) ns++;
    }
    crossings(sh, ws, t);
    ws->segs = core_grow(ws->segs, sizeof *ws->segs, ns + ws->cross_count + 1, &ws->segs_cap);
    if (ws->cross_count) memcpy(ws->segs[ns], ws->cross, ws->cross_count * sizeof *ws->cross);
    ns += ws->cross_count;
    // Split the pieces along them, then ask the light about each piece.
    pieces cur = { 0 };
    cutter cut = { .rays = sh->rays, .f = &r->f, .light = { Lf[0], Lf[1], Lf[2] }, .side = sgn, .area = r->area,
                   .segs = (const double (*)[2][2])ws->segs, .ns = ns, .capped = &st->capped,
                   .rays_cast = &st->rays };
    for (uint32_t pi = 0; pi < r->ps.n; pi++) split_all(&cut, &r->ps.v[pi].p, r->ps.v[pi].lights, 0, &cur);
    core_free(r->ps.v);
    bool any_lit = false, any_dark = false;
    for (uint32_t pi = 0; pi < cur.n; pi++) {
        const poly *pp = &cur.v[pi].p;
        double cx = 0, cy = 0;
        for (int i = 0; i < pp->n; i++) {
            cx += pp->x[i];
            cy += pp->y[i];
        }
        cx /= pp->n;
        cy /= pp->n;
        float org[3], dir[3];
        for (int k = 0; k < 3; k++) {
            double w = r->f.o[k] + cx * r->f.u[k] + cy * r->f.v[k] + sgn * r->f.n[k] * 1e-4;
            org[k] = (float)w;
        }
        glm_vec3_sub(Lf, org, dir);
        float dist = glm_vec3_norm(dir);
        glm_vec3_scale(dir, 1.0f / dist, dir);
        st->rays++;
        if (!ray_occluded(sh->rays, org, dir, 0.0f, dist - 1e-4f)) {
            cur.v[pi].lights |= bit;
            any_lit = true;
        } else {
            any_dark = true;
        }
    }
    r->ps = cur;
    if (any_lit && any_dark) st->split++;
    else if (any_lit) st->lit++;
    else st->shadowed++;
}

static uint64_t all_lights(uint32_t nl) { return nl >= 64 ? ~0ull : (1ull << nl) - 1; }

typedef struct job {
    const shared *sh;
    uint32_t thread, threads;
    shd_stats st;
} job;

static int classify_some(void *arg)
{
    job *j = arg;
    ray_thread_init();
    scratch ws = { 0 };
    // Each receiver belongs to one thread, which takes it through every light in order.
    for (uint32_t k = j->thread; k < j->sh->todo_count; k += j->threads) {
        const redo_item *td = &j->sh->todo[k];
        for (uint32_t li = 0; li < j->sh->nl; li++)
            if (td->lights >> li & 1) classify(j->sh, &ws, td->t, li, &j->st);
        receiver *r = &j->sh->rc[td->t];
        merge_pieces(&r->ps);
        if (td->lights == all_lights(j->sh->nl)) r->full_pieces = r->ps.n;
    }
    core_free(ws.cand);
    core_free(ws.segs);
    core_free(ws.cross);
    return 0;
}

/* The weights of a piece corner (x, y) of receiver t over its three
 * corners. Watertight across neighbours: a receiver corner gets exactly its
 * own vertex, and a point on an edge gets weights on that edge's two
 * vertices alone, from the parameter registered for it along the welded
 * edge (low id to high), so that both triangles sharing the edge compute
 * bit for bit the same position there. Other points: barycentrics. */
static void corner_weights(const receiver *r, const scn_scene *s, const uint32_t *weld, uint32_t t,
                           const edge_point *ep, size_t ep_n, double x, double y, double det, double b[3])
{
    for (int c = 0; c < 3; c++)
        if (x == r->p2[c][0] && y == r->p2[c][1]) {
            b[0] = b[1] = b[2] = 0.0;
            b[c] = 1.0;
            return;
        }
    for (int e = 0; e < 3; e++) {
        const double *a = r->p2[e], *bb = r->p2[(e + 1) % 3];
        double dx = bb[0] - a[0], dy = bb[1] - a[1], l2 = dx * dx + dy * dy;
        double tt = ((x - a[0]) * dx + (y - a[1]) * dy) / l2;
        double cr = (x - a[0]) * dy - (y - a[1]) * dx;
        if (tt <= 1e-9 || tt >= 1 - 1e-9 || cr * cr > ON_EDGE_EPS * ON_EDGE_EPS * l2 * l2) continue;
        uint32_t va = weld[s->indices[t * 3 + e]], vb = weld[s->indices[t * 3 + (e + 1) % 3]];
        double u = va < vb ? tt : 1 - tt; // from the lower welded id
        // The registered parameter nearest u: the one both sides use.
        edge_point key = { edge_key(va, vb), -1 };
        size_t lo = 0, hi = ep_n;
        while (lo < hi) {
            size_t mid = (lo + hi) / 2;
            if (cmp_edge_point(&ep[mid], &key) < 0) lo = mid + 1;
            else hi = mid;
        }
        double best = u, bd = 1e-7;
        for (size_t i = lo; i < ep_n && ep[i].edge == key.edge; i++)
            if (fabs(ep[i].t - u) < bd) {
                bd = fabs(ep[i].t - u);
                best = ep[i].t;
            }
        int cl = va < vb ? e : (e + 1) % 3, ch = va < vb ? (e + 1) % 3 : e;
        b[0] = b[1] = b[2] = 0.0;
        b[cl] = 1.0 - best;
        b[ch] = best;
        return;
    }
    const double *A = r->p2[0], *B = r->p2[1], *C = r->p2[2];
    double b1 = ((x - A[0]) * (C[1] - A[1]) - (C[0] - A[0]) * (y - A[1])) / det;
    double b2 = ((B[0] - A[0]) * (y - A[1]) - (x - A[0]) * (B[1] - A[1])) / det;
    b[0] = 1 - b1 - b2;
    b[1] = b1;
    b[2] = b2;
}

/* ---- state kept between classifications ------------------------------------------------------- */
struct shd_state {
    const scn_scene *s;
    uint32_t nt, nl;
    uint32_t *weld;            /* per vertex: the first vertex at its rest position */
    edge_rec *edges;           /* every triangle edge, welded, sorted: neighbours together */
    uint32_t *group_count;     /* per triangle edge: triangles sharing it */
    receiver *rc;              /* per triangle: its frame and pieces at the pose classified last */
    float (*matrix)[16];       /* the movers' matrices then */
    float (*mover_lo)[3], (*mover_hi)[3]; /* and their world boxes */
    bool valid;                /* classified at least once */
};

shd_state *shd_state_create(const scn_scene *s)
{
    shd_state *st = core_calloc(1, sizeof *st);
    st->s = s;
    uint32_t nt = st->nt = s->tri_count;
    st->nl = CORE_MIN(s->light_count, (uint32_t)SHD_MAX_LIGHTS);
    // Welding by exact rest position: neighbours share edges through it.
    uint32_t *weld = st->weld = core_malloc((s->vertex_count ? s->vertex_count : 1) * sizeof *weld);
    {
        uint32_t size = 16;
        while (size < s->vertex_count * 2u) size <<= 1;
        uint32_t *slot = core_malloc(size * sizeof *slot);
        memset(slot, 0xff, size * sizeof *slot);
        for (uint32_t i = 0; i < s->vertex_count; i++) {
            const float *p = s->vertices[i].pos;
            uint32_t h = 2166136261u;
            for (int b = 0; b < 12; b++) h = (h ^ ((const uint8_t *)p)[b]) * 16777619u;
            h &= size - 1;
            while (slot[h] != UINT32_MAX && memcmp(s->vertices[slot[h]].pos, p, 12) != 0) h = (h + 1) & (size - 1);
            if (slot[h] == UINT32_MAX) slot[h] = i;
            weld[i] = slot[h];
        }
        core_free(slot);
    }
    // Edges, welded: which triangles share each, so that silhouettes can be told.
    edge_rec *edges = st->edges = core_malloc((size_t)(nt ? nt : 1) * 3 * sizeof *edges);
    for (uint32_t t = 0; t < nt; t++)
        for (int e = 0; e < 3; e++)
            edges[t * 3 + e] = (edge_rec){ edge_key(weld[s->indices[t * 3 + e]], weld[s->indices[t * 3 + (e + 1) % 3]]),
                                           t * 3 + (uint32_t)e };
    qsort(edges, (size_t)nt * 3, sizeof *edges, cmp_edge_rec);
    uint32_t *group_count = st->group_count = core_malloc((size_t)(nt ? nt : 1) * 3 * sizeof *group_count);
    for (uint32_t i = 0; i < nt * 3;) {
        uint32_t j = i;
        while (j < nt * 3 && edges[j].key == edges[i].key) j++;
        for (uint32_t k = i; k < j; k++) group_count[edges[k].slot] = j - i;
        i = j;
    }
    st->rc = core_calloc(nt ? nt : 1, sizeof *st->rc);
    uint32_t nm = s->mover_count ? s->mover_count : 1;
    st->matrix = core_calloc(nm, sizeof *st->matrix);
    st->mover_lo = core_calloc(nm, sizeof *st->mover_lo);
    st->mover_hi = core_calloc(nm, sizeof *st->mover_hi);
    return st;
}

void shd_state_destroy(shd_state *st)
{
    if (!st) return;
    for (uint32_t t = 0; t < st->nt; t++) core_free(st->rc[t].ps.v);
    core_free(st->rc);
    core_free(st->weld);
    core_free(st->edges);
    core_free(st->group_count);
    core_free(st->matrix);
    core_free(st->mover_lo);
    core_free(st->mover_hi);
    core_free(st);
}

/* Receiver t afresh at its posed corners: its frame, and one whole piece. */
static void receiver_reset(receiver *r, const double tri[3][3], uint32_t nl)
{
    core_free(r->ps.v);
    memset(r, 0, sizeof *r);
    double e1[3], e2[3], n[3];
    for (int k = 0; k < 3; k++) {
        e1[k] = tri[1][k] - tri[0][k];
        e2[k] = tri[2][k] - tri[0][k];
    }
    n[0] = e1[1] * e2[2] - e1[2] * e2[1];
    n[1] = e1[2] * e2[0] - e1[0] * e2[2];
    n[2] = e1[0] * e2[1] - e1[1] * e2[0];
    double len = sqrt(dot3(n, n)), l1 = sqrt(dot3(e1, e1));
    if (len <= 0 || l1 <= 0) return; // degenerate: no pieces
    for (int k = 0; k < 3; k++) {
        r->f.n[k] = n[k] / len;
        r->f.u[k] = e1[k] / l1;
        r->f.o[k] = tri[0][k];
    }
    r->f.v[0] = r->f.n[1] * r->f.u[2] - r->f.n[2] * r->f.u[1];
    r->f.v[1] = r->f.n[2] * r->f.u[0] - r->f.n[0] * r->f.u[2];
    r->f.v[2] = r->f.n[0] * r->f.u[1] - r->f.n[1] * r->f.u[0];
    r->f.d = -dot3(r->f.n, r->f.o);
    poly whole = { .n = 3 };
    for (int c = 0; c < 3; c++) {
        to2d(&r->f, tri[c], &r->p2[c][0], &r->p2[c][1]);
        whole.x[c] = r->p2[c][0];
        whole.y[c] = r->p2[c][1];
    }
    r->area = fabs(poly_area(&whole));
    pieces_add(&r->ps, &whole, nl < 64 ? ~0ull << nl : 0); // lights past the classified ones reach all
}

static bool boxes_overlap(const float alo[3], const float ahi[3], const float blo[3], const float bhi[3])
{
    for (int k = 0; k < 3; k++)
        if (ahi[k] < blo[k] || bhi[k] < alo[k]) return false;
    return true;
}

int shd_update(shd_state *state, const scn_pose *pose, const ray_world *rays, uint32_t threads_wanted, shd_mesh *out,
               shd_stats *stats)
{
    uint64_t t0 = core_time_ns();
    shd_stats st = { 0 };
    memset(out, 0, sizeof *out);
    const scn_scene *s = state->s;
    uint32_t nt = state->nt, nl = state->nl, nm = s->mover_count;

    // World-space triangles at the pose, and the movers' boxes.
    double (*tri)[3][3] = core_malloc((nt ? nt : 1) * sizeof *tri);
    float (*mlo)[3] = core_malloc((nm ? nm : 1) * sizeof *mlo), (*mhi)[3] = core_malloc((nm ? nm : 1) * sizeof *mhi);
    for (uint32_t m = 0; m < nm; m++)
        for (int k = 0; k < 3; k++) {
            mlo[m][k] = INFINITY;
            mhi[m][k] = -INFINITY;
        }
    for (uint32_t t = 0; t < nt; t++) {
        mat4 m;
        scn_pose_object_matrix(pose, s, s->tri_object[t], (float *)m);
        int32_t mover = s->objects[s->tri_object[t]].mover;
        for (int c = 0; c < 3; c++) {
            vec3 w;
            glm_mat4_mulv3(m, (float *)s->vertices[s->indices[t * 3 + c]].pos, 1.0f, w);
            for (int k = 0; k < 3; k++) {
                tri[t][c][k] = w[k];
                if (mover >= 0) {
                    mlo[mover][k] = fminf(mlo[mover][k], w[k] - 1e-3f);
                    mhi[mover][k] = fmaxf(mhi[mover][k], w[k] + 1e-3f);
                }
            }
        }
    }
    // What to classify again: everything the first time; after that the
    // triangles of movers that moved, and every receiver one of them may
    // shade or have shaded -- its box, before or after, meets the volume
    // between the receiver and a light. The rest keep their pieces.
    bool *moved = core_calloc(nm ? nm : 1, sizeof *moved);
    uint32_t nmoved = 0;
    for (uint32_t m = 0; m < nm; m++) {
        moved[m] = !state->valid || memcmp(state->matrix[m], pose->matrix[m], sizeof state->matrix[m]) != 0;
        nmoved += moved[m];
    }
    redo_item *todo = core_malloc((nt ? nt : 1) * sizeof *todo);
    uint32_t ntodo = 0;
    receiver *rc = state->rc;
    const uint64_t all = all_lights(nl);
    for (uint32_t t = 0; t < nt; t++) {
        int32_t mover = s->objects[s->tri_object[t]].mover;
        uint64_t redo = (!state->valid || (mover >= 0 && moved[mover])) ? all : 0;
        for (uint32_t m = 0; m < nm && redo != all && rc[t].area > 0; m++) {
            if (!moved[m]) continue;
            float lo[3], hi[3];
            for (int k = 0; k < 3; k++) {
                lo[k] = fminf(mlo[m][k], state->mover_lo[m][k]);
                hi[k] = fmaxf(mhi[m][k], state->mover_hi[m][k]);
            }
            // A mover that pierces the receiver cuts it for every light.
            float tl[3], th[3];
            for (int k = 0; k < 3; k++) {
                tl[k] = (float)fmin(tri[t][0][k], fmin(tri[t][1][k], tri[t][2][k])) - 1e-4f;
                th[k] = (float)fmax(tri[t][0][k], fmax(tri[t][1][k], tri[t][2][k])) + 1e-4f;
            }
            if (boxes_overlap(tl, th, lo, hi)) {
                redo = all;
                break;
            }
            for (uint32_t li = 0; li < nl; li++) {
                if (redo >> li & 1) continue;
                double L[3] = { s->lights[li].position[0], s->lights[li].position[1], s->lights[li].position[2] };
                double planes[4][4];
                light_volume(&rc[t], (const double (*)[3])tri[t], L, planes);
                if (!box_outside(lo, hi, (const double (*)[4])planes, 4)) redo |= 1ull << li;
            }
        }
        if (!redo) continue;
        // Classified again for some lights only, a receiver keeps its other
        // cuts (its pieces stay whole for the other lights); once old cuts
        // have doubled its pieces, it starts afresh.
        if (redo == all || rc[t].ps.n > 2 * rc[t].full_pieces + 8) {
            redo = all;
            receiver_reset(&rc[t], (const double (*)[3])tri[t], nl);
        }
        todo[ntodo++] = (redo_item){ t, redo };
    }
    st.reclassified = ntodo;
    const uint32_t *weld = state->weld;
    const edge_rec *edges = state->edges;
    const uint32_t *group_count = state->group_count;

    int8_t *facing = core_malloc((size_t)(nl ? nl : 1) * (nt ? nt : 1));
    for (uint32_t li = 0; li < nl; li++) {
        double L[3] = { s->lights[li].position[0], s->lights[li].position[1], s->lights[li].position[2] };
        for (uint32_t t = 0; t < nt; t++) {
            const receiver *r = &rc[t];
            double dl = dot3(r->f.n, L) + r->f.d;
            facing[(size_t)li * nt + t] = r->area <= 0 ? 0 : dl > PLANE_EPS ? 1 : dl < -PLANE_EPS ? -1 : 0;
        }
    }
    silhouettes *sil = core_calloc(nl ? nl : 1, sizeof *sil);
    for (uint32_t li = 0; li < nl; li++) {
        const int8_t *fa = &facing[(size_t)li * nt];
        silhouettes *sl = &sil[li];
        size_t cap = 0;
        for (uint32_t i = 0; i < nt * 3;) {
            uint32_t n = group_count[edges[i].slot];
            uint32_t to = edges[i].slot / 3, e0 = edges[i].slot % 3;
            bool edge = n != 2, any = false;
            for (uint32_t k = i; k < i + n; k++) any |= fa[edges[k].slot / 3] != 0;
            if (n == 2) edge = fa[edges[i].slot / 3] != fa[edges[i + 1].slot / 3];
            if (edge && any) {
                sl->seg = core_grow(sl->seg, sizeof *sl->seg, sl->count + 1, &cap);
                memcpy(sl->seg[sl->count][0], tri[to][e0], sizeof(double) * 3);
                memcpy(sl->seg[sl->count][1], tri[to][(e0 + 1) % 3], sizeof(double) * 3);
                sl->count++;
            }
            i += n;
        }
        sl->lo = core_malloc((sl->count ? sl->count : 1) * sizeof *sl->lo);
        sl->hi = core_malloc((sl->count ? sl->count : 1) * sizeof *sl->hi);
        for (uint32_t k = 0; k < sl->count; k++)
            for (int c = 0; c < 3; c++) {
                sl->lo[k][c] = (float)fmin(sl->seg[k][0][c], sl->seg[k][1][c]) - 1e-4f;
                sl->hi[k][c] = (float)fmax(sl->seg[k][0][c], sl->seg[k][1][c]) + 1e-4f;
            }
        sl->bb = (bvh){ .lo = (const float (*)[3])sl->lo, .hi = (const float (*)[3])sl->hi };
        sl->bb.order = core_malloc((sl->count ? sl->count : 1) * sizeof(uint32_t));
        for (uint32_t k = 0; k < sl->count; k++) sl->bb.order[k] = k;
        if (sl->count) bvh_build(&sl->bb, 0, sl->count);
        st.silhouette_edges += sl->count;
    }
    // Every triangle's box, for the lines where triangles pierce a receiver.
    float (*tlo)[3] = core_malloc((nt ? nt : 1) * sizeof *tlo), (*thi)[3] = core_malloc((nt ? nt : 1) * sizeof *thi);
    for (uint32_t t = 0; t < nt; t++)
        for (int k = 0; k < 3; k++) {
            tlo[t][k] = (float)fmin(tri[t][0][k], fmin(tri[t][1][k], tri[t][2][k])) - 1e-4f;
            thi[t][k] = (float)fmax(tri[t][0][k], fmax(tri[t][1][k], tri[t][2][k])) + 1e-4f;
        }
    bvh tb = { .lo = (const float (*)[3])tlo, .hi = (const float (*)[3])thi };
    tb.order = core_malloc((nt ? nt : 1) * sizeof(uint32_t));
    for (uint32_t t = 0; t < nt; t++) tb.order[t] = t;
    if (nt) bvh_build(&tb, 0, nt);
    shared sh = { .s = s, .tri = (const double (*)[3][3])tri, .rc = rc, .sil = sil, .facing = facing, .tris = &tb,
                  .rays = rays, .nt = nt, .nl = nl, .todo = todo, .todo_count = ntodo };
    uint32_t threads = threads_wanted ? threads_wanted : 1;
    threads = CORE_CLAMP(threads, 1u, 64u);
    job jobs[64];
    thrd_t th[64];
    for (uint32_t i = 0; i < threads; i++) {
        jobs[i] = (job){ .sh = &sh, .thread = i, .threads = threads };
        if (i > 0 && thrd_create(&th[i], classify_some, &jobs[i]) != thrd_success) core_panic("cannot start a thread");
    }
    classify_some(&jobs[0]);
    for (uint32_t i = 0; i < threads; i++) {
        if (i > 0) thrd_join(th[i], NULL);
        st.receivers += jobs[i].st.receivers;
        st.lit += jobs[i].st.lit;
        st.shadowed += jobs[i].st.shadowed;
        st.split += jobs[i].st.split;
        st.occluder_tests += jobs[i].st.occluder_tests;
        st.rays += jobs[i].st.rays;
        st.capped += jobs[i].st.capped;
    }
    for (uint32_t li = 0; li < nl; li++) {
        bvh_free(&sil[li].bb);
        core_free(sil[li].seg);
        core_free(sil[li].lo);
        core_free(sil[li].hi);
    }
    core_free(sil);
    bvh_free(&tb);
    core_free(tlo);
    core_free(thi);
    core_free(facing);
    core_free(todo);

    // Every piece vertex on a receiver's boundary is registered on its edge.
    edge_point *ep = NULL;
    size_t ep_n = 0, ep_cap = 0;
    for (uint32_t t = 0; t < nt; t++) {
        receiver *r = &rc[t];
        for (uint32_t pi = 0; pi < r->ps.n; pi++) {
            const poly *p = &r->ps.v[pi].p;
            for (int i = 0; i < p->n; i++)
                for (int e = 0; e < 3; e++) {
                    const double *a = r->p2[e], *b = r->p2[(e + 1) % 3];
                    double dx = b[0] - a[0], dy = b[1] - a[1], l2 = dx * dx + dy * dy;
                    double tt = ((p->x[i] - a[0]) * dx + (p->y[i] - a[1]) * dy) / l2;
                    double cr = (p->x[i] - a[0]) * dy - (p->y[i] - a[1]) * dx;
                    if (tt <= 1e-9 || tt >= 1 - 1e-9 || cr * cr > ON_EDGE_EPS * ON_EDGE_EPS * l2 * l2) continue;
                    uint32_t va = weld[s->indices[t * 3 + e]], vb = weld[s->indices[t * 3 + (e + 1) % 3]];
                    ep = core_grow(ep, sizeof *ep, ep_n + 1, &ep_cap);
                    ep[ep_n++] = (edge_point){ edge_key(va, vb), va < vb ? tt : 1 - tt };
                }
        }
    }
    qsort(ep, ep_n, sizeof *ep, cmp_edge_point);

    // Emit, in draw order, each piece fan-triangulated with every point that
    // lies on its edges (its own receiver's pieces, and the registered edges).
    out_mesh om = { 0 };
    out->first_piece = core_malloc((nt + 1) * sizeof(uint32_t));
    double (*extra)[2] = NULL, *px = NULL, *py = NULL;
    size_t extra_cap = 0, outline_cap = 0;
    uint32_t *ids = NULL;
    bool *corner = NULL;
    for (uint32_t k = 0; k < nt; k++) {
        uint32_t t = s->draw_tri[k];
        receiver *r = &rc[t];
        out->first_piece[k] = (uint32_t)om.tn;
        const scn_vertex *tv[3] = { &s->vertices[s->indices[t * 3]], &s->vertices[s->indices[t * 3 + 1]],
                                    &s->vertices[s->indices[t * 3 + 2]] };
        // Candidate points: all piece corners of this receiver, and its edges' registered points.
        size_t nx = 0;
        for (uint32_t pi = 0; pi < r->ps.n; pi++)
            for (int i = 0; i < r->ps.v[pi].p.n; i++) {
                extra = core_grow(extra, sizeof *extra, nx + 1, &extra_cap);
                extra[nx][0] = r->ps.v[pi].p.x[i];
                extra[nx++][1] = r->ps.v[pi].p.y[i];
            }
        for (int e = 0; e < 3 && r->ps.n; e++) {
            uint32_t va = weld[s->indices[t * 3 + e]], vb = weld[s->indices[t * 3 + (e + 1) % 3]];
            edge_point key = { edge_key(va, vb), -1 };
            size_t lo = 0, hi = ep_n;
            while (lo < hi) { // first registered point of this edge
                size_t mid = (lo + hi) / 2;
                if (cmp_edge_point(&ep[mid], &key) < 0) lo = mid + 1;
                else hi = mid;
            }
            for (size_t i = lo; i < ep_n && ep[i].edge == key.edge; i++) {
                double tt = va < vb ? ep[i].t : 1 - ep[i].t;
                const double *a = r->p2[e], *b = r->p2[(e + 1) % 3];
                extra = core_grow(extra, sizeof *extra, nx + 1, &extra_cap);
                extra[nx][0] = a[0] + tt * (b[0] - a[0]);
                extra[nx++][1] = a[1] + tt * (b[1] - a[1]);
            }
        }
        // Barycentrics of the receiver's 2D frame.
        const double *A = r->p2[0], *B = r->p2[1], *C = r->p2[2];
        double det = (B[0] - A[0]) * (C[1] - A[1]) - (C[0] - A[0]) * (B[1] - A[1]);
        // A piece's outline with every point on its edges: at most its corners and all candidates.
        size_t need = MAX_POLY + nx;
        if (need > outline_cap) {
            outline_cap = need;
            px = core_realloc(px, outline_cap * sizeof *px);
            py = core_realloc(py, outline_cap * sizeof *py);
            ids = core_realloc(ids, (outline_cap + 1) * sizeof *ids);
            corner = core_realloc(corner, outline_cap * sizeof *corner);
        }
        for (uint32_t pi = 0; pi < r->ps.n; pi++) {
            const poly *p = &r->ps.v[pi].p;
            int m = 0;
            for (int i = 0; i < p->n; i++) {
                int j = (i + 1) % p->n;
                corner[m] = true;
                px[m] = p->x[i];
                py[m++] = p->y[i];
                // Points strictly inside edge (i, j), in order along it.
                double dx = p->x[j] - p->x[i], dy = p->y[j] - p->y[i], l2 = dx * dx + dy * dy;
                if (l2 <= 0) continue;
                int first = m;
                for (size_t q = 0; q < nx; q++) {
                    double tt = ((extra[q][0] - p->x[i]) * dx + (extra[q][1] - p->y[i]) * dy) / l2;
                    double cr = (extra[q][0] - p->x[i]) * dy - (extra[q][1] - p->y[i]) * dx;
                    if (tt <= 1e-9 || tt >= 1 - 1e-9 || cr * cr > ON_EDGE_EPS * ON_EDGE_EPS * l2 * l2) continue;
                    // insertion sort by tt, skipping duplicates
                    int at = m;
                    bool dup = false;
                    for (int z = first; z < m; z++) {
                        double tz = ((px[z] - p->x[i]) * dx + (py[z] - p->y[i]) * dy) / l2;
                        if (fabs(tz - tt) < 1e-9) dup = true;
                        if (tz > tt && at == m) at = z;
                    }
                    if (dup) continue;
                    for (int z = m; z > at; z--) {
                        px[z] = px[z - 1];
                        py[z] = py[z - 1];
                        corner[z] = corner[z - 1];
                    }
                    px[at] = extra[q][0];
                    py[at] = extra[q][1];
                    corner[at] = false;
                    m++;
                }
            }
            for (int i = 0; i < m; i++) {
                double b[3];
                corner_weights(r, s, weld, t, ep, ep_n, px[i], py[i], det, b);
                ids[i] = lerp_vertex(&om, tv, b);
            }
            // A fan from a corner none of whose fan triangles is flat (points
            // added on the edges beside a corner would make slivers that
            // hide T-junctions); failing that, a fan from the centre.
            double ext = fabs(poly_area(p)) * 1e-10;
            int apex = -1;
            for (int c = 0; c < m && apex < 0; c++) {
                if (!corner[c]) continue;
                bool flat = false;
                for (int f = 1; f + 1 < m && !flat; f++) {
                    int i = (c + f) % m, j = (c + f + 1) % m;
                    double ar = (px[i] - px[c]) * (py[j] - py[c]) - (px[j] - px[c]) * (py[i] - py[c]);
                    flat = fabs(ar) <= ext;
                }
                if (!flat) apex = c;
            }
            // The piece keeps the receiver's winding (fans of a convex polygon).
            bool flip = (poly_area(p) > 0) != (det > 0);
            uint64_t lights = r->ps.v[pi].lights;
            if (apex >= 0) {
                for (int f = 1; f + 1 < m; f++) {
                    uint32_t a = ids[apex], i = ids[(apex + f) % m], j = ids[(apex + f + 1) % m];
                    if (flip) emit_tri(&om, a, j, i, t, lights);
                    else emit_tri(&om, a, i, j, t, lights);
                }
            } else {
                double cx = 0, cy = 0, b[3];
                for (int i = 0; i < p->n; i++) {
                    cx += p->x[i] / p->n;
                    cy += p->y[i] / p->n;
                }
                corner_weights(r, s, weld, t, ep, ep_n, cx, cy, det, b);
                uint32_t a = lerp_vertex(&om, tv, b);
                for (int i = 0; i < m; i++) {
                    uint32_t u = ids[i], v = ids[(i + 1) % m];
                    if (flip) emit_tri(&om, a, v, u, t, lights);
                    else emit_tri(&om, a, u, v, t, lights);
                }
            }
        }
    }
    out->first_piece[nt] = (uint32_t)om.tn;
    core_free(px);
    core_free(py);
    core_free(ids);
    core_free(corner);
    core_free(extra);
    core_free(ep);
    core_free(tri);
    for (uint32_t m = 0; m < nm; m++) memcpy(state->matrix[m], pose->matrix[m], sizeof state->matrix[m]);
    memcpy(state->mover_lo, mlo, (nm ? nm : 1) * sizeof *mlo);
    memcpy(state->mover_hi, mhi, (nm ? nm : 1) * sizeof *mhi);
    state->valid = true;
    core_free(mlo);
    core_free(mhi);
    core_free(moved);
    (void)nmoved;
    out->vertices = om.v;
    out->vertex_count = (uint32_t)om.vn;
    out->indices = om.idx;
    out->tri_source = om.src;
    out->tri_lights = om.lights;
    out->tri_count = (uint32_t)om.tn;
    out->pose_version = pose->version;
    st.ms = (double)(core_time_ns() - t0) * 1e-6;
    if (stats) *stats = st;
    return CORE_OK;
}

int shd_compute(const scn_scene *s, const scn_pose *pose, const ray_world *rays, uint32_t threads, shd_mesh *out,
                shd_stats *stats)
{
    shd_state *st = shd_state_create(s);
    int rc = shd_update(st, pose, rays, threads, out, stats);
    shd_state_destroy(st);
    return rc;
}
