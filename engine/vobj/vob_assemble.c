/* vob_assemble: a request's meshed tiles -> one virtual object.
 *
 * Mirage's placement: the tiles' pieces (vob_mesh.c) in one vertex array;
 * a ray on the border between two tiles is traced by both, bit for bit
 * alike, so the vertices on a tile's border are stored once. Both
 * placements are then cut into chunks of whole tiles (or runs of
 * triangles) over at most 65,536 vertices each, so that indices take 16
 * bits; drawn in order, every chunk's cells, then every chunk's slivers.
 *
 * The paper's placement: each hit goes to the nearest vertex of its receiver
 * triangle, the closest hit wins, and the receiver triangles whose three
 * vertices were all reached are drawn in their own connectivity.
 */
#include <math.h>
#include <string.h>

#include "core.h"
#include "core_math.h"
#include "vob.h"
#include "vob_local.h"

void vob_result_free(vob_result *r)
{
    if (!r) return;
    core_free(r->vertices);
    core_free(r->indices);
    core_free(r->chunks);
    core_free(r);
}

uint64_t vob_result_bytes(const vob_result *r)
{
    return (uint64_t)r->vertex_count * sizeof(vob_vertex) + (uint64_t)r->index_count * sizeof(uint16_t);
}

/* ---- chunks: a mesh over global vertex ids -> runs of at most
 * VOB_CHUNK_VERTICES vertices with 16-bit indices. Groups (tiles, or runs
 * of the paper's triangles) are never split: a chunk takes the next group
 * while the vertices it adds fit, so a vertex is stored again only where
 * groups of two chunks share it (a tile row's border). ---- */
typedef struct chunker {
    const vob_vertex *gv;         /* the global vertices */
    uint32_t *chunk_of, *local;   /* per global vertex: the chunk (+ 1) holding it, its place there */
    uint32_t *group_of;           /* per global vertex: the group (+ 1) last counting it */
    vob_vertex *v;
    size_t nv, vcap;
    uint16_t *idx;
    size_t ni, icap;
    uint32_t *part[2];            /* the open chunk's base and over indices (local) */
    size_t np[2], pcap[2];
    vob_chunk *chunks;
    size_t nc, ccap;
    uint32_t open_vertices;       /* in the open chunk */
} chunker;

static void chunk_close(chunker *k)
{
    if (!k->np[0] && !k->np[1]) return;
    k->chunks = core_grow(k->chunks, sizeof *k->chunks, k->nc + 1, &k->ccap);
    k->chunks[k->nc++] = (vob_chunk){ .base_vertex = (uint32_t)(k->nv - k->open_vertices),
                                      .first_index = (uint32_t)k->ni,
                                      .base_count = (uint32_t)k->np[0],
                                      .over_count = (uint32_t)k->np[1] };
    k->idx = core_grow(k->idx, sizeof *k->idx, k->ni + k->np[0] + k->np[1], &k->icap);
    for (int p = 0; p < 2; p++)
        for (size_t i = 0; i < k->np[p]; i++) k->idx[k->ni++] = (uint16_t)k->part[p][i];
    k->np[0] = k->np[1] = 0;
    k->open_vertices = 0;
}

/* Group g's triangles: n[p] global indices of part p (base, over). */
static void chunk_group(chunker *k, uint32_t g, const uint32_t *const ids[2], const size_t n[2])
{
    uint32_t cur = (uint32_t)k->nc + 1, add = 0;
    for (int p = 0; p < 2; p++)
        for (size_t i = 0; i < n[p]; i++) {
            uint32_t id = ids[p][i];
            if (k->chunk_of[id] != cur && k->group_of[id] != g + 1) add++;
            k->group_of[id] = g + 1;
        }
    CORE_ASSERT(add <= VOB_CHUNK_VERTICES);
    if (k->open_vertices + add > VOB_CHUNK_VERTICES) {
        chunk_close(k);
        cur = (uint32_t)k->nc + 1;
    }
    for (int p = 0; p < 2; p++) {
        k->part[p] = core_grow(k->part[p], sizeof(uint32_t), k->np[p] + n[p], &k->pcap[p]);
        for (size_t i = 0; i < n[p]; i++) {
            uint32_t id = ids[p][i];
            if (k->chunk_of[id] != cur) {
                k->chunk_of[id] = cur;
                k->local[id] = k->open_vertices++;
                k->v = core_grow(k->v, sizeof *k->v, k->nv + 1, &k->vcap);
                k->v[k->nv++] = k->gv[id];
            }
            k->part[p][k->np[p]++] = k->local[id];
        }
    }
}

