/* rdr_vobj: the render thread's side of virtual objects.
 *
 * Each frame: landed results are copied into new GPU buffers within a byte
 * budget and swapped in at once (the buffers they replace are retired until
 * the fence of the frame that last used them); then every window of the tree
 * whose virtual object is missing or stale (its view moved, the movers moved,
 * the settings changed) gets a request, one in flight per window and layer.
 * The previous virtual object stays on screen until its successor lands: a
 * stale mirror beats an empty one. A window whose portal marked no pixel in
 * the last frame measured (occlusion queries: hidden behind something
 * nearer) is not regenerated while it stays hidden; off-screen portals make
 * no window at all. Nothing here waits, except in sync mode
 * (mirage render), which drains the workers so frames are deterministic.
 */
#include <math.h>
#include <string.h>

#include "core.h"
#include "core_math.h"
#include "rdr_local.h"

static void destroy_buffer(gpu_device *dev, void *object)
{
    gpu_buffer *b = object;
    gpu_buffer_destroy(dev, b);
    core_free(b);
}

static void retire(rdr_world *w, gpu_frames *frames, gpu_buffer *b)
{
    if (!b->buffer) return;
    gpu_buffer *copy = core_malloc(sizeof *copy);
    *copy = *b;
    memset(b, 0, sizeof *b);
    if (frames) gpu_frames_retire(frames, destroy_buffer, copy);
    else destroy_buffer(w->sys->dev, copy); // no frame has used it yet
}

rdr_vo_entry *rdr__vo_find(rdr_world *w, uint64_t window)
{
    for (uint32_t i = 0; i < w->vo_count; i++)
        if (w->vo_entries[i].window == window) return &w->vo_entries[i];
    return NULL;
}

static rdr_vo_entry *entry_for(rdr_world *w, uint64_t window)
{
    rdr_vo_entry *e = rdr__vo_find(w, window);
    if (e) return e;
    size_t cap = w->vo_cap;
    w->vo_entries = core_grow(w->vo_entries, sizeof *w->vo_entries, w->vo_count + 1, &cap);
    w->vo_cap = (uint32_t)cap;
    e = &w->vo_entries[w->vo_count++];
    memset(e, 0, sizeof *e);
    e->window = window;
    return e;
}

/* Takes one result into its window's buffer. Returns the bytes copied. */
static uint64_t land(rdr_world *w, gpu_frames *frames, vob_result *res, rdr_stats *st)
{
    rdr_vo_entry *e = rdr__vo_find(w, res->window);
    uint32_t L = res->req.layer;
    if (e && e->layer[L].inflight == res->request) e->layer[L].inflight = 0;
    if (!e || e->layer[L].shown_id > res->request) return 0; // superseded or evicted: dropped
    uint64_t bytes = (uint64_t)res->vertex_count * sizeof(vob_vertex);
    gpu_buffer nb = { 0 };
    if (res->vertex_count) {
        if (gpu_buffer_create(w->sys->dev, bytes, VK_BUFFER_USAGE_VERTEX_BUFFER_BIT, GPU_MEM_HOST, &nb)) return 0;
        if (nb.mapped) memcpy(nb.mapped, res->vertices, bytes);
        else gpu_buffer_upload(w->sys->dev, &nb, res->vertices, bytes);
    }
    retire(w, frames, &e->layer[L].buf);
    e->layer[L].buf = nb;
    e->layer[L].count = res->vertex_count;
    e->layer[L].valid = true;
    e->layer[L].req = res->req;
    e->layer[L].shown_id = res->request;
    if (e->layer[L].submit_ns) {
        w->last_latency_ms = (double)(core_time_ns() - e->layer[L].submit_ns) * 1e-6;
        w->last_latency_frames = (uint32_t)(w->frame_serial - e->layer[L].submit_frame);
    }
    st->rays += res->rays;
    st->results++;
    st->torn_cells += res->torn_cells;
    st->cells += res->cells;
    st->regen_ms += res->trace_ms + res->assemble_ms;
    return bytes;
}

void rdr__vo_pump(rdr_world *w, gpu_frames *frames, rdr_stats *st)
{
    if (!w->vo.system) return;
    uint64_t t0 = core_time_ns(), budget = w->vo.upload_budget ? w->vo.upload_budget : (32ull << 20), used = 0;
    vob_result *res;
    // Results held back by last frame's budget first, then new ones, in order.
    for (;;) {
        uint64_t th = core_time_ns();
        res = w->vo_pending_count ? w->vo_pending[0] : vob_system_poll(w->vo.system);
        st->handoff_ms += (double)(core_time_ns() - th) * 1e-6;
        if (!res) break;
        uint64_t bytes = (uint64_t)res->vertex_count * sizeof(vob_vertex);
        if (used > 0 && used + bytes > budget && !w->vo.sync) {
            if (!w->vo_pending_count) {
                size_t cap = w->vo_pending_cap;
                w->vo_pending = core_grow(w->vo_pending, sizeof *w->vo_pending, 1, &cap);
                w->vo_pending_cap = (uint32_t)cap;
                w->vo_pending[0] = res;
                w->vo_pending_count = 1;
            }
            break;
        }
        if (w->vo_pending_count) w->vo_pending_count = 0;
        used += land(w, frames, res, st);
        vob_result_free(res);
    }
    st->upload_ms += (double)(core_time_ns() - t0) * 1e-6;
    st->latency_ms = w->last_latency_ms;
    st->latency_frames = w->last_latency_frames;
}

