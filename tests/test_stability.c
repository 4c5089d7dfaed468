/* Stability tests: sweeps of hundreds of camera poses through the cases
 * where the optical-mapping method breaks -- the eye crossing a concave
 * mirror's focal line (folds: one receiver point, several images), grazing
 * views of curved mirrors, the eye on a portal's surface or a hair in front
 * of it, total internal reflection in glass and water, and random poses.
 *
 * 1. CPU only: for every pose and every curved portal of its level, a
 *    vob_request over the whole image (a conservative window) is traced
 *    tile by tile and assembled with both placements (Mirage's ray grid and
 *    the paper's nearest vertex). Every traced hit and every virtual vertex
 *    must be finite, no vertex farther than 1e6 m from the eye, weights in
 *    [0, 1], materials in range, and no triangle of a cell silently dropped.
 * 2. GPU (lavapipe): a subset of the poses is rendered with virtual objects
 *    and with the flat method (portals as ordinary surfaces). Every pixel
 *    outside all portal windows (the reference tracer's portal mask, dilated
 *    by one pixel) must be the same in both: virtual objects never draw
 *    outside their stencil window. The poses with the eye exactly on a
 *    portal's vertex are a test of their own.
 * 3. The same poses at 4 x 4 samples per pixel against the Embree reference
 *    at 4 x 4 inside the windows (PSNR, per pose family, unlit and, for every
 *    other pose, lit), the 10th percentile and the median of each family
 *    floored: the truth for a pixel is its integral, and both sides estimate
 *    it from the same samples. A family with too few measurable frames fails.
 *    Funhouse, atrium and cornell-sphere all get GPU frames.
 * 4. Sync mode (mirage render's) draws every window's current virtual object
 *    in the first frame of a pose, and a complete frame repeats exactly.
 * In a sanitizer tree (MIRAGE_QUICK=1) 2 to 4 take a third of the GPU poses
 * (pick_drawn), every family and variant still among them.
 */
#include <stdarg.h>
#include <stdatomic.h>
#include <stdio.h>
#include <threads.h>

#include "gpu_util.h"
#include "lvl.h"
#include "ray.h"
#include "trc.h"
#include "vob.h"

#define CW 96        /* CPU request target */
#define CH 54
#define CSPACING 2
#define CTOLERANCE 0.5f /* merged cells and error-driven refinement too, not only the default fixed lattice */
#define GW 160       /* GPU frames */
#define GH 90
#define GAA 4        /* samples per pixel (GAA x GAA) of the frames measured against the reference */
#define MAX_DIST 1e6f /* metres: no virtual vertex farther from the eye */

/* ---- levels ------------------------------------------------------------------------- */
enum { LV_FUNHOUSE, LV_ATRIUM, LV_CORNELL, LV_COUNT };
static const char *const k_level_name[LV_COUNT] = { "funhouse", "atrium", "cornell-sphere" };

typedef struct level {
    bool loaded;
    scn_scene *s;
    ray_world *rw;
    scn_pose pose;
    uint32_t *tri_portal;
    vob_ctx vc;
    uint32_t curved[16], ncurved; /* portals drawn through virtual objects */
} level;
static level g_lv[LV_COUNT];

static level *level_get(int i)
{
    level *L = &g_lv[i];
    if (L->loaded) return L;
    char path[SCN_PATH_MAX], err[1024];
    T_ASSERT_EQ(lvl_resolve(k_level_name[i], path, sizeof path, err, sizeof err), CORE_OK);
    T_ASSERT_EQ(lvl_load(path, &L->s, err, sizeof err), CORE_OK);
    T_ASSERT_EQ(ray_world_create(L->s, 0, &L->rw, err, sizeof err), CORE_OK);
    scn_pose_init(&L->pose, L->s);
    scn_pose_at(&L->pose, L->s, 0);
    ray_world_set_pose(L->rw, &L->pose);
    L->tri_portal = vob_tri_portals(L->s);
    L->vc = (vob_ctx){ .scene = L->s, .rays = L->rw, .pose = &L->pose, .tri_portal = L->tri_portal };
    for (uint32_t p = 0; p < L->s->portal_count && L->ncurved < CORE_COUNTOF(L->curved); p++)
        if (!scn_portal_is_planar_mirror(&L->s->portals[p])) L->curved[L->ncurved++] = p;
    T_ASSERT(L->ncurved > 0);
    L->loaded = true;
    return L;
}

static void levels_free(void)
{
    for (int i = 0; i < LV_COUNT; i++) {
        level *L = &g_lv[i];
        if (!L->loaded) continue;
        core_free(L->tri_portal);
        ray_world_destroy(L->rw);
        scn_pose_deinit(&L->pose);
        scn_destroy(L->s);
        memset(L, 0, sizeof *L);
    }
}

static uint32_t portal_named(const level *L, const char *object)
{
    for (uint32_t p = 0; p < L->s->portal_count; p++)
        if (strcmp(L->s->objects[L->s->portals[p].object].name, object) == 0) return p;
    T_FAIL("%s has no portal in object %s", L->s->path, object);
}

/* ---- deterministic randomness -------------------------------------------------------- */
typedef struct lcg {
    uint32_t s;
} lcg;

static float rnd(lcg *g) /* [0, 1) */
{
    g->s = g->s * 1664525u + 1013904223u;
    return (float)(g->s >> 8) / 16777216.0f;
}

static float rnd_in(lcg *g, float lo, float hi) { return lo + (hi - lo) * rnd(g); }

static void rnd_unit(lcg *g, float out[3])
{
    for (;;) {
        vec3 v = { rnd_in(g, -1, 1), rnd_in(g, -1, 1), rnd_in(g, -1, 1) };
        float n = glm_vec3_norm(v);
        if (n > 0.05f && n <= 1.0f) {
            glm_vec3_scale(v, 1.0f / n, out);
            return;
        }
    }
}

/* A unit vector perpendicular to n (n unit), at angle phi around it. */
static void tangent_at(const float n[3], float phi, float out[3])
{
    vec3 a = { 0, 1, 0 }, t1, t2;
    if (fabsf(n[1]) > 0.9f) glm_vec3_copy((vec3){ 1, 0, 0 }, a);
    glm_vec3_cross((float *)n, a, t1);
    glm_vec3_normalize(t1);
    glm_vec3_cross((float *)n, t1, t2);
    for (int k = 0; k < 3; k++) out[k] = cosf(phi) * t1[k] + sinf(phi) * t2[k];
    glm_vec3_normalize(out);
}

/* A point of a portal: one of its vertices, or a random point of one of its
 * triangles, with its (interpolated) normal. */
static void portal_point(const level *L, uint32_t portal, lcg *g, bool at_vertex, float p[3], float n[3])
{
    const scn_portal *po = &L->s->portals[portal];
    uint32_t nt = po->index_count / 3;
    uint32_t t = CORE_MIN((uint32_t)(rnd(g) * (float)nt), nt - 1);
    const uint32_t *ix = &L->s->draw_indices[po->first_index + 3 * t];
    float b[3];
    if (at_vertex) {
        int k = CORE_MIN((int)(rnd(g) * 3), 2);
        b[0] = b[1] = b[2] = 0;
        b[k] = 1;
    } else {
        float r1 = sqrtf(rnd(g)), r2 = rnd(g);
        b[0] = 1 - r1, b[1] = r1 * (1 - r2), b[2] = r1 * r2;
    }
    for (int c = 0; c < 3; c++) {
        p[c] = n[c] = 0;
        for (int k = 0; k < 3; k++) {
            p[c] += b[k] * L->s->vertices[ix[k]].pos[c];
            n[c] += b[k] * L->s->vertices[ix[k]].normal[c];
        }
    }
    glm_vec3_normalize(n);
}

/* Whether the ray's first surface is the portal (from the side its normals
 * face when front_only); *at gets the hit. */
