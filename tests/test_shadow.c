/* The shadow module: lit and shadow pieces against geometry (a shadow's area
 * from its projection, pieces that tile every triangle, no T-junctions inside
 * a receiver, no corner twice in a piece), against shadow rays cast at random
 * points (a shadow edge seen through a narrow gap included), and in the
 * corner cases (an occluder standing on or piercing the receiver, a light in
 * a receiver's plane, the unshadowed mesh, the thread count). */
#include <string.h>

#include "core.h"
#include "core_math.h"
#include "shd.h"
#include "t.h"

/* ---- scenes built in code ---------------------------------------------------------------- */
typedef struct world {
    scn_scene *s;
    ray_world *rays;
    scn_pose pose;
    shd_mesh m;
    uint32_t mat;
    uint32_t *draw_of; /* per loaded triangle: its draw index */
} world;

static void world_begin(world *w)
{
    memset(w, 0, sizeof *w);
    w->s = scn_create();
    w->mat = scn_add_material(w->s, &(scn_material){ .name = "grey", .kd = { 0.5f, 0.5f, 0.5f }, .texture = -1 });
}

static void light(world *w, float x, float y, float z)
{
    scn_add_light(w->s, &(scn_light){ .position = { x, y, z }, .color = { 1, 1, 1 }, .intensity = 1 });
}

static void cross3(const double a[3], const double b[3], double out[3])
{
    out[0] = a[1] * b[2] - a[2] * b[1];
    out[1] = a[2] * b[0] - a[0] * b[2];
    out[2] = a[0] * b[1] - a[1] * b[0];
}

static double dot3(const double a[3], const double b[3]) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

static void sub3(const double a[3], const double b[3], double out[3])
{
    for (int k = 0; k < 3; k++) out[k] = a[k] - b[k];
}

/* The (unnormalised) normal and area of triangle a, b, c. */
static double tri_normal(const double a[3], const double b[3], const double c[3], double n[3])
{
    double e1[3], e2[3];
    sub3(b, a, e1);
    sub3(c, a, e2);
    cross3(e1, e2, n);
    return 0.5 * sqrt(dot3(n, n));
}

/* A planar quad a, b, c, d, wound so that its normal points along `out`
 * (which it must not be perpendicular to). */
static void quad(world *w, uint32_t obj, const float a[3], const float b[3], const float c[3], const float d[3],
                 const float out[3])
{
    const float *p[4] = { a, b, c, d };
    double da[3], db[3], dc[3], n[3], o[3] = { out[0], out[1], out[2] };
    for (int k = 0; k < 3; k++) {
        da[k] = a[k];
        db[k] = b[k];
        dc[k] = c[k];
    }
    tri_normal(da, db, dc, n);
    CORE_ASSERT(fabs(dot3(n, o)) > 0);
    double nn = sqrt(dot3(n, n)) * (dot3(n, o) < 0 ? -1 : 1);
    if (nn < 0) { // a, d, c, b
        p[1] = d;
        p[3] = b;
    }
    float fn[3] = { (float)(n[0] / nn), (float)(n[1] / nn), (float)(n[2] / nn) };
    uint32_t ix[4];
    for (int j = 0; j < 4; j++) {
        scn_vertex v = { .pos = { p[j][0], p[j][1], p[j][2] }, .normal = { fn[0], fn[1], fn[2] } };
        ix[j] = scn_add_vertex(w->s, &v);
    }
    scn_add_triangle(w->s, ix[0], ix[1], ix[2], w->mat, obj);
    scn_add_triangle(w->s, ix[0], ix[2], ix[3], w->mat, obj);
}

/* An axis-aligned box, faces wound outwards. */
static void box(world *w, uint32_t obj, const float lo[3], const float hi[3])
{
    for (int axis = 0; axis < 3; axis++)
        for (int side = 0; side < 2; side++) {
            int u = (axis + 1) % 3, v = (axis + 2) % 3;
            float c[4][3], out[3] = { 0, 0, 0 };
            out[axis] = side ? 1.0f : -1.0f;
            const int uv[4][2] = { { 0, 0 }, { 1, 0 }, { 1, 1 }, { 0, 1 } };
            for (int j = 0; j < 4; j++) {
                c[j][axis] = side ? hi[axis] : lo[axis];
                c[j][u] = uv[j][0] ? hi[u] : lo[u];
                c[j][v] = uv[j][1] ? hi[v] : lo[v];
            }
            quad(w, obj, c[0], c[1], c[2], c[3], out);
        }
}

/* A square floor at y = 0, [-h, h] in x and z, of n x n quads, facing up. */
static uint32_t floor_grid(world *w, float h, int n)
{
    uint32_t obj = scn_add_object(w->s, "floor");
    const float up[3] = { 0, 1, 0 };
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) {
            float x0 = -h + 2 * h * (float)i / (float)n, x1 = -h + 2 * h * (float)(i + 1) / (float)n;
            float z0 = -h + 2 * h * (float)j / (float)n, z1 = -h + 2 * h * (float)(j + 1) / (float)n;
            if (i + 1 == n) x1 = h;
            if (j + 1 == n) z1 = h;
            quad(w, obj, (float[3]){ x0, 0, z0 }, (float[3]){ x1, 0, z0 }, (float[3]){ x1, 0, z1 },
                 (float[3]){ x0, 0, z1 }, up);
        }
    return obj;
}

