/* Virtual-object requests and the local workers, without a GPU: which
 * requests may be traced at all (they will come over a network), what one
 * may cost, and what becomes of a result that finds no room in the queue.
 * The funhouse's concave mirror seen from its `concave` camera is the case:
 * a fold runs through it, so many cells are torn. */
#include <stdio.h>

#include "core.h"
#include "core_math.h"
#include "lvl.h"
#include "ray.h"
#include "t.h"
#include "vob.h"
#include "shd.h"

static struct {
    scn_scene *s;
    ray_world *rw;
    scn_pose pose;
    uint32_t *tri_portal;
    vob_ctx vc;
    uint32_t concave;
    scn_view view;
} g;

static void setup(void)
{
    if (g.s) return;
    char path[SCN_PATH_MAX], err[1024];
    T_ASSERT_EQ(lvl_resolve("funhouse", path, sizeof path, err, sizeof err), CORE_OK);
    T_ASSERT_EQ(lvl_load(path, &g.s, err, sizeof err), CORE_OK);
    T_ASSERT_EQ(ray_world_create(g.s, 0, &g.rw, err, sizeof err), CORE_OK);
    scn_pose_init(&g.pose, g.s);
    ray_world_set_pose(g.rw, &g.pose);
    g.tri_portal = vob_tri_portals(g.s);
    g.vc = (vob_ctx){ .scene = g.s, .rays = g.rw, .pose = &g.pose, .tri_portal = g.tri_portal };
    g.concave = UINT32_MAX;
    for (uint32_t p = 0; p < g.s->portal_count; p++)
        if (!strcmp(g.s->objects[g.s->portals[p].object].name, "mirror_concave")) g.concave = p;
    T_ASSERT(g.concave != UINT32_MAX);
    const scn_camera *cam = scn_find_camera(g.s, "concave");
    T_ASSERT(cam != NULL);
    scn_camera_view(cam, 0, &g.view);
    ray_thread_init();
}

/* The concave mirror over a whole w x h target, unlit, from the camera. */
static vob_request concave_request(uint32_t w, uint32_t h, uint32_t spacing)
{
    setup();
    mat4 proj, view, vp;
    core_perspective(g.view.fov_deg, (float)w / (float)h, CORE_NEAR, CORE_FAR, proj);
    core_look_at(g.view.eye, g.view.at, g.view.up, view);
    glm_mat4_mul(proj, view, vp);
    vob_request r = { .id = 1, .window = 1, .scene_hash = g.s->content_hash, .portal = g.concave,
                      .x0 = 0, .y0 = 0, .x1 = (int32_t)w, .y1 = (int32_t)h, .width = w, .height = h,
                      .spacing = spacing, .tolerance = 0.5f, .depth = g.s->max_depth, // merging exercised
                      .method = VOB_MIRAGE };
    memcpy(r.eye, g.view.eye, sizeof r.eye);
    memcpy(r.viewproj, vp, sizeof r.viewproj);
    return r;
}

/* Traces and assembles a request on this thread. */
static vob_result *generate(const vob_request *r)
{
    uint32_t n = vob_tile_count(r);
    vob_tile *tiles = core_malloc((n ? n : 1) * sizeof *tiles);
    for (uint32_t t = 0; t < n; t++) {
        vob_trace_tile(&g.vc, r, t, &tiles[t]);
        vob_mesh_tile(&g.vc, r, &tiles[t]);
    }
    vob_result *res = vob_assemble(&g.vc, r, tiles, n);
    for (uint32_t t = 0; t < n; t++) vob_tile_release(&tiles[t]);
    core_free(tiles);
    return res;
}

T_TEST(a_request_the_renderer_would_make_passes_the_check)
{
    vob_request r = concave_request(320, 180, 2);
    char err[256] = "";
    T_ASSERT_EQ(vob_request_check(g.s, &r, err, sizeof err), CORE_OK);
    r.x0 = 100, r.y0 = 50, r.x1 = 101, r.y1 = 51; // one pixel is a window
    T_ASSERT_EQ(vob_request_check(g.s, &r, err, sizeof err), CORE_OK);
    T_ASSERT_EQ(vob_tile_count(&r), 1);
}

