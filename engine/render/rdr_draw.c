/* rdr_draw: one frame's passes, in order.
 *
 *   world at level 0 (stencil 0)
 *   for each visible planar mirror M of a node N at level L < depth:
 *     mark:    stencil L -> L+1       where M passes the depth test
 *     far:     depth -> far           inside the new window
 *     the world seen in M (node C)    stencil == L+1, clipped at M's plane,
 *                                     its own mirrors recursing the same way
 *     resolve: own * (1 - Ks) + reflected * Ks; M's depth back; L+1 -> L
 *   mirrors at the limit, or cut by the node budget: (1 - Ks) * own, opaque.
 *
 * The mark tests M against the depth of level L as it stands: a mirror in
 * front of another either comes first (and the later one fails behind its
 * restored depth) or comes later (and overwrites the window it occludes), so
 * no pass relies on two pipelines producing bit-identical depth.
 *
 * Mirror draws use depth clamp, so that an eye a millimetre from a mirror
 * (inside the near plane) still sees the mirror and never what is behind.
 */
#include <math.h>
#include <string.h>

// stb_easy_font is a header of static functions; not all of them are used.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wmissing-braces"
#include <stb_easy_font.h>
#pragma GCC diagnostic pop

#include "core.h"
#include "core_math.h"
#include "rdr_local.h"

typedef struct draw_item {
    float d2;
    uint32_t index;
} draw_item;

static int cmp_item(const void *a, const void *b)
{
    const draw_item *x = a, *y = b;
    if (x->d2 != y->d2) return x->d2 < y->d2 ? -1 : 1;
    return x->index < y->index ? -1 : x->index > y->index;
}

typedef struct rec {
    rdr_world *w;
    rdr_slot *slot;
    VkCommandBuffer cmd;
    const rdr_pipes *pipes;
    const rdr_target *t;
    const rdr_settings *set;
    const scn_pose *pose;
    rdr_stats *stats;
    VkPipeline bound;
    uint32_t queries;
    draw_item *order; /* scratch, one per chunk */
} rec;

static void bind(rec *r, enum rdr_pipe p)
{
    VkPipeline pipe = r->pipes->pipe[p];
    if (r->bound == pipe) return;
    vkCmdBindPipeline(r->cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, pipe);
    r->bound = pipe;
}

static void scissor(rec *r, rdr_rect rc)
{
    vkCmdSetScissor(r->cmd, 0, 1,
                    &(VkRect2D){ { rc.x0, rc.y0 }, { (uint32_t)(rc.x1 - rc.x0), (uint32_t)(rc.y1 - rc.y0) } });
}

/* Draws the draw-order index range [first, first + count) of the scene: the
 * pieces of its triangles when the world carries shadow pieces. */
static void draw_range(rec *r, uint32_t pass, int32_t mover, uint32_t mode, uint32_t first,
                       uint32_t count)
{
    const uint32_t *fp = r->w->first_piece;
    if (fp) {
        uint32_t a = fp[first / 3], b = fp[(first + count) / 3];
        first = a * 3;
        count = (b - a) * 3;
    }
    if (!count) return;
    rdr_draw_pc pc = { pass, (uint32_t)(mover + 1), mode, 0 };
    vkCmdPushConstants(r->cmd, r->w->layout, VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT,
                       0, sizeof pc, &pc);
    vkCmdDrawIndexed(r->cmd, count, 1, first, 0, 0);
    r->stats->draws++;
    r->stats->triangles_drawn += count / 3;
}

static void draw_portal(rec *r, uint32_t pass, uint32_t portal, uint32_t mode)
{
    const scn_portal *p = &r->w->scene->portals[portal];
    draw_range(r, pass, p->mover, mode, p->first_index, p->index_count);
}

static void draw_mirror(rec *r, uint32_t pass, const rdr_mirror *m, uint32_t mode)
{
    draw_portal(r, pass, m->portal, mode);
}