static void world_finish(world *w, uint32_t threads)
{
    char err[256];
    CORE_ASSERT(scn_finalize(w->s, err, sizeof err) == CORE_OK);
    CORE_ASSERT(ray_world_create(w->s, 1, &w->rays, err, sizeof err) == CORE_OK);
    scn_pose_init(&w->pose, w->s);
    ray_thread_init();
    w->draw_of = core_malloc(w->s->tri_count * sizeof *w->draw_of);
    for (uint32_t k = 0; k < w->s->tri_count; k++) w->draw_of[w->s->draw_tri[k]] = k;
    shd_stats st;
    CORE_ASSERT(shd_compute(w->s, &w->pose, w->rays, threads, &w->m, &st) == CORE_OK);
}

static void world_free(world *w)
{
    shd_mesh_free(&w->m);
    core_free(w->draw_of);
    scn_pose_deinit(&w->pose);
    ray_world_destroy(w->rays);
    scn_destroy(w->s);
}

/* ---- reading the mesh -------------------------------------------------------------------------- */
static void piece_corner(const shd_mesh *m, uint32_t p, int c, double out[3])
{
    const float *v = m->vertices[m->indices[p * 3 + c]].pos;
    for (int k = 0; k < 3; k++) out[k] = v[k];
}

static double piece_area(const shd_mesh *m, uint32_t p, double n[3])
{
    double a[3], b[3], c[3], nn[3];
    piece_corner(m, p, 0, a);
    piece_corner(m, p, 1, b);
    piece_corner(m, p, 2, c);
    return tri_normal(a, b, c, n ? n : nn);
}

static void scene_corner(const scn_scene *s, uint32_t t, int c, double out[3])
{
    const float *v = s->vertices[s->indices[t * 3 + c]].pos;
    for (int k = 0; k < 3; k++) out[k] = v[k];
}

static double scene_area(const scn_scene *s, uint32_t t, double n[3])
{
    double a[3], b[3], c[3], nn[3];
    scene_corner(s, t, 0, a);
    scene_corner(s, t, 1, b);
    scene_corner(s, t, 2, c);
    return tri_normal(a, b, c, n ? n : nn);
}

/* The pieces [*first, *end) of loaded-order scene triangle t. */
static void pieces_of(const world *w, uint32_t t, uint32_t *first, uint32_t *end)
{
    uint32_t k = w->draw_of[t];
    *first = w->m.first_piece[k];
    *end = w->m.first_piece[k + 1];
}

/* The smallest barycentric of p in piece triangle q, or -1 when p is off its
 * plane (more than 1e-5 m) or the triangle is degenerate. */
static double inside(const shd_mesh *m, uint32_t q, const double p[3])
{
    double a[3], b[3], c[3], n[3], e1[3], e2[3], d[3];
    piece_corner(m, q, 0, a);
    piece_corner(m, q, 1, b);
    piece_corner(m, q, 2, c);
    sub3(b, a, e1);
    sub3(c, a, e2);
    sub3(p, a, d);
    cross3(e1, e2, n);
    double nn = dot3(n, n);
    if (nn <= 1e-24) return -1;
    if (fabs(dot3(d, n)) / sqrt(nn) > 1e-5) return -1;
    double d11 = dot3(e1, e1), d12 = dot3(e1, e2), d22 = dot3(e2, e2), dp1 = dot3(d, e1), dp2 = dot3(d, e2);
    double den = d11 * d22 - d12 * d12;
    double v = (d22 * dp1 - d12 * dp2) / den, u = (d11 * dp2 - d12 * dp1) / den;
    return fmin(1 - u - v, fmin(u, v));
}

/* The piece triangle of object obj that contains p (the one it is deepest
 * inside), or UINT32_MAX. */
static uint32_t piece_at(const world *w, uint32_t obj, const double p[3])
{
    uint32_t best = UINT32_MAX;
    double best_b = -1e-7;
    for (uint32_t t = 0; t < w->s->tri_count; t++) {
        if (w->s->tri_object[t] != obj) continue;
        uint32_t first, end;
        pieces_of(w, t, &first, &end);
        for (uint32_t q = first; q < end; q++) {
            double b = inside(&w->m, q, p);
            if (b > best_b) {
                best_b = b;
                best = q;
            }
        }
    }
    return best;
}

/* What a shadow ray says: from p (on a surface of normal n), started 1e-4 m
 * off the surface on the light's side, does it reach light li? */
static bool ray_lit(const world *w, const double p[3], const double n[3], uint32_t li)
{
    const float *L = w->s->lights[li].position;
    double nl = sqrt(dot3(n, n)), Ld[3] = { L[0], L[1], L[2] }, d[3];
    sub3(Ld, p, d);
    double side = dot3(d, n) > 0 ? 1 : -1;
    float org[3], dir[3];
    for (int k = 0; k < 3; k++) org[k] = (float)(p[k] + side * 1e-4 * n[k] / nl);
    glm_vec3_sub((float *)L, org, dir);
    float dist = glm_vec3_norm(dir);
    glm_vec3_scale(dir, 1.0f / dist, dir);
    return !ray_occluded(w->rays, org, dir, 0.0f, dist - 1e-4f);
}