typedef struct bad_case {
    const char *what, *says;
    void (*spoil)(vob_request *r);
} bad_case;

static void zero_width(vob_request *r) { r->x1 = r->x0; }
static void inverted(vob_request *r) { r->y1 = r->y0 - 5; }
static void negative(vob_request *r) { r->x0 = -1; }
static void past_target(vob_request *r) { r->x1 = (int32_t)r->width + 1; }
static void no_target(vob_request *r) { r->width = 0; }
static void portal_range(vob_request *r) { r->portal = g.s->portal_count; }
static void nan_matrix(vob_request *r) { r->viewproj[5] = NAN; }
static void inf_eye(vob_request *r) { r->eye[1] = INFINITY; }
static void nan_plane(vob_request *r) { r->clip_plane[3] = NAN; }
static void singular(vob_request *r) { memset(r->viewproj, 0, sizeof r->viewproj); }
static void spacing0(vob_request *r) { r->spacing = 0; }
static void spacing_big(vob_request *r) { r->spacing = VOB_MAX_SPACING + 1; }
static void depth_big(vob_request *r) { r->depth = SCN_MAX_DEPTH + 1; }
static void depth_neg(vob_request *r) { r->depth = -1; }
static void rays_big(vob_request *r) { r->max_rays = VOB_MAX_RAYS + 1; }
static void grid_big(vob_request *r) { r->width = r->height = 4096, r->x1 = r->y1 = 4096, r->spacing = 1; }
static void method_bad(vob_request *r) { r->method = (vob_method)7; }
static void layer_bad(vob_request *r) { r->layer = (vob_layer)9; }

T_TEST(requests_that_may_not_be_traced_are_refused_with_the_reason)
{
    static const bad_case cases[] = {
        { "zero-width window", "empty", zero_width },        { "inverted window", "empty", inverted },
        { "negative corner", "empty", negative },            { "window past the target", "outside", past_target },
        { "no target", "target", no_target },                { "portal out of range", "portal", portal_range },
        { "NaN in the matrix", "not finite", nan_matrix },   { "infinite eye", "not finite", inf_eye },
        { "NaN clip plane", "not finite", nan_plane },       { "singular matrix", "no inverse", singular },
        { "spacing 0", "spacing", spacing0 },                { "spacing too large", "spacing", spacing_big },
        { "depth too large", "depth", depth_big },           { "negative depth", "depth", depth_neg },
        { "cast budget too large", "max_rays", rays_big },   { "grid too large", "grid", grid_big },
        { "unknown method", "method", method_bad },          { "unknown layer", "layer", layer_bad },
    };
    for (size_t i = 0; i < CORE_COUNTOF(cases); i++) {
        vob_request r = concave_request(320, 180, 2);
        cases[i].spoil(&r);
        char err[256] = "";
        int rc = vob_request_check(g.s, &r, err, sizeof err);
        printf("# %s: %s\n", cases[i].what, err);
        T_ASSERT_EQ(rc, CORE_EINVAL);
        T_ASSERT_STR_CONTAINS(err, cases[i].says);
        T_ASSERT_STR_CONTAINS(err, "request 1");
    }
}

T_TEST(the_system_refuses_a_bad_request_and_traces_nothing)
{
    setup();
    vob_system *v = NULL;
    char err[256];
    T_ASSERT_EQ(vob_system_create(g.s, &(vob_system_desc){ .threads = 1 }, &v, err, sizeof err), CORE_OK);
    vob_request r = concave_request(320, 180, 2);
    nan_matrix(&r);
    T_ASSERT_EQ(vob_system_submit(v, &r, &g.pose, err, sizeof err), CORE_EINVAL);
    T_ASSERT_STR_CONTAINS(err, "not finite");
    T_ASSERT_EQ(vob_system_submit(v, &r, &g.pose, NULL, 0), CORE_EINVAL);
    vob_system_drain(v);
    T_ASSERT(vob_system_poll(v) == NULL);
    // A good one afterwards is answered.
    r = concave_request(64, 36, 2);
    r.id = 2;
    T_ASSERT_EQ(vob_system_submit(v, &r, &g.pose, err, sizeof err), CORE_OK);
    vob_system_drain(v);
    vob_result *res = vob_system_poll(v);
    T_ASSERT(res != NULL);
    T_ASSERT_EQ(res->request, 2);
    T_ASSERT(res->index_count > 0);
    vob_result_free(res);
    vob_system_destroy(v);
}