static bool first_hit_is(const level *L, const float eye[3], const float dir[3], uint32_t portal, bool front_only,
                         float at[3])
{
    ray_hit h;
    if (!ray_cast(L->rw, eye, dir, 0, TRC_FAR, &h)) return false;
    if (L->tri_portal[h.tri] != portal + 1) return false;
    if (at)
        for (int k = 0; k < 3; k++) at[k] = eye[k] + dir[k] * h.t;
    if (!front_only) return true;
    const uint32_t *ix = &L->s->indices[h.tri * 3];
    float b[3] = { 1 - h.u - h.v, h.u, h.v }, n[3] = { 0, 0, 0 };
    for (int k = 0; k < 3; k++)
        for (int c = 0; c < 3; c++) n[c] += b[k] * L->s->vertices[ix[k]].normal[c];
    return glm_vec3_dot((float *)dir, n) < 0;
}

/* ---- poses ------------------------------------------------------------------------------ */
enum { FAM_FOLD, FAM_GRAZING, FAM_CONTACT, FAM_TIR, FAM_RANDOM, FAM_COUNT };
static const char *const k_family_name[FAM_COUNT] = { "fold", "grazing", "contact", "tir", "random" };

typedef struct pose {
    scn_view v;
    uint8_t level, family;
    bool lit;
    bool aimed;            /* looks at a portal (GPU poses are taken from these) */
    uint8_t variant;       /* contact: 0 on the surface, 1 at 1 mm, 2 at 0.1 mm */
    char what[40];
} pose;

static pose *g_poses;
static uint32_t g_pose_count;
static size_t g_pose_cap;

static void add_pose(int lv, int family, const float eye[3], const float dir[3], float fov, bool aimed,
                     const char *what)
{
    g_poses = core_grow(g_poses, sizeof *g_poses, g_pose_count + 1, &g_pose_cap);
    pose *p = &g_poses[g_pose_count];
    memset(p, 0, sizeof *p);
    vec3 d;
    glm_vec3_normalize_to((float *)dir, d);
    glm_vec3_copy((float *)eye, p->v.eye);
    glm_vec3_add((float *)eye, d, p->v.at);
    // Looking (almost) straight up or down, "up" is +z: lookAt needs them apart.
    glm_vec3_copy(fabsf(d[1]) > 0.98f ? (vec3){ 0, 0, 1 } : (vec3){ 0, 1, 0 }, p->v.up);
    p->v.fov_deg = fov;
    p->level = (uint8_t)lv;
    p->family = (uint8_t)family;
    p->lit = g_pose_count % 2 == 1; // lit adds Fresnel weights and glass's reflection layer
    p->aimed = aimed;
    snprintf(p->what, sizeof p->what, "%s", what);
    g_pose_count++;
}

static void add_pose_at(int lv, int family, const float eye[3], const float at[3], float fov, bool aimed,
                        const char *what)
{
    vec3 d;
    glm_vec3_sub((float *)at, (float *)eye, d);
    add_pose(lv, family, eye, d, fov, aimed, what);
}

/* (a) Folds: the eye on the concave mirror's axis x = 0, crossing its focal
 * line z = -6.1 (R/2 in front of the mirror), heights 1.2 .. 2.0, looking at
 * points of the mirror. A third of the sweep lies within 5 cm of the focus. */
static void poses_fold(void)
{
    level *L = level_get(LV_FUNHOUSE);
    uint32_t concave = portal_named(L, "mirror_concave");
    lcg g = { 1001 };
    const int n = 72;
    for (int i = 0; i < n; i++) {
        float z = i < 48 ? -5.0f - 2.0f * ((float)i + rnd(&g)) / 48.0f : -6.1f + rnd_in(&g, -0.05f, 0.05f);
        float eye[3] = { 0, rnd_in(&g, 1.2f, 2.0f), z };
        float ax = i % 4 == 0 ? 0.0f : rnd_in(&g, -1.3f, 1.3f);
        float at[3] = { ax, rnd_in(&g, 0.5f, 2.1f), -4.35f - sqrtf(3.5f * 3.5f - ax * ax) };
        vec3 d, hit;
        glm_vec3_sub(at, eye, d);
        glm_vec3_normalize(d);
        T_ASSERT(first_hit_is(L, eye, d, concave, true, hit));
        add_pose_at(LV_FUNHOUSE, FAM_FOLD, eye, at, rnd_in(&g, 45, 75), true, "concave focal line");
    }
}

/* A grazing pose: the view direction theta from the tangent plane at a point
 * P of the portal, the eye dist before P, its first surface P itself (within
 * 3 cm) seen from the side its normals face. Returns false when the sampled
 * configuration is impossible (the eye behind a concave sheet, occluded). */
static bool grazing_pose(level *L, int lv, int family, uint32_t portal, lcg *g, float theta_lo,
                         float theta_hi, float dist_lo, float dist_hi, const char *what)
{
    float P[3], N[3], T[3], D[3], eye[3], hit[3];
    portal_point(L, portal, g, false, P, N);
    tangent_at(N, rnd_in(g, 0, 2 * GLM_PIf), T);
    float th = glm_rad(rnd_in(g, theta_lo, theta_hi));
    float dist = dist_lo * powf(dist_hi / dist_lo, rnd(g)); // log-uniform
    for (int k = 0; k < 3; k++) {
        D[k] = cosf(th) * T[k] - sinf(th) * N[k];
        eye[k] = P[k] - D[k] * dist;
    }
    if (!first_hit_is(L, eye, D, portal, true, hit) || glm_vec3_distance(hit, P) > 0.03f) return false;
    add_pose(lv, family, eye, D, rnd_in(g, 45, 75), true, what);
    return true;
}

/* (b) Grazing views of the convex, wavy and concave mirrors: 1 .. 10 degrees
 * from the tangent plane, from every direction along the sheet (left, right,
 * above, below), the eye 3 cm .. 2 m before the point it looks at. */
static void poses_grazing(void)
{
    level *L = level_get(LV_FUNHOUSE);
    const char *const mirrors[] = { "mirror_convex", "mirror_wavy", "mirror_concave" };
    lcg g = { 2002 };
    for (size_t m = 0; m < CORE_COUNTOF(mirrors); m++) {
        uint32_t portal = portal_named(L, mirrors[m]);
        int made = 0, tries = 0;
        while (made < 24) {
            T_ASSERT(++tries < 5000);
            if (grazing_pose(L, LV_FUNHOUSE, FAM_GRAZING, portal, &g, 1, 10, 0.03f, 2.0f, mirrors[m])) made++;
        }
    }
}

/* (c) The eye on a portal's surface (exactly at a vertex) and 1 mm / 0.1 mm in
 * front of it along the vertex normal, looking at it, along it, and 5 degrees
 * into it. Funhouse's three curved mirrors, atrium's curved mirror, glass
 * sphere, glass wall and water. */
static void poses_contact(void)
{
    typedef struct { int level; const char *object; int vertices; } target;
    const target targets[] = { { LV_FUNHOUSE, "mirror_convex", 8 }, { LV_FUNHOUSE, "mirror_concave", 8 },
                               { LV_FUNHOUSE, "mirror_wavy", 8 },   { LV_ATRIUM, "mirror_convex", 4 },
                               { LV_ATRIUM, "glass_sphere", 4 },    { LV_ATRIUM, "glass_wall", 4 },
                               { LV_ATRIUM, "water", 4 } };
    const float offsets[] = { 0.0f, 1e-3f, 1e-4f };
    lcg g = { 3003 };
    for (size_t t = 0; t < CORE_COUNTOF(targets); t++) {
        level *L = level_get(targets[t].level);
        uint32_t portal = portal_named(L, targets[t].object);
        for (int v = 0; v < targets[t].vertices; v++) {
            float P[3], N[3], T[3];
            portal_point(L, portal, &g, true, P, N);
            tangent_at(N, rnd_in(&g, 0, 2 * GLM_PIf), T);
            for (size_t o = 0; o < CORE_COUNTOF(offsets); o++) {
                float eye[3], D[3];
                int dir = (v + (int)o) % 3;
                for (int k = 0; k < 3; k++) {
                    eye[k] = P[k] + N[k] * offsets[o];
                    float th = glm_rad(5);
                    D[k] = dir == 0 ? -N[k] : dir == 1 ? T[k] : cosf(th) * T[k] - sinf(th) * N[k];
                }
                char what[40];
                snprintf(what, sizeof what, "%s %s %.4f", targets[t].object,
                         dir == 0 ? "at" : dir == 1 ? "along" : "into", (double)offsets[o]);
                add_pose(targets[t].level, FAM_CONTACT, eye, D, 60, dir != 1, what);
                g_poses[g_pose_count - 1].variant = (uint8_t)o;
            }
        }
    }
}