/* The lights reaching the piece of object obj at p; fails when no piece holds p. */
#define LIGHTS_AT(w, obj, x, y, z, out)                                                                           \
    do {                                                                                                           \
        double p_[3] = { (x), (y), (z) };                                                                          \
        uint32_t q_ = piece_at((w), (obj), p_);                                                                    \
        if (q_ == UINT32_MAX) T_FAIL("no piece of object %u holds (%g, %g, %g)", (unsigned)(obj), p_[0], p_[1], p_[2]); \
        *(out) = (w)->m.tri_lights[q_];                                                                           \
    } while (0)

static bool same_point(const double a[3], const double b[3])
{
    return fabs(a[0] - b[0]) <= 1e-6 && fabs(a[1] - b[1]) <= 1e-6 && fabs(a[2] - b[2]) <= 1e-6;
}

/* Whether two corners of piece triangle q are one point (within 1e-6 m;
 * exactly, when `exact`): such a triangle is a segment, covering nothing. */
static bool collapsed(const shd_mesh *m, uint32_t q, bool exact)
{
    double c[3][3];
    for (int k = 0; k < 3; k++) piece_corner(m, q, k, c[k]);
    for (int k = 0; k < 3; k++) {
        const double *a = c[k], *b = c[(k + 1) % 3];
        if (exact ? a[0] == b[0] && a[1] == b[1] && a[2] == b[2] : same_point(a, b)) return true;
    }
    return false;
}

/* Every piece-triangle edge of object obj that is not on the outer boundary
 * (where boundary(a, b) says so) is shared by exactly two piece triangles,
 * and every boundary edge by one: endpoints match within 1e-6 m, triangles
 * collapsed to a segment left out. Returns the number of edges that do not;
 * prints the first few. */
typedef bool (*boundary_fn)(const double a[3], const double b[3]);

static uint32_t unshared_edges(const world *w, uint32_t obj, boundary_fn boundary, uint32_t *edge_count)
{
    double (*e)[2][3] = NULL;
    size_t n = 0, cap = 0;
    for (uint32_t t = 0; t < w->s->tri_count; t++) {
        if (w->s->tri_object[t] != obj) continue;
        uint32_t first, end;
        pieces_of(w, t, &first, &end);
        for (uint32_t q = first; q < end; q++)
            for (int c = 0; c < 3 && !collapsed(&w->m, q, false); c++) {
                e = core_grow(e, sizeof *e, n + 1, &cap);
                piece_corner(&w->m, q, c, e[n][0]);
                piece_corner(&w->m, q, (c + 1) % 3, e[n][1]);
                n++;
            }
    }
    uint32_t bad = 0;
    for (size_t i = 0; i < n; i++) {
        uint32_t shared = 0;
        for (size_t j = 0; j < n; j++)
            if ((same_point(e[i][0], e[j][0]) && same_point(e[i][1], e[j][1])) ||
                (same_point(e[i][0], e[j][1]) && same_point(e[i][1], e[j][0])))
                shared++;
        uint32_t want = boundary(e[i][0], e[i][1]) ? 1 : 2;
        if (shared != want) {
            if (bad < 5)
                printf("# edge (%.7f %.7f %.7f)-(%.7f %.7f %.7f) in %u piece triangles, not %u\n", e[i][0][0],
                       e[i][0][1], e[i][0][2], e[i][1][0], e[i][1][1], e[i][1][2], shared, want);
            bad++;
        }
    }
    core_free(e);
    *edge_count = (uint32_t)n;
    return bad;
}

static uint64_t lcg_state;

static double rnd(void)
{
    lcg_state = lcg_state * 6364136223846793005ull + 1442695040888963407ull;
    return (double)(lcg_state >> 11) * (1.0 / 9007199254740992.0);
}

/* ---- the scenes ---------------------------------------------------------------------------------------- */
/* Test 1's: a 4 x 4 m floor of two triangles, a 0.5 m square rotated by 30
 * degrees 1 m above it, a light 3 m up but not over it. */
#define SQ_SIDE 0.5
#define SQ_H 1.0
#define LIGHT_H 3.0
static const double sq_centre[2] = { 0.3, -0.2 }, sq_light[2] = { 0.8, 0.5 };

static uint32_t square_world(world *w)
{
    world_begin(w);
    uint32_t fl = floor_grid(w, 2, 1);
    uint32_t oc = scn_add_object(w->s, "square");
    float c[4][3];
    double a = glm_rad(30.0f), r = SQ_SIDE / 2;
    const double sx[4] = { -1, 1, 1, -1 }, sz[4] = { -1, -1, 1, 1 };
    for (int j = 0; j < 4; j++) {
        c[j][0] = (float)(sq_centre[0] + r * (sx[j] * cos(a) - sz[j] * sin(a)));
        c[j][1] = (float)SQ_H;
        c[j][2] = (float)(sq_centre[1] + r * (sx[j] * sin(a) + sz[j] * cos(a)));
    }
    quad(w, oc, c[0], c[1], c[2], c[3], (float[3]){ 0, 1, 0 });
    light(w, (float)sq_light[0], (float)LIGHT_H, (float)sq_light[1]);
    world_finish(w, 1);
    return fl;
}