/* A curved portal's window: its virtual object(s), drawn with the view that sees it. */
static void record_vobj(rec *r, uint32_t ni)
{
    rdr_world *w = r->w;
    const rdr_node *n = &w->tree->nodes[ni];
    if (n->level > r->stats->depth_reached) r->stats->depth_reached = n->level;
    r->stats->vobj_windows++;
    const rdr_vo_entry *e = rdr__vo_find(w, n->key);
    if (!e || !e->layer[0].valid) {
        r->stats->vobj_missing++; // the window shows the background until its object lands
        return;
    }
    vkCmdSetStencilReference(r->cmd, VK_STENCIL_FACE_FRONT_AND_BACK, n->level);
    bool lit = r->set->shading == RDR_SHADING_LIT;
    for (int L = 0; L < (lit ? 2 : 1); L++) {
        if (!e->layer[L].valid || !e->layer[L].index_count) continue;
        bind(r, L == 0 ? PIPE_VOBJ : PIPE_VOBJ_ADD);
        // The request the object answers: its vertices are positions on its
        // screen and lengths along its eye rays (a stale object, made from
        // an eye since left, stays where it was in space).
        const vob_request *q = &e->layer[L].req;
        sh_vobj_draw pc = { .draw = { ni, 0, SH_MODE_SHADE, w->scene->material_count },
                            .eye = { q->eye[0], q->eye[1], q->eye[2], 1.0f },
                            .window = { (float)q->x0, (float)q->y0, (float)q->width, (float)q->height } };
        mat4 inv;
        vob_request_inverse(q, (float *)inv);
        memcpy(pc.inv_viewproj, inv, sizeof inv);
        vkCmdPushConstants(r->cmd, w->layout, VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT, 0, sizeof pc,
                           &pc);
        vkCmdBindVertexBuffers(r->cmd, 0, 1, &e->layer[L].buf.buffer, (VkDeviceSize[]){ 0 });
        vkCmdBindIndexBuffer(r->cmd, e->layer[L].buf.buffer, e->layer[L].index_offset, VK_INDEX_TYPE_UINT16);
        // Every chunk's cells, then what is drawn over them.
        for (int part = 0; part < 2; part++)
            for (uint32_t k = 0; k < e->layer[L].chunk_count; k++) {
                const vob_chunk *ch = &e->layer[L].chunks[k];
                uint32_t count = part ? ch->over_count : ch->base_count;
                if (!count) continue;
                vkCmdDrawIndexed(r->cmd, count, 1, ch->first_index + (part ? ch->base_count : 0), (int32_t)ch->base_vertex,
                                 0);
                r->stats->draws++;
            }
        r->stats->virtual_vertices += e->layer[L].index_count;
        r->stats->triangles_drawn += e->layer[L].index_count / 3;
        r->stats->vobj_vertices += e->layer[L].vertex_count;
        r->stats->vobj_triangles += e->layer[L].index_count / 3;
        r->stats->vobj_bytes += e->layer[L].buf.size;
        r->stats->vobj_layers++;
    }
    // Back to the world's geometry for the draws that follow.
    vkCmdBindVertexBuffers(r->cmd, 0, 1, &w->vertices.buffer, (VkDeviceSize[]){ 0 });
    vkCmdBindIndexBuffer(r->cmd, w->indices.buffer, 0, VK_INDEX_TYPE_UINT32);
}

/* Bounds of a box moved by a mover (rest-pose bounds when static). */
static void moved_bounds(const rec *r, int32_t mover, const float *bmin, const float *bmax,
                         float out_min[3], float out_max[3])
{
    if (mover < 0) {
        memcpy(out_min, bmin, 3 * sizeof(float));
        memcpy(out_max, bmax, 3 * sizeof(float));
        return;
    }
    mat4 m;
    scn_pose_mover_matrix(r->pose, mover, (float *)m);
    vec3 box[2] = { { bmin[0], bmin[1], bmin[2] }, { bmax[0], bmax[1], bmax[2] } }, nb[2];
    glm_aabb_transform(box, m, nb);
    memcpy(out_min, nb[0], 3 * sizeof(float));
    memcpy(out_max, nb[1], 3 * sizeof(float));
}

