/* app_shadow: keeps a world's lit and shadow polygons current (PAPER §1.3).
 *
 * Lights are static; what changes a shadow is a mover. So the world's
 * geometry is classified once, and again whenever the movers' pose changes
 * (only the triangles a moved mover can touch: shd_update):
 *  - sync (mirage render): at once, before the frame is drawn, so frames are
 *    deterministic;
 *  - background (the walkthrough): on a thread of its own with its own ray
 *    world. The render thread posts the latest pose and picks up a finished
 *    geometry with try-locks only, so it never waits; until the first
 *    classification lands the world is drawn without shadows, and after a
 *    mover moves its old shadows stay until the new ones land. After the
 *    first classification the thread runs at background priority
 *    (core_thread_background): frames come first, shadows catch up.
 */
#include <stdio.h>
#include <string.h>
#include <threads.h>

#include "app.h"
#include "core.h"
#include "ray.h"
#include "shd.h"

struct app_shadows {
    rdr_world *world;
    const scn_scene *scene;
    ray_world *rays;
    shd_state *state;            /* pieces kept between classifications (one thread at a time) */
    uint32_t threads;
    bool background;
    uint64_t done_version;       /* the pose last classified (sync), or last posted (background) */
    app_shadow_stats stats;
    /* background */
    thrd_t thread;
    mtx_t lock;
    cnd_t wake;
    bool running, quit;
    scn_pose posted;             /* the latest pose the render thread posted */
    bool posted_new;
    rdr_geometry *ready;         /* finished, not yet handed to the world */
    app_shadow_stats ready_stats;
};

static void pose_copy(scn_pose *dst, const scn_pose *src)
{
    dst->time = src->time;
    dst->version = src->version;
    memcpy(dst->matrix, src->matrix, (size_t)src->mover_count * sizeof *src->matrix);
}

/* Classifies the scene at pose: a geometry for the world, or NULL. */
static rdr_geometry *classify(app_shadows *a, ray_world *rays, const scn_pose *pose, uint32_t threads,
                              app_shadow_stats *st)
{
    uint64_t t0 = core_time_ns();
    ray_world_set_pose(rays, pose);
    shd_mesh m;
    shd_stats ss;
    if (shd_update(a->state, pose, rays, threads, &m, &ss) != CORE_OK) return NULL;
    rdr_geometry *g = rdr_geometry_build(a->scene, &m);
    st->triangles = m.tri_count;
    shd_mesh_free(&m);
    st->split = ss.split;
    st->capped = ss.capped;
    st->reclassified = ss.reclassified;
    st->rays = ss.rays;
    st->classify_ms = ss.ms;
    st->total_ms = (double)(core_time_ns() - t0) * 1e-6;
    st->pose_version = pose->version;
    st->classifications++;
    return g;
}

static int worker(void *arg)
{
    app_shadows *a = arg;
    ray_thread_init();
    scn_pose pose;
    scn_pose_init(&pose, a->scene);
    mtx_lock(&a->lock);
    for (;;) {
        while (!a->quit && !a->posted_new) cnd_wait(&a->wake, &a->lock);
        if (a->quit) break;
        pose_copy(&pose, &a->posted);
        a->posted_new = false;
        app_shadow_stats st = a->ready_stats;
        mtx_unlock(&a->lock);
        // The first classification on every thread asked for, updates on this one.
        rdr_geometry *g = classify(a, a->rays, &pose, st.classifications ? 1 : a->threads, &st);
        mtx_lock(&a->lock);
        if (g) {
            rdr_geometry_free(a->ready); // superseded before the render thread took it
            a->ready = g;
            a->ready_stats = st;
            // The first shadows come as fast as they can; updates after a
            // mover moved take the CPU time frames leave (on a machine whose
            // cores also rasterise, frames would otherwise share them).
            if (st.classifications == 1) core_thread_background();
        }
    }
    mtx_unlock(&a->lock);
    scn_pose_deinit(&pose);
    return 0;
}

app_shadows *app_shadows_start(rdr_world *w, const scn_scene *s, uint32_t threads, bool background)
{
    char err[512];
    app_shadows *a = core_calloc(1, sizeof *a);
    a->world = w;
    a->scene = s;
    a->threads = threads ? threads : 1;
    a->background = background;
    if (ray_world_create(s, 0, &a->rays, err, sizeof err)) {
        fprintf(stderr, "%s: %s\n", s->path, err);
        core_free(a);
        return NULL;
    }
    a->state = shd_state_create(s);
    if (background) {
        scn_pose_init(&a->posted, s);
        if (mtx_init(&a->lock, mtx_plain) != thrd_success || cnd_init(&a->wake) != thrd_success ||
            thrd_create(&a->thread, worker, a) != thrd_success) {
            fprintf(stderr, "%s: cannot start the shadow thread\n", s->path);
            ray_world_destroy(a->rays);
            shd_state_destroy(a->state);
            scn_pose_deinit(&a->posted);
            core_free(a);
            return NULL;
        }
        a->running = true;
    }
    return a;
}

void app_shadows_update(app_shadows *a, const scn_pose *pose)
{
    if (!a) return;
    if (!a->background) {
        if (a->stats.classifications && pose->version == a->done_version) return;
        rdr_geometry *g = classify(a, a->rays, pose, a->threads, &a->stats);
        if (g) rdr_world_set_geometry(a->world, g);
        a->done_version = pose->version;
        return;
    }
    // The render thread: try-locks only.
    if (mtx_trylock(&a->lock) != thrd_success) return;
    if (a->ready) {
        rdr_world_set_geometry(a->world, a->ready);
        a->ready = NULL;
        a->stats = a->ready_stats;
    }
    if (pose->version != a->done_version) { // versions start at 1: the first pose is posted too
        pose_copy(&a->posted, pose);
        a->posted_new = true;
        a->done_version = pose->version;
        cnd_signal(&a->wake);
    }
    mtx_unlock(&a->lock);
}

bool app_shadows_stats(const app_shadows *a, app_shadow_stats *out)
{
    if (!a) return false;
    *out = a->stats;
    return true;
}

void app_shadows_stop(app_shadows *a)
{
    if (!a) return;
    if (a->running) {
        mtx_lock(&a->lock);
        a->quit = true;
        cnd_signal(&a->wake);
        mtx_unlock(&a->lock);
        thrd_join(a->thread, NULL);
        rdr_geometry_free(a->ready);
        mtx_destroy(&a->lock);
        cnd_destroy(&a->wake);
        scn_pose_deinit(&a->posted);
    }
    ray_world_destroy(a->rays);
    shd_state_destroy(a->state);
    core_free(a);
}