/* Several occluders over a floor of 3 x 3 quads, in front of a wall, and two
 * lights: shadows overlap, cross triangle seams, fall on the wall and on
 * the occluders themselves. */
static uint32_t clutter_world(world *w, uint32_t threads)
{
    world_begin(w);
    uint32_t fl = floor_grid(w, 3, 3);
    quad(w, scn_add_object(w->s, "wall"), (float[3]){ -3, 0, -3 }, (float[3]){ 3, 0, -3 }, (float[3]){ 3, 3, -3 },
         (float[3]){ -3, 3, -3 }, (float[3]){ 0, 0, 1 });
    box(w, scn_add_object(w->s, "crate"), (float[3]){ -1.2f, 0, -1.5f }, (float[3]){ -0.4f, 0.8f, -0.7f });
    box(w, scn_add_object(w->s, "block"), (float[3]){ 0.8f, 0.6f, -2.0f }, (float[3]){ 1.4f, 1.0f, -1.4f });
    quad(w, scn_add_object(w->s, "shelf"), (float[3]){ 0.3f, 1.5f, -0.4f }, (float[3]){ 1.1f, 1.5f, -0.4f },
         (float[3]){ 1.1f, 1.5f, 0.4f }, (float[3]){ 0.3f, 1.5f, 0.4f }, (float[3]){ 0, 1, 0 });
    // a tilted parallelogram: a, a + u, a + u + v, a + v
    quad(w, scn_add_object(w->s, "board"), (float[3]){ -0.5f, 1.0f, 0.8f }, (float[3]){ 0.5f, 1.3f, 0.8f },
         (float[3]){ 0.5f, 1.5f, 1.6f }, (float[3]){ -0.5f, 1.2f, 1.6f }, (float[3]){ 0, 1, 0 });
    light(w, 0.4f, 3.0f, 1.0f);
    light(w, -2.0f, 2.5f, 2.0f);
    world_finish(w, threads);
    return fl;
}

static bool on_square_border(const double a[3], const double b[3])
{
    for (int k = 0; k < 3; k += 2)
        for (int s = -1; s <= 1; s += 2)
            if (fabs(a[k] - 2.0 * s) <= 1e-6 && fabs(b[k] - 2.0 * s) <= 1e-6) return true;
    return false;
}

static bool on_clutter_border(const double a[3], const double b[3])
{
    for (int k = 0; k < 3; k += 2)
        for (int s = -1; s <= 1; s += 2)
            if (fabs(a[k] - 3.0 * s) <= 1e-6 && fabs(b[k] - 3.0 * s) <= 1e-6) return true;
    return false;
}

/* ---- the tests ------------------------------------------------------------------------------------------ */
/* The receiver here is test 1's floor (the "wall" lies down). */
T_TEST(a_wall_of_two_triangles_is_split_into_lit_and_shadow)
{
    world w;
    uint32_t fl = square_world(&w);
    double lit = 0, dark = 0, cx = 0, cz = 0;
    uint32_t n_lit = 0, n_dark = 0;
    for (uint32_t t = 0; t < w.s->tri_count; t++) {
        if (w.s->tri_object[t] != fl) continue;
        uint32_t first, end;
        pieces_of(&w, t, &first, &end);
        for (uint32_t q = first; q < end; q++) {
            double a = piece_area(&w.m, q, NULL);
            if (w.m.tri_lights[q] & 1) {
                lit += a;
                n_lit++;
            } else {
                double p[3][3];
                for (int c = 0; c < 3; c++) piece_corner(&w.m, q, c, p[c]);
                cx += a * (p[0][0] + p[1][0] + p[2][0]) / 3;
                cz += a * (p[0][2] + p[1][2] + p[2][2]) / 3;
                dark += a;
                n_dark++;
            }
        }
    }
    T_ASSERT(n_lit > 0);
    T_ASSERT(n_dark > 0);
    // The square's shadow: the square scaled by H / (H - h) about the light's foot.
    double k = LIGHT_H / (LIGHT_H - SQ_H), side = SQ_SIDE * k;
    T_ASSERT_NEAR(dark, side * side, 1e-3 * side * side);
    T_ASSERT_NEAR(lit + dark, 16.0, 1e-6 * 16);
    T_ASSERT_NEAR(cx / dark, sq_light[0] + (sq_centre[0] - sq_light[0]) * k, 1e-3);
    T_ASSERT_NEAR(cz / dark, sq_light[1] + (sq_centre[1] - sq_light[1]) * k, 1e-3);
    world_free(&w);
}

