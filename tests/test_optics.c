/* Virtual-object rays against closed-form optics: the path length and the
 * receiver point vob_trace_ray reports, and the virtual vertex they make
 * (eye + dir * length), for three analytic cases whose paths this file
 * computes itself, in double precision, from the geometry the levels were
 * generated from (tools/gen_optics_levels.py; the constants below repeat
 * its numbers):
 *
 *  - a tilted planar mirror (tests/data/levels/optics_plane/): the virtual
 *    vertex is the receiver mirrored through the mirror's plane, and the
 *    length is |eye - P| + |P - receiver|;
 *  - a convex sphere mirror, a 64 x 32 UV sphere with exact vertex normals
 *    (optics_sphere/): the reflection off the true sphere, within a bound
 *    derived from the tessellation, pixel by pixel;
 *  - a tilted glass slab of index 1.5 (optics_slab/): Snell in and out, the
 *    exit parallel to the entry, the length the sum of three segments.
 *
 * Each level is a closed diffuse room around the portal, so every path ends
 * on a wall; the receiver is the room's exit point of the last segment. No
 * trc_* function or engine optics helper is called: the only engine code
 * run is the level loader, the ray world and vob_trace_ray, and only the
 * vob_hit fields status, events, length, dir and pos are read.
 *
 * Error bounds (ray_bound below). The engine works in float and starts
 * every secondary ray TRC_EPS off the surface (along the facet normal), so
 * its path is not exactly the analytic one. For a segment whose origin is
 * within a of the analytic one and whose direction is within ang radians of
 * it, the two rays are at most a + ang s apart after a distance s; where the
 * analytic ray meets its end plane at cosine cw, the engine's ray meets that
 * plane within b = (a + ang s)(1 + 1 / (cw - ang)) of the analytic point,
 * and the segment's length differs by at most a + b (triangle inequality).
 * Each event adds TRC_EPS to the next origin's error. Float rounding is
 * ROUND per point and ANG_ROUND per direction (float32 has 6e-8 relative
 * precision; points here are within 12 m of the origin, ulp 1e-6). The
 * sphere adds its tessellation (see the test). Omitting a segment, or
 * reflecting about a wrong normal, or refracting with a wrong index, is off
 * by centimetres to metres: far outside every bound used here.
 */
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "core.h"
#include "core_math.h"
#include "lvl.h"
#include "ray.h"
#include "t.h"
#include "trc.h" /* TRC_EPS only: the engine's secondary-ray offset, which the bounds include */
#include "vob.h"

/* ---- the levels' geometry (tools/gen_optics_levels.py) ------------------------------ */
static const double ROOM_LO[3] = { -4, -2, -7 }, ROOM_HI[3] = { 4, 4, 4 };
/* Plane mirror: z = -2 - 0.25 x + 0.125 y, x in [-1.5, 1.5], y in [-0.5, 2.5]. */
#define MIRROR_Z0 (-2.0)
#define MIRROR_A (-0.25)
#define MIRROR_B 0.125
static const double MIRROR_X[2] = { -1.5, 1.5 }, MIRROR_Y[2] = { -0.5, 2.5 };
/* Sphere mirror. */
static const double SPHERE_C[3] = { 0, 1, -3 };
#define SPHERE_R 1.0
/* Glass slab: front face z = -2 - 0.25 x - 0.125 y, back face 0.5 further down z. */
#define SLAB_Z0 (-2.0)
#define SLAB_DZ (-0.5)
#define SLAB_A (-0.25)
#define SLAB_B (-0.125)
#define SLAB_NI 1.5
static const double SLAB_X[2] = { -1.5, 1.5 }, SLAB_Y[2] = { -0.5, 2.5 };

/* ---- the request ---------------------------------------------------------------------- */
#define W 320u
#define H 240u
#define STEP 4      /* every 4th pixel centre of the request's grid, both ways */
#define MARGIN 0.02 /* metres: rays this close to a portal's edge are not judged */
#define EDGE 0.3    /* metres: nor receivers this close to a wall's edge */