static void record_node(rec *r, uint32_t ni)
{
    rdr_world *w = r->w;
    const scn_scene *s = w->scene;
    const rdr_tree *tree = w->tree;
    const rdr_node *n = &tree->nodes[ni];
    bool flat = r->set->method == RDR_METHOD_FLAT;
    if (n->level > r->stats->depth_reached) r->stats->depth_reached = n->level;

    scissor(r, n->rect);
    vkCmdSetStencilReference(r->cmd, VK_STENCIL_FACE_FRONT_AND_BACK, n->level);
    bind(r, PIPE_SCENE);
    vec4 planes[6];
    uint32_t np = rdr_node_planes(n, r->t->width, r->t->height, planes);
    // Visible chunks front to back from this level's eye, so that early depth
    // testing spares the fragment shader most of the overdraw.
    uint32_t nvis = 0;
    for (uint32_t i = 0; i < s->chunk_count; i++) {
        const scn_chunk *c = &s->chunks[i];
        float bmin[3], bmax[3];
        moved_bounds(r, c->mover, c->bmin, c->bmax, bmin, bmax);
        if (!rdr_box_visible(planes, np, bmin, bmax)) {
            r->stats->chunks_culled++;
            continue;
        }
        // Distance from the eye to the box (0 inside it).
        float d2 = 0;
        for (int k = 0; k < 3; k++) {
            float e = n->eye[k], q = e < bmin[k] ? bmin[k] - e : e > bmax[k] ? e - bmax[k] : 0;
            d2 += q * q;
        }
        r->order[nvis++] = (draw_item){ d2, i };
    }
    qsort(r->order, nvis, sizeof *r->order, cmp_item);
    for (uint32_t k = 0; k < nvis; k++) {
        const scn_chunk *c = &s->chunks[r->order[k].index];
        r->stats->chunks_drawn++;
        draw_range(r, ni, c->mover, SH_MODE_SHADE, c->first_index, c->index_count);
    }
    // Flat: every portal is an ordinary surface. Otherwise portals are
    // windows (below) or, at the limit, their own share.
    if (flat) {
        for (uint32_t i = 0; i < s->portal_count; i++) {
            const scn_portal *p = &s->portals[i];
            float bmin[3], bmax[3];
            moved_bounds(r, p->mover, p->bmin, p->bmax, bmin, bmax);
            if (!rdr_box_visible(planes, np, bmin, bmax)) continue;
            draw_range(r, ni, p->mover, SH_MODE_SHADE, p->first_index, p->index_count);
        }
        return;
    }

    // Portals seen here but not opened (depth limit, budget, too small):
    // their own share only, so nothing behind them ever shows.
    bind(r, PIPE_MIRROR_LIMIT);
    for (uint32_t mi = 0; mi < w->mirror_count; mi++) {
        if ((int32_t)mi == n->mirror) continue;
        bool child = false;
        for (uint32_t k = 0; k < n->child_count; k++)
            if (tree->nodes[n->first_child + k].mirror == (int32_t)mi) child = true;
        rdr_rect rc;
        if (child || !rdr_mirror_rect(n, &w->mirrors[mi], r->t->width, r->t->height, &rc)) continue;
        draw_mirror(r, ni, &w->mirrors[mi], SH_MODE_PORTAL_OWN);
    }
    for (uint32_t ci = 0; ci < w->curved_count; ci++) {
        bool child = false;
        for (uint32_t k = 0; k < n->child_count; k++)
            if (tree->nodes[n->first_child + k].curved == (int32_t)ci) child = true;
        rdr_rect rc;
        if (child || !rdr_box_rect(n, w->curved[ci].bmin, w->curved[ci].bmax, r->t->width, r->t->height, &rc))
            continue;
        draw_portal(r, ni, w->curved[ci].portal, SH_MODE_PORTAL_OWN);
    }
    if (n->child_count == 0) return;

    for (uint32_t k = 0; k < n->child_count; k++) {
        uint32_t ci = n->first_child + k;
        const rdr_node *c = &tree->nodes[ci];
        uint32_t portal = c->kind == RDR_NODE_VOBJ ? w->curved[c->curved].portal : w->mirrors[c->mirror].portal;
        const scn_material *pm = &s->materials[s->portals[portal].material];
        scissor(r, c->rect);
        vkCmdSetStencilReference(r->cmd, VK_STENCIL_FACE_FRONT_AND_BACK, n->level);
        bind(r, PIPE_MIRROR_MARK);
        bool count = ci < RDR_MAX_NODES;
        if (count)
            vkCmdBeginQuery(r->cmd, r->slot->queries, ci,
                            w->sys->dev->precise_occlusion ? VK_QUERY_CONTROL_PRECISE_BIT : 0);
        draw_portal(r, ni, portal, SH_MODE_SHADE);
        if (count) vkCmdEndQuery(r->cmd, r->slot->queries, ci);
        r->slot->query_level1[ci] = c->level != 1                      ? 0
                                    : c->kind != RDR_NODE_VOBJ         ? RDR_PORTAL_PLANAR
                                    : pm->kind == SCN_MAT_GLASS        ? RDR_PORTAL_GLASS
                                                                       : RDR_PORTAL_CURVED;
        r->slot->query_window[ci] = c->kind == RDR_NODE_VOBJ ? c->key : 0;
        if (ci + 1 > r->queries) r->queries = ci + 1;

        vkCmdSetStencilReference(r->cmd, VK_STENCIL_FACE_FRONT_AND_BACK, c->level);
        bind(r, PIPE_MIRROR_FAR);
        draw_portal(r, ni, portal, SH_MODE_SHADE);

        if (c->kind == RDR_NODE_VOBJ) {
            record_vobj(r, ci);
        } else {
            record_node(r, ci);
        }

        // A mirror blends its own share by (1 - Ks) over what it shows; glass
        // has none (its Tf and Fresnel weights are in the virtual object).
        scissor(r, c->rect);
        vkCmdSetStencilReference(r->cmd, VK_STENCIL_FACE_FRONT_AND_BACK, c->level);
        if (pm->kind == SCN_MAT_MIRROR)
            vkCmdSetBlendConstants(r->cmd, (float[4]){ pm->ks[0], pm->ks[1], pm->ks[2], 1.0f });
        else
            vkCmdSetBlendConstants(r->cmd, (float[4]){ 1.0f, 1.0f, 1.0f, 1.0f });
        bind(r, PIPE_MIRROR_RESOLVE);
        draw_portal(r, ni, portal, SH_MODE_SHADE);
    }
}