static bool same_view(const vob_request *a, const vob_request *b)
{
    if (a->portal != b->portal || a->x0 != b->x0 || a->y0 != b->y0 || a->x1 != b->x1 || a->y1 != b->y1 ||
        a->width != b->width || a->height != b->height || a->spacing != b->spacing || a->depth != b->depth ||
        a->lit != b->lit || a->shadows != b->shadows || a->method != b->method || a->pose_version != b->pose_version)
        return false;
    for (int k = 0; k < 3; k++)
        if (fabsf(a->eye[k] - b->eye[k]) > 1e-5f) return false;
    for (int k = 0; k < 16; k++)
        if (fabsf(a->viewproj[k] - b->viewproj[k]) > 1e-6f * (1.0f + fabsf(a->viewproj[k]))) return false;
    return true;
}

void rdr__vo_request(rdr_world *w, const rdr_target *t, const scn_pose *pose, const rdr_settings *set,
                     rdr_stats *st)
{
    if (!w->vo.system) return;
    const scn_scene *s = w->scene;
    const rdr_tree *tree = w->tree;
    for (uint32_t i = 0; i < tree->count; i++) {
        const rdr_node *n = &tree->nodes[i];
        if (n->kind != RDR_NODE_VOBJ) continue;
        const rdr_node *parent = &tree->nodes[n->parent];
        const scn_portal *p = &s->portals[w->curved[n->curved].portal];
        rdr_vo_entry *e = entry_for(w, n->key);
        e->last_used = w->frame_serial;
        uint64_t area = (uint64_t)(n->rect.x1 - n->rect.x0) * (uint64_t)(n->rect.y1 - n->rect.y0);
        uint32_t max_rays = w->vo.max_rays ? w->vo.max_rays : 65536;
        uint32_t spacing = w->vo.spacing ? w->vo.spacing : 2;
        // Ray density follows the window's size on screen, within the budget.
        while ((uint64_t)spacing * spacing * max_rays < area) spacing++;
        vob_request r = {
            .window = n->key,
            .scene_hash = s->content_hash,
            .pose_version = pose->version,
            .portal = w->curved[n->curved].portal,
            .eye = { parent->eye[0], parent->eye[1], parent->eye[2] },
            .clip_plane = { parent->clip_plane[0], parent->clip_plane[1], parent->clip_plane[2],
                            parent->clip_plane[3] },
            .x0 = n->rect.x0, .y0 = n->rect.y0, .x1 = n->rect.x1, .y1 = n->rect.y1,
            .width = t->width,
            .height = t->height,
            .spacing = spacing,
            .depth = set->depth - (int)parent->level,
            .lit = set->shading == RDR_SHADING_LIT,
            .shadows = set->shading == RDR_SHADING_LIT && set->shadows,
            .method = set->vobj,
        };
        memcpy(r.viewproj, parent->viewproj, sizeof r.viewproj);
        int layers = (p->kind == SCN_MAT_GLASS && r.lit) ? 2 : 1;
        for (int L = 0; L < layers; L++) {
            r.layer = (vob_layer)L;
            if (e->layer[L].inflight) continue; // one at a time per window and layer
            if (e->layer[L].valid && same_view(&e->layer[L].req, &r)) continue;
            // Hidden windows keep what they have (frames that wait for every
            // object, mirage render's, have no measurement to go by).
            if (e->layer[L].valid && e->hidden && !w->vo.sync) {
                st->vobj_hidden++;
                continue;
            }
            r.id = ++w->vo_next_id;
            uint64_t th = core_time_ns();
            int rc = vob_system_submit(w->vo.system, &r, pose);
            st->handoff_ms += (double)(core_time_ns() - th) * 1e-6;
            if (rc != CORE_OK) continue; // full: next frame
            e->layer[L].inflight = r.id;
            e->layer[L].submit_ns = core_time_ns();
            e->layer[L].submit_frame = w->frame_serial;
            st->requests++;
        }
    }
}

void rdr__vo_evict(rdr_world *w, gpu_frames *frames)
{
    for (uint32_t i = 0; i < w->vo_count;) {
        rdr_vo_entry *e = &w->vo_entries[i];
        bool busy = e->layer[0].inflight || e->layer[1].inflight;
        if (!busy && w->frame_serial - e->last_used > 240) {
            retire(w, frames, &e->layer[0].buf);
            retire(w, frames, &e->layer[1].buf);
            w->vo_entries[i] = w->vo_entries[--w->vo_count];
            continue;
        }
        i++;
    }
}

void rdr__vo_destroy_all(rdr_world *w)
{
    for (uint32_t i = 0; i < w->vo_count; i++)
        for (int L = 0; L < 2; L++) gpu_buffer_destroy(w->sys->dev, &w->vo_entries[i].layer[L].buf);
    for (uint32_t i = 0; i < w->vo_pending_count; i++) vob_result_free(w->vo_pending[i]);
    core_free(w->vo_pending);
    core_free(w->vo_entries);
    w->vo_entries = NULL;
    w->vo_count = w->vo_cap = 0;
}