T_TEST(a_paced_system_keeps_to_its_rate)
{
    setup();
    vob_request r = concave_request(160, 90, 2);
    double secs[2];
    uint64_t rays[2];
    for (int paced = 0; paced < 2; paced++) {
        vob_system *v = NULL;
        char err[256];
        // 2 threads sharing 4000 rays a second.
        vob_system_desc d = { .threads = 2, .pace = paced ? 4000 : 0 };
        T_ASSERT_EQ(vob_system_create(g.s, &d, &v, err, sizeof err), CORE_OK);
        uint64_t t0 = core_time_ns();
        T_ASSERT_EQ(vob_system_submit(v, &r, &g.pose, err, sizeof err), CORE_OK);
        vob_system_drain(v);
        secs[paced] = (double)(core_time_ns() - t0) * 1e-9;
        vob_result *res = vob_system_poll(v);
        T_ASSERT(res != NULL);
        rays[paced] = res->rays;
        vob_result_free(res);
        vob_system_destroy(v);
    }
    T_ASSERT_EQ(rays[0], rays[1]);
    printf("# %llu rays: %.3f s unpaced, %.3f s at 4000 rays/s\n", (unsigned long long)rays[0], secs[0], secs[1]);
    // A lower bound: a tile's sleep never comes short, whatever the machine
    // (each thread's share, less one tile's rounding of a millisecond).
    T_ASSERT_LE((double)rays[1] / 4000 - 0.05, secs[1]);
}

T_TEST(a_tight_cast_budget_coarsens_the_request_instead_of_growing_it)
{
    vob_request r = concave_request(480, 270, 2);
    vob_result *free_run = generate(&r);
    r.max_rays = 1; // no refinement at all: the grid's own casts
    vob_result *grid = generate(&r);
    T_ASSERT_EQ(grid->refined_cells, 0);
    // Every cell that asks for refinement (the torn ones, and those whose
    // error asks) is refined without a budget, coarsened with none.
    T_ASSERT_EQ(free_run->coarsened_cells, 0);
    T_ASSERT_EQ(grid->coarsened_cells, free_run->refined_cells);
    T_ASSERT(free_run->refined_cells >= free_run->torn_cells);
    T_ASSERT(free_run->rays > grid->rays * 5 / 4); // refinement matters here
    uint64_t budget = grid->rays + (free_run->rays - grid->rays) / 2;
    r.max_rays = (uint32_t)budget;
    vob_result *tight = generate(&r);
    printf("# casts: %llu free (%u cells refined, %u torn), %llu grid only, %llu with a budget of %llu "
           "(%u refined, %u coarsened)\n",
           (unsigned long long)free_run->rays, free_run->refined_cells, free_run->torn_cells,
           (unsigned long long)grid->rays, (unsigned long long)tight->rays, (unsigned long long)budget,
           tight->refined_cells, tight->coarsened_cells);
    T_ASSERT(tight->coarsened_cells > 0);
    T_ASSERT(tight->refined_cells > 0);
    T_ASSERT_EQ(tight->refined_cells + tight->coarsened_cells, free_run->refined_cells);
    // Estimated at the grid paths' mean cost: within a tenth of the budget.
    T_ASSERT(tight->rays <= budget + budget / 10);
    T_ASSERT(tight->rays > grid->rays);
    // The same cells either way: coarsening leaves no hole.
    T_ASSERT_EQ(tight->cells, free_run->cells);
    T_ASSERT_EQ(tight->torn_cells, free_run->torn_cells);
    vob_result_free(free_run);
    vob_result_free(grid);
    vob_result_free(tight);
}