static void portal_bounds(const level *L, uint32_t p, float c[3], float ext[3])
{
    const scn_portal *po = &L->s->portals[p];
    for (int k = 0; k < 3; k++) {
        c[k] = 0.5f * (po->bmin[k] + po->bmax[k]);
        ext[k] = po->bmax[k] - po->bmin[k];
    }
}

/* (d) Total internal reflection and near-critical refraction in the atrium:
 * the glass sphere's rim from outside, the eye inside the sphere and inside
 * the glass wall (beyond the critical angle of 41.8 degrees), the glass wall
 * grazed from both sides, the water grazed from just above it, and seen from
 * under it beyond its critical angle (48.8 degrees). */
static void poses_tir(void)
{
    level *L = level_get(LV_ATRIUM);
    uint32_t sphere = portal_named(L, "glass_sphere"), wall = portal_named(L, "glass_wall"),
             water = portal_named(L, "water");
    float C[3], E[3], W[3], WE[3], G[3], GE[3];
    portal_bounds(L, sphere, C, E);
    portal_bounds(L, water, W, WE);
    portal_bounds(L, wall, G, GE);
    float R = 0.5f * E[0];
    T_ASSERT(R > 0.3f && R < 0.6f && GE[0] < 0.2f && WE[1] < 1e-3f);
    lcg g = { 4004 };
    int made, tries;
    // The sphere's rim from 0.6 .. 2.5 m: grazing entry, long internal chords.
    for (made = 0, tries = 0; made < 14;) {
        T_ASSERT(++tries < 5000);
        float u[3], eye[3], toc[3], w[3], at[3];
        rnd_unit(&g, u);
        if (fabsf(u[1]) > 0.5f) continue;
        float dist = R * rnd_in(&g, 1.4f, 5.5f);
        for (int k = 0; k < 3; k++) eye[k] = C[k] + u[k] * dist, toc[k] = -u[k];
        if (!first_hit_is(L, eye, toc, sphere, true, NULL)) continue;
        tangent_at(toc, rnd_in(&g, 0, 2 * GLM_PIf), w);
        float rim = R * rnd_in(&g, 0.8f, 1.0f);
        for (int k = 0; k < 3; k++) at[k] = C[k] + w[k] * rim;
        add_pose_at(LV_ATRIUM, FAM_TIR, eye, at, rnd_in(&g, 40, 70), true, "sphere rim");
        made++;
    }
    // Inside the sphere, any direction.
    for (made = 0; made < 12; made++) {
        float u[3], d[3], eye[3];
        rnd_unit(&g, u);
        rnd_unit(&g, d);
        float r = R * 0.85f * cbrtf(rnd(&g));
        for (int k = 0; k < 3; k++) eye[k] = C[k] + u[k] * r;
        add_pose(LV_ATRIUM, FAM_TIR, eye, d, rnd_in(&g, 50, 90), true, "inside sphere");
    }
    // Inside the glass wall, 45 .. 89 degrees from its faces' normal.
    for (made = 0; made < 12; made++) {
        float eye[3] = { G[0] + GE[0] * rnd_in(&g, -0.4f, 0.4f), G[1] + GE[1] * rnd_in(&g, -0.45f, 0.45f),
                         G[2] + GE[2] * rnd_in(&g, -0.45f, 0.45f) };
        float a = glm_rad(rnd_in(&g, 45, 89)), phi = rnd_in(&g, 0, 2 * GLM_PIf), sx = made % 2 ? 1.0f : -1.0f;
        float d[3] = { sx * cosf(a), sinf(a) * sinf(phi), sinf(a) * cosf(phi) };
        add_pose(LV_ATRIUM, FAM_TIR, eye, d, 60, true, "inside glass wall");
    }
    // The glass wall grazed, 1 .. 10 degrees, from the atrium and the gallery.
    for (made = 0, tries = 0; made < 12;) {
        T_ASSERT(++tries < 20000);
        lcg before = g;
        float P[3], N[3];
        portal_point(L, wall, &g, false, P, N);
        bool atrium_side = N[0] < -0.9f, gallery_side = N[0] > 0.9f;
        if (!(made % 2 ? gallery_side : atrium_side)) continue;
        g = before; // the same point again, inside grazing_pose
        if (grazing_pose(L, LV_ATRIUM, FAM_TIR, wall, &g, 1, 10, 0.1f, 2.0f,
                         made % 2 ? "glass wall grazing (gallery)" : "glass wall grazing (atrium)"))
            made++;
        else
            rnd(&g);
    }
    // The water from 0.5 .. 5 degrees above it, the eye over the basin.
    for (made = 0, tries = 0; made < 12;) {
        T_ASSERT(++tries < 5000);
        float P[3] = { W[0] + WE[0] * rnd_in(&g, -0.45f, 0.45f), W[1], W[2] + WE[2] * rnd_in(&g, -0.4f, 0.4f) };
        float th = glm_rad(rnd_in(&g, 0.5f, 5)), phi = rnd_in(&g, 0, 2 * GLM_PIf), dist = rnd_in(&g, 0.05f, 1.0f);
        float D[3] = { cosf(th) * cosf(phi), -sinf(th), cosf(th) * sinf(phi) }, eye[3], hit[3];
        for (int k = 0; k < 3; k++) eye[k] = P[k] - D[k] * dist;
        if (!first_hit_is(L, eye, D, water, true, hit) || glm_vec3_distance(hit, P) > 0.03f) continue;
        add_pose(LV_ATRIUM, FAM_TIR, eye, D, rnd_in(&g, 45, 75), true, "water grazing");
        made++;
    }
    // Under the water looking up at it 5 .. 40 degrees above the horizontal:
    // incidence beyond the critical angle.
    for (made = 0, tries = 0; made < 10;) {
        T_ASSERT(++tries < 5000);
        float eye[3] = { W[0] + WE[0] * rnd_in(&g, -0.45f, 0.45f), W[1] - rnd_in(&g, 0.02f, 0.4f),
                         W[2] + WE[2] * rnd_in(&g, -0.4f, 0.4f) };
        float el = glm_rad(rnd_in(&g, 5, 40)), phi = rnd_in(&g, 0, 2 * GLM_PIf);
        float D[3] = { cosf(el) * cosf(phi), sinf(el), cosf(el) * sinf(phi) };
        if (!first_hit_is(L, eye, D, water, false, NULL)) continue;
        add_pose(LV_ATRIUM, FAM_TIR, eye, D, rnd_in(&g, 45, 75), true, "under water");
        made++;
    }
}

/* (e) Random poses across each level: two in three look at a random point of
 * a random curved portal from an eye that sees it, the rest anywhere (eyes in
 * walls and outside included). */