T_TEST(pieces_cover_each_triangle_exactly)
{
    world w;
    clutter_world(&w, 1);
    T_ASSERT_EQ(w.m.first_piece[0], 0);
    T_ASSERT_EQ(w.m.first_piece[w.s->tri_count], w.m.tri_count);
    uint32_t split = 0;
    for (uint32_t t = 0; t < w.s->tri_count; t++) {
        double n[3], area = scene_area(w.s, t, n), sum = 0;
        uint32_t first, end;
        pieces_of(&w, t, &first, &end);
        T_ASSERT(end > first);
        split += end - first > 1;
        for (uint32_t q = first; q < end; q++) {
            T_ASSERT_EQ(w.m.tri_source[q], t);
            double pn[3], a = piece_area(&w.m, q, pn), longest = 0;
            for (int c = 0; c < 3; c++) {
                double u[3], v[3], e[3];
                piece_corner(&w.m, q, c, u);
                piece_corner(&w.m, q, (c + 1) % 3, v);
                sub3(v, u, e);
                longest = fmax(longest, sqrt(dot3(e, e)));
            }
            // each piece keeps its triangle's winding (slivers of collinear corners have none)
            if (2 * a / longest > 1e-5 && dot3(pn, n) <= 0) T_FAIL("piece %u of triangle %u is wound backwards", q, t);
            sum += a;
        }
        if (fabs(sum - area) > 1e-6 * area)
            T_FAIL("triangle %u: pieces' area %.9g, its own %.9g", t, sum, area);
    }
    T_ASSERT(split >= 8); // the scene really is cut
    world_free(&w);
}

/* Shadow rays at `want` random points inside piece triangles (never within
 * 1e-3 m of their edges), to every light not grazing the surface there,
 * against the pieces' masks: the number of disagreements (the first few
 * printed); *checks counts the rays. Half the points fall in pieces picked
 * by index (the many small ones along shadow edges), half by area. */
static uint32_t disagreements(const world *w, uint32_t want, uint64_t seed, uint32_t *checks)
{
    const shd_mesh *m = &w->m;
    double *cum = core_malloc(m->tri_count * sizeof *cum), total = 0;
    for (uint32_t q = 0; q < m->tri_count; q++) cum[q] = total += piece_area(m, q, NULL);
    lcg_state = seed;
    uint32_t samples = 0, tries = 0, wrong = 0;
    *checks = 0;
    while (samples < want && tries < 100 * want) {
        tries++;
        uint32_t q;
        if (samples % 2) {
            q = (uint32_t)(rnd() * m->tri_count);
        } else {
            double x = rnd() * total;
            uint32_t lo = 0, hi = m->tri_count - 1;
            while (lo < hi) {
                uint32_t mid = (lo + hi) / 2;
                if (cum[mid] < x) lo = mid + 1;
                else hi = mid;
            }
            q = lo;
        }
        if (q >= m->tri_count) continue;
        double c[3][3], p[3];
        for (int k = 0; k < 3; k++) piece_corner(m, q, k, c[k]);
        double u = rnd(), v = rnd();
        if (u + v > 1) {
            u = 1 - u;
            v = 1 - v;
        }
        for (int k = 0; k < 3; k++) p[k] = c[0][k] + u * (c[1][k] - c[0][k]) + v * (c[2][k] - c[0][k]);
        bool near_edge = false;
        for (int e = 0; e < 3 && !near_edge; e++) {
            double ed[3], d[3], x[3];
            sub3(c[(e + 1) % 3], c[e], ed);
            sub3(p, c[e], d);
            cross3(ed, d, x);
            double len = sqrt(dot3(ed, ed));
            near_edge = len <= 0 || sqrt(dot3(x, x)) / len < 1e-3;
        }
        if (near_edge) continue;
        samples++;
        uint32_t t = m->tri_source[q];
        double n[3];
        scene_area(w->s, t, n);
        double nl = sqrt(dot3(n, n));
        for (uint32_t li = 0; li < w->s->light_count; li++) {
            const float *L = w->s->lights[li].position;
            double Ld[3] = { L[0], L[1], L[2] }, d[3];
            sub3(Ld, p, d);
            if (fabs(dot3(d, n)) / nl < 1e-3) continue; // grazing: the in-plane test's business
            (*checks)++;
            bool ray = ray_lit(w, p, n, li), piece = (m->tri_lights[q] >> li) & 1;
            if (ray != piece) {
                if (wrong < 6)
                    printf("# piece %u (triangle %u, object %u) at (%.5f %.5f %.5f), light %u: piece says %s, ray %s\n",
                           q, t, w->s->tri_object[t], p[0], p[1], p[2], li, piece ? "lit" : "dark", ray ? "lit" : "dark");
                wrong++;
            }
        }
    }
    core_free(cum);
    if (samples < want) printf("# only %u of %u points away from the pieces' edges\n", samples, want);
    return samples < want ? UINT32_MAX : wrong;
}

T_TEST(every_piece_agrees_with_shadow_rays)
{
    world w;
    clutter_world(&w, 4);
    uint32_t checks, wrong = disagreements(&w, 6000, 12345, &checks);
    T_ASSERT(checks > 10000);
    if (wrong) T_FAIL("%u of %u shadow rays disagree with the pieces", wrong, checks);
    world_free(&w);
}

T_TEST(no_t_junctions_inside_a_receiver)
{
    world w;
    uint32_t fl = square_world(&w), edges;
    T_ASSERT_EQ(unshared_edges(&w, fl, on_square_border, &edges), 0);
    T_ASSERT(edges > 6 * 3); // the floor was cut
    world_free(&w);
    // Many triangles, overlapping shadows of two lights, seams through them.
    fl = clutter_world(&w, 1);
    T_ASSERT_EQ(unshared_edges(&w, fl, on_clutter_border, &edges), 0);
    T_ASSERT(edges > 18 * 3);
    world_free(&w);
}