T_TEST(a_result_that_finds_the_result_queue_full_is_reported_lost)
{
    setup();
    vob_system *v = NULL;
    char err[256];
    T_ASSERT_EQ(vob_system_create(g.s, &(vob_system_desc){ .threads = 1, .queue = 4, .results = 1 }, &v, err,
                                  sizeof err),
                CORE_OK);
    for (uint64_t id = 1; id <= 3; id++) {
        vob_request r = concave_request(64, 36, 2);
        r.id = id;
        T_ASSERT_EQ(vob_system_submit(v, &r, &g.pose, err, sizeof err), CORE_OK);
    }
    vob_system_drain(v); // nobody polled: only the first result had room
    uint64_t lost[8];
    uint32_t n = vob_system_lost(v, lost, 8);
    T_ASSERT_EQ(n, 2);
    T_ASSERT_EQ(lost[0], 2);
    T_ASSERT_EQ(lost[1], 3);
    T_ASSERT_EQ(vob_system_lost(v, lost, 8), 0); // taken once
    T_ASSERT_EQ(vob_system_lost_total(v), 2);
    vob_result *res = vob_system_poll(v);
    T_ASSERT(res != NULL);
    T_ASSERT_EQ(res->request, 1);
    vob_result_free(res);
    T_ASSERT(vob_system_poll(v) == NULL);
    vob_system_destroy(v);
}

/* Traces a request's tiles on this thread and meshes them. */
static vob_tile *trace_all(const vob_ctx *c, const vob_request *r, uint32_t *count)
{
    uint32_t n = vob_tile_count(r);
    vob_tile *tiles = core_malloc((n ? n : 1) * sizeof *tiles);
    for (uint32_t t = 0; t < n; t++) {
        vob_trace_tile(c, r, t, &tiles[t]);
        vob_mesh_tile(c, r, &tiles[t]);
    }
    *count = n;
    return tiles;
}

static void release_all(vob_tile *tiles, uint32_t n)
{
    for (uint32_t t = 0; t < n; t++) vob_tile_release(&tiles[t]);
    core_free(tiles);
}

static uint64_t fnv64(const uint8_t *p, size_t n)
{
    uint64_t h = 1469598103934665603ull;
    for (size_t i = 0; i < n; i++) h = (h ^ p[i]) * 1099511628211ull;
    return h;
}

/* The blob's trailing checksum, made right again after a deliberate edit. */
static void reseal(uint8_t *b, size_t len)
{
    uint64_t h = fnv64(b, len - 8);
    for (int i = 0; i < 8; i++) b[len - 8 + i] = (uint8_t)(h >> (8 * i));
}

T_TEST(a_tile_blob_round_trips_bit_for_bit_and_meshes_the_same)
{
    vob_request r = concave_request(320, 180, 2);
    uint32_t n;
    vob_tile *tiles = trace_all(&g.vc, &r, &n);
    uint32_t with_fine = 0;
    size_t bytes = 0;
    for (uint32_t t = 0; t < n; t++) {
        const vob_tile *a = &tiles[t];
        size_t len = vob_tile_blob_size(a);
        uint8_t *buf = core_malloc(len);
        T_ASSERT_EQ(vob_tile_write(a, buf), len);
        bytes += len;
        vob_tile b;
        char err[256] = "";
        T_ASSERT_EQ(vob_tile_read(g.s, &r, t, buf, len, &b, err, sizeof err), CORE_OK);
        // The hits, bit for bit, and the counts.
        for (uint32_t j = 0; j < a->nj; j++)
            T_ASSERT(!memcmp(&a->hits[j * (VOB_TILE + 1)], &b.hits[j * (VOB_TILE + 1)], a->ni * sizeof *a->hits));
        T_ASSERT_EQ(b.fine_count, a->fine_count);
        for (uint32_t k = 0; k < a->fine_count; k++) {
            T_ASSERT(a->fine[k].a == b.fine[k].a && a->fine[k].b == b.fine[k].b);
            T_ASSERT(!memcmp(&a->fine[k].hit, &b.fine[k].hit, sizeof a->fine[k].hit));
        }
        T_ASSERT_EQ(b.rays, a->rays);
        T_ASSERT_EQ(b.refined, a->refined);
        T_ASSERT_EQ(b.paths, a->paths);
        with_fine += a->fine_count > 0;
        // Meshing the received hits gives the same piece.
        vob_mesh_tile(&g.vc, &r, &b);
        T_ASSERT_EQ(b.vertex_count, a->vertex_count);
        T_ASSERT_EQ(b.index_count, a->index_count);
        T_ASSERT_EQ(b.edge_vertices, a->edge_vertices);
        T_ASSERT(!memcmp(a->vertices, b.vertices, a->vertex_count * sizeof *a->vertices));
        T_ASSERT(!memcmp(a->indices, b.indices, a->index_count * sizeof *a->indices));
        vob_tile_release(&b);
        core_free(buf);
    }
    printf("# %u tiles, %u with refinement rays, %zu blob bytes\n", n, with_fine, bytes);
    T_ASSERT(with_fine > 0); // the refinement part of the format is exercised
    release_all(tiles, n);
}