/* World-space triangles and planes of the planar mirrors at this pose. */
static void update_mirrors(rdr_world *w, const scn_pose *pose)
{
    if (w->mirror_pose_version == pose->version) return;
    const scn_scene *s = w->scene;
    for (uint32_t mi = 0; mi < w->mirror_count; mi++) {
        rdr_mirror *m = &w->mirrors[mi];
        const scn_portal *p = &s->portals[m->portal];
        mat4 mm;
        scn_pose_mover_matrix(pose, p->mover, (float *)mm);
        float *out = (float *)m->tris;
        for (uint32_t i = 0; i < p->index_count; i++) {
            const float *v = s->vertices[s->draw_indices[p->first_index + i]].pos;
            vec3 q;
            glm_mat4_mulv3(mm, (float *)v, 1.0f, q);
            memcpy(&out[i * 3], q, sizeof q);
        }
        core_plane_transform(p->plane, mm, m->plane);
    }
    w->mirror_pose_version = pose->version;
}

/* World-space bounds of the curved portals at this pose. */
static void update_curved(rdr_world *w, const scn_pose *pose)
{
    const scn_scene *s = w->scene;
    for (uint32_t ci = 0; ci < w->curved_count; ci++) {
        const scn_portal *p = &s->portals[w->curved[ci].portal];
        if (p->mover < 0) {
            memcpy(w->curved[ci].bmin, p->bmin, sizeof p->bmin);
            memcpy(w->curved[ci].bmax, p->bmax, sizeof p->bmax);
            continue;
        }
        mat4 m;
        scn_pose_mover_matrix(pose, p->mover, (float *)m);
        vec3 box[2] = { { p->bmin[0], p->bmin[1], p->bmin[2] }, { p->bmax[0], p->bmax[1], p->bmax[2] } }, nb[2];
        glm_aabb_transform(box, m, nb);
        memcpy(w->curved[ci].bmin, nb[0], sizeof nb[0]);
        memcpy(w->curved[ci].bmax, nb[1], sizeof nb[1]);
    }
}