T_TEST(an_occluder_standing_on_the_receiver_casts_from_its_base)
{
    world w;
    world_begin(&w);
    uint32_t fl = floor_grid(&w, 2, 1);
    box(&w, scn_add_object(w.s, "box"), (float[3]){ -0.25f, 0, -0.25f }, (float[3]){ 0.25f, 0.5f, 0.25f });
    light(&w, -1.5f, 2.0f, 0.0f);
    world_finish(&w, 1);
    uint64_t l;
    const double up[3] = { 0, 1, 0 };
    // Near side: lit up to the base.
    for (double d = 0.002; d < 0.3; d *= 3) {
        LIGHTS_AT(&w, fl, -0.25 - d, 0, 0.1, &l);
        T_ASSERT(ray_lit(&w, (double[3]){ -0.25 - d, 0, 0.1 }, up, 0));
        if (!(l & 1)) T_FAIL("%g m before the base: dark", d);
    }
    // Far side: dark from the base to the top edge's shadow, x = -1.5 + 1.75 * 2 / 1.5.
    const double end = -1.5 + 1.75 * 2 / 1.5;
    for (double d = 0.002; 0.25 + d < end - 0.01; d *= 2) {
        LIGHTS_AT(&w, fl, 0.25 + d, 0, 0.1, &l);
        T_ASSERT(!ray_lit(&w, (double[3]){ 0.25 + d, 0, 0.1 }, up, 0));
        if (l & 1) T_FAIL("%g m past the base: lit", d);
    }
    LIGHTS_AT(&w, fl, end + 0.005, 0, 0.1, &l);
    T_ASSERT(l & 1);
    LIGHTS_AT(&w, fl, end - 0.005, 0, 0.1, &l);
    T_ASSERT(!(l & 1));
    // The dark floor: the footprint and the top face's shadow (x in [1/6, 5/6],
    // z in [-1/3, 1/3]), hulled: 11/16 m^2. Under the box too, since the
    // shadow rays start inside it there.
    double dark = 0;
    for (uint32_t t = 0; t < w.s->tri_count; t++) {
        if (w.s->tri_object[t] != fl) continue;
        uint32_t first, end_piece;
        pieces_of(&w, t, &first, &end_piece);
        for (uint32_t q = first; q < end_piece; q++)
            if (!(w.m.tri_lights[q] & 1)) dark += piece_area(&w.m, q, NULL);
    }
    T_ASSERT_NEAR(dark, 11.0 / 16, 1e-3 * 11 / 16);
    uint32_t checks, wrong = disagreements(&w, 2000, 99, &checks);
    if (wrong) T_FAIL("%u of %u shadow rays disagree with the pieces", wrong, checks);
    world_free(&w);
}

T_TEST(an_occluder_piercing_the_receiver_cuts_it_where_it_passes_through)
{
    world w;
    world_begin(&w);
    uint32_t wall = scn_add_object(w.s, "wall");
    quad(&w, wall, (float[3]){ -1, 0, 0 }, (float[3]){ 1, 0, 0 }, (float[3]){ 1, 2, 0 }, (float[3]){ -1, 2, 0 },
         (float[3]){ 0, 0, 1 });
    // A shelf 4 cm thick through the wall, 1 cm out behind it.
    box(&w, scn_add_object(w.s, "shelf"), (float[3]){ -0.3f, 0.98f, -0.01f }, (float[3]){ 0.3f, 1.02f, 0.5f });
    light(&w, 0.2f, 2.0f, 1.5f);
    world_finish(&w, 1);
    uint64_t l;
    const double front[3] = { 0, 0, 1 };
    for (double x = -0.25; x <= 0.25; x += 0.05) {
        T_ASSERT(ray_lit(&w, (double[3]){ x, 1.025, 0 }, front, 0));
        T_ASSERT(!ray_lit(&w, (double[3]){ x, 0.975, 0 }, front, 0));
        LIGHTS_AT(&w, wall, x, 1.025, 0, &l);
        if (!(l & 1)) T_FAIL("5 mm above the shelf at x = %g: dark", x);
        LIGHTS_AT(&w, wall, x, 0.975, 0, &l);
        if (l & 1) T_FAIL("5 mm below the shelf at x = %g: lit", x);
    }
    // The shadow below ends where the shelf's front bottom edge casts: y = 2 - 1.02 * 1.5.
    LIGHTS_AT(&w, wall, 0.1, 0.47 + 0.005, 0, &l);
    T_ASSERT(!(l & 1));
    LIGHTS_AT(&w, wall, 0.1, 0.47 - 0.005, 0, &l);
    T_ASSERT(l & 1);
    world_free(&w);
}

/* Test 5's box with a second light: both cut the floor along the box's base
 * edges, the second time through the corners the first cut made. */