static void chunker_init(chunker *k, const vob_vertex *gv, size_t nv)
{
    memset(k, 0, sizeof *k);
    k->gv = gv;
    k->chunk_of = core_calloc(nv ? nv : 1, sizeof(uint32_t));
    k->local = core_malloc((nv ? nv : 1) * sizeof(uint32_t));
    k->group_of = core_calloc(nv ? nv : 1, sizeof(uint32_t));
}

/* Closes the last chunk and hands the mesh to res. */
static void chunker_finish(chunker *k, vob_result *res)
{
    chunk_close(k);
    res->vertices = k->v;
    res->vertex_count = (uint32_t)k->nv;
    res->indices = k->idx;
    res->index_count = (uint32_t)k->ni;
    res->chunks = k->chunks;
    res->chunk_count = (uint32_t)k->nc;
    core_free(k->chunk_of);
    core_free(k->local);
    core_free(k->group_of);
    core_free(k->part[0]);
    core_free(k->part[1]);
}

typedef struct vertex_claim {
    float dist2;            /* squared distance of the winning hit to the vertex; < 0: unclaimed */
    uint32_t hit;           /* its index in the grid */
} vertex_claim;

/* grid: the request's nx x ny lattice rays (n of them, 0 for none). */
static void assemble_paper(const vob_ctx *c, const vob_request *r, const vob_hit *grid, uint32_t nx, uint32_t n,
                           vob_mesh *m)
{
    const scn_scene *s = c->scene;
    vertex_claim *claim = core_malloc((s->vertex_count ? s->vertex_count : 1) * sizeof *claim);
    for (uint32_t i = 0; i < s->vertex_count; i++) claim[i].dist2 = -1;
    uint8_t *reached = core_calloc(s->tri_count ? s->tri_count : 1, 1);
    for (uint32_t i = 0; i < n; i++) {
        const vob_hit *h = &grid[i];
        if (h->status != VOB_SURFACE) continue;
        // The nearest vertex of the hit triangle; the closest hit wins.
        float b[3] = { 1.0f - h->bary[0] - h->bary[1], h->bary[0], h->bary[1] };
        int k = b[0] >= b[1] && b[0] >= b[2] ? 0 : b[1] >= b[2] ? 1 : 2;
        uint32_t v = s->indices[h->tri * 3 + k];
        vec3 p;
        glm_vec3_copy((float *)s->vertices[v].pos, p);
        int32_t mover = s->objects[s->tri_object[h->tri]].mover;
        if (mover >= 0) glm_mat4_mulv3((vec4 *)c->pose->matrix[mover], p, 1.0f, p);
        float d2 = glm_vec3_distance2(p, (float *)h->pos);
        if (claim[v].dist2 < 0 || d2 < claim[v].dist2) {
            claim[v].dist2 = d2;
            claim[v].hit = i;
        }
        reached[h->tri] = 1;
    }
    // Triangles of every object the rays reached, drawn where all three vertices have a place.
    uint8_t *obj_hit = core_calloc(s->object_count ? s->object_count : 1, 1);
    for (uint32_t t = 0; t < s->tri_count; t++)
        if (reached[t]) obj_hit[s->tri_object[t]] = 1;
    for (uint32_t t = 0; t < s->tri_count; t++) {
        if (!obj_hit[s->tri_object[t]]) continue;
        const uint32_t *ix = &s->indices[t * 3];
        if (claim[ix[0]].dist2 < 0 || claim[ix[1]].dist2 < 0 || claim[ix[2]].dist2 < 0) continue;
        vob_vertex v[3];
        for (int k = 0; k < 3; k++) {
            uint32_t hi = claim[ix[k]].hit;
            float px = (float)r->x0 + 0.5f + (float)((hi % nx) * r->spacing);
            float py = (float)r->y0 + 0.5f + (float)((hi / nx) * r->spacing);
            vob__vertex_of(r, &grid[hi], px, py, &v[k]);
            // The real vertex, not the hit: the paper moves the mesh vertex.
            v[k].tri = t;
            v[k].bary[0] = k == 1 ? 65535 : 0;
            v[k].bary[1] = k == 2 ? 65535 : 0;
        }
        vob__mesh_tri(m, VOB_PART_BASE, vob__mesh_vertex(m, &v[0]), vob__mesh_vertex(m, &v[1]), vob__mesh_vertex(m, &v[2]));
    }
    core_free(obj_hit);
    core_free(reached);
    core_free(claim);
}