static void poses_random(void)
{
    lcg g = { 5005 };
    for (int lv = 0; lv < LV_COUNT; lv++) {
        level *L = level_get(lv);
        const float *lo = L->s->bmin, *hi = L->s->bmax;
        int made = 0, tries = 0;
        while (made < 60) {
            T_ASSERT(++tries < 50000);
            float eye[3] = { rnd_in(&g, lo[0], hi[0]), rnd_in(&g, lo[1], hi[1]), rnd_in(&g, lo[2], hi[2]) };
            if (made % 3 == 2) {
                float d[3];
                rnd_unit(&g, d);
                add_pose(lv, FAM_RANDOM, eye, d, rnd_in(&g, 30, 100), false, "anywhere");
                made++;
                continue;
            }
            uint32_t portal = L->curved[CORE_MIN((uint32_t)(rnd(&g) * (float)L->ncurved), L->ncurved - 1)];
            float P[3], N[3], d[3];
            portal_point(L, portal, &g, false, P, N);
            glm_vec3_sub(P, eye, d);
            float len = glm_vec3_norm(d);
            if (len < 0.05f) continue;
            glm_vec3_scale(d, 1.0f / len, d);
            bool mirror = L->s->portals[portal].kind == SCN_MAT_MIRROR;
            if (!first_hit_is(L, eye, d, portal, mirror, NULL)) continue;
            const char *name = L->s->objects[L->s->portals[portal].object].name;
            add_pose(lv, FAM_RANDOM, eye, d, rnd_in(&g, 30, 100), true, name);
            made++;
        }
    }
}

static void poses_build(void)
{
    if (g_pose_count) return;
    poses_fold();
    poses_grazing();
    poses_contact();
    poses_tir();
    poses_random();
}

/* ---- 1. virtual vertices (CPU) ------------------------------------------------------------ */
typedef struct pose_check {
    uint32_t requests, nonempty;
    uint64_t verts_mirage, verts_paper, rays;
    uint32_t cells, torn;
    uint32_t bad;            /* hits or vertices breaking a rule */
    uint32_t dropped;        /* cells whose triangles did not all come out */
    char first_bad[200];
    double ms;
} pose_check;

static bool finite_n(const float *v, int n)
{
    for (int k = 0; k < n; k++)
        if (!isfinite(v[k])) return false;
    return true;
}

static bool unit_interval3(const float *w)
{
    for (int k = 0; k < 3; k++)
        if (!(w[k] >= 0.0f && w[k] <= 1.0f)) return false;
    return true;
}

/* Counts a broken rule; the first one's description is kept. */
__attribute__((format(printf, 2, 3))) static void bad(pose_check *pc, const char *fmt, ...)
{
    if (pc->bad++) return;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(pc->first_bad, sizeof pc->first_bad, fmt, ap);
    va_end(ap);
}

static void check_hit(const vob_hit *h, const char *portal, int layer, pose_check *pc)
{
    if (h->status == VOB_OUTSIDE) return;
    if (!isfinite(h->length) || !finite_n(h->dir, 3) || !finite_n(h->pos, 3) || !finite_n(h->normal, 3) ||
        !finite_n(h->uv, 2) || !finite_n(h->to_viewer, 3) || !finite_n(h->weight, 3) || !finite_n(h->add, 3))
        bad(pc, "%s layer %d: a traced hit is not finite (length %g pos %g %g %g)", portal, layer, (double)h->length,
            (double)h->pos[0], (double)h->pos[1], (double)h->pos[2]);
    else if (!unit_interval3(h->weight))
        bad(pc, "%s layer %d: hit weight outside [0, 1]: %g %g %g", portal, layer, (double)h->weight[0],
            (double)h->weight[1], (double)h->weight[2]);
}

static void check_vertices(const vob_result *res, const float eye[3], uint32_t tri_count, const char *portal,
                           const char *method, int layer, pose_check *pc)
{
    for (uint32_t k = 0; k < res->chunk_count; k++) {
        const vob_chunk *ch = &res->chunks[k];
        if (ch->base_count % 3 || ch->over_count % 3 ||
            ch->first_index + ch->base_count + ch->over_count > res->index_count)
            bad(pc, "%s %s layer %d: chunk %u (%u + %u indices from %u) is not a triangle list", portal, method,
                layer, k, ch->base_count, ch->over_count, ch->first_index);
        else
            for (uint32_t i = 0; i < ch->base_count + ch->over_count; i++)
                if (ch->base_vertex + res->indices[ch->first_index + i] >= res->vertex_count) {
                    bad(pc, "%s %s layer %d: chunk %u index %u is vertex %u of %u", portal, method, layer, k, i,
                        ch->base_vertex + res->indices[ch->first_index + i], res->vertex_count);
                    break;
                }
    }
    for (uint32_t i = 0; i < res->vertex_count; i++) {
        vob_vertex_info v;
        vob_vertex_decode(&res->req, &res->vertices[i], &v);
        if (!finite_n(v.vpos, 3) || !finite_n(v.add, 3)) {
            bad(pc, "%s %s layer %d: vertex %u not finite: vpos %g %g %g", portal, method, layer, i,
                (double)v.vpos[0], (double)v.vpos[1], (double)v.vpos[2]);
            continue;
        }
        if (glm_vec3_distance(v.vpos, (float *)eye) > MAX_DIST)
            bad(pc, "%s %s layer %d: vertex %u more than 1e6 m from the eye: vpos %g %g %g", portal, method, layer,
                i, (double)v.vpos[0], (double)v.vpos[1], (double)v.vpos[2]);
        if (v.tri != VOB_SKY && v.tri >= tri_count)
            bad(pc, "%s %s layer %d: vertex %u receiver %u of %u triangles", portal, method, layer, i, v.tri,
                tri_count);
        if (v.bary[0] + v.bary[1] > 1.0f + 2e-4f)
            bad(pc, "%s %s layer %d: vertex %u barycentrics %g %g outside the triangle", portal, method, layer, i,
                (double)v.bary[0], (double)v.bary[1]);
    }
}

/* Every curved portal of the pose's level, the whole image as its window, both
 * placements (each traced by its own request), both layers for lit glass. */
static void check_pose(const pose *p, pose_check *pc)
{
    uint64_t t0 = core_time_ns();
    memset(pc, 0, sizeof *pc);
    const level *L = &g_lv[p->level];
    const scn_scene *s = L->s;
    mat4 proj, view, vp;
    core_perspective(p->v.fov_deg, (float)CW / (float)CH, CORE_NEAR, CORE_FAR, proj);
    core_look_at(p->v.eye, p->v.at, p->v.up, view);
    glm_mat4_mul(proj, view, vp);
    for (uint32_t c = 0; c < L->ncurved; c++) {
        uint32_t portal = L->curved[c];
        const char *pname = s->objects[s->portals[portal].object].name;
        int layers = s->portals[portal].kind == SCN_MAT_GLASS && p->lit ? 2 : 1;
        for (int layer = 0; layer < layers; layer++)
            for (int m = 0; m < 2; m++) {
                vob_request r = {
                    .id = 1, .window = portal, .scene_hash = s->content_hash, .pose_version = L->pose.version,
                    .portal = portal, .x0 = 0, .y0 = 0, .x1 = CW, .y1 = CH, .width = CW, .height = CH,
                    .spacing = CSPACING, .tolerance = CTOLERANCE, .depth = s->max_depth, .lit = p->lit,
                    .method = m ? VOB_PAPER : VOB_MIRAGE, .layer = (vob_layer)layer,
                };
                memcpy(r.eye, p->v.eye, sizeof r.eye);
                memcpy(r.viewproj, vp, sizeof r.viewproj);
                const char *mname = m ? "paper" : "mirage";
                uint32_t nt = vob_tile_count(&r);
                vob_tile *tiles = core_malloc((nt ? nt : 1) * sizeof *tiles);
                uint32_t dropped = 0;
                for (uint32_t t = 0; t < nt; t++) {
                    vob_trace_tile(&L->vc, &r, t, &tiles[t]);
                    vob_mesh_tile(&L->vc, &r, &tiles[t]);
                    for (uint32_t k = 0; k < tiles[t].nj; k++)
                        for (uint32_t i = 0; i < tiles[t].ni; i++)
                            check_hit(&tiles[t].hits[k * (VOB_TILE + 1) + i], pname, layer, pc);
                    dropped += tiles[t].dropped;
                }
                // A triangle with a non-finite vertex is dropped (a hole).
                if (dropped) {
                    pc->dropped++;
                    bad(pc, "%s %s layer %d: %u triangles dropped for non-finite vertices", pname, mname, layer,
                        dropped);
                }
                vob_result *res = vob_assemble(&L->vc, &r, tiles, nt);
                check_vertices(res, p->v.eye, s->tri_count, pname, mname, layer, pc);
                pc->requests++;
                if (res->vertex_count) pc->nonempty++;
                if (m) pc->verts_paper += res->vertex_count;
                else pc->verts_mirage += res->vertex_count;
                pc->rays += res->rays;
                if (!m && layer == VOB_LAYER_MAIN) {
                    pc->cells += res->cells;
                    pc->torn += res->torn_cells;
                }
                vob_result_free(res);
                for (uint32_t t = 0; t < nt; t++) vob_tile_release(&tiles[t]);
                core_free(tiles);
            }
    }
    pc->ms = (double)(core_time_ns() - t0) * 1e-6;
}

