/* rdr_vobj: the render thread's side of virtual objects.
 *
 * Each frame: finished results are taken from the workers and copied into
 * new GPU buffers within a byte budget per frame, oldest first; a result
 * larger than what is left of the budget is copied in slices over several
 * frames and swapped in only when whole (the buffers results replace are
 * retired until the fence of the frame that last used them). A request
 * whose result the workers had to drop is asked again. Then every window of the tree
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

/* The entry layer waiting for request `id`, or NULL. */
static rdr_vo_entry *inflight_entry(rdr_world *w, uint64_t id, uint32_t *layer)
{
    for (uint32_t i = 0; i < w->vo_count; i++)
        for (uint32_t L = 0; L < 2; L++)
            if (w->vo_entries[i].layer[L].inflight == id) {
                *layer = L;
                return &w->vo_entries[i];
            }
    return NULL;
}

/* Whether a result would still be shown: its window is kept, nothing newer
 * is shown there, and no newer result for it waits behind it. */
static bool wanted(rdr_world *w, uint32_t at)
{
    const vob_result *res = w->vo_pending[at];
    rdr_vo_entry *e = rdr__vo_find(w, res->window);
    if (!e || e->layer[res->req.layer].shown_id > res->request) return false;
    for (uint32_t k = at + 1; k < w->vo_pending_count; k++) {
        const vob_result *n = w->vo_pending[k];
        if (n->window == res->window && n->req.layer == res->req.layer && n->request > res->request) return false;
    }
    return true;
}

/* Swaps a wholly copied result's buffer into its window. */
static void land(rdr_world *w, gpu_frames *frames, const vob_result *res, gpu_buffer nb, rdr_stats *st)
{
    rdr_vo_entry *e = rdr__vo_find(w, res->window);
    uint32_t L = res->req.layer;
    CORE_ASSERT(e);
    if (e->layer[L].inflight == res->request) e->layer[L].inflight = 0;
    retire(w, frames, &e->layer[L].buf);
    e->layer[L].buf = nb;
    e->layer[L].vertex_count = res->vertex_count;
    e->layer[L].index_count = res->index_count;
    core_free(e->layer[L].chunks);
    e->layer[L].chunks = core_malloc((res->chunk_count ? res->chunk_count : 1) * sizeof(vob_chunk));
    if (res->chunk_count) memcpy(e->layer[L].chunks, res->chunks, res->chunk_count * sizeof(vob_chunk));
    e->layer[L].chunk_count = res->chunk_count;
    e->layer[L].index_offset = (VkDeviceSize)res->vertex_count * sizeof(vob_vertex);
    e->layer[L].valid = true;
    e->layer[L].req = res->req;
    e->layer[L].shown_id = res->request;
    if (e->layer[L].submit_ns) {
        w->last_latency_ms = (double)(core_time_ns() - e->layer[L].submit_ns) * 1e-6;
        w->last_latency_frames = (uint32_t)(w->frame_serial - e->layer[L].submit_frame);
    }
    st->rays += res->rays;
    st->paths += res->paths;
    st->results++;
    st->torn_cells += res->torn_cells;
    st->cells += res->cells;
    st->refined_cells += res->refined_cells;
    st->coarsened_cells += res->coarsened_cells;
    st->leaves += res->leaves;
    st->shadow_pieces_results += res->shadow_pieces;
    st->regen_ms += res->trace_ms + res->assemble_ms;
}

/* Copies up to `room` more bytes of a result (its vertices, then its
 * indices) into dst, from byte `done` on. Returns the bytes copied. */
static uint64_t copy_slice(uint8_t *dst, const vob_result *res, uint64_t done, uint64_t room)
{
    uint64_t vb = (uint64_t)res->vertex_count * sizeof(vob_vertex), total = vob_result_bytes(res), n = 0;
    while (done + n < total && n < room) {
        uint64_t at = done + n, len;
        if (at < vb) {
            len = CORE_MIN(vb - at, room - n);
            memcpy(dst + at, (const uint8_t *)res->vertices + at, len);
        } else {
            len = CORE_MIN(total - at, room - n);
            memcpy(dst + at, (const uint8_t *)res->indices + (at - vb), len);
        }
        n += len;
    }
    return n;
}

