/* The worker system's tile protocol under concurrency, without a GPU: a
 * fake cluster client on a thread of its own claims tiles of the request
 * being traced (vob_system_take_tile), traces them with a ray world of its
 * own, as a worker PC does (vob_trace_tile, vob_tile_write), and hands the
 * blobs back (vob_system_put_tile) while the system's own threads trace
 * the rest; it also gives tiles back untraced, puts a tile twice and for a
 * request that has finished, sends wrong blobs that a spot check finds, and
 * goes away mid-request under remote_only. Every result must be byte for
 * byte (vertices, indices, chunks) the request traced here alone, and the
 * counts must say every tile was traced exactly once where it should be.
 * Twenty requests a case, to give ThreadSanitizer (the build-tsan/ tree of
 * ./dev.sh test) interleavings. Also: a second request handed out while
 * the first one's tiles are all out, and a window traced before handing
 * its dearest tile out first. The funhouse's concave mirror from its
 * `concave` camera is the request: a fold runs through it, so tiles refine. */
#include <stdatomic.h>
#include <stdio.h>
#include <threads.h>

#include "core.h"
#include "core_math.h"
#include "lvl.h"
#include "ray.h"
#include "t.h"
#include "vob.h"

#define REQUESTS 20

static struct {
    scn_scene *s;
    ray_world *rw;
    scn_pose pose;
    uint32_t *tri_portal;
    vob_ctx vc;
    uint32_t concave;
    scn_view view;
    vob_request req[REQUESTS];    /* the requests of every case (ids set per case) */
    vob_result *local[REQUESTS];  /* each traced on this thread alone */
    uint64_t tiles;               /* the requests' tiles in all */
} g;

