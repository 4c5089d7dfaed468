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
                      .spacing = spacing, .depth = g.s->max_depth, .method = VOB_MIRAGE };
    memcpy(r.eye, g.view.eye, sizeof r.eye);
    memcpy(r.viewproj, vp, sizeof r.viewproj);
    return r;
}

/* Traces and assembles a request on this thread. */
static vob_result *generate(const vob_request *r)
{
    uint32_t n = vob_tile_count(r);
    vob_tile *tiles = core_malloc((n ? n : 1) * sizeof *tiles);
    for (uint32_t t = 0; t < n; t++) vob_trace_tile(&g.vc, r, t, &tiles[t]);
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

T_TEST(a_tight_cast_budget_coarsens_the_request_instead_of_growing_it)
{
    vob_request r = concave_request(480, 270, 2);
    vob_result *free_run = generate(&r);
    r.max_rays = 1; // no refinement at all: the grid's own casts
    vob_result *grid = generate(&r);
    T_ASSERT_EQ(grid->refined_cells, 0);
    T_ASSERT_EQ(grid->coarsened_cells, grid->torn_cells);
    T_ASSERT(free_run->rays > grid->rays * 5 / 4); // refinement matters here
    uint64_t budget = grid->rays + (free_run->rays - grid->rays) / 2;
    r.max_rays = (uint32_t)budget;
    vob_result *tight = generate(&r);
    printf("# casts: %llu free (%u of %u torn cells refined), %llu grid only, %llu with a budget of %llu "
           "(%u refined, %u coarsened)\n",
           (unsigned long long)free_run->rays, free_run->refined_cells, free_run->torn_cells,
           (unsigned long long)grid->rays, (unsigned long long)tight->rays, (unsigned long long)budget,
           tight->refined_cells, tight->coarsened_cells);
    T_ASSERT_EQ(free_run->coarsened_cells, 0);
    T_ASSERT_EQ(free_run->refined_cells, free_run->torn_cells);
    T_ASSERT(tight->coarsened_cells > 0);
    T_ASSERT(tight->refined_cells > 0);
    T_ASSERT_EQ(tight->refined_cells + tight->coarsened_cells, tight->torn_cells);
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