static void pop_pending(rdr_world *w)
{
    vob_result_free(w->vo_pending[0]);
    memmove(w->vo_pending, w->vo_pending + 1, (w->vo_pending_count - 1) * sizeof *w->vo_pending);
    w->vo_pending_count--;
    w->vo_upload_done = 0;
}

/* A result that will not be shown: its window may ask again. */
static void drop_first(rdr_world *w, gpu_frames *frames)
{
    const vob_result *res = w->vo_pending[0];
    rdr_vo_entry *e = rdr__vo_find(w, res->window);
    if (e && e->layer[res->req.layer].inflight == res->request) e->layer[res->req.layer].inflight = 0;
    retire(w, frames, &w->vo_upload);
    pop_pending(w);
}

void rdr__vo_pump(rdr_world *w, gpu_frames *frames, rdr_stats *st)
{
    if (!w->vo.system) return;
    uint64_t t0 = core_time_ns(), budget = w->vo.upload_budget ? w->vo.upload_budget : (32ull << 20), used = 0;
    // Requests the workers could not answer are asked again.
    uint64_t lost[64];
    uint32_t nl;
    while ((nl = vob_system_lost(w->vo.system, lost, CORE_COUNTOF(lost))) > 0) {
        for (uint32_t i = 0; i < nl; i++) {
            uint32_t L;
            rdr_vo_entry *e = inflight_entry(w, lost[i], &L);
            if (e) e->layer[L].inflight = 0;
            st->lost++;
        }
        if (nl < CORE_COUNTOF(lost)) break;
    }
    // Everything finished, into our own queue (at most one per window and layer).
    for (;;) {
        uint64_t th = core_time_ns();
        vob_result *res = vob_system_poll(w->vo.system);
        st->handoff_ms += (double)(core_time_ns() - th) * 1e-6;
        if (!res) break;
        size_t cap = w->vo_pending_cap;
        w->vo_pending = core_grow(w->vo_pending, sizeof *w->vo_pending, w->vo_pending_count + 1, &cap);
        w->vo_pending_cap = (uint32_t)cap;
        w->vo_pending[w->vo_pending_count++] = res;
    }
    // Oldest first, within the budget (all of it in sync mode).
    while (w->vo_pending_count > 0) {
        const vob_result *res = w->vo_pending[0];
        if (!wanted(w, 0)) { // superseded or evicted
            drop_first(w, frames);
            continue;
        }
        uint64_t total = vob_result_bytes(res);
        uint64_t room = w->vo.sync ? total : budget - used;
        if (room == 0 && total > 0) break;
        if (total && !w->vo_upload.buffer) {
            if (gpu_buffer_create(w->sys->dev, total, VK_BUFFER_USAGE_VERTEX_BUFFER_BIT | VK_BUFFER_USAGE_INDEX_BUFFER_BIT,
                                  GPU_MEM_HOST, &w->vo_upload)) {
                drop_first(w, frames); // logged by gpu: the window keeps what it shows and asks again
                continue;
            }
            w->vo_upload_done = 0;
        }
        uint64_t n = 0;
        if (total && w->vo_upload.mapped) {
            n = copy_slice(w->vo_upload.mapped, res, w->vo_upload_done, room);
        } else if (total) { // not host-visible: one staged copy, whose wait counts (never chosen on lavapipe)
            uint8_t *tmp = core_malloc(total);
            copy_slice(tmp, res, 0, total);
            gpu_buffer_upload(w->sys->dev, &w->vo_upload, tmp, total);
            core_free(tmp);
            n = total - w->vo_upload_done;
        }
        w->vo_upload_done += n;
        used += n;
        st->upload_bytes += n;
        if (w->vo_upload_done < total) break; // the rest next frame
        gpu_buffer nb = w->vo_upload;
        memset(&w->vo_upload, 0, sizeof w->vo_upload);
        land(w, frames, res, nb, st);
        pop_pending(w);
    }
    st->upload_ms += (double)(core_time_ns() - t0) * 1e-6;
    st->latency_ms = w->last_latency_ms;
    st->latency_frames = w->last_latency_frames;
}