T_TEST(a_cut_through_a_piece_corner_does_not_repeat_it)
{
    world w;
    world_begin(&w);
    floor_grid(&w, 2, 1);
    box(&w, scn_add_object(w.s, "box"), (float[3]){ -0.25f, 0, -0.25f }, (float[3]){ 0.25f, 0.5f, 0.25f });
    light(&w, -1.5f, 2.0f, 0.0f);
    light(&w, -1.0f, 2.5f, 0.7f);
    world_finish(&w, 1);
    uint32_t repeats = 0;
    for (uint32_t q = 0; q < w.m.tri_count; q++)
        if (collapsed(&w.m, q, true)) {
            double c[3][3];
            for (int k = 0; k < 3; k++) piece_corner(&w.m, q, k, c[k]);
            int k = c[0][0] == c[1][0] && c[0][2] == c[1][2] ? 0 : c[1][0] == c[2][0] && c[1][2] == c[2][2] ? 1 : 2;
            if (repeats < 4)
                printf("# piece triangle %u (of triangle %u) has two corners at (%g %g %g)\n", q, w.m.tri_source[q],
                       c[k][0], c[k][1], c[k][2]);
            repeats++;
        }
    T_ASSERT_EQ(repeats, 0);
    world_free(&w);
}

/* A long strip's shadow hidden by two plates above it but for a 10 cm gap:
 * the strip's edges are shadow edges only inside the gap, a hundredth of
 * their length on the floor. */
T_TEST(a_shadow_edge_seen_through_a_narrow_gap_still_cuts)
{
    world w;
    world_begin(&w);
    uint32_t fl = floor_grid(&w, 6, 1);
    const float up[3] = { 0, 1, 0 };
    // the light 6 m up over the origin: the strip (2 m up) casts at 1.5x, the plates (3 m) at 2x
    quad(&w, scn_add_object(w.s, "strip"), (float[3]){ -3.6f, 2, 0.07f }, (float[3]){ 3.6f, 2, 0.07f },
         (float[3]){ 3.6f, 2, 0.27f }, (float[3]){ -3.6f, 2, 0.27f }, up);
    quad(&w, scn_add_object(w.s, "plate"), (float[3]){ -2.9f, 3, -0.5f }, (float[3]){ 2.0f, 3, -0.5f },
         (float[3]){ 2.0f, 3, 0.5f }, (float[3]){ -2.9f, 3, 0.5f }, up);
    quad(&w, scn_add_object(w.s, "plate"), (float[3]){ 2.05f, 3, -0.5f }, (float[3]){ 2.9f, 3, -0.5f },
         (float[3]){ 2.9f, 3, 0.5f }, (float[3]){ 2.05f, 3, 0.5f }, up);
    light(&w, 0, 6, 0);
    world_finish(&w, 1);
    // In the gap (x in [4.0, 4.1] on the floor): the strip's shadow, z in [0.105, 0.405], and light either side.
    uint64_t l;
    LIGHTS_AT(&w, fl, 4.05, 0, 0.25, &l);
    T_ASSERT(!(l & 1));
    LIGHTS_AT(&w, fl, 4.05, 0, 0.6, &l);
    T_ASSERT(l & 1);
    LIGHTS_AT(&w, fl, 4.05, 0, -0.3, &l);
    T_ASSERT(l & 1);
    LIGHTS_AT(&w, fl, 3.9, 0, 0.25, &l); // under the plate
    T_ASSERT(!(l & 1));
    uint32_t checks, wrong = disagreements(&w, 4000, 777, &checks);
    if (wrong) T_FAIL("%u of %u shadow rays disagree with the pieces", wrong, checks);
    world_free(&w);
}

T_TEST(the_unshadowed_mesh_is_the_scene_itself)
{
    world w;
    clutter_world(&w, 1);
    shd_mesh u;
    shd_unshadowed(w.s, &u);
    T_ASSERT_EQ(u.tri_count, w.s->tri_count);
    T_ASSERT_EQ(u.vertex_count, w.s->vertex_count);
    for (uint32_t t = 0; t < u.tri_count; t++) {
        T_ASSERT(u.tri_lights[t] == ~0ull);
        T_ASSERT_EQ(u.first_piece[t], t);
        T_ASSERT_EQ(u.tri_source[t], w.s->draw_tri[t]);
        for (int c = 0; c < 3; c++) T_ASSERT_EQ(u.indices[t * 3 + c], w.s->draw_indices[t * 3 + c]);
    }
    T_ASSERT_EQ(u.first_piece[u.tri_count], u.tri_count);
    T_ASSERT(memcmp(u.vertices, w.s->vertices, w.s->vertex_count * sizeof *u.vertices) == 0);
    shd_mesh_free(&u);
    world_free(&w);
}

T_TEST(a_light_in_the_plane_of_a_receiver_reaches_nothing_there)
{
    world w;
    world_begin(&w);
    uint32_t fl = floor_grid(&w, 2, 1);
    // A wall in the plane x = z; light 0 lies in it, light 1 does not.
    uint32_t wall = scn_add_object(w.s, "wall");
    quad(&w, wall, (float[3]){ -1, 0, -1 }, (float[3]){ 1, 0, 1 }, (float[3]){ 1, 2, 1 }, (float[3]){ -1, 2, -1 },
         (float[3]){ 1, 0, -1 });
    light(&w, 0.5f, 3.0f, 0.5f);
    light(&w, 1.5f, 2.5f, -1.0f);
    world_finish(&w, 1);
    uint32_t on_wall = 0;
    for (uint32_t t = 0; t < w.s->tri_count; t++) {
        uint32_t first, end;
        pieces_of(&w, t, &first, &end);
        for (uint32_t q = first; q < end; q++) {
            if (w.s->tri_object[t] == wall) {
                on_wall++;
                if (w.m.tri_lights[q] & 1) T_FAIL("piece %u on the wall is reached by the light in its plane", q);
                if (!(w.m.tri_lights[q] & 2)) T_FAIL("piece %u on the wall is not reached by light 1", q);
            }
        }
    }
    T_ASSERT(on_wall >= 2);
    // The floor does see light 0, and the wall's shadow from it is a line: nothing dark.
    uint64_t l;
    LIGHTS_AT(&w, fl, 1.5, 0, -1.5, &l);
    T_ASSERT(l & 1);
    LIGHTS_AT(&w, fl, -1.5, 0, 1.5, &l);
    T_ASSERT(l & 1);
    world_free(&w);
}