/* Rounding (see the header): a point, a direction, and the float sum of the
 * segment lengths. */
#define ROUND 2e-5
#define ANG_ROUND 2e-6
#define LEN_ROUND(L) (1e-6 * (L))
/* hit.dir against the pinhole's own ray: the engine unprojects a point on
 * the near plane (CORE_NEAR = 0.01 m from the eye) in float, so p - eye
 * loses about ulp(|eye|) / 0.01 ~ 1.2e-5 rad (8.5e-6 measured); a pixel is
 * 2 tan(25 deg) / 240 = 3.9e-3 rad, so 1e-4 is a fortieth of one. */
#define DIR_TOL 1e-4

/* ---- vectors in double ---------------------------------------------------------------- */
typedef struct v3 {
    double x, y, z;
} v3;
static v3 v3_make(double x, double y, double z) { return (v3){ x, y, z }; }
static v3 v3_f(const float f[3]) { return (v3){ f[0], f[1], f[2] }; }
static v3 v3_d(const double d[3]) { return (v3){ d[0], d[1], d[2] }; }
static v3 add(v3 a, v3 b) { return (v3){ a.x + b.x, a.y + b.y, a.z + b.z }; }
static v3 sub(v3 a, v3 b) { return (v3){ a.x - b.x, a.y - b.y, a.z - b.z }; }
static v3 mul(v3 a, double s) { return (v3){ a.x * s, a.y * s, a.z * s }; }
static v3 madd(v3 a, v3 d, double t) { return add(a, mul(d, t)); }
static double dot(v3 a, v3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
static v3 cross(v3 a, v3 b) { return (v3){ a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x }; }
static double len(v3 a) { return sqrt(dot(a, a)); }
static v3 unit(v3 a) { return mul(a, 1.0 / len(a)); }
static double dist(v3 a, v3 b) { return len(sub(a, b)); }
static double comp(v3 a, int k) { return k == 0 ? a.x : k == 1 ? a.y : a.z; }
/* Angle between two vectors, accurate for small angles. */
static double angle(v3 a, v3 b) { return atan2(len(cross(a, b)), dot(a, b)); }
/* Mirror reflection of d about unit n. */
static v3 reflect(v3 d, v3 n) { return madd(d, n, -2.0 * dot(d, n)); }

/* Snell at a plane of unit normal n facing the incoming unit d (d.n < 0),
 * from index n1 to n2. Returns false for total internal reflection. */
static bool refract(v3 d, v3 n, double n1, double n2, v3 *out)
{
    double eta = n1 / n2, ci = -dot(d, n), k = 1.0 - eta * eta * (1.0 - ci * ci);
    if (k < 0) return false;
    *out = unit(madd(mul(d, eta), n, eta * ci - sqrt(k)));
    return true;
}

/* Where a ray from inside the room leaves it: distance, point, the wall's
 * axis and the cosine there, and whether the point keeps EDGE from the
 * wall's edges (so that a ray a little off still meets the same wall). */
typedef struct wall_hit {
    double s, cos;
    v3 pos;
    int axis;
    bool clear;
} wall_hit;

static wall_hit room_exit(v3 p, v3 d)
{
    wall_hit w = { .s = DBL_MAX, .axis = -1 };
    for (int k = 0; k < 3; k++) {
        double dk = comp(d, k), pk = comp(p, k);
        if (dk == 0) continue;
        double s = ((dk > 0 ? ROOM_HI[k] : ROOM_LO[k]) - pk) / dk;
        if (s < w.s) w.s = s, w.axis = k;
    }
    w.pos = madd(p, d, w.s);
    w.cos = fabs(comp(d, w.axis));
    w.clear = true;
    for (int k = 0; k < 3; k++)
        if (k != w.axis && (comp(w.pos, k) - ROOM_LO[k] < EDGE || ROOM_HI[k] - comp(w.pos, k) < EDGE)) w.clear = false;
    return w;
}

/* The bound of the header for one segment: origin within a, direction
 * within ang, length s, end plane met at cosine cw. Returns the end point's
 * bound b and adds the segment length's (a + b) to *len_bound. */
static double ray_bound(double a, double ang, double s, double cw, double *len_bound)
{
    double b = (a + ang * s) * (1.0 + 1.0 / (cw - ang));
    *len_bound += a + b;
    return b;
}

/* ---- levels --------------------------------------------------------------------------- */
typedef struct level {
    scn_scene *s;
    ray_world *rw;
    scn_pose pose;
    uint32_t *tri_portal;
    vob_ctx vc;
    uint32_t portal;
    scn_view view;
    bool loaded;
} level;

enum { PLANE, SPHERE, SLAB, LEVELS };
static level g_levels[LEVELS];

/* tests/data/levels/NAME/NAME.json, with the portal of object `object`. */
static level *load(int which, const char *name, const char *object)
{
    level *l = &g_levels[which];
    if (l->loaded) return l;
    char arg[SCN_PATH_MAX], path[SCN_PATH_MAX], err[1024];
    snprintf(arg, sizeof arg, "%s/tests/data/levels/%s/%s.json", MIRAGE_SOURCE_DIR, name, name);
    T_ASSERT_EQ(lvl_resolve(arg, path, sizeof path, err, sizeof err), CORE_OK);
    if (lvl_load(path, &l->s, err, sizeof err) != CORE_OK) T_FAIL("%s", err);
    T_ASSERT_EQ(ray_world_create(l->s, 0, &l->rw, err, sizeof err), CORE_OK);
    scn_pose_init(&l->pose, l->s);
    ray_world_set_pose(l->rw, &l->pose);
    l->tri_portal = vob_tri_portals(l->s);
    l->vc = (vob_ctx){ .scene = l->s, .rays = l->rw, .pose = &l->pose, .tri_portal = l->tri_portal };
    l->loaded = true;
    l->portal = UINT32_MAX;
    for (uint32_t p = 0; p < l->s->portal_count; p++)
        if (!strcmp(l->s->objects[l->s->portals[p].object].name, object)) {
            T_ASSERT(l->portal == UINT32_MAX); // one portal per object
            l->portal = p;
        }
    T_ASSERT(l->portal != UINT32_MAX);
    const scn_camera *cam = scn_find_camera(l->s, "view");
    T_ASSERT(cam != NULL);
    scn_camera_view(cam, 0, &l->view);
    return l;
}

static void unload(level *l)
{
    if (!l->loaded) return;
    core_free(l->tri_portal);
    ray_world_destroy(l->rw);
    scn_pose_deinit(&l->pose);
    scn_destroy(l->s);
    memset(l, 0, sizeof *l);
}

/* The portal over the whole W x H target from the level's camera, unlit,
 * as tests/test_vobj.c's concave_request. */
static vob_request request(const level *l)
{
    mat4 proj, view, vp;
    core_perspective(l->view.fov_deg, (float)W / (float)H, CORE_NEAR, CORE_FAR, proj);
    core_look_at(l->view.eye, l->view.at, l->view.up, view);
    glm_mat4_mul(proj, view, vp);
    vob_request r = { .id = 1, .window = 1, .scene_hash = l->s->content_hash, .portal = l->portal,
                      .x0 = 0, .y0 = 0, .x1 = (int32_t)W, .y1 = (int32_t)H, .width = W, .height = H,
                      .spacing = 1, .depth = l->s->max_depth, .lit = false, .shadows = false,
                      .method = VOB_MIRAGE };
    memcpy(r.eye, l->view.eye, sizeof r.eye);
    memcpy(r.viewproj, vp, sizeof r.viewproj);
    return r;
}

/* The pinhole's ray through pixel position (px, py), y down (the
 * projection's y is flipped), in closed form. */
static v3 pinhole(const scn_view *v, double px, double py)
{
    v3 f = unit(sub(v3_f(v->at), v3_f(v->eye)));
    v3 r = unit(cross(f, v3_f(v->up)));
    v3 u = cross(r, f);
    double th = tan(v->fov_deg * M_PI / 360.0), aspect = (double)W / H;
    double x = (2.0 * px / W - 1.0) * th * aspect, y = (1.0 - 2.0 * py / H) * th;
    return unit(add(f, add(mul(r, x), mul(u, y))));
}

static double g_dir_worst; /* worst angle of hit.dir to the pinhole's ray, all tests */

/* One pixel's engine ray, its status checked against what the test expects
 * of it; returns the hit and, in *d, its first direction (unit, double),
 * itself checked against the pinhole. */
static vob_hit trace_pixel(const level *l, const vob_request *r, double px, double py, v3 *d)
{
    vob_hit h;
    uint64_t rays = 0;
    vob_trace_ray(&l->vc, r, (float)px, (float)py, &h, &rays);
    T_ASSERT(rays >= 1);
    v3 dp = pinhole(&l->view, px, py);
    *d = unit(v3_f(h.dir));
    T_ASSERT_NEAR(len(v3_f(h.dir)), 1.0, 1e-6);
    T_ASSERT_LE(angle(*d, dp), DIR_TOL);
    g_dir_worst = fmax(g_dir_worst, angle(*d, dp));
    return h;
}

/* What a test found: worst errors, and worst error / bound. */
typedef struct tally {
    int judged, outside;
    double len_err, pos_err, vpos_err, worst_ratio, worst_len_bound, worst_pos_bound;
} tally;

static void note(tally *t, double len_err, double len_bound, double pos_err, double pos_bound, double vpos_err,
                 double vpos_bound)
{
    T_ASSERT_LE(len_err, len_bound);
    T_ASSERT_LE(pos_err, pos_bound);
    T_ASSERT_LE(vpos_err, vpos_bound);
    t->judged++;
    t->len_err = fmax(t->len_err, len_err);
    t->pos_err = fmax(t->pos_err, pos_err);
    t->vpos_err = fmax(t->vpos_err, vpos_err);
    t->worst_ratio = fmax(t->worst_ratio, fmax(len_err / len_bound, fmax(pos_err / pos_bound, vpos_err / vpos_bound)));
    t->worst_len_bound = fmax(t->worst_len_bound, len_bound);
    t->worst_pos_bound = fmax(t->worst_pos_bound, pos_bound);
}

static void report(const char *what, const tally *t)
{
    printf("# %s: %d rays judged, %d outside the portal; worst |d length| %.3g m (bounds up to %.3g), "
           "|d receiver| %.3g m (bounds up to %.3g), |d virtual vertex| %.3g m; worst error/bound %.3f; hit.dir within %.2g rad of the pinhole\n",
           what, t->judged, t->outside, t->len_err, t->worst_len_bound, t->pos_err, t->worst_pos_bound, t->vpos_err,
           t->worst_ratio, g_dir_worst);
}

/* The receiver is on the wall the analytic path ends on. */
static void assert_on_wall(const vob_hit *h, const wall_hit *w)
{
    int k = w->axis;
    double plane = comp(w->pos, k);
    T_ASSERT_NEAR(h->pos[k], plane, 1e-4);
}

/* ---- 1. the plane mirror -------------------------------------------------------------- */
T_TEST(a_plane_mirror_puts_the_virtual_vertex_at_the_receivers_mirror_image)
{
    level *l = load(PLANE, "optics_plane", "mirror");
    T_ASSERT(TRC_EPS <= 1e-3); // the bounds stay meaningful
    const scn_portal *po = &l->s->portals[l->portal];
    T_ASSERT(po->planar);
    T_ASSERT_EQ(po->kind, SCN_MAT_MIRROR);
    // The plane n.x = c: z - A x - B y = Z0.
    v3 nr = v3_make(-MIRROR_A, -MIRROR_B, 1.0);
    v3 n = unit(nr);
    double c = MIRROR_Z0 / len(nr);
    vob_request r = request(l);
    char err[256] = "";
    T_ASSERT_EQ(vob_request_check(l->s, &r, err, sizeof err), CORE_OK);
    v3 eye = v3_f(r.eye);
    tally t = { 0 };
    for (uint32_t j = 0; j < H; j += STEP)
        for (uint32_t i = 0; i < W; i += STEP) {
            double px = i + 0.5, py = j + 0.5;
            v3 d;
            vob_hit h = trace_pixel(l, &r, px, py, &d);
            double tp = (c - dot(n, eye)) / dot(n, d);
            v3 P = madd(eye, d, tp);
            // The mirror is the parallelogram over [X0, X1] x [Y0, Y1].
            double in = fmin(fmin(P.x - MIRROR_X[0], MIRROR_X[1] - P.x), fmin(P.y - MIRROR_Y[0], MIRROR_Y[1] - P.y));
            if (tp > 0 && in < -MARGIN) {
                T_ASSERT_EQ(h.status, VOB_OUTSIDE);
                t.outside++;
                continue;
            }
            if (!(tp > 0 && in > MARGIN)) continue;
            v3 rd = reflect(d, n);
            wall_hit w = room_exit(P, rd);
            if (!w.clear) continue;
            T_ASSERT_EQ(h.status, VOB_SURFACE);
            T_ASSERT_EQ(h.events, 1);
            assert_on_wall(&h, &w);
            double L = tp + w.s; // |eye - P| + |P - receiver|
            T_ASSERT_NEAR(L, dist(eye, P) + dist(P, w.pos), 1e-9);
            // Bounds: the hit on the mirror within ROUND; the reflected ray
            // from TRC_EPS off it, its direction within rounding.
            double len_bound = ROUND, pos_bound = ray_bound(ROUND + TRC_EPS, ANG_ROUND, w.s, w.cos, &len_bound);
            len_bound += LEN_ROUND(L);
            v3 pos = v3_f(h.pos), vpos = madd(eye, d, h.length);
            // The receiver mirrored through the mirror plane is the virtual vertex.
            v3 image = madd(pos, n, -2.0 * (dot(n, pos) - c));
            note(&t, fabs(h.length - L), len_bound, dist(pos, w.pos), pos_bound, dist(vpos, image),
                 len_bound + pos_bound);
            // ... and the analytic virtual vertex is the analytic receiver's image.
            v3 avpos = madd(eye, d, L), aimage = madd(w.pos, n, -2.0 * (dot(n, w.pos) - c));
            T_ASSERT_LE(dist(avpos, aimage), 1e-9);
            T_ASSERT_LE(dist(vpos, avpos), len_bound);
        }
    report("plane mirror", &t);
    T_ASSERT(t.judged >= 500);
    T_ASSERT(t.outside >= 500);
}

/* ---- 2. the sphere mirror ------------------------------------------------------------- */
/* Smallest t >= 0 where eye + t d enters the sphere of radius rad about C, or -1. */
static double sphere_entry(v3 eye, v3 d, v3 C, double rad)
{
    v3 oc = sub(eye, C);
    double b = dot(d, oc), cc = dot(oc, oc) - rad * rad, disc = b * b - cc;
    if (disc < 0) return -1;
    return -b - sqrt(disc);
}

T_TEST(a_sphere_mirror_reflects_like_the_true_sphere_within_its_tessellation)
{
    level *l = load(SPHERE, "optics_sphere", "sphere");
    const scn_scene *s = l->s;
    const scn_portal *po = &s->portals[l->portal];
    T_ASSERT(!po->planar);
    T_ASSERT_EQ(po->kind, SCN_MAT_MIRROR);
    T_ASSERT(s->materials[po->material].smooth); // reflected about interpolated vertex normals
    v3 C = v3_d(SPHERE_C);
    /* The tessellation, measured on the loaded mesh. Every point Q of the
     * mesh lies in the shell r_min <= |Q - C| <= r_max: r_max the farthest
     * vertex (a triangle is in the hull of its corners), r_min the nearest
     * triangle plane (every point of a triangle is in its plane). For the
     * 64 x 32 UV sphere of radius 1, r_min = 1 - h with h = 1 - sqrt(1 -
     * rho^2) ~ rho^2 / 2 ~ 2.4e-3 m for the largest circumradius rho ~ 0.069
     * (half a cell's diagonal at the equator). The mesh is closed around C
     * and misses the inner ball, so a ray from the eye meets it first
     * between its entries into the balls of radius r_max and r_min.
     * The vertex normals are (v - C) / |v - C| to the OBJ's 6 decimals
     * (asserted within 2e-6 rad, with |v - C| within 2e-6 of R), so the
     * interpolated normal at Q = sum b_i v_i, normalize(sum b_i n_i), is
     * normalize((Q - C) / R + at most 4e-6) = normalize(Q - C) within
     * NORMAL_ROUND = 5e-6 rad (|Q - C| / R >= 0.997): the true normal of
     * the sphere where Q is seen from C. */
    double r_min = DBL_MAX, r_max = 0, normal_err = 0;
    for (uint32_t k = 0; k < po->index_count / 3; k++) {
        uint32_t tri = s->draw_tri[po->first_index / 3 + k];
        v3 p[3];
        for (int c = 0; c < 3; c++) {
            const scn_vertex *v = &s->vertices[s->indices[tri * 3 + c]];
            p[c] = v3_f(v->pos);
            r_max = fmax(r_max, dist(p[c], C));
            normal_err = fmax(normal_err, angle(v3_f(v->normal), sub(p[c], C)));
        }
        v3 fn = unit(cross(sub(p[1], p[0]), sub(p[2], p[0])));
        r_min = fmin(r_min, fabs(dot(fn, sub(p[0], C))));
    }
    const double NORMAL_ROUND = 5e-6;
    printf("# sphere mesh: %u triangles, |Q - C| in [%.6f, %.6f], vertex normals off by %.2g rad\n",
           po->index_count / 3, r_min, r_max, normal_err);
    T_ASSERT_NEAR(r_max, SPHERE_R, 2e-6);                // the vertices are on the sphere
    T_ASSERT(r_min > SPHERE_R - 3e-3 && r_min < SPHERE_R); // a few thousand triangles, not a dozen
    T_ASSERT_LE(normal_err, 2e-6);

    vob_request r = request(l);
    char err[256] = "";
    T_ASSERT_EQ(vob_request_check(s, &r, err, sizeof err), CORE_OK);
    v3 eye = v3_f(r.eye);
    tally t = { 0 };
    for (uint32_t j = 0; j < H; j += STEP)
        for (uint32_t i = 0; i < W; i += STEP) {
            double px = i + 0.5, py = j + 0.5;
            v3 d;
            vob_hit h = trace_pixel(l, &r, px, py, &d);
            if (sphere_entry(eye, d, C, r_max) < 0) { // misses the mesh's hull
                T_ASSERT_EQ(h.status, VOB_OUTSIDE);
                t.outside++;
                continue;
            }
            double tp = sphere_entry(eye, d, C, SPHERE_R);
            if (tp < 0) continue;
            v3 P = madd(eye, d, tp), n = unit(sub(P, C));
            double mu = -dot(d, n); // cosine of incidence
            if (mu < 0.7) continue; // near the silhouette the mesh's outline is not the sphere's
            v3 rd = reflect(d, n);
            wall_hit w = room_exit(P, rd);
            if (!w.clear || w.cos < 0.3) continue;
            T_ASSERT_EQ(h.status, VOB_SURFACE);
            T_ASSERT_EQ(h.events, 1);
            assert_on_wall(&h, &w);
            double L = tp + w.s;
            /* Bounds. The engine's hit Q is at t in [t_out, t_in] (entries
             * into r_max, r_min), so within dt of P along the ray; the
             * normal there is off the true one at P by at most delta, the
             * larger angle at C from P to either end (it grows along the
             * ray until the closest approach, far beyond t_in), plus
             * NORMAL_ROUND; the reflection turns by at most twice that.
             * Then the segment bound: origin within dt + TRC_EPS + ROUND,
             * direction within 2 delta. At the centre dt ~ 2.4e-3 and
             * delta ~ 0; at incidence 45 deg dt ~ 3.4e-3, delta ~ 2.4e-3
             * rad, and over the 4 to 7 m to a wall the receiver's bound
             * is some 3 to 7 cm (the run prints the worst); a facet
             * normal, off the interpolated one by up to ~3 deg, puts
             * receivers tens of centimetres off. */
            double t_out = sphere_entry(eye, d, C, r_max), t_in = sphere_entry(eye, d, C, r_min);
            T_ASSERT(t_out >= 0 && t_in >= t_out);
            double dt = fmax(tp - t_out, t_in - tp);
            double delta =
                fmax(angle(sub(madd(eye, d, t_out), C), n), angle(sub(madd(eye, d, t_in), C), n)) + NORMAL_ROUND;
            double len_bound = dt + ROUND;
            double pos_bound = ray_bound(dt + TRC_EPS + ROUND, 2 * delta + ANG_ROUND, w.s, w.cos, &len_bound);
            len_bound += LEN_ROUND(L);
            v3 pos = v3_f(h.pos), vpos = madd(eye, d, h.length);
            note(&t, fabs(h.length - L), len_bound, dist(pos, w.pos), pos_bound, dist(vpos, madd(eye, d, L)),
                 len_bound);
        }
    report("sphere mirror", &t);
    T_ASSERT(t.judged >= 300);
    T_ASSERT(t.outside >= 500);
    // The bounds are tight enough to mean something: centimetres, not metres.
    T_ASSERT_LE(t.worst_pos_bound, 0.25);
}

/* ---- 3. the glass slab ---------------------------------------------------------------- */
/* The slab's bounding box, MARGIN larger all round. */
static const double SLAB_LO[3] = { -1.5 - MARGIN, -0.5 - MARGIN, -3.1875 - MARGIN };
static const double SLAB_HI[3] = { 1.5 + MARGIN, 2.5 + MARGIN, -1.5625 + MARGIN };

/* Whether the ray o + t d, t >= 0, misses the box [lo, hi] (slabs method). */
static bool misses_box(v3 o, v3 d, const double lo[3], const double hi[3])
{
    double t0 = 0, t1 = DBL_MAX;
    for (int k = 0; k < 3; k++) {
        double ok = comp(o, k), dk = comp(d, k);
        if (dk == 0) {
            if (ok < lo[k] || ok > hi[k]) return true;
            continue;
        }
        double a = (lo[k] - ok) / dk, b = (hi[k] - ok) / dk;
        t0 = fmax(t0, fmin(a, b));
        t1 = fmin(t1, fmax(a, b));
    }
    return t0 > t1;
}

T_TEST(a_glass_slab_shifts_the_ray_parallel_and_adds_its_three_segments)
{
    level *l = load(SLAB, "optics_slab", "slab");
    const scn_scene *s = l->s;
    const scn_portal *po = &s->portals[l->portal];
    T_ASSERT_EQ(po->kind, SCN_MAT_GLASS);
    T_ASSERT_NEAR(s->materials[po->material].ni, SLAB_NI, 1e-6);
    T_ASSERT(!s->materials[po->material].smooth); // flat faces: facet normals
    // Both faces n.x = c (n towards the camera, out of the front face).
    v3 nr = v3_make(-SLAB_A, -SLAB_B, 1.0);
    v3 n = unit(nr);
    double c_front = SLAB_Z0 / len(nr), c_back = (SLAB_Z0 + SLAB_DZ) / len(nr);
    vob_request r = request(l);
    char err[256] = "";
    T_ASSERT_EQ(vob_request_check(s, &r, err, sizeof err), CORE_OK);
    v3 eye = v3_f(r.eye);
    tally t = { 0 };
    double worst_shift = 0, worst_exit_angle = 0;
    for (uint32_t j = 0; j < H; j += STEP)
        for (uint32_t i = 0; i < W; i += STEP) {
            double px = i + 0.5, py = j + 0.5;
            v3 d;
            vob_hit h = trace_pixel(l, &r, px, py, &d);
            if (misses_box(eye, d, SLAB_LO, SLAB_HI)) {
                T_ASSERT_EQ(h.status, VOB_OUTSIDE);
                t.outside++;
                continue;
            }
            double t1 = (c_front - dot(n, eye)) / dot(n, d);
            v3 P1 = madd(eye, d, t1);
            double in1 = fmin(fmin(P1.x - SLAB_X[0], SLAB_X[1] - P1.x), fmin(P1.y - SLAB_Y[0], SLAB_Y[1] - P1.y));
            if (!(t1 > 0 && in1 > MARGIN)) continue;
            v3 T, D;
            T_ASSERT(refract(d, n, 1.0, SLAB_NI, &T));
            double t2 = (c_back - dot(n, P1)) / dot(n, T);
            v3 P2 = madd(P1, T, t2);
            double in2 = fmin(fmin(P2.x - SLAB_X[0], SLAB_X[1] - P2.x), fmin(P2.y - SLAB_Y[0], SLAB_Y[1] - P2.y));
            if (!(t2 > 0 && in2 > MARGIN)) continue; // it would leave through a side face
            T_ASSERT(refract(T, n, SLAB_NI, 1.0, &D));   // n faces T too (T.n < 0)
            T_ASSERT_LE(angle(D, d), 1e-12);              // parallel faces: out parallel to in
            T_ASSERT(angle(T, d) > 1e-3 || dot(d, n) < -0.9999); // and bent inside unless head-on
            wall_hit w = room_exit(P2, D);
            if (!w.clear) continue;
            T_ASSERT_EQ(h.status, VOB_SURFACE);
            T_ASSERT_EQ(h.events, 2);
            assert_on_wall(&h, &w);
            double L = t1 + t2 + w.s; // the three segments
            // Bounds: entry within ROUND; the inside segment from TRC_EPS
            // off it to the back face (cosine |T.n|); the last from TRC_EPS
            // off that to the wall.
            double len_bound = ROUND;
            double b2 = ray_bound(ROUND + TRC_EPS, ANG_ROUND, t2, fabs(dot(T, n)), &len_bound);
            double pos_bound = ray_bound(b2 + TRC_EPS, ANG_ROUND, w.s, w.cos, &len_bound);
            len_bound += LEN_ROUND(L);
            v3 pos = v3_f(h.pos), vpos = madd(eye, d, h.length);
            note(&t, fabs(h.length - L), len_bound, dist(pos, w.pos), pos_bound, dist(vpos, madd(eye, d, L)),
                 len_bound);
            // The engine's last segment runs parallel to the first: from the
            // exit point to its receiver along d, within the bounds' angle.
            double exit_angle = angle(sub(pos, P2), d);
            T_ASSERT_LE(exit_angle, (pos_bound + b2 + TRC_EPS) / (w.s - pos_bound));
            worst_exit_angle = fmax(worst_exit_angle, exit_angle);
            // The slab shifts the ray sideways: the receiver is not where the
            // straight ray meets the wall (by more than every bound).
            wall_hit straight = room_exit(eye, d);
            worst_shift = fmax(worst_shift, dist(straight.pos, w.pos));
        }
    report("glass slab", &t);
    printf("# glass slab: lateral shift up to %.3g m, last segment within %.3g rad of the first\n", worst_shift,
           worst_exit_angle);
    T_ASSERT(t.judged >= 500);
    T_ASSERT(t.outside >= 500);
    T_ASSERT(worst_shift > 100 * t.worst_pos_bound);
}

int main(int argc, char **argv)
{
    ray_thread_init();
    int rc = t_main(argc, argv);
    for (int i = 0; i < LEVELS; i++) unload(&g_levels[i]);
    return rc;
}