T_TEST(a_truncated_corrupted_or_foreign_tile_blob_is_refused)
{
    vob_request r = concave_request(320, 180, 2);
    uint32_t n;
    vob_tile *tiles = trace_all(&g.vc, &r, &n);
    uint32_t t = 0;
    while (t < n && !tiles[t].fine_count) t++; // one with refinement rays
    T_ASSERT(t < n);
    size_t len = vob_tile_blob_size(&tiles[t]);
    uint8_t *good = core_malloc(len), *b = core_malloc(len);
    vob_tile_write(&tiles[t], good);
    vob_tile out;
    char err[256];
    // Every truncation.
    for (size_t cut = 0; cut < len; cut += 1 + cut / 16) {
        T_ASSERT_EQ(vob_tile_read(g.s, &r, t, good, cut, &out, err, sizeof err), CORE_EINVAL);
        T_ASSERT(out.fine == NULL && out.vertices == NULL); // nothing kept
    }
    printf("# truncated: %s\n", err);
    // Every single flipped byte.
    uint32_t refused = 0;
    for (size_t k = 0; k < len; k++) {
        memcpy(b, good, len);
        b[k] ^= 0x5a;
        refused += vob_tile_read(g.s, &r, t, b, len, &out, err, sizeof err) == CORE_EINVAL;
    }
    T_ASSERT_EQ(refused, len);
    printf("# corrupted: %s\n", err);
    // Another request's, or another tile's.
    vob_request other = r;
    other.id = 99;
    T_ASSERT_EQ(vob_tile_read(g.s, &other, t, good, len, &out, err, sizeof err), CORE_EINVAL);
    T_ASSERT_STR_CONTAINS(err, "request");
    T_ASSERT_EQ(vob_tile_read(g.s, &r, t + 1, good, len, &out, err, sizeof err), CORE_EINVAL);
    // Sealed anew (a hostile sender computes the checksum too): a receiver
    // triangle outside the scene, a refinement ray out of place.
    memcpy(b, good, len);
    size_t first_hit = len - 8 - (size_t)tiles[t].fine_count * (4 + 116) - (size_t)tiles[t].ni * tiles[t].nj * 116;
    uint32_t bad_tri = g.s->tri_count + 5;
    bool surface = b[first_hit] == VOB_SURFACE;
    for (size_t k = first_hit; !surface && k + 116 <= len; k += 116) {
        first_hit = k;
        surface = b[k] == VOB_SURFACE;
    }
    T_ASSERT(surface);
    memcpy(b + first_hit + 4, &bad_tri, 4);
    reseal(b, len);
    T_ASSERT_EQ(vob_tile_read(g.s, &r, t, b, len, &out, err, sizeof err), CORE_EINVAL);
    printf("# hostile receiver: %s\n", err);
    memcpy(b, good, len);
    size_t fine0 = len - 8 - (size_t)tiles[t].fine_count * (4 + 116);
    b[fine0] = 0, b[fine0 + 1] = 0, b[fine0 + 2] = 0, b[fine0 + 3] = 0; // a lattice position
    reseal(b, len);
    T_ASSERT_EQ(vob_tile_read(g.s, &r, t, b, len, &out, err, sizeof err), CORE_EINVAL);
    printf("# hostile refinement: %s\n", err);
    core_free(good);
    core_free(b);
    release_all(tiles, n);
}