T_TEST(the_pieces_do_not_depend_on_the_thread_count)
{
    world a, b;
    clutter_world(&a, 1);
    clutter_world(&b, 5);
    T_ASSERT_EQ(a.m.tri_count, b.m.tri_count);
    T_ASSERT_EQ(a.m.vertex_count, b.m.vertex_count);
    T_ASSERT(memcmp(a.m.first_piece, b.m.first_piece, (a.s->tri_count + 1) * sizeof *a.m.first_piece) == 0);
    T_ASSERT(memcmp(a.m.tri_lights, b.m.tri_lights, a.m.tri_count * sizeof *a.m.tri_lights) == 0);
    T_ASSERT(memcmp(a.m.indices, b.m.indices, a.m.tri_count * 3 * sizeof *a.m.indices) == 0);
    T_ASSERT(memcmp(a.m.vertices, b.m.vertices, a.m.vertex_count * sizeof *a.m.vertices) == 0);
    world_free(&a);
    world_free(&b);
}

/* Lit area of each light over the pieces of every draw triangle. */
static double *lit_areas(const scn_scene *s, const shd_mesh *m)
{
    double *a = core_calloc((size_t)s->tri_count * 2, sizeof *a);
    for (uint32_t k = 0; k < s->tri_count; k++)
        for (uint32_t q = m->first_piece[k]; q < m->first_piece[k + 1]; q++)
            for (int li = 0; li < 2; li++)
                if (m->tri_lights[q] >> li & 1) a[k * 2 + li] += piece_area(m, q, NULL);
    return a;
}

T_TEST(an_update_after_a_mover_moves_equals_a_fresh_classification)
{
    // A box slides over a floor of 6 x 6 quads between two lights; a second
    // box far off in a corner is neither touched by it nor redone.
    world w;
    world_begin(&w);
    floor_grid(&w, 6, 6);
    box(&w, scn_add_object(w.s, "slider"), (float[3]){ -1.5f, 0.5f, -0.3f }, (float[3]){ -0.9f, 1.0f, 0.3f });
    box(&w, scn_add_object(w.s, "corner"), (float[3]){ 5.0f, 0, 5.0f }, (float[3]){ 5.5f, 0.4f, 5.5f });
    light(&w, -1, 3, 0);
    light(&w, 1, 2.5f, 0.5f);
    float path[2][3] = { { 0, 0, 0 }, { 2.0f, 0, 0 } };
    scn_add_mover(w.s, &(scn_mover){ .object = "slider", .kind = SCN_MOVER_TRANSLATE, .mode = SCN_MODE_LOOP,
                                     .path = path, .path_count = 2, .metres_per_second = 1.0f });
    world_finish(&w, 1);
    shd_state *st = shd_state_create(w.s);
    shd_mesh m0, m1, fresh;
    shd_stats s0, s1, sf;
    T_ASSERT_EQ(shd_update(st, &w.pose, w.rays, 2, &m0, &s0), CORE_OK);
    T_ASSERT_EQ(s0.reclassified, w.s->tri_count);
    // Nothing moved: nothing is classified again, and the mesh is the same.
    T_ASSERT_EQ(shd_update(st, &w.pose, w.rays, 2, &m1, &s1), CORE_OK);
    T_ASSERT_EQ(s1.reclassified, 0u);
    T_ASSERT_EQ(m1.tri_count, m0.tri_count);
    shd_mesh_free(&m1);
    for (int step = 1; step <= 3; step++) {
        scn_pose_at(&w.pose, w.s, 0.5 * step);
        ray_world_set_pose(w.rays, &w.pose);
        T_ASSERT_EQ(shd_update(st, &w.pose, w.rays, 2, &m1, &s1), CORE_OK);
        T_ASSERT(s1.reclassified > 0);
        T_ASSERT(s1.reclassified < w.s->tri_count); // the far box stays as it was
        T_ASSERT_EQ(shd_compute(w.s, &w.pose, w.rays, 1, &fresh, &sf), CORE_OK);
        double *a = lit_areas(w.s, &m1), *b = lit_areas(w.s, &fresh);
        for (uint32_t i = 0; i < w.s->tri_count * 2; i++) T_ASSERT_NEAR(a[i], b[i], 1e-6 * (1 + b[i])); // float vertices
        core_free(a);
        core_free(b);
        shd_mesh_free(&m1);
        shd_mesh_free(&fresh);
    }
    shd_mesh_free(&m0);
    shd_state_destroy(st);
    world_free(&w);
}

int main(int argc, char **argv) { return t_main(argc, argv); }