static void record_overlay(rec *r, const rdr_overlay *ov)
{
    if (!ov || ov->count == 0) return;
    CORE_ASSERT(ov->count <= RDR_OVERLAY_MAX_LINES);
    // stb_easy_font writes quads (x, y, z, rgba); we expand them to triangles.
    static char quads[64 * 1024];
    float *dst = r->slot->overlay.mapped;
    size_t cap = r->slot->overlay.size / 12, nv = 0;
    const float scale = 2.0f, x0 = 10.0f, y0 = 10.0f;
    // Background panel.
    float wmax = 0;
    for (uint32_t i = 0; i < ov->count; i++)
        wmax = fmaxf(wmax, (float)stb_easy_font_width((char *)ov->lines[i]));
    float pw = wmax * scale + 12, ph = (float)ov->count * 12 * scale + 8;
    const float panel[6][2] = { { x0 - 6, y0 - 4 }, { x0 - 6 + pw, y0 - 4 }, { x0 - 6 + pw, y0 - 4 + ph },
                                { x0 - 6, y0 - 4 }, { x0 - 6 + pw, y0 - 4 + ph }, { x0 - 6, y0 - 4 + ph } };
    for (int k = 0; k < 6; k++) {
        dst[nv * 3 + 0] = panel[k][0];
        dst[nv * 3 + 1] = panel[k][1];
        uint8_t c[4] = { 0, 0, 0, 150 };
        memcpy(&dst[nv * 3 + 2], c, 4);
        nv++;
    }
    for (uint32_t i = 0; i < ov->count; i++) {
        unsigned char color[4] = { 255, 255, 160, 255 };
        int nq = stb_easy_font_print(0, 0, (char *)ov->lines[i], color, quads, sizeof quads);
        for (int q = 0; q < nq && nv + 6 <= cap; q++) {
            static const int tri[6] = { 0, 1, 2, 0, 2, 3 };
            for (int k = 0; k < 6; k++) {
                const float *qv = (const float *)(quads + (size_t)(q * 4 + tri[k]) * 16);
                dst[nv * 3 + 0] = x0 + qv[0] * scale;
                dst[nv * 3 + 1] = y0 + (qv[1] + (float)i * 12) * scale;
                memcpy(&dst[nv * 3 + 2], &qv[3], 4);
                nv++;
            }
        }
    }
    scissor(r, (rdr_rect){ 0, 0, (int32_t)r->t->width, (int32_t)r->t->height });
    bind(r, PIPE_OVERLAY);
    float size[2] = { (float)r->t->width, (float)r->t->height };
    vkCmdPushConstants(r->cmd, r->w->overlay_layout, VK_SHADER_STAGE_VERTEX_BIT, 0, sizeof size, size);
    vkCmdBindVertexBuffers(r->cmd, 0, 1, &r->slot->overlay.buffer, (VkDeviceSize[]){ 0 });
    vkCmdDraw(r->cmd, (uint32_t)nv, 1, 0, 0);
}