/* Every receiver object whose image covers a 2 x 2 block of pixels (traced
 * at every pixel) holds a lattice ray of the virtual object: nothing that
 * size falls between rays unnoticed. */
T_TEST(no_receiver_two_pixels_wide_falls_between_the_lattice_rays)
{
    vob_request r = concave_request(320, 180, 2);
    uint32_t w = r.width, h = r.height;
    uint32_t *obj = core_malloc((size_t)w * h * sizeof *obj);
    for (uint32_t y = 0; y < h; y++)
        for (uint32_t x = 0; x < w; x++) {
            vob_hit hit;
            vob_trace_ray(&g.vc, &r, (float)x + 0.5f, (float)y + 0.5f, &hit, NULL);
            obj[y * w + x] = hit.status == VOB_SURFACE ? g.s->tri_object[hit.tri] : UINT32_MAX;
        }
    uint8_t *big = core_calloc(g.s->object_count, 1), *seen = core_calloc(g.s->object_count, 1);
    for (uint32_t y = 0; y + 1 < h; y++)
        for (uint32_t x = 0; x + 1 < w; x++) {
            uint32_t o = obj[y * w + x];
            if (o != UINT32_MAX && obj[y * w + x + 1] == o && obj[(y + 1) * w + x] == o && obj[(y + 1) * w + x + 1] == o)
                big[o] = 1;
        }
    uint32_t n;
    vob_tile *tiles = trace_all(&g.vc, &r, &n);
    for (uint32_t t = 0; t < n; t++)
        for (uint32_t k = 0; k < VOB_TILE_RAYS; k++) {
            const vob_hit *hh = &tiles[t].hits[k];
            if (k % (VOB_TILE + 1) < tiles[t].ni && k / (VOB_TILE + 1) < tiles[t].nj && hh->status == VOB_SURFACE)
                seen[g.s->tri_object[hh->tri]] = 1;
        }
    uint32_t objects = 0, small = 0;
    for (uint32_t o = 0; o < g.s->object_count; o++) {
        objects += big[o];
        if (big[o] && !seen[o]) T_FAIL("object %s covers 2x2 pixels but no lattice ray", g.s->objects[o].name);
    }
    // The check has teeth: at spacing 8 some object seen at every pixel is missed.
    r.spacing = 8;
    release_all(tiles, n);
    tiles = trace_all(&g.vc, &r, &n);
    memset(seen, 0, g.s->object_count);
    for (uint32_t t = 0; t < n; t++)
        for (uint32_t k = 0; k < VOB_TILE_RAYS; k++) {
            const vob_hit *hh = &tiles[t].hits[k];
            if (k % (VOB_TILE + 1) < tiles[t].ni && k / (VOB_TILE + 1) < tiles[t].nj && hh->status == VOB_SURFACE)
                seen[g.s->tri_object[hh->tri]] = 1;
        }
    for (uint32_t o = 0; o < g.s->object_count; o++) small += big[o] && !seen[o];
    printf("# %u objects 2x2 pixels or larger in the mirror, all held at spacing 2; %u missed at spacing 8\n", objects,
           small);
    T_ASSERT(objects > 3);
    T_ASSERT(small > 0);
    release_all(tiles, n);
    core_free(big);
    core_free(seen);
    core_free(obj);
}