static bool same_view(const vob_request *a, const vob_request *b)
{
    if (a->portal != b->portal || a->x0 != b->x0 || a->y0 != b->y0 || a->x1 != b->x1 || a->y1 != b->y1 ||
        a->width != b->width || a->height != b->height || a->spacing != b->spacing || a->depth != b->depth ||
        a->tolerance != b->tolerance ||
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
        if (n->rect.x1 <= n->rect.x0 || n->rect.y1 <= n->rect.y0) continue; // no pixel: nothing to ask
        uint32_t max_rays = w->vo.max_rays ? w->vo.max_rays : VOB_MAX_GRID;
        uint32_t spacing = w->vo.spacing ? w->vo.spacing : 2;
        // Ray density follows the window's size on screen, within the budget.
        uint32_t ww = (uint32_t)(n->rect.x1 - n->rect.x0), wh = (uint32_t)(n->rect.y1 - n->rect.y0);
        while ((uint64_t)((ww + spacing - 1) / spacing + 1) * ((wh + spacing - 1) / spacing + 1) > max_rays &&
               spacing < VOB_MAX_SPACING)
            spacing++;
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
            .tolerance = w->vo.tolerance,
            .depth = set->depth - (int)parent->level,
            .lit = set->shading == RDR_SHADING_LIT,
            .shadows = set->shading == RDR_SHADING_LIT && set->shadows,
            .method = set->vobj,
        };
        // Lights from the pieces the world is drawn with, when they are of this pose.
        if (r.shadows && w->geometry_shadowed && w->geometry_pose == pose->version)
            r.shadow_version = w->vo_shadow_version;
        memcpy(r.viewproj, parent->viewproj, sizeof r.viewproj);
        int layers = (p->kind == SCN_MAT_GLASS && r.lit) ? 2 : 1;
        for (int L = 0; L < layers; L++) {
            r.layer = (vob_layer)L;
            if (e->layer[L].inflight) continue; // one at a time per window and layer
            if (e->layer[L].valid && (w->vo.frozen || same_view(&e->layer[L].req, &r))) continue;
            // Hidden windows keep what they have (frames that wait for every
            // object, mirage render's, have no measurement to go by).
            if (e->layer[L].valid && e->hidden && !w->vo.sync) {
                st->vobj_hidden++;
                continue;
            }
            r.id = ++w->vo_next_id;
            uint64_t th = core_time_ns();
            char err[256];
            int rc = vob_system_submit(w->vo.system, &r, pose, err, sizeof err);
            st->handoff_ms += (double)(core_time_ns() - th) * 1e-6;
            if (rc == CORE_EINVAL && !e->refused) { // the renderer's own request: a bug, said once per window
                core_log(CORE_LOG_ERROR, "vobj", "%s", err);
                e->refused = true;
            }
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
            for (int L = 0; L < 2; L++) {
                retire(w, frames, &e->layer[L].buf);
                core_free(e->layer[L].chunks);
            }
            w->vo_entries[i] = w->vo_entries[--w->vo_count];
            continue;
        }
        i++;
    }
}

void rdr__vo_destroy_all(rdr_world *w)
{
    for (uint32_t i = 0; i < w->vo_count; i++)
        for (int L = 0; L < 2; L++) {
            gpu_buffer_destroy(w->sys->dev, &w->vo_entries[i].layer[L].buf);
            core_free(w->vo_entries[i].layer[L].chunks);
        }
    gpu_buffer_destroy(w->sys->dev, &w->vo_upload);
    for (uint32_t i = 0; i < w->vo_pending_count; i++) vob_result_free(w->vo_pending[i]);
    core_free(w->vo_pending);
    core_free(w->vo_entries);
    w->vo_entries = NULL;
    w->vo_count = w->vo_cap = 0;
}