void rdr__record(rdr_world *w, rdr_slot *slot, gpu_frames *frames, VkCommandBuffer cmd, const rdr_target *t,
                 const scn_view *view, const scn_pose *pose, const rdr_settings *settings,
                 const rdr_overlay *overlay, rdr_stats *stats)
{
    uint64_t t0 = core_time_ns();
    const scn_scene *s = w->scene;
    memset(stats, 0, sizeof *stats);
    stats->anisotropy = slot->exact_textures ? 1.0f : w->sys->anisotropy;
    rec r = { .w = w, .slot = slot, .cmd = cmd, .t = t, .set = settings, .pose = pose, .stats = stats };
    r.pipes = rdr__pipes(w, t->color_format, settings->shading == RDR_SHADING_UNLIT);
    rdr__geometry_swap(w, frames, stats);

    float *inst = slot->instances.mapped;
    glm_mat4_identity((vec4 *)inst);
    for (uint32_t m = 0; m < s->mover_count; m++) memcpy(&inst[16 * (m + 1)], pose->matrix[m], 64);

    sh_frame *fr = slot->frame.mapped;
    memset(fr, 0, sizeof *fr);
    memcpy(fr->ambient, s->ambient, 3 * sizeof(float));
    memcpy(fr->background, s->background, 3 * sizeof(float));
    uint32_t nl = CORE_MIN(s->light_count, (uint32_t)SH_MAX_LIGHTS);
    fr->counts[0] = nl;
    fr->counts[1] = settings->shadows ? 1u : 0u;
    for (uint32_t i = 0; i < nl; i++) {
        memcpy(fr->lights[i].position, s->lights[i].position, 3 * sizeof(float));
        for (int k = 0; k < 3; k++) fr->lights[i].radiance[k] = s->lights[i].color[k] * s->lights[i].intensity;
    }

    update_mirrors(w, pose);
    update_curved(w, pose);
    w->frame_serial++;
    bool flat = settings->method == RDR_METHOD_FLAT;
    rdr_tree_build(w->tree,
                   &(rdr_tree_desc){
                       .eye = { view->eye[0], view->eye[1], view->eye[2] },
                       .at = { view->at[0], view->at[1], view->at[2] },
                       .up = { view->up[0], view->up[1], view->up[2] },
                       .fov_deg = view->fov_deg,
                       .width = t->width,
                       .height = t->height,
                       .max_depth = flat ? 0 : (uint32_t)settings->depth,
                   },
                   w->mirrors, flat ? 0 : w->mirror_count, w->curved, flat ? 0 : w->curved_count);
    sh_pass *passes = slot->passes.mapped;
    for (uint32_t i = 0; i < w->tree->count; i++) {
        const rdr_node *n = &w->tree->nodes[i];
        memcpy(passes[i].viewproj, n->viewproj, 64);
        memcpy(passes[i].clip_plane, n->clip_plane, 16);
        memcpy(passes[i].eye, n->eye, 12);
        passes[i].eye[3] = 1.0f;
        if (n->level == 1) stats->portals_visible++;
    }
    stats->portal_nodes = w->tree->count - 1;
    stats->truncated = w->tree->truncated;

    // Virtual objects: take what landed, ask for what is missing or stale;
    // mirage render waits for them so that its frames are deterministic.
    rdr__vo_pump(w, frames, stats);
    if (!flat) rdr__vo_request(w, t, pose, settings, stats);
    if (w->vo.sync && w->vo.system && stats->requests) {
        // Until every window's object is current: a request the queue refused
        // (full, or its lock busy that instant) is made again once it drained.
        uint64_t tw = core_time_ns();
        for (int round = 0; round < 64; round++) {
            vob_system_drain(w->vo.system);
            rdr__vo_pump(w, frames, stats);
            uint32_t before = stats->requests;
            rdr__vo_request(w, t, pose, settings, stats);
            if (stats->requests == before) break;
        }
        stats->waited = true;
        stats->regen_ms = (double)(core_time_ns() - tw) * 1e-6;
    }
    rdr__vo_evict(w, frames);

    vkCmdResetQueryPool(cmd, slot->queries, 0, RDR_MAX_NODES);
    // Reversed depth clears to 0 (far); the stencil starts at level 0.
    VkRenderingAttachmentInfo depth_stencil = {
        .sType = VK_STRUCTURE_TYPE_RENDERING_ATTACHMENT_INFO,
        .imageView = t->depth_view,
        .imageLayout = VK_IMAGE_LAYOUT_DEPTH_STENCIL_ATTACHMENT_OPTIMAL,
        .loadOp = VK_ATTACHMENT_LOAD_OP_CLEAR,
        .storeOp = VK_ATTACHMENT_STORE_OP_DONT_CARE,
        .clearValue = { .depthStencil = { 0.0f, 0 } },
    };
    VkClearValue clear_color = { .color = { { s->background[0], s->background[1], s->background[2], 1.0f } } };
    vkCmdBeginRendering(cmd, &(VkRenderingInfo){
                                 .sType = VK_STRUCTURE_TYPE_RENDERING_INFO,
                                 .renderArea = { { 0, 0 }, { t->width, t->height } },
                                 .layerCount = 1,
                                 .colorAttachmentCount = 1,
                                 .pColorAttachments = &(VkRenderingAttachmentInfo){
                                     .sType = VK_STRUCTURE_TYPE_RENDERING_ATTACHMENT_INFO,
                                     .imageView = t->color_view,
                                     .imageLayout = VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL,
                                     .loadOp = VK_ATTACHMENT_LOAD_OP_CLEAR,
                                     .storeOp = VK_ATTACHMENT_STORE_OP_STORE,
                                     .clearValue = clear_color,
                                 },
                                 .pDepthAttachment = &depth_stencil,
                                 .pStencilAttachment = &depth_stencil,
                             });
    vkCmdSetViewport(cmd, 0, 1, &(VkViewport){ 0, 0, (float)t->width, (float)t->height, 0.0f, 1.0f });
    vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, w->layout, 0, 1,
                            &slot->set[settings->shading == RDR_SHADING_UNLIT ? 1 : 0], 0, NULL);
    vkCmdBindVertexBuffers(cmd, 0, 1, &w->vertices.buffer, (VkDeviceSize[]){ 0 });
    vkCmdBindIndexBuffer(cmd, w->indices.buffer, 0, VK_INDEX_TYPE_UINT32);
    memset(slot->query_level1, 0, sizeof slot->query_level1);
    memset(slot->query_window, 0, sizeof slot->query_window);
    // A node draws all its chunks before it recurses: one scratch array will do.
    r.order = core_malloc(sizeof *r.order * (s->chunk_count ? s->chunk_count : 1));
    record_node(&r, 0);
    core_free(r.order);
    record_overlay(&r, overlay);
    vkCmdEndRendering(cmd);
    slot->query_count = r.queries;
    slot->queries_pending = true;
    stats->record_ms = (double)(core_time_ns() - t0) * 1e-6;
}