vob_result *vob_assemble(const vob_ctx *c, const vob_request *r, const vob_tile *tiles, uint32_t tile_count)
{
    uint64_t t0 = core_time_ns();
    uint32_t nx, ny;
    vob_grid_size(r, &nx, &ny);
    vob_result *res = core_calloc(1, sizeof *res);
    res->request = r->id;
    res->window = r->window;
    res->pose_version = r->pose_version;
    res->req = *r;
    res->grid_rays = nx * ny;
    for (uint32_t t = 0; t < tile_count; t++) {
        const vob_tile *tile = &tiles[t];
        CORE_ASSERT(tile->index == t);
        res->rays += tile->rays;
        res->paths += tile->paths;
        res->cells += tile->cells;
        res->torn_cells += tile->torn_cells;
        res->refined_cells += tile->refined_cells;
        res->coarsened_cells += tile->coarsened_cells;
        res->leaves += tile->leaves;
        res->dropped += tile->dropped;
    }
    res->shadow_pieces = tile_count > 0;
    for (uint32_t t = 0; t < tile_count; t++) res->shadow_pieces &= tiles[t].shadow_pieces;
    if (r->method == VOB_PAPER) {
        // All distinct grid rays (tiles share their last row and column).
        vob_hit *grid = core_malloc((size_t)nx * ny * sizeof *grid);
        for (uint32_t t = 0; t < tile_count; t++) {
            const vob_tile *tile = &tiles[t];
            for (uint32_t j = 0; j < tile->nj; j++)
                for (uint32_t i = 0; i < tile->ni; i++)
                    grid[(tile->j0 + j) * nx + tile->i0 + i] = tile->hits[j * (VOB_TILE + 1) + i];
        }
        vob_mesh m = { 0 };
        assemble_paper(c, r, grid, nx, tile_count ? nx * ny : 0, &m);
        core_free(grid);
        chunker k;
        chunker_init(&k, m.v, m.count);
        const size_t run = 3 * 4096; // triangles a group
        for (size_t at = 0; at < m.icount[VOB_PART_BASE]; at += run) {
            const uint32_t *ids[2] = { m.idx[VOB_PART_BASE] + at, NULL };
            const size_t n[2] = { CORE_MIN(run, m.icount[VOB_PART_BASE] - at), 0 };
            chunk_group(&k, (uint32_t)(at / run), ids, n);
        }
        chunker_finish(&k, res);
        vob__mesh_free(&m);
    } else {
        // All the tiles' vertices in one array. A ray on the border between
        // two tiles is traced by both, bit for bit alike: the vertices on a
        // tile's border are stored once (the rest are its own).
        size_t ni = 0, nv = 0, ne = 0; // ni: the most indices a tile has
        uint32_t *base = core_malloc((tile_count ? tile_count : 1) * sizeof *base);
        for (uint32_t t = 0; t < tile_count; t++) {
            ni = CORE_MAX(ni, (size_t)tiles[t].index_count);
            base[t] = (uint32_t)nv;
            nv += tiles[t].vertex_count;
            ne += tiles[t].edge_vertices;
        }
        vob_mesh m = { 0 };
        vob__mesh_reserve(&m, ne);
        m.v = core_grow(m.v, sizeof *m.v, nv ? nv : 1, &m.cap);
        uint32_t *remap = core_malloc((nv ? nv : 1) * sizeof *remap);
        for (uint32_t t = 0; t < tile_count; t++) {
            const vob_tile *tile = &tiles[t];
            for (uint32_t k = 0; k < tile->edge_vertices; k++) remap[base[t] + k] = vob__mesh_vertex(&m, &tile->vertices[k]);
        }
        for (uint32_t t = 0; t < tile_count; t++) {
            const vob_tile *tile = &tiles[t];
            uint32_t own = tile->vertex_count - tile->edge_vertices;
            if (own) memcpy(m.v + m.count, tile->vertices + tile->edge_vertices, own * sizeof *m.v);
            for (uint32_t k = 0; k < own; k++) remap[base[t] + tile->edge_vertices + k] = (uint32_t)(m.count + k);
            m.count += own;
        }
        // Chunks of whole tiles: each tile's cells, and what is drawn over
        // every tile's cells.
        chunker k;
        chunker_init(&k, m.v, m.count);
        uint32_t *ids = core_malloc((ni ? ni : 1) * sizeof *ids);
        for (uint32_t t = 0; t < tile_count; t++) {
            const vob_tile *tile = &tiles[t];
            for (uint32_t i = 0; i < tile->index_count; i++) ids[i] = remap[base[t] + tile->indices[i]];
            const uint32_t *part[2] = { ids, ids + tile->over_first };
            const size_t n[2] = { tile->over_first, tile->index_count - tile->over_first };
            chunk_group(&k, t, part, n);
        }
        core_free(ids);
        chunker_finish(&k, res);
        core_free(base);
        core_free(remap);
        vob__mesh_free(&m);
    }
    res->assemble_ms = (double)(core_time_ns() - t0) * 1e-6;
    return res;
}