typedef struct sweep {
    const uint32_t *index;
    uint32_t count;
    pose_check *out;
    atomic_uint next;
} sweep;

static int sweep_worker(void *arg)
{
    sweep *sw = arg;
    ray_thread_init();
    for (;;) {
        uint32_t i = atomic_fetch_add(&sw->next, 1);
        if (i >= sw->count) return 0;
        check_pose(&g_poses[sw->index[i]], &sw->out[i]);
    }
}

static int cmp_u64(const void *a, const void *b)
{
    uint64_t x = *(const uint64_t *)a, y = *(const uint64_t *)b;
    return x < y ? -1 : x > y;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

/* Of a 24 x 14 grid of the pose's eye rays (main paths, as trc_render's
 * mask follows them), how many meet total internal reflection within the
 * level's depth: evidence that the family exercises it. */
static uint32_t tir_rays(const pose *p)
{
    const level *L = &g_lv[p->level];
    trc_ctx tc = { .scene = L->s, .rays = L->rw, .pose = &L->pose, .max_depth = L->s->max_depth };
    uint32_t n = 0;
    for (int j = 0; j < 14; j++)
        for (int i = 0; i < 24; i++) {
            float org[3], dir[3], tnear, t0 = 0;
            trc_primary(&p->v, 24, 14, (float)i + 0.5f, (float)j + 0.5f, org, dir, &tnear);
            for (int events = 0; events <= tc.max_depth;) {
                trc_surface sf;
                if (!trc_hit(&tc, org, dir, t0, TRC_FAR, &sf)) break;
                scn_mat_kind kind = L->s->materials[sf.material].kind;
                if (events == 0 && sf.t < tnear && kind == SCN_MAT_DIFFUSE) {
                    t0 = sf.t + TRC_EPS;
                    continue;
                }
                if (kind == SCN_MAT_DIFFUSE) break;
                trc_bounce b;
                if (kind == SCN_MAT_MIRROR) trc_reflect(&sf, dir, &b);
                else trc_refract(&tc, &sf, dir, &b);
                if (b.total) {
                    n++;
                    break;
                }
                memcpy(org, b.org, sizeof org);
                memcpy(dir, b.dir, sizeof dir);
                t0 = 0;
                events++;
            }
        }
    return n;
}

/* Runs check_pose over every pose of a family (on two threads), prints the
 * family's summary and each failing pose, and fails on any. */
static void vertex_sweep(int family, uint32_t min_poses)
{
    poses_build();
    uint64_t t0 = core_time_ns();
    uint32_t *index = core_malloc(g_pose_count * sizeof *index), n = 0;
    for (uint32_t i = 0; i < g_pose_count; i++)
        if (g_poses[i].family == family) index[n++] = i;
    T_ASSERT(n >= min_poses);
    pose_check *pc = core_calloc(n, sizeof *pc);
    sweep sw = { .index = index, .count = n, .out = pc };
    atomic_init(&sw.next, 0);
    thrd_t th[2];
    for (int k = 0; k < 2; k++) T_ASSERT_EQ(thrd_create(&th[k], sweep_worker, &sw), thrd_success);
    for (int k = 0; k < 2; k++) thrd_join(th[k], NULL);

    uint32_t failing = 0, seen = 0, tir_poses = 0, tir_total = 0, most_torn = 0, most_verts = 0;
    uint64_t *vm = core_malloc(n * sizeof *vm), *vp = core_malloc(n * sizeof *vp), rays = 0;
    double torn_sum = 0, torn_max = 0, ms_max = 0;
    uint32_t torn_poses = 0;
    for (uint32_t i = 0; i < n; i++) {
        const pose *p = &g_poses[index[i]];
        const pose_check *c = &pc[i];
        vm[i] = c->verts_mirage;
        vp[i] = c->verts_paper;
        rays += c->rays;
        if (c->ms > ms_max) ms_max = c->ms;
        if (c->nonempty) seen++;
        if (c->verts_mirage > pc[most_verts].verts_mirage) most_verts = i;
        if (c->cells) {
            double f = (double)c->torn / (double)c->cells;
            torn_sum += f;
            torn_poses++;
            if (f > torn_max) torn_max = f, most_torn = i;
        }
        if (family == FAM_TIR) {
            uint32_t t = tir_rays(p);
            tir_total += t;
            tir_poses += t > 0;
        }
        if (c->bad) {
            failing++;
            printf("# FAIL %s pose %u (%s, %s, %s): eye %.5f %.5f %.5f at %.5f %.5f %.5f fov %.1f: %u bad, first: %s\n",
                   k_level_name[p->level], index[i], p->what, k_family_name[family], p->lit ? "lit" : "unlit",
                   (double)p->v.eye[0], (double)p->v.eye[1], (double)p->v.eye[2], (double)p->v.at[0],
                   (double)p->v.at[1], (double)p->v.at[2], (double)p->v.fov_deg, c->bad, c->first_bad);
        }
    }
    for (int k = 0; k < 2; k++) {
        uint32_t i = k ? most_verts : most_torn;
        const pose *p = &g_poses[index[i]];
        printf("# %s: %s pose %u (%s, %s): %.1f %% of %u cells torn, %llu mirage / %llu paper vertices, %.0f ms\n",
               k ? "most vertices" : "most torn", k_level_name[p->level], index[i], p->what,
               p->lit ? "lit" : "unlit", pc[i].cells ? 100.0 * pc[i].torn / pc[i].cells : 0.0, pc[i].cells,
               (unsigned long long)pc[i].verts_mirage, (unsigned long long)pc[i].verts_paper, pc[i].ms);
    }
    if (family == FAM_TIR)
        printf("# tir: %u of %u poses have eye rays meeting total internal reflection (%u of %u sample rays)\n",
               tir_poses, n, tir_total, n * 24 * 14);
    qsort(vm, n, sizeof *vm, cmp_u64);
    qsort(vp, n, sizeof *vp, cmp_u64);
    printf("# %s: %u poses (%u see a curved portal), torn cells per pose mean %.1f %% max %.1f %%, "
           "vertices per pose mirage median %llu max %llu, paper median %llu max %llu, %llu rays, "
           "slowest pose %.0f ms, %.1f s; %u poses break a rule\n",
           k_family_name[family], n, seen, torn_poses ? 100.0 * torn_sum / torn_poses : 0.0, 100.0 * torn_max,
           (unsigned long long)vm[n / 2], (unsigned long long)vm[n - 1], (unsigned long long)vp[n / 2],
           (unsigned long long)vp[n - 1], (unsigned long long)rays, ms_max,
           (double)(core_time_ns() - t0) * 1e-9, failing);
    core_free(vm);
    core_free(vp);
    core_free(pc);
    core_free(index);
    T_ASSERT_EQ(failing, 0);
    T_ASSERT(seen >= n / 2); // the sweep is not vacuous
    if (family == FAM_TIR) T_ASSERT(tir_poses * 3 >= n); // inside the sphere, the pane, under the water
}

T_TEST(virtual_vertices_stay_finite_as_the_eye_crosses_the_concave_focal_line)
{
    vertex_sweep(FAM_FOLD, 60);
}

T_TEST(virtual_vertices_stay_finite_at_grazing_views_of_curved_mirrors)
{
    vertex_sweep(FAM_GRAZING, 60);
}

T_TEST(virtual_vertices_stay_finite_with_the_eye_on_or_a_hair_before_a_portal)
{
    vertex_sweep(FAM_CONTACT, 60);
}

T_TEST(virtual_vertices_stay_finite_through_total_internal_reflection)
{
    vertex_sweep(FAM_TIR, 60);
}

T_TEST(virtual_vertices_stay_finite_from_random_poses_in_every_level)
{
    vertex_sweep(FAM_RANDOM, 60 * LV_COUNT);
}

/* ---- 2 and 3. frames (GPU) -------------------------------------------------------------------- */
typedef struct gpu_rec {
    uint32_t pose;
    uint32_t outside_diff;     /* pixels outside every window (dilated) that differ from the flat frame */
    uint32_t outside_diff_lit;
    uint32_t portal_px, curved_px;
    uint32_t colours, ref_colours;
    uint32_t vobj_missing;     /* windows drawn without a virtual object, once all were current */
    uint32_t late;             /* vobj frames (unlit, lit) whose first render lacked a current virtual object */
    uint32_t late_requests;    /* requests the renders after the first still made */
    bool unrepeatable;         /* a complete frame rendered again came out different */
    double psnr[2];            /* unlit, lit, inside the curved/glass windows (eroded); -1: too few
                                * pixels; -2: not rendered in that shading */
} gpu_rec;

#define GPU_MAX 128
static struct {
    bool done;
    gpu_rec rec[GPU_MAX];
    uint32_t n;
    double seconds;
} g_gpu;

/* Pixels (x, y) whose 3 x 3 neighbourhood has some (any = true) or only
 * (any = false) mask values >= lo. */
static bool neighbourhood(const uint8_t *mask, int x, int y, uint8_t lo, bool any)
{
    for (int dy = -1; dy <= 1; dy++)
        for (int dx = -1; dx <= 1; dx++) {
            int xx = x + dx, yy = y + dy;
            if (xx < 0 || yy < 0 || xx >= GW || yy >= GH) continue;
            bool in = mask[yy * GW + xx] >= lo;
            if (any && in) return true;
            if (!any && !in) return false;
        }
    return !any;
}

static uint32_t outside_differences(const img *a, const img *b, const uint8_t *mask)
{
    uint32_t n = 0;
    for (int y = 0; y < GH; y++)
        for (int x = 0; x < GW; x++) {
            // The mask marks pixels whose centre ray meets a portal on its main
            // path. Raster and ray disagree by a pixel at silhouettes, so the
            // windows are dilated by one pixel: only pixels at least one pixel
            // away from every window must be untouched.
            if (neighbourhood(mask, x, y, 1, true)) continue;
            size_t i = (size_t)y * GW + x;
            if (memcmp(&a->px[i * 4], &b->px[i * 4], 3) != 0) n++;
        }
    return n;
}

/* PSNR of a against ref over the pixels well inside curved/glass windows
 * (mask >= 170, eroded by one pixel); -1 with fewer than 32 such pixels. */
static double window_psnr(const img *a, const img *ref, const uint8_t *mask)
{
    double se = 0;
    uint32_t n = 0;
    for (int y = 0; y < GH; y++)
        for (int x = 0; x < GW; x++) {
            if (!neighbourhood(mask, x, y, 170, false)) continue;
            size_t i = (size_t)y * GW + x;
            for (int k = 0; k < 3; k++) {
                double e = (double)a->px[i * 4 + k] - (double)ref->px[i * 4 + k];
                se += e * e;
            }
            n++;
        }
    if (n < 32) return -1;
    double mse = se / (3.0 * n);
    return mse <= 0 ? 99.0 : 10.0 * log10(255.0 * 255.0 / mse);
}

static void dump_pose(const img *vobj, const img *flat, const img *ref, const uint8_t *mask, uint32_t pi)
{
    char name[64];
    snprintf(name, sizeof name, "stability_%u_vobj", pi);
    img_dump(vobj, name);
    snprintf(name, sizeof name, "stability_%u_flat", pi);
    img_dump(flat, name);
    snprintf(name, sizeof name, "stability_%u_ref", pi);
    img_dump(ref, name);
    img m = { GW, GH, core_malloc((size_t)GW * GH * 4) };
    for (size_t i = 0; i < (size_t)GW * GH; i++) {
        m.px[i * 4] = m.px[i * 4 + 1] = m.px[i * 4 + 2] = mask[i];
        m.px[i * 4 + 3] = 255;
    }
    snprintf(name, sizeof name, "stability_%u_mask", pi);
    img_dump(&m, name);
    img_free(&m);
}

/* A virtual-object frame once every window shows its current virtual
 * object. Sync mode (mirage render) drains the workers before drawing, but a
 * request the system refuses (vob_system_submit never waits: its queue lock
 * held by a waking worker reads as full) is simply not made, and that window
 * shows its previous pose's object, or none. So the pose is rendered again
 * until a render asks for nothing: the frames compared are complete, and the
 * first render's shortfall is recorded (sync_frames_... below). */
static img render_current(gpu_ctx *ctx, const scn_view *v, rdr_settings set, gpu_rec *rec)
{
    rdr_stats st;
    img a = gpu_ctx_render(ctx, v, set, &st);
    for (uint32_t again = 0;; again++) {
        T_ASSERT(again < 16);
        img b = gpu_ctx_render(ctx, v, set, &st);
        if (st.requests == 0) {
            // Nothing asked for: every window was current in a, and b is a again.
            if (again == 0 && memcmp(a.px, b.px, (size_t)GW * GH * 4) != 0) rec->unrepeatable = true;
            rec->vobj_missing += st.vobj_missing;
            img_free(&a);
            return b;
        }
        if (again == 0) rec->late++;
        rec->late_requests += st.requests;
        img_free(&a);
        a = b;
    }
}

typedef struct gpu_pick {
    int level, family;
    uint32_t count;
    uint32_t variants;     /* the picks cycle through the family's variants */
} gpu_pick;

static const gpu_pick k_gpu_picks[] = {
    { LV_FUNHOUSE, FAM_FOLD, 10, 1 },   { LV_FUNHOUSE, FAM_GRAZING, 10, 1 }, { LV_FUNHOUSE, FAM_CONTACT, 9, 3 },
    { LV_FUNHOUSE, FAM_RANDOM, 12, 1 }, { LV_ATRIUM, FAM_CONTACT, 9, 3 },    { LV_ATRIUM, FAM_TIR, 20, 1 },
    { LV_ATRIUM, FAM_RANDOM, 12, 1 },   { LV_CORNELL, FAM_RANDOM, 12, 1 },
};

static bool quick(void)
{
    const char *q = getenv("MIRAGE_QUICK");
    return q && strcmp(q, "1") == 0;
}

/* Whether a pick's j-th frame is drawn: all of them, or in a sanitizer tree
 * (MIRAGE_QUICK=1) every frame of the contact picks (the eye on a portal or
 * a hair before it, the sharpest case, whose families are small) and of the
 * others the first two rounds through the pick's variants and every third
 * after: every family and variant, the same checks, 51 of the 92 frames. */
static bool pick_drawn(const gpu_pick *pk, uint32_t j)
{
    uint32_t round = j / pk->variants;
    return !quick() || pk->family == FAM_CONTACT || round < 2 || round % 3 == 0;
}

static void gpu_level(int lv)
{
    level *L = level_get(lv);
    // Two targets: one sample per pixel for what the stencil windows contain
    // (a geometric property: the centre-ray mask says where they are), and
    // GAA x GAA for the error against the reference, whose truth for a pixel
    // is its integral (the raster mipmaps its textures, the tracer samples
    // them at every one of its samples).
    gpu_ctx ctx, ctx_aa;
    gpu_ctx_begin(&ctx, L->s, GW, GH, 1);
    gpu_ctx_begin(&ctx_aa, L->s, GW, GH, GAA);
    vob_system *vs = NULL, *vs_aa = NULL;
    char err[512];
    T_ASSERT_EQ(vob_system_create(L->s, &(vob_system_desc){ .threads = 2 }, &vs, err, sizeof err), CORE_OK);
    T_ASSERT_EQ(vob_system_create(L->s, &(vob_system_desc){ .threads = 2 }, &vs_aa, err, sizeof err), CORE_OK);
    rdr_world_set_vobj(ctx.world, &(rdr_vobj_desc){ .system = vs, .sync = true });
    // As mirage render: the same density of grid rays per output pixel at any --aa.
    rdr_world_set_vobj(ctx_aa.world, &(rdr_vobj_desc){ .system = vs_aa, .sync = true, .spacing = 2 * GAA });
    const int depth = L->s->max_depth;
    trc_ctx tc = { .scene = L->s, .rays = L->rw, .pose = &L->pose, .lit = false, .shadows = false,
                   .max_depth = depth };
    trc_ctx tc_lit = tc;
    tc_lit.lit = true; // shadows off on both sides: what is measured is the optics
    uint8_t *mask = core_malloc((size_t)GW * GH);
    img ref = { GW, GH, core_malloc((size_t)GW * GH * 4) }, ref_aa = { GW, GH, core_malloc((size_t)GW * GH * 4) };
    for (size_t k = 0; k < CORE_COUNTOF(k_gpu_picks); k++) {
        const gpu_pick *pk = &k_gpu_picks[k];
        if (pk->level != lv) continue;
        uint32_t *cand = core_malloc(g_pose_count * sizeof *cand), nc = 0;
        for (uint32_t i = 0; i < g_pose_count; i++)
            if (g_poses[i].level == lv && g_poses[i].family == pk->family && g_poses[i].aimed) cand[nc++] = i;
        T_ASSERT(nc >= pk->count);
        for (uint32_t j = 0; j < pk->count; j++) {
            if (!pick_drawn(pk, j)) continue;
            T_ASSERT(g_gpu.n < GPU_MAX);
            // Evenly spread, the first from there of the variant this pick wants.
            uint32_t c0 = (uint32_t)((uint64_t)j * nc / pk->count), pi = UINT32_MAX;
            for (uint32_t c = 0; c < nc && pi == UINT32_MAX; c++)
                if (g_poses[cand[(c0 + c) % nc]].variant == j % pk->variants) pi = cand[(c0 + c) % nc];
            T_ASSERT(pi != UINT32_MAX);
            const pose *p = &g_poses[pi];
            gpu_rec *rec = &g_gpu.rec[g_gpu.n++];
            memset(rec, 0, sizeof *rec);
            rec->pose = pi;
            rdr_settings vset = { .method = RDR_METHOD_VOBJ, .shading = RDR_SHADING_UNLIT, .depth = depth };
            rdr_settings fset = { .method = RDR_METHOD_FLAT, .shading = RDR_SHADING_UNLIT, .depth = depth };
            img a = render_current(&ctx, &p->v, vset, rec), f = gpu_ctx_render(&ctx, &p->v, fset, NULL);
            trc_render(&tc, &p->v, &(trc_image_desc){ .width = GW, .height = GH, .aa = 1, .rgba = ref.px,
                                                      .portal_mask = mask },
                       &(trc_image_stats){ 0 });
            for (size_t i = 0; i < (size_t)GW * GH; i++) {
                rec->portal_px += mask[i] != 0;
                rec->curved_px += mask[i] >= 170;
            }
            rec->outside_diff = outside_differences(&a, &f, mask);
            rec->colours = img_distinct_colours(&a, 16);
            rec->ref_colours = img_distinct_colours(&ref, 16);
            img a_aa = render_current(&ctx_aa, &p->v, vset, &(gpu_rec){ 0 });
            trc_render(&tc, &p->v, &(trc_image_desc){ .width = GW, .height = GH, .aa = GAA, .rgba = ref_aa.px },
                       &(trc_image_stats){ 0 });
            rec->psnr[0] = window_psnr(&a_aa, &ref_aa, mask);
            rec->psnr[1] = -2;
            img_free(&a_aa);
            if (j % 2) {
                // Lit: glass adds its reflection layer on top, and every
                // virtual vertex carries its own shading.
                vset.shading = fset.shading = RDR_SHADING_LIT;
                img al = render_current(&ctx, &p->v, vset, rec), fl = gpu_ctx_render(&ctx, &p->v, fset, NULL);
                rec->outside_diff_lit = outside_differences(&al, &fl, mask);
                if (rec->outside_diff_lit) dump_pose(&al, &fl, &ref, mask, pi);
                img_free(&al);
                img_free(&fl);
                img al_aa = render_current(&ctx_aa, &p->v, vset, &(gpu_rec){ 0 });
                trc_render(&tc_lit, &p->v,
                           &(trc_image_desc){ .width = GW, .height = GH, .aa = GAA, .rgba = ref_aa.px },
                           &(trc_image_stats){ 0 });
                rec->psnr[1] = window_psnr(&al_aa, &ref_aa, mask);
                img_free(&al_aa);
            }
            if (rec->outside_diff) dump_pose(&a, &f, &ref, mask, pi);
            img_free(&a);
            img_free(&f);
        }
        core_free(cand);
    }
    img_free(&ref);
    img_free(&ref_aa);
    core_free(mask);
    gpu_ctx_end(&ctx);
    gpu_ctx_end(&ctx_aa);
    vob_system_destroy(vs);
    vob_system_destroy(vs_aa);
}

static void gpu_sweep(void)
{
    if (g_gpu.done) return;
    gpu_sys();
    poses_build();
    g_gpu.n = 0; // a sweep cut short by a failed assertion starts again
    uint64_t t0 = core_time_ns();
    ray_thread_init();
    gpu_level(LV_FUNHOUSE);
    gpu_level(LV_ATRIUM);
    gpu_level(LV_CORNELL);
    g_gpu.seconds = (double)(core_time_ns() - t0) * 1e-9;
    g_gpu.done = true;
}

static void print_pose(const char *why, const gpu_rec *r)
{
    const pose *p = &g_poses[r->pose];
    printf("# %s: %s pose %u (%s, %s): eye %.5f %.5f %.5f at %.5f %.5f %.5f up %.0f %.0f %.0f fov %.1f: "
           "%u outside pixels differ unlit, %u lit; %u portal pixels, %u curved/glass\n",
           why, k_level_name[p->level], r->pose, k_family_name[p->family], p->what, (double)p->v.eye[0],
           (double)p->v.eye[1], (double)p->v.eye[2], (double)p->v.at[0], (double)p->v.at[1], (double)p->v.at[2],
           (double)p->v.up[0], (double)p->v.up[1], (double)p->v.up[2], (double)p->v.fov_deg, r->outside_diff,
           r->outside_diff_lit, r->portal_px, r->curved_px);
}

static bool on_surface(const gpu_rec *r)
{
    const pose *p = &g_poses[r->pose];
    return p->family == FAM_CONTACT && p->variant == 0;
}

T_TEST(virtual_objects_change_no_pixel_outside_the_portal_windows)
{
    gpu_sweep();
    uint32_t failing = 0, with_windows = 0, blank = 0, missing = 0, n = 0;
    for (uint32_t i = 0; i < g_gpu.n; i++) {
        const gpu_rec *r = &g_gpu.rec[i];
        if (on_surface(r)) continue; // the next test
        n++;
        if (r->outside_diff || r->outside_diff_lit) {
            failing++;
            print_pose("FAIL pixels outside the windows", r);
        }
        if (r->curved_px >= 50) with_windows++;
        if (r->colours < 8 && r->ref_colours >= 8) {
            blank++;
            print_pose("FAIL nearly blank frame", r);
        }
        if (r->vobj_missing) print_pose("FAIL a window without its virtual object", r);
        missing += r->vobj_missing;
    }
    printf("# frames: %u poses at %ux%u (%u with >= 50 curved/glass window pixels), %u with pixels outside the "
           "windows changed, %u nearly blank where the reference is not, %u windows without a virtual object; "
           "sweep %.1f s\n",
           n, GW, GH, with_windows, failing, blank, missing, g_gpu.seconds);
    T_ASSERT_EQ(failing, 0);
    T_ASSERT(with_windows * 4 >= n * 3); // most poses see a window: the test is not vacuous
    T_ASSERT_EQ(blank, 0);
    T_ASSERT_EQ(missing, 0);
    gpu_assert_no_validation_messages();
}

/* The eye exactly on a portal's surface, at one of its vertices: a
 * triangle through the eye covers no pixel, and the reference sees past it. */
T_TEST(virtual_objects_change_no_pixel_outside_the_windows_with_the_eye_exactly_on_a_portal)
{
    gpu_sweep();
    uint32_t failing = 0, n = 0;
    for (uint32_t i = 0; i < g_gpu.n; i++) {
        const gpu_rec *r = &g_gpu.rec[i];
        if (!on_surface(r)) continue;
        n++;
        if (r->outside_diff || r->outside_diff_lit) {
            failing++;
            print_pose("FAIL pixels outside the windows", r);
        }
    }
    printf("# frames with the eye on a portal vertex: %u poses, %u with pixels outside the windows changed\n", n,
           failing);
    T_ASSERT(n >= 4);
    T_ASSERT_EQ(failing, 0);
    gpu_assert_no_validation_messages();
}

/* Each family's window PSNR, unlit and lit (its 10th percentile by nearest
 * rank), must stay above its floor: 3 dB under what lavapipe measures, in
 * dB (measured in brackets). Lit frames put the reflection layer of glass
 * and every vertex's shading to the test: with its total reflection counted
 * twice, lit TIR measured 17.1 dB. Atrium contact unlit is low for one pose,
 * the eye 0.1 mm before the convex mirror looking 5 degrees into it: part of
 * its window shows the background (13.9 dB; the paper's placement draws
 * nothing there either). */
static const double k_psnr_p10_floor[][2] = {
    { 36, 42 }, // funhouse fold      (39.5, 45.7)
    { 28, 36 }, // funhouse grazing   (31.7, 39.0)
    { 32, 39 }, // funhouse contact   (35.0, 42.2)
    { 24, 25 }, // funhouse random    (27.7, 28.4)
    { 10, 40 }, // atrium contact     (13.9, 43.4)
    { 33, 29 }, // atrium tir         (36.3, 32.5)
    { 31, 35 }, // atrium random      (34.1, 38.2)
    { 37, 34 }, // cornell-sphere random (40.5, 37.8)
};
/* And every family's median (lowest measured: funhouse random unlit, 32.7 dB). */
#define PSNR_MEDIAN_FLOOR 30.0
_Static_assert(CORE_COUNTOF(k_psnr_p10_floor) == CORE_COUNTOF(k_gpu_picks), "a floor for every pick");

T_TEST(virtual_object_frames_stay_near_the_reference_in_every_pose_family)
{
    gpu_sweep();
    bool low = false, unmeasured = false;
    for (size_t k = 0; k < CORE_COUNTOF(k_gpu_picks); k++)
        for (int sh = 0; sh < 2; sh++) {
            const gpu_pick *pk = &k_gpu_picks[k];
            const char *lname = k_level_name[pk->level], *fname = k_family_name[pk->family],
                       *shading = sh ? "lit" : "unlit";
            double v[GPU_MAX];
            uint32_t n = 0, frames = 0, worst = UINT32_MAX;
            for (uint32_t i = 0; i < g_gpu.n; i++) {
                const gpu_rec *r = &g_gpu.rec[i];
                const pose *p = &g_poses[r->pose];
                if (p->level != pk->level || p->family != pk->family || r->psnr[sh] == -2) continue;
                // The eye exactly on a portal: the reference's samples meet the
                // sheet through the eye or pass it at random (its window is
                // noise), so those frames are held to the outside test alone.
                if (on_surface(r)) continue;
                frames++;
                if (r->psnr[sh] < 0) continue;
                v[n++] = r->psnr[sh];
                if (worst == UINT32_MAX || r->psnr[sh] < g_gpu.rec[worst].psnr[sh]) worst = i;
            }
            // A family whose frames see too few window pixels measures
            // nothing: that fails, it does not pass by default. Half its
            // frames must count (measured: all of them, but for atrium
            // contact 4 of 6 unlit and 2 of 3 lit).
            if (n * 2 < frames || n == 0) {
                printf("# FAIL psnr %s %s %s: %u of %u frames with enough window pixels\n", lname, fname, shading,
                       n, frames);
                unmeasured = true;
                continue;
            }
            qsort(v, n, sizeof *v, cmp_double);
            // Nearest rank: with 5 to 20 frames a family's 10th percentile is
            // its lowest or second-lowest frame.
            double p10 = v[(n * 10 + 99) / 100 - 1], median = n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
            const pose *wp = &g_poses[g_gpu.rec[worst].pose];
            printf("# psnr %s %s %s: %u of %u frames, min %.1f dB, 10th percentile %.1f dB (floor %.1f), "
                   "median %.1f dB, max %.1f dB; lowest pose %u (%s): --eye %.5f,%.5f,%.5f --at %.5f,%.5f,%.5f "
                   "--up %.0f,%.0f,%.0f --fov %.2f\n",
                   lname, fname, shading, n, frames, v[0], p10, k_psnr_p10_floor[k][sh], median, v[n - 1],
                   g_gpu.rec[worst].pose, wp->what, (double)wp->v.eye[0], (double)wp->v.eye[1],
                   (double)wp->v.eye[2], (double)wp->v.at[0], (double)wp->v.at[1], (double)wp->v.at[2],
                   (double)wp->v.up[0], (double)wp->v.up[1], (double)wp->v.up[2], (double)wp->v.fov_deg);
            if (p10 < k_psnr_p10_floor[k][sh] || median < PSNR_MEDIAN_FLOOR) {
                printf("# FAIL psnr %s %s %s: 10th percentile %.1f dB (floor %.1f), median %.1f dB (floor %.1f)\n",
                       lname, fname, shading, p10, k_psnr_p10_floor[k][sh], median, PSNR_MEDIAN_FLOOR);
                low = true;
            }
        }
    T_ASSERT(!unmeasured);
    T_ASSERT(!low);
    gpu_assert_no_validation_messages();
}

T_TEST(sync_frames_show_every_virtual_object_current_on_the_first_render)
{
    gpu_sweep();
    uint32_t late = 0, requests = 0, unrepeatable = 0;
    for (uint32_t i = 0; i < g_gpu.n; i++) {
        const gpu_rec *r = &g_gpu.rec[i];
        if (r->late) {
            late += r->late;
            requests += r->late_requests;
            const pose *p = &g_poses[r->pose];
            printf("# FAIL late virtual objects: %s pose %u (%s, %s): %u of its vobj frames needed another render, "
                   "%u requests made only by a later render\n",
                   k_level_name[p->level], r->pose, k_family_name[p->family], p->what, r->late, r->late_requests);
        }
        if (r->unrepeatable) {
            unrepeatable++;
            print_pose("FAIL a complete frame rendered again differs", r);
        }
    }
    printf("# sync mode: %u of %u poses had a vobj frame drawn with some window's virtual object missing or from "
           "the previous pose (%u requests made only by a second render); %u complete frames not repeatable\n",
           late, g_gpu.n, requests, unrepeatable);
    T_ASSERT_EQ(unrepeatable, 0);
    T_ASSERT_EQ(late, 0);
    gpu_assert_no_validation_messages();
}

int main(int argc, char **argv)
{
    ray_thread_init();
    int rc = t_main(argc, argv);
    core_free(g_poses);
    levels_free();
    // A failed test leaves its GPU objects behind: destroying the device then
    // would bury the failure under the layer's leak reports.
    if (g_sys && rc == 0) rdr_system_destroy(g_sys);
    return rc;
}