void rdr__slot_collect(rdr_world *w, rdr_slot *slot, rdr_stats *stats)
{
    if (!slot->queries_pending) return;
    slot->queries_pending = false;
    if (slot->query_count == 0) return;
    uint64_t results[RDR_MAX_NODES];
    // Query i belongs to node i; the root (0) has none.
    if (slot->query_count < 2) return;
    VkResult res = vkGetQueryPoolResults(w->sys->dev->device, slot->queries, 1, slot->query_count - 1,
                                         sizeof results, results + 1, sizeof(uint64_t),
                                         VK_QUERY_RESULT_64_BIT);
    if (res != VK_SUCCESS) return; // not available: leave the count at 0
    uint64_t px[4] = { 0 };
    for (uint32_t i = 1; i < slot->query_count; i++) {
        px[slot->query_level1[i]] += results[i];
        // A curved window that marked no pixel (its portal hidden behind
        // something nearer) needs no new virtual object while it stays so.
        rdr_vo_entry *e = slot->query_window[i] ? rdr__vo_find(w, slot->query_window[i]) : NULL;
        if (e) e->hidden = results[i] == 0;
    }
    uint64_t aa2 = slot->aa2 ? slot->aa2 : 1;
    stats->portal_pixels_planar = (uint32_t)(px[RDR_PORTAL_PLANAR] / aa2);
    stats->portal_pixels_curved = (uint32_t)(px[RDR_PORTAL_CURVED] / aa2);
    stats->portal_pixels_glass = (uint32_t)(px[RDR_PORTAL_GLASS] / aa2);
    stats->portal_pixels = (uint32_t)((px[1] + px[2] + px[3]) / aa2);
}