/* Request i: the concave mirror over a 160 x 90 target, the camera moved i cm sideways. */
static vob_request concave_request(uint32_t i)
{
    const uint32_t w = 160, h = 90;
    float eye[3], at[3];
    for (int k = 0; k < 3; k++) eye[k] = g.view.eye[k], at[k] = g.view.at[k];
    eye[0] += 0.01f * (float)i;
    at[0] += 0.01f * (float)i;
    mat4 proj, view, vp;
    core_perspective(g.view.fov_deg, (float)w / (float)h, CORE_NEAR, CORE_FAR, proj);
    core_look_at(eye, at, g.view.up, view);
    glm_mat4_mul(proj, view, vp);
    vob_request r = { .id = 1, .window = 1, .scene_hash = g.s->content_hash, .portal = g.concave,
                      .x0 = 0, .y0 = 0, .x1 = (int32_t)w, .y1 = (int32_t)h, .width = w, .height = h,
                      .spacing = 2, .tolerance = 0.5f, .depth = g.s->max_depth, .method = VOB_MIRAGE };
    memcpy(r.eye, eye, sizeof r.eye);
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

static void setup(void)
{
    if (g.s) return;
    char path[SCN_PATH_MAX], err[1024];
    T_ASSERT_EQ(lvl_resolve("funhouse", path, sizeof path, err, sizeof err), CORE_OK);
    T_ASSERT_EQ(lvl_load(path, &g.s, err, sizeof err), CORE_OK);
    T_ASSERT_EQ(ray_world_create(g.s, 1, &g.rw, err, sizeof err), CORE_OK);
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
    for (uint32_t i = 0; i < REQUESTS; i++) {
        g.req[i] = concave_request(i);
        T_ASSERT_EQ(vob_request_check(g.s, &g.req[i], err, sizeof err), CORE_OK);
        g.local[i] = generate(&g.req[i]);
        T_ASSERT(g.local[i]->index_count > 0);
        T_ASSERT(g.local[i]->refined_cells > 0); // the fold: tiles with refinement rays in their blobs
        g.tiles += vob_tile_count(&g.req[i]);
    }
}

/* Whether res is the local result of request i, byte for byte. */
static bool same_mesh(const vob_result *res, uint32_t i)
{
    const vob_result *l = g.local[i];
    if (res->vertex_count != l->vertex_count || res->index_count != l->index_count ||
        res->chunk_count != l->chunk_count) {
        printf("# request %u: %u vertices, %u indices, %u chunks; traced here alone %u, %u, %u\n", i,
               res->vertex_count, res->index_count, res->chunk_count, l->vertex_count, l->index_count,
               l->chunk_count);
        return false;
    }
    bool same = memcmp(res->vertices, l->vertices, sizeof *l->vertices * l->vertex_count) == 0 &&
                memcmp(res->indices, l->indices, sizeof *l->indices * l->index_count) == 0 &&
                memcmp(res->chunks, l->chunks, sizeof *l->chunks * l->chunk_count) == 0;
    if (!same) printf("# request %u: the mesh's bytes differ from the one traced here alone\n", i);
    return same;
}

/* ---- the fake cluster client ----------------------------------------------------------- */
typedef enum behaviour {
    HONEST,                       /* traces every tile it takes and puts it back */
    RETURNS,                      /* gives every third tile back untraced */
    REPEATS,                      /* puts every tile twice, and the previous request's last one again */
    WRONG,                        /* traces from an eye 1 mm off; puts them spot-checked (one before unchecked) */
    LEAVES,                       /* goes away (set_remote(0)) mid-request, every other request */
} behaviour;

typedef struct client {
    vob_system *v;
    behaviour how;
    uint32_t source;
    ray_world *rw;                /* a worker PC's own world, posed by the tiles it takes */
    scn_pose pose;
    vob_ctx ctx;
    float *matrices;
    thrd_t thread;
    mtx_t mtx;
    cnd_t cnd;
    bool wake, stop;              /* under mtx */
    atomic_bool gone;             /* LEAVES: left, until the test brings it back */
    uint32_t seq;                 /* tiles it has answered or given back (its thread's) */
    atomic_uint_fast64_t woken, taken, put, returned, stale_puts, wrong_spot_puts, left;
    atomic_uint_fast64_t wrong_requests; /* requests it put a wrong, spot-checked blob for */
    atomic_uint_fast64_t mismatches, mismatch_other; /* the mismatch listener's calls; of another source */
    uint64_t last_request, wrong_request;
    uint32_t last_index;
    uint8_t *last_blob;
    size_t last_len;
} client;

/* The system's listeners (its lock held): they only signal. */
static void wake_client(void *user)
{
    client *c = user;
    atomic_fetch_add(&c->woken, 1);
    mtx_lock(&c->mtx);
    c->wake = true;
    cnd_signal(&c->cnd);
    mtx_unlock(&c->mtx);
}

static void on_mismatch(void *user, uint32_t source)
{
    client *c = user;
    atomic_fetch_add(&c->mismatches, 1);
    if (source != c->source) atomic_fetch_add(&c->mismatch_other, 1);
}

typedef struct traced {
    vob_remote_tile t;
    uint8_t *blob;
    size_t len;
    bool wrong;                   /* differs from the tile traced from the request's own eye */
} traced;

/* Traces a claimed tile into a blob, as net/worker/wrk.c does. */
static void trace_remote(client *c, traced *x)
{
    vob_remote_tile *t = &x->t;
    if (t->pose_version != c->pose.version) {
        memcpy(c->pose.matrix, t->matrices, sizeof(float) * 16 * t->mover_count);
        c->pose.version = t->pose_version;
        c->pose.time = t->pose_time;
        ray_world_set_pose(c->rw, &c->pose);
    }
    vob_request req = t->req;
    vob_tile tile;
    vob_trace_tile(&c->ctx, &req, t->index, &tile);
    x->len = vob_tile_blob_size(&tile);
    x->blob = core_malloc(x->len);
    vob_tile_write(&tile, x->blob);
    vob_tile_release(&tile);
    x->wrong = false;
    if (c->how == WRONG) {
        req.eye[0] += 1e-3f; // well-formed, and wrong (MIRAGE_WORKER_FAULT=wrong)
        vob_trace_tile(&c->ctx, &req, t->index, &tile);
        size_t n = vob_tile_blob_size(&tile);
        uint8_t *bad = core_malloc(n);
        vob_tile_write(&tile, bad);
        vob_tile_release(&tile);
        x->wrong = n != x->len || memcmp(bad, x->blob, n) != 0;
        core_free(x->blob);
        x->blob = bad, x->len = n;
    }
}

static void put(client *c, traced *x, bool spot)
{
    vob_system_put_tile(c->v, x->t.req.id, x->t.index, x->blob, x->len, c->source, spot);
    atomic_fetch_add(&c->put, 1);
    if (c->how == REPEATS) {
        vob_system_put_tile(c->v, x->t.req.id, x->t.index, x->blob, x->len, c->source, spot); // dropped
        atomic_fetch_add(&c->stale_puts, 1);
    }
}

/* Takes what there is to take, in batches of two (a worker's window), and
 * answers it the client's way. */
static void serve(client *c)
{
    traced batch[2];
    while (!atomic_load(&c->gone)) {
        uint32_t n = 0;
        while (n < 2) {
            batch[n].t = (vob_remote_tile){ .matrices = c->matrices + 16 * (size_t)n * c->pose.mover_count };
            if (!vob_system_take_tile(c->v, c->source, &batch[n].t)) break;
            n++;
        }
        if (n == 0) break;
        atomic_fetch_add(&c->taken, n);
        uint64_t id = batch[0].t.req.id;
        if (c->how == REPEATS && c->last_blob && c->last_request != id) {
            // The previous request is over: its tile is dropped, as is one out of range.
            vob_system_put_tile(c->v, c->last_request, c->last_index, c->last_blob, c->last_len, c->source, false);
            vob_system_put_tile(c->v, id, 1u << 30, c->last_blob, c->last_len, c->source, false);
            atomic_fetch_add(&c->stale_puts, 2);
        }
        if (c->how == LEAVES && id % 2 == 1) {
            // Gone with its tiles in flight: they go back, then no worker is
            // left (net_client.c's on_conn_closed: give_back, publish).
            atomic_store(&c->gone, true);
            for (uint32_t i = 0; i < n; i++) vob_system_return_tile(c->v, id, batch[i].t.index);
            atomic_fetch_add(&c->returned, n);
            vob_system_set_remote(c->v, 0);
            atomic_fetch_add(&c->left, 1);
            return;
        }
        for (uint32_t i = 0; i < n; i++) {
            if (c->how == RETURNS && c->seq++ % 3 == 0) {
                vob_system_return_tile(c->v, batch[i].t.req.id, batch[i].t.index);
                atomic_fetch_add(&c->returned, 1);
                batch[i].blob = NULL;
                continue;
            }
            trace_remote(c, &batch[i]);
        }
        for (uint32_t i = 0; i < n; i++) {
            traced *x = &batch[i];
            if (!x->blob) continue;
            if (c->how == WRONG) {
                // Unchecked only when a wrong, checked one of the same request
                // follows: the check must then take this one back too.
                bool spot = !(i == 0 && n == 2 && batch[1].wrong);
                put(c, x, spot);
                if (x->wrong && spot) {
                    atomic_fetch_add(&c->wrong_spot_puts, 1);
                    if (c->wrong_request != x->t.req.id) atomic_fetch_add(&c->wrong_requests, 1);
                    c->wrong_request = x->t.req.id;
                }
            } else {
                put(c, x, false);
            }
            core_free(c->last_blob);
            c->last_blob = x->blob, c->last_len = x->len;
            c->last_request = x->t.req.id, c->last_index = x->t.index;
        }
    }
}

static int client_main(void *arg)
{
    client *c = arg;
    ray_thread_init();
    for (;;) {
        mtx_lock(&c->mtx);
        // The listener wakes it when tiles become claimable; a tile given
        // back is claimable without a call, so it looks every millisecond too.
        struct timespec until;
        timespec_get(&until, TIME_UTC);
        until.tv_nsec += 1000000;
        if (until.tv_nsec >= 1000000000) until.tv_sec++, until.tv_nsec -= 1000000000;
        while (!c->wake && !c->stop)
            if (cnd_timedwait(&c->cnd, &c->mtx, &until) == thrd_timedout) break;
        bool stop = c->stop;
        c->wake = false;
        mtx_unlock(&c->mtx);
        if (stop) break;
        serve(c);
    }
    return 0;
}

static void client_start(client *c, vob_system *v, behaviour how)
{
    char err[256];
    memset(c, 0, sizeof *c);
    c->v = v;
    c->how = how;
    c->source = 3; // any worker number of a cluster
    T_ASSERT_EQ(ray_world_create(g.s, 1, &c->rw, err, sizeof err), CORE_OK);
    scn_pose_init(&c->pose, g.s);
    c->pose.version = 0; // posed by its first tile, whatever its version
    c->ctx = (vob_ctx){ .scene = g.s, .rays = c->rw, .pose = &c->pose, .tri_portal = g.tri_portal };
    c->matrices = core_calloc(2 * (size_t)(g.s->mover_count ? g.s->mover_count : 1), sizeof(float) * 16);
    mtx_init(&c->mtx, mtx_plain);
    cnd_init(&c->cnd);
    vob_system_set_listener(v, wake_client, c);
    vob_system_set_mismatch_listener(v, on_mismatch, c);
    T_ASSERT_EQ(thrd_create(&c->thread, client_main, c), thrd_success);
}

static void client_stop(client *c)
{
    // Once set_listener(NULL) returns no call runs: the client may go.
    vob_system_set_listener(c->v, NULL, NULL);
    vob_system_set_mismatch_listener(c->v, NULL, NULL);
    mtx_lock(&c->mtx);
    c->stop = true;
    cnd_signal(&c->cnd);
    mtx_unlock(&c->mtx);
    thrd_join(c->thread, NULL);
    core_free(c->last_blob);
    core_free(c->matrices);
    scn_pose_deinit(&c->pose);
    ray_world_destroy(c->rw);
    mtx_destroy(&c->mtx);
    cnd_destroy(&c->cnd);
}

static void submit(vob_system *v, vob_request r)
{
    char err[256];
    int rc;
    // A worker or the client holding the lock this instant makes it EAGAIN.
    while ((rc = vob_system_submit(v, &r, &g.pose, err, sizeof err)) == CORE_EAGAIN) core_sleep_ms(1);
    T_ASSERT_EQ(rc, CORE_OK);
}

/* Takes the results of requests first..first + n - 1 (ids base + i) and
 * checks each against the local one; returns how many matched. */
static uint32_t check_results(vob_system *v, uint64_t base, uint32_t first, uint32_t n)
{
    uint32_t matched = 0, got = 0;
    bool seen[REQUESTS] = { 0 };
    vob_result *res;
    while ((res = vob_system_poll(v)) != NULL) {
        got++;
        uint64_t i = res->request - base;
        T_ASSERT(res->request >= base && i >= first && i < first + n && !seen[i]);
        seen[i] = true;
        matched += same_mesh(res, (uint32_t)i);
        vob_result_free(res);
    }
    T_ASSERT_EQ(got, n);
    return matched;
}

/* All twenty requests submitted at once, traced by two local threads and
 * the client; returns the system's counts. */
static vob_system_counts run_batch(behaviour how, uint64_t base, client *c, bool remote_only)
{
    setup();
    vob_system *v = NULL;
    char err[256];
    T_ASSERT_EQ(vob_system_create(g.s, &(vob_system_desc){ .threads = 2, .queue = REQUESTS, .remote_only = remote_only },
                                  &v, err, sizeof err),
                CORE_OK);
    client_start(c, v, how);
    vob_system_set_remote(v, 1);
    for (uint32_t i = 0; i < REQUESTS; i++) {
        vob_request r = g.req[i];
        r.id = base + i;
        submit(v, r);
    }
    vob_system_drain(v);
    vob_system_counts counts = vob_system_get_counts(v);
    vob_system_set_remote(v, 0);
    client_stop(c);
    T_ASSERT_EQ(check_results(v, base, 0, REQUESTS), REQUESTS);
    T_ASSERT(vob_system_poll(v) == NULL);
    T_ASSERT_EQ(vob_system_lost_total(v), 0);
    vob_system_destroy(v);
    printf("# %llu tiles: %llu traced by the system's threads, the client took %llu, put %llu, gave back %llu "
           "(woken %llu times)\n",
           (unsigned long long)g.tiles, (unsigned long long)counts.local_tiles, (unsigned long long)c->taken,
           (unsigned long long)c->put, (unsigned long long)c->returned, (unsigned long long)c->woken);
    return counts;
}

T_TEST(tiles_traced_by_a_client_thread_assemble_to_the_local_result)
{
    client c;
    vob_system_counts n = run_batch(HONEST, 1000, &c, false);
    // Both sides traced, and every tile exactly once: the client's or the system's.
    T_ASSERT(c.put > 0);
    T_ASSERT(n.local_tiles > 0);
    T_ASSERT_EQ(c.put, c.taken);
    T_ASSERT_EQ(n.local_tiles + c.put, g.tiles);
    T_ASSERT_EQ(n.refused_blobs, 0);
    T_ASSERT_EQ(n.spot_checks, 0);
    T_ASSERT(c.woken > 0); // the listener heard of new requests
}

T_TEST(tiles_the_client_gives_back_are_traced_by_the_system)
{
    client c;
    vob_system_counts n = run_batch(RETURNS, 2000, &c, false);
    T_ASSERT(c.returned > 0);
    T_ASSERT(c.put > 0);
    T_ASSERT_EQ(c.put + c.returned, c.taken);
    T_ASSERT_EQ(n.local_tiles + c.put, g.tiles);
    T_ASSERT_EQ(n.refused_blobs, 0);
}

T_TEST(a_tile_put_twice_or_for_a_finished_request_is_dropped)
{
    client c;
    vob_system_counts n = run_batch(REPEATS, 3000, &c, false);
    T_ASSERT(c.put > 0);
    T_ASSERT(c.stale_puts > c.put); // each put repeated, and stale ones at request changes
    // Had a repeat counted, a request would have ended with a tile missing
    // (and its mesh differed) or this sum exceeded the tiles.
    T_ASSERT_EQ(n.local_tiles + c.put, g.tiles);
    T_ASSERT_EQ(n.refused_blobs, 0);
}

T_TEST(a_wrong_blob_fails_its_spot_check_and_the_result_is_still_local)
{
    client c;
    vob_system_counts n = run_batch(WRONG, 4000, &c, false);
    printf("# %llu wrong spot-checked puts in %llu requests, %llu mismatches heard, %llu spot checks\n",
           (unsigned long long)c.wrong_spot_puts, (unsigned long long)c.wrong_requests,
           (unsigned long long)c.mismatches, (unsigned long long)n.spot_checks);
    T_ASSERT(c.wrong_requests > 0);
    T_ASSERT_EQ(c.mismatch_other, 0);
    // At least one mismatch in each request it sent a wrong checked blob
    // for (two read at once may both be heard), never more than those blobs.
    T_ASSERT(c.mismatches >= c.wrong_requests);
    T_ASSERT(c.mismatches <= c.wrong_spot_puts);
    T_ASSERT_EQ(n.spot_check_failures, c.mismatches);
    T_ASSERT(n.spot_checks >= n.spot_check_failures);
    T_ASSERT_EQ(n.refused_blobs, 0);
}

T_TEST(remote_only_threads_finish_a_request_the_client_left)
{
    setup();
    vob_system *v = NULL;
    char err[256];
    T_ASSERT_EQ(vob_system_create(g.s, &(vob_system_desc){ .threads = 2, .remote_only = true }, &v, err, sizeof err),
                CORE_OK);
    client c;
    client_start(&c, v, LEAVES);
    uint64_t base = 5000, stayed_local = 0, left_local = 0;
    uint32_t matched = 0;
    for (uint32_t i = 0; i < REQUESTS; i++) {
        uint64_t before = vob_system_get_counts(v).local_tiles;
        atomic_store(&c.gone, false); // back (or still there) before each request
        vob_system_set_remote(v, 1);
        vob_request r = g.req[i];
        r.id = base + i;
        submit(v, r);
        vob_system_drain(v); // returns only when every tile was traced, by someone
        uint64_t local = vob_system_get_counts(v).local_tiles - before;
        if (r.id % 2 == 1) left_local += local;
        else stayed_local += local;
        matched += check_results(v, base, i, 1);
    }
    client_stop(&c);
    vob_system_destroy(v);
    printf("# the client left %llu times; the system's threads traced %llu tiles after it left, %llu while it "
           "stayed\n",
           (unsigned long long)c.left, (unsigned long long)left_local, (unsigned long long)stayed_local);
    T_ASSERT_EQ(matched, REQUESTS);
    T_ASSERT_EQ(c.left, REQUESTS / 2);
    // While a worker is connected, remote_only's threads trace nothing; once
    // it has gone, at least the tiles it gave back.
    T_ASSERT_EQ(stayed_local, 0);
    T_ASSERT(left_local >= c.returned);
    T_ASSERT(c.returned > 0);
}

/* Traces a claimed tile on this thread (the test's own world: the pose is
 * the level's) and puts it back for source 1. */
static void answer(vob_system *v, const vob_remote_tile *t)
{
    vob_tile tile;
    vob_trace_tile(&g.vc, &t->req, t->index, &tile);
    size_t n = vob_tile_blob_size(&tile);
    uint8_t *blob = core_malloc(n);
    vob_tile_write(&tile, blob);
    vob_system_put_tile(v, t->req.id, t->index, blob, n, 1, false);
    core_free(blob);
    vob_tile_release(&tile);
}

T_TEST(the_next_request_is_handed_out_while_the_last_ones_tiles_are_out_and_dearest_first)
{
    setup();
    vob_system *v = NULL;
    char err[256];
    // remote_only with a worker connected: the system's thread traces no
    // tile, this thread is the worker.
    T_ASSERT_EQ(vob_system_create(g.s, &(vob_system_desc){ .threads = 1, .remote_only = true }, &v, err, sizeof err),
                CORE_OK);
    vob_system_set_remote(v, 1);
    float m[16 * 4];
    for (int round = 0; round < 2; round++) {
        vob_request a = g.req[0], b = g.req[1];
        a.id = 10 * (uint64_t)round + 1, b.id = a.id + 1;
        b.window = 2; // another window, as a step's requests are
        submit(v, a); // retried while the system's thread holds the lock (TSan's CI run met it)
        submit(v, b);
        uint32_t na = vob_tile_count(&a), nb = vob_tile_count(&b), got_a = 0, got_b = 0;
        vob_remote_tile *t = core_calloc(na + nb, sizeof *t);
        uint32_t max_cost = 0, first_cost = 0;
        // Every tile of a, then (a's all out, none answered) b's are handed out too.
        for (uint64_t end = core_time_ns() + 10000000000ull; got_a + got_b < na + nb && core_time_ns() < end;) {
            vob_remote_tile *x = &t[got_a + got_b];
            x->matrices = m;
            if (!vob_system_take_tile(v, 1, x)) {
                core_sleep_ms(1); // b is taken up by the system's thread
                continue;
            }
            if (x->req.id == a.id) {
                T_ASSERT_EQ(got_b, 0); // a's first: the oldest
                if (got_a == 0) first_cost = x->cost;
                max_cost = CORE_MAX(max_cost, x->cost);
                got_a++;
            } else {
                T_ASSERT_EQ(x->req.id, b.id);
                T_ASSERT_EQ(x->oldest, a.id); // a is still traced: nothing older to cancel
                got_b++;
            }
        }
        T_ASSERT_EQ(got_a, na);
        T_ASSERT_EQ(got_b, nb);
        if (round == 1) {
            // a's window was traced before: its dearest tile first.
            T_ASSERT(max_cost > 0);
            T_ASSERT_EQ(first_cost, max_cost);
        }
        for (uint32_t i = 0; i < na + nb; i++) answer(v, &t[i]);
        core_free(t);
        vob_system_drain(v);
        for (int k = 0; k < 2; k++) {
            vob_result *res = vob_system_poll(v);
            T_ASSERT(res != NULL);
            T_ASSERT(same_mesh(res, res->request == a.id ? 0 : 1));
            vob_result_free(res);
        }
    }
    vob_system_destroy(v);
}

T_TEST(the_tail_rule_leaves_a_requests_last_tiles_to_the_fastest)
{
    // A worker of 1000 rays/s, idle, beside one of 4000 rays/s holding 2000 rays.
    vob_load slow = { 1000, 0 }, fast = { 4000, 2000 };
    // Plenty left: the cluster is through 50000 + 2000 rays in 10.4 s, the
    // slow one through a 1000-ray tile in 1 s: it takes it.
    T_ASSERT(vob_tail_take(slow, 1000, 50000, &fast, 1));
    // The last 1000 rays: the cluster is through them in 0.6 s, the fast
    // one through its backlog and that tile in 0.75 s; the slow one would
    // take 1 s: it leaves the tile to the fast one.
    T_ASSERT(!vob_tail_take(slow, 1000, 1000, &fast, 1));
    // The fast one takes it, and the slow one takes a cheap last tile (0.1 s).
    T_ASSERT(vob_tail_take(fast, 1000, 1000, &slow, 1));
    T_ASSERT(vob_tail_take(slow, 100, 100, &fast, 1));
    // Not measured: it takes; others not measured count for nothing.
    T_ASSERT(vob_tail_take((vob_load){ 0, 0 }, 1000, 1000, &fast, 1));
    vob_load unknown = { 0, 5000 };
    T_ASSERT(vob_tail_take(slow, 1000, 1000, &unknown, 1));
}

int main(int argc, char **argv) { return t_main(argc, argv); }