/* Lit with shadows: the lights of the classified pieces, or shadow rays. */
T_TEST(lights_come_from_the_classification_when_the_request_names_it)
{
    vob_request r = concave_request(320, 180, 2);
    r.lit = r.shadows = true;
    shd_mesh m;
    shd_stats ss;
    T_ASSERT_EQ(shd_compute(g.s, &g.pose, g.rw, 1, &m, &ss), CORE_OK);
    vob_shadow *sh = vob_shadow_create(g.s, &m);
    shd_mesh_free(&m);
    vob_ctx c = g.vc;
    c.shadow = sh;
    vob_result *rays = generate(&r); // no version named: shadow rays
    T_ASSERT(!rays->shadow_pieces);
    r.shadow_version = vob_shadow_version(sh);
    uint32_t n;
    vob_tile *tiles = trace_all(&c, &r, &n);
    vob_result *pieces = vob_assemble(&c, &r, tiles, n);
    T_ASSERT(pieces->shadow_pieces);
    r.shadow_version ^= 1; // a classification the worker does not hold: shadow rays
    vob_result *other = vob_assemble(&c, &r, tiles, 0);
    T_ASSERT(!other->shadow_pieces);
    vob_tile t0;
    vob_trace_tile(&c, &r, 0, &t0);
    T_ASSERT(!t0.shadow_pieces);
    vob_tile_release(&t0);
    // The same lights at the lattice's hits, but for a few near piece edges
    // (lights behind the receiver light nothing either way: shadow rays
    // leave them set, the pieces clear them).
    r.shadow_version ^= 1;
    uint32_t hits = 0, agree = 0;
    for (uint32_t t = 0; t < n; t++) {
        vob_tile tr;
        vob_request rr = r;
        rr.shadow_version = 0;
        vob_trace_tile(&g.vc, &rr, t, &tr);
        for (uint32_t k = 0; k < VOB_TILE_RAYS; k++) {
            if (k % (VOB_TILE + 1) >= tr.ni || k / (VOB_TILE + 1) >= tr.nj || tr.hits[k].status != VOB_SURFACE) continue;
            const vob_hit *hh = &tr.hits[k];
            float nv = glm_vec3_dot((float *)hh->normal, (float *)hh->to_viewer) < 0 ? -1.0f : 1.0f;
            uint64_t front = 0;
            for (uint32_t li = 0; li < g.s->light_count && li < 64; li++) {
                vec3 L;
                glm_vec3_sub((float *)g.s->lights[li].position, (float *)hh->pos, L);
                if (nv * glm_vec3_dot((float *)hh->normal, L) > 0) front |= 1ull << li;
            }
            hits++;
            agree += (hh->lights & front) == (tiles[t].hits[k].lights & front);
        }
        vob_tile_release(&tr);
    }
    printf("# lights: %u of %u lattice hits agree; casts %llu with pieces, %llu with shadow rays\n", agree, hits,
           (unsigned long long)pieces->rays, (unsigned long long)rays->rays);
    T_ASSERT(hits > 1000);
    T_ASSERT(agree >= hits - hits / 100);
    T_ASSERT(pieces->rays * 2 < rays->rays);
    vob_result_free(rays);
    vob_result_free(pieces);
    vob_result_free(other);
    release_all(tiles, n);
    vob_shadow_free(sh);
}

/* The tolerance merges smooth lattice cells: none at 0 (every cell is its
 * own), many at half a pixel, with fewer vertices. */
T_TEST(the_tolerance_merges_cells_and_zero_keeps_the_lattice)
{
    vob_request r = concave_request(320, 180, 2);
    r.tolerance = 0;
    vob_result *fixed = generate(&r);
    r.tolerance = 0.5f;
    vob_result *merged = generate(&r);
    printf("# tolerance 0: %u cells drawn of %u, %u vertices; 0.5: %u cells drawn, %u vertices, %u refined (%u torn)\n",
           fixed->leaves, fixed->cells, fixed->vertex_count, merged->leaves, merged->vertex_count,
           merged->refined_cells, merged->torn_cells);
    T_ASSERT_EQ(fixed->leaves, fixed->cells);
    T_ASSERT_EQ(fixed->refined_cells, fixed->torn_cells); // no refinement by error at 0
    T_ASSERT_EQ(merged->cells, fixed->cells);
    T_ASSERT(merged->leaves < fixed->cells * 9 / 10);
    T_ASSERT(merged->vertex_count < fixed->vertex_count);
    T_ASSERT_EQ(merged->dropped, 0);
    vob_result_free(fixed);
    vob_result_free(merged);
}

