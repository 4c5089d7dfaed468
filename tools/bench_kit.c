/* bench_kit: what the benchmarks share (see bench_kit.h). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "bench_kit.h"
#include "core.h"
#include "core_math.h"
#include "lvl.h"
#include "ray.h"
#include "shd.h"

float bench_tolerance = VOB_DEFAULT_TOLERANCE;

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

double bench_quantile(double *v, size_t n, double q)
{
    if (!n) return 0;
    qsort(v, n, sizeof *v, cmp_double);
    return v[(size_t)((double)(n - 1) * q + 0.5)];
}

double bench_ms_since(uint64_t t0) { return (double)(core_time_ns() - t0) * 1e-6; }

void bench_sleep_us(long us)
{
    struct timespec ts = { us / 1000000, (us % 1000000) * 1000 };
    nanosleep(&ts, NULL);
}

int bench_level_load(bench_level *L, const char *name)
{
    memset(L, 0, sizeof *L);
    snprintf(L->name, sizeof L->name, "%s", name);
    char path[SCN_PATH_MAX], err[1024];
    if (lvl_resolve(name, path, sizeof path, err, sizeof err) || lvl_load(path, &L->s, err, sizeof err)) {
        fprintf(stderr, "%s\n", err);
        return 1;
    }
    const scn_scene *s = L->s;
    scn_pose_init(&L->pose, s);
    if (ray_world_create(s, 1, &L->rays, err, sizeof err)) {
        fprintf(stderr, "%s: %s\n", s->path, err);
        return 1;
    }
    ray_world_set_pose(L->rays, &L->pose);
    L->tri_portal = vob_tri_portals(s);
    shd_mesh sm;
    shd_stats ss;
    uint64_t t0 = core_time_ns();
    if (shd_compute(s, &L->pose, L->rays, 1, &sm, &ss)) {
        fprintf(stderr, "%s: shadow classification failed\n", s->path);
        return 1;
    }
    L->shadow = vob_shadow_create(s, &sm);
    L->shadow_ms = bench_ms_since(t0);
    shd_mesh_free(&sm);
    L->ctx = (vob_ctx){ .scene = s, .rays = L->rays, .pose = &L->pose, .tri_portal = L->tri_portal,
                        .shadow = L->shadow };
    // As rdr_world.c and rdr_draw.c: planar mirrors by plane and triangles,
    // every other portal (curved mirrors, glass) by its bounds, at this pose.
    uint32_t tris = 0;
    for (uint32_t i = 0; i < s->portal_count; i++)
        if (scn_portal_is_planar_mirror(&s->portals[i])) {
            L->mirror_count++;
            tris += s->portals[i].index_count / 3;
        }
    L->mirrors = core_calloc(L->mirror_count ? L->mirror_count : 1, sizeof *L->mirrors);
    L->mirror_tris = core_malloc((tris ? tris : 1) * 9 * sizeof(float));
    L->curved = core_calloc(s->portal_count ? s->portal_count : 1, sizeof *L->curved);
    float *at = L->mirror_tris;
    uint32_t m = 0;
    for (uint32_t i = 0; i < s->portal_count; i++) {
        const scn_portal *p = &s->portals[i];
        mat4 mm;
        scn_pose_mover_matrix(&L->pose, p->mover, (float *)mm);
        if (scn_portal_is_planar_mirror(p)) {
            rdr_mirror *mr = &L->mirrors[m++];
            mr->portal = i;
            mr->tris = at;
            mr->tri_count = p->index_count / 3;
            memcpy(mr->ks, s->materials[p->material].ks, sizeof mr->ks);
            for (uint32_t k = 0; k < p->index_count; k++) {
                vec3 q;
                glm_mat4_mulv3(mm, (float *)s->vertices[s->draw_indices[p->first_index + k]].pos, 1.0f, q);
                memcpy(&at[k * 3], q, sizeof q);
            }
            at += mr->tri_count * 9;
            core_plane_transform(p->plane, mm, mr->plane);
        } else {
            rdr_curved *c = &L->curved[L->curved_count++];
            c->portal = i;
            vec3 box[2] = { { p->bmin[0], p->bmin[1], p->bmin[2] }, { p->bmax[0], p->bmax[1], p->bmax[2] } }, nb[2];
            glm_aabb_transform(box, mm, nb);
            memcpy(c->bmin, nb[0], sizeof nb[0]);
            memcpy(c->bmax, nb[1], sizeof nb[1]);
        }
    }
    L->tree = core_malloc(sizeof *L->tree);
    return 0;
}

void bench_level_free(bench_level *L)
{
    core_free(L->tree);
    core_free(L->curved);
    core_free(L->mirror_tris);
    core_free(L->mirrors);
    core_free(L->tri_portal);
    vob_shadow_free(L->shadow);
    ray_world_destroy(L->rays);
    if (L->s) scn_pose_deinit(&L->pose);
    scn_destroy(L->s);
}

uint32_t bench_view_requests(bench_level *L, const scn_view *v, uint32_t width, uint32_t height, bool lit, bool shadows,
                              uint64_t *next_id, vob_request *out, uint32_t max, uint32_t *windows)
{
    const scn_scene *s = L->s;
    int depth = s->max_depth;
    rdr_tree_build(L->tree,
                   &(rdr_tree_desc){ .eye = { v->eye[0], v->eye[1], v->eye[2] },
                                     .at = { v->at[0], v->at[1], v->at[2] },
                                     .up = { v->up[0], v->up[1], v->up[2] },
                                     .fov_deg = v->fov_deg,
                                     .width = width,
                                     .height = height,
                                     .max_depth = (uint32_t)depth },
                   L->mirrors, L->mirror_count, L->curved, L->curved_count);
    uint32_t n = 0;
    *windows = 0;
    for (uint32_t i = 0; i < L->tree->count; i++) {
        const rdr_node *nd = &L->tree->nodes[i];
        if (nd->kind != RDR_NODE_VOBJ) continue;
        (*windows)++;
        const rdr_node *parent = &L->tree->nodes[nd->parent];
        const scn_portal *p = &s->portals[L->curved[nd->curved].portal];
        uint32_t spacing = 2, ww = (uint32_t)(nd->rect.x1 - nd->rect.x0), wh = (uint32_t)(nd->rect.y1 - nd->rect.y0);
        while ((uint64_t)((ww + spacing - 1) / spacing + 1) * ((wh + spacing - 1) / spacing + 1) > VOB_MAX_GRID &&
               spacing < VOB_MAX_SPACING)
            spacing++;
        vob_request r = {
            .window = nd->key,
            .scene_hash = s->content_hash,
            .pose_version = L->pose.version,
            .portal = L->curved[nd->curved].portal,
            .eye = { parent->eye[0], parent->eye[1], parent->eye[2] },
            .clip_plane = { parent->clip_plane[0], parent->clip_plane[1], parent->clip_plane[2],
                            parent->clip_plane[3] },
            .x0 = nd->rect.x0, .y0 = nd->rect.y0, .x1 = nd->rect.x1, .y1 = nd->rect.y1,
            .width = width,
            .height = height,
            .spacing = spacing,
            .tolerance = bench_tolerance,
            .shadow_version = lit && shadows ? vob_shadow_version(L->shadow) : 0,
            .depth = depth - (int)parent->level,
            .lit = lit,
            .shadows = lit && shadows,
            .method = VOB_MIRAGE,
        };
        memcpy(r.viewproj, parent->viewproj, sizeof r.viewproj);
        int layers = (p->kind == SCN_MAT_GLASS && lit) ? 2 : 1;
        for (int k = 0; k < layers && n < max; k++) {
            r.layer = (vob_layer)k;
            r.id = ++*next_id;
            out[n++] = r;
        }
    }
    return n;
}


static uint64_t fnv1a(uint64_t h, const void *p, size_t n)
{
    const uint8_t *b = p;
    for (size_t i = 0; i < n; i++) h = (h ^ b[i]) * 0x100000001b3ull;
    return h;
}

uint64_t bench_result_digest(const vob_result *r, uint64_t k)
{
    uint64_t h = fnv1a(0xcbf29ce484222325ull, &k, sizeof k);
    h = fnv1a(h, r->vertices, sizeof *r->vertices * r->vertex_count);
    h = fnv1a(h, r->indices, sizeof *r->indices * r->index_count);
    return fnv1a(h, r->chunks, sizeof *r->chunks * r->chunk_count);
}

double bench_run_path(vob_system *sys, const bench_step *steps, uint32_t nsteps, const scn_pose *pose,
                      bench_path_run *out)
{
    uint64_t t_start = core_time_ns(), k0 = 0;
    uint64_t sub_ns[BENCH_MAX_REQ];
    out->lat_count = 0;
    out->requests = out->rays = out->vertices = 0;
    out->assemble_ms = 0;
    out->digest = 0;
    for (uint32_t st = 0; st < nsteps; st++) {
        const bench_step *p = &steps[st];
        uint64_t t_step = core_time_ns();
        bool at = out->at && st == out->at_step;
        uint64_t base = p->nreq ? p->req[0].id : 0;
        uint32_t sent = 0, got = 0;
        while (got < p->nreq) {
            while (sent < p->nreq && vob_system_submit(sys, &p->req[sent], pose, NULL, 0) == CORE_OK)
                sub_ns[sent++] = core_time_ns();
            if (at && core_time_ns() - t_step >= (uint64_t)BENCH_AT_MS * 1000000) {
                at = false;
                out->at_s = (double)(core_time_ns() - t_start) * 1e-9;
                out->at(out->at_ctx);
            }
            vob_result *res = vob_system_poll(sys);
            if (!res) {
                bench_sleep_us(100);
                continue;
            }
            uint64_t now = core_time_ns();
            uint64_t k = res->request - base;
            if (k < sent) out->lat[out->lat_count++] = (double)(now - sub_ns[k]) * 1e-6;
            out->requests++;
            out->rays += res->rays;
            out->vertices += res->vertex_count;
            out->assemble_ms += res->assemble_ms;
            out->digest += bench_result_digest(res, k0 + k); // a sum: the order results land in does not count
            vob_result_free(res);
            got++;
        }
        if (at) { // the step was through before BENCH_AT_MS: at its end, then
            out->at_s = (double)(core_time_ns() - t_start) * 1e-9;
            out->at(out->at_ctx);
        }
        k0 += p->nreq;
        if (out->step_s) out->step_s[st] = (double)(core_time_ns() - t_step) * 1e-9;
    }
    return (double)(core_time_ns() - t_start) * 1e-9;
}

bench_step *bench_path(bench_level *L, const scn_camera *cam, uint32_t steps, uint32_t width, uint32_t height, bool lit,
                       uint64_t *next_id, bench_path_info *info)
{
    double dur = scn_camera_duration(cam);
    bench_step *path = core_calloc(steps ? steps : 1, sizeof *path);
    *info = (bench_path_info){ 0 };
    for (uint32_t st = 0; st < steps; st++) {
        scn_view v;
        scn_camera_view(cam, steps > 1 ? dur * (double)st / (double)(steps - 1) : 0.0, &v);
        uint32_t windows;
        path[st].nreq = bench_view_requests(L, &v, width, height, lit, false, next_id, path[st].req, BENCH_MAX_REQ,
                                            &windows);
        info->requests += path[st].nreq;
        info->steps_with_windows += path[st].nreq > 0;
        for (uint32_t i = 0; i < path[st].nreq; i++) {
            const vob_request *q = &path[st].req[i];
            info->pixels += (uint64_t)(q->x1 - q->x0) * (uint64_t)(q->y1 - q->y0);
        }
    }
    return path;
}
