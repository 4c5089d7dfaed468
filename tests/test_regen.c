/* Regeneration as the walkthrough does it (frames never wait): results the
 * workers had to drop are asked for again, and the per-frame upload budget
 * holds for every result, a large one landing in slices over frames. Each
 * ends with the frame a waiting render (mirage render's sync mode) draws:
 * nothing is lost on the way. */
#include "gpu_util.h"
#include "lvl.h"
#include "vob.h"

#define W 320
#define H 180

static scn_scene *load(const char *name)
{
    char path[SCN_PATH_MAX], err[1024];
    scn_scene *s = NULL;
    T_ASSERT_EQ(lvl_resolve(name, path, sizeof path, err, sizeof err), CORE_OK);
    T_ASSERT_EQ(lvl_load(path, &s, err, sizeof err), CORE_OK);
    return s;
}

static scn_view camera(const scn_scene *s, const char *name)
{
    const scn_camera *cam = scn_find_camera(s, name);
    T_ASSERT(cam != NULL);
    scn_view v;
    scn_camera_view(cam, 0, &v);
    return v;
}

static const rdr_settings k_lit = { .method = RDR_METHOD_VOBJ, .shading = RDR_SHADING_LIT, .depth = 3 };

/* A target and a world whose virtual objects come from a one-thread system. */
static vob_system *regen_begin(gpu_ctx *c, const scn_scene *s, vob_system_desc sd, rdr_vobj_desc vd)
{
    gpu_ctx_begin(c, s, W, H, 1);
    vob_system *vs = NULL;
    char err[256];
    sd.threads = 1;
    T_ASSERT_EQ(vob_system_create(s, &sd, &vs, err, sizeof err), CORE_OK);
    vd.system = vs;
    rdr_world_set_vobj(c->world, &vd);
    return vs;
}

static void regen_end(gpu_ctx *c, vob_system *vs)
{
    gpu_ctx_end(c);
    vob_system_destroy(vs);
}

/* The frame a render that waits for every virtual object draws. */
static img waited_frame(const scn_scene *s, const scn_view *v)
{
    gpu_ctx c;
    vob_system *vs = regen_begin(&c, s, (vob_system_desc){ 0 }, (rdr_vobj_desc){ .sync = true });
    img out = gpu_ctx_render(&c, v, k_lit, NULL);
    regen_end(&c, vs);
    return out;
}

typedef struct run {
    uint32_t frames, lost, requests, max_upload, missing_last;
    uint64_t uploaded;
} run;

/* Frames of a world that does not wait, with the workers done between
 * frames (so that what they drop is dropped every time), until a frame asks
 * for nothing more. */
static img walk_frames(gpu_ctx *c, vob_system *vs, const scn_view *v, run *r)
{
    memset(r, 0, sizeof *r);
    for (;;) {
        T_ASSERT(r->frames < 64);
        rdr_stats st;
        img f = gpu_ctx_render(c, v, k_lit, &st);
        r->frames++;
        r->lost += st.lost;
        r->requests += st.requests;
        r->uploaded += st.upload_bytes;
        if (st.upload_bytes > r->max_upload) r->max_upload = (uint32_t)st.upload_bytes;
        r->missing_last = st.vobj_missing;
        T_ASSERT(!st.waited);
        if (st.requests == 0 && st.vobj_missing == 0 && st.upload_bytes == 0 && r->frames > 1) return f;
        img_free(&f);
        vob_system_drain(vs);
    }
}

T_TEST(a_result_dropped_for_want_of_room_is_asked_for_again)
{
    gpu_sys();
    scn_scene *s = load("atrium");
    scn_view v = camera(s, "sphere"); // lit glass: two layers, two requests at once
    img want = waited_frame(s, &v);
    // Room for one finished result: the second is dropped every time it
    // finishes before the frame that takes the first. Both are submitted in
    // one frame unless a waking worker holds the queue's lock at the second
    // (the render thread only try-locks it): then nothing is lost, so the
    // walk is run again, fresh, until the case happens.
    uint32_t lost = 0;
    for (int attempt = 0; attempt < 8 && !lost; attempt++) {
        gpu_ctx c;
        vob_system *vs = regen_begin(&c, s, (vob_system_desc){ .queue = 4, .results = 1 }, (rdr_vobj_desc){ 0 });
        run r;
        img got = walk_frames(&c, vs, &v, &r);
        printf("# %u frames, %u requests, %u lost and asked again; system dropped %llu\n", r.frames, r.requests,
               r.lost, (unsigned long long)vob_system_lost_total(vs));
        // Every window and layer as the waiting render has them: nothing stuck.
        T_ASSERT_EQ(img_compare(&got, &want, 0).max_abs, 0);
        T_ASSERT_EQ(r.missing_last, 0);
        T_ASSERT_EQ((uint64_t)r.lost, vob_system_lost_total(vs));
        T_ASSERT(r.requests > r.lost);
        lost = r.lost;
        img_free(&got);
        regen_end(&c, vs);
    }
    T_ASSERT(lost > 0); // the case really happened
    img_free(&want);
    scn_destroy(s);
    gpu_assert_no_validation_messages();
}

T_TEST(the_upload_budget_holds_for_every_result_and_a_large_one_lands_in_slices)
{
    gpu_sys();
    scn_scene *s = load("funhouse");
    scn_view v = camera(s, "concave");
    img want = waited_frame(s, &v);
    const uint64_t budget = 128 << 10; // well under the concave mirror's result (about 600 KB at the test size)
    gpu_ctx c;
    vob_system *vs = regen_begin(&c, s, (vob_system_desc){ 0 }, (rdr_vobj_desc){ .upload_budget = budget });
    run r;
    img got = walk_frames(&c, vs, &v, &r);
    printf("# %llu bytes uploaded over %u frames, at most %u in one (budget %llu)\n", (unsigned long long)r.uploaded,
           r.frames, r.max_upload, (unsigned long long)budget);
    T_ASSERT(r.uploaded > 3 * budget); // a result larger than the budget, several times over
    T_ASSERT(r.max_upload <= budget);
    T_ASSERT(r.frames >= (uint32_t)(r.uploaded / budget));
    T_ASSERT_EQ(r.lost, 0);
    T_ASSERT_EQ(img_compare(&got, &want, 0).max_abs, 0);
    img_free(&got);
    img_free(&want);
    regen_end(&c, vs);
    scn_destroy(s);
    gpu_assert_no_validation_messages();
}

int main(int argc, char **argv) { return gpu_finish(t_main(argc, argv)); }