static void teardown(void)
{
    core_free(g.tri_portal);
    ray_world_destroy(g.rw);
    scn_pose_deinit(&g.pose);
    scn_destroy(g.s);
}

int main(int argc, char **argv)
{
    int rc = t_main(argc, argv);
    teardown();
    return rc;
}

T_TEST(a_mesh_past_65536_vertices_is_drawn_in_chunks_in_the_tiles_order)
{
    // The concave mirror at 1920x1080 (default lattice and tolerance):
    // past one chunk's vertices, so 16-bit indices need several.
    vob_request r = concave_request(1920, 1080, 2);
    r.tolerance = 0;
    uint32_t n = vob_tile_count(&r);
    vob_tile *tiles = core_malloc(n * sizeof *tiles);
    for (uint32_t t = 0; t < n; t++) {
        vob_trace_tile(&g.vc, &r, t, &tiles[t]);
        vob_mesh_tile(&g.vc, &r, &tiles[t]);
    }
    vob_result *res = vob_assemble(&g.vc, &r, tiles, n);
    printf("# %u vertices in %u chunks, %u indices\n", res->vertex_count, res->chunk_count, res->index_count);
    T_ASSERT(res->vertex_count > VOB_CHUNK_VERTICES && res->chunk_count >= 2);
    // The chunks' vertex blocks follow each other and each fits 16 bits;
    // their index ranges follow each other and cover the index list.
    uint32_t next_vertex = 0, next_index = 0;
    for (uint32_t k = 0; k < res->chunk_count; k++) {
        const vob_chunk *ch = &res->chunks[k];
        uint32_t end = k + 1 < res->chunk_count ? res->chunks[k + 1].base_vertex : res->vertex_count;
        T_ASSERT_EQ(ch->base_vertex, next_vertex);
        T_ASSERT(end > ch->base_vertex && end - ch->base_vertex <= VOB_CHUNK_VERTICES);
        T_ASSERT_EQ(ch->first_index, next_index);
        T_ASSERT(ch->base_count % 3 == 0 && ch->over_count % 3 == 0);
        for (uint32_t i = 0; i < ch->base_count + ch->over_count; i++)
            T_ASSERT(ch->base_vertex + res->indices[ch->first_index + i] < end);
        next_vertex = end;
        next_index = ch->first_index + ch->base_count + ch->over_count;
    }
    T_ASSERT_EQ(next_index, res->index_count);
    // Drawn in order (every chunk's base part, then every over part), the
    // triangles' vertices are the tiles' own, tile by tile, base then over.
    const vob_vertex **want = core_malloc(res->index_count * sizeof *want);
    size_t nw = 0;
    for (int part = 0; part < 2; part++)
        for (uint32_t t = 0; t < n; t++) {
            uint32_t from = part ? tiles[t].over_first : 0, to = part ? tiles[t].index_count : tiles[t].over_first;
            for (uint32_t i = from; i < to; i++) want[nw++] = &tiles[t].vertices[tiles[t].indices[i]];
        }
    T_ASSERT_EQ(nw, res->index_count);
    size_t at = 0, differ = 0;
    for (int part = 0; part < 2; part++)
        for (uint32_t k = 0; k < res->chunk_count; k++) {
            const vob_chunk *ch = &res->chunks[k];
            uint32_t from = ch->first_index + (part ? ch->base_count : 0), count = part ? ch->over_count : ch->base_count;
            for (uint32_t i = 0; i < count; i++)
                differ += memcmp(&res->vertices[ch->base_vertex + res->indices[from + i]], want[at++], sizeof(vob_vertex)) != 0;
        }
    T_ASSERT_EQ(differ, 0);
    core_free(want);
    vob_result_free(res);
    for (uint32_t t = 0; t < n; t++) vob_tile_release(&tiles[t]);
    core_free(tiles);
}
