/* vob_blob: a traced tile as one flat little-endian byte blob, and back.
 *
 * A blob comes from another machine: every field is checked before anything
 * is kept, so that meshing may trust a tile read here as it trusts one
 * traced here (receiver triangles inside the scene, refined cells whole). */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "core.h"
#include "vob.h"

#define BLOB_MAGIC 0x3154564du /* "MVT1" */
#define BLOB_FORMAT 1u
#define HEADER_BYTES (4 + 4 + 8 + 4 * 5 + 8 + 4 * 5 + 8 + 1 + 4)
#define HIT_BYTES (1 + 1 + 2 + 4 * 3 + 4 * 23 + 8)
#define FINE_BYTES (4 + HIT_BYTES)
#define SUM_BYTES 8

typedef struct writer { uint8_t *p; } writer;
typedef struct reader { const uint8_t *p; } reader;

static void put(writer *w, uint64_t v, int bytes)
{
    for (int i = 0; i < bytes; i++) *w->p++ = (uint8_t)(v >> (8 * i));
}
static void put_f(writer *w, float f)
{
    uint32_t u;
    memcpy(&u, &f, 4);
    put(w, u, 4);
}
static uint64_t get(reader *r, int bytes)
{
    uint64_t v = 0;
    for (int i = 0; i < bytes; i++) v |= (uint64_t)*r->p++ << (8 * i);
    return v;
}
static float get_f(reader *r)
{
    uint32_t u = (uint32_t)get(r, 4);
    float f;
    memcpy(&f, &u, 4);
    return f;
}

static uint64_t checksum(const uint8_t *p, size_t n)
{
    uint64_t h = 1469598103934665603ull;
    for (size_t i = 0; i < n; i++) h = (h ^ p[i]) * 1099511628211ull;
    return h;
}

/* The 23 floats of a hit, in blob order. */
static float *hit_floats(vob_hit *h, float *f[23])
{
    float *all[] = { &h->length, h->dir, h->dir + 1, h->dir + 2, h->pos, h->pos + 1, h->pos + 2, h->normal,
                     h->normal + 1, h->normal + 2, h->uv, h->uv + 1, h->bary, h->bary + 1, h->to_viewer,
                     h->to_viewer + 1, h->to_viewer + 2, h->weight, h->weight + 1, h->weight + 2, h->add, h->add + 1,
                     h->add + 2 };
    memcpy(f, all, sizeof all);
    return f[0];
}

static void put_hit(writer *w, const vob_hit *h)
{
    put(w, h->status, 1);
    put(w, h->events, 1);
    put(w, h->rays, 2);
    put(w, h->tri, 4);
    put(w, h->material, 4);
    put(w, h->signature, 4);
    float *f[23];
    hit_floats((vob_hit *)h, f);
    for (int k = 0; k < 23; k++) put_f(w, *f[k]);
    put(w, h->lights, 8);
}

static void get_hit(reader *r, vob_hit *h)
{
    memset(h, 0, sizeof *h);
    h->status = (uint8_t)get(r, 1);
    h->events = (uint8_t)get(r, 1);
    h->rays = (uint16_t)get(r, 2);
    h->tri = (uint32_t)get(r, 4);
    h->material = (uint32_t)get(r, 4);
    h->signature = (uint32_t)get(r, 4);
    float *f[23];
    hit_floats(h, f);
    for (int k = 0; k < 23; k++) *f[k] = get_f(r);
    h->lights = get(r, 8);
}

size_t vob_tile_blob_size(const vob_tile *t)
{
    return HEADER_BYTES + (size_t)t->ni * t->nj * HIT_BYTES + (size_t)t->fine_count * FINE_BYTES + SUM_BYTES;
}

size_t vob_tile_write(const vob_tile *t, uint8_t *buf)
{
    writer w = { buf };
    put(&w, BLOB_MAGIC, 4);
    put(&w, BLOB_FORMAT, 4);
    put(&w, t->request, 8);
    put(&w, t->index, 4);
    put(&w, t->i0, 4);
    put(&w, t->j0, 4);
    put(&w, t->ni, 4);
    put(&w, t->nj, 4);
    put(&w, t->rays, 8);
    put(&w, t->paths, 4);
    put(&w, t->cells, 4);
    put(&w, t->torn_cells, 4);
    put(&w, t->refined_cells, 4);
    put(&w, t->coarsened_cells, 4);
    put(&w, t->refined, 8);
    put(&w, t->shadow_pieces, 1);
    put(&w, t->fine_count, 4);
    for (uint32_t j = 0; j < t->nj; j++)
        for (uint32_t i = 0; i < t->ni; i++) put_hit(&w, &t->hits[j * (VOB_TILE + 1) + i]);
    for (uint32_t k = 0; k < t->fine_count; k++) {
        put(&w, t->fine[k].a, 2);
        put(&w, t->fine[k].b, 2);
        put_hit(&w, &t->fine[k].hit);
    }
    put(&w, checksum(buf, (size_t)(w.p - buf)), 8);
    return (size_t)(w.p - buf);
}

/* Whether a hit could have come from tracing request r in scene s. */
static bool hit_ok(const scn_scene *s, const vob_request *r, const vob_hit *h)
{
    if (h->status > VOB_BACKGROUND || h->events > r->depth) return false;
    float *f[23];
    hit_floats((vob_hit *)h, f);
    for (int k = 0; k < 23; k++)
        if (!isfinite(*f[k])) return false;
    if (h->status == VOB_SURFACE) return h->tri < s->tri_count && h->material < s->material_count;
    if (h->status == VOB_BACKGROUND) return h->material == s->material_count;
    return true;
}

int vob_tile_read(const scn_scene *s, const vob_request *r, uint32_t index, const uint8_t *buf, size_t len,
                  vob_tile *out, char *err, size_t err_size)
{
#define BAD(...) do { snprintf(err, err_size, __VA_ARGS__); goto fail; } while (0)
    memset(out, 0, sizeof *out);
    if (len < HEADER_BYTES + SUM_BYTES) BAD("tile blob: %zu bytes, shorter than its header", len);
    reader rd = { buf };
    uint32_t magic = (uint32_t)get(&rd, 4), format = (uint32_t)get(&rd, 4);
    if (magic != BLOB_MAGIC) BAD("tile blob: not a tile (magic %08x)", magic);
    if (format != BLOB_FORMAT) BAD("tile blob: format %u (this build reads %u)", format, BLOB_FORMAT);
    out->request = get(&rd, 8);
    out->index = (uint32_t)get(&rd, 4);
    out->i0 = (uint32_t)get(&rd, 4);
    out->j0 = (uint32_t)get(&rd, 4);
    out->ni = (uint32_t)get(&rd, 4);
    out->nj = (uint32_t)get(&rd, 4);
    out->rays = get(&rd, 8);
    out->paths = (uint32_t)get(&rd, 4);
    out->cells = (uint32_t)get(&rd, 4);
    out->torn_cells = (uint32_t)get(&rd, 4);
    out->refined_cells = (uint32_t)get(&rd, 4);
    out->coarsened_cells = (uint32_t)get(&rd, 4);
    out->refined = get(&rd, 8);
    uint8_t pieces = (uint8_t)get(&rd, 1);
    uint32_t fine_count = (uint32_t)get(&rd, 4);
    // The place the request gives this tile.
    uint32_t nx, ny;
    vob_grid_size(r, &nx, &ny);
    uint32_t tx = (nx - 1 + VOB_TILE - 1) / VOB_TILE, sp = r->spacing;
    uint32_t i0 = (index % tx) * VOB_TILE, j0 = (index / tx) * VOB_TILE;
    if (out->request != r->id || out->index != index)
        BAD("tile blob: answers request %llu tile %u, not request %llu tile %u", (unsigned long long)out->request,
            out->index, (unsigned long long)r->id, index);
    if (index >= vob_tile_count(r) || out->i0 != i0 || out->j0 != j0 ||
        out->ni != CORE_MIN((uint32_t)VOB_TILE + 1, nx - i0) || out->nj != CORE_MIN((uint32_t)VOB_TILE + 1, ny - j0))
        BAD("tile blob: tile %u at %u,%u (%ux%u rays) is not the request's", index, out->i0, out->j0, out->ni, out->nj);
    uint32_t fw = (out->ni - 1) * sp + 1, fh = (out->nj - 1) * sp + 1;
    if (pieces > 1 || fine_count > fw * fh)
        BAD("tile blob: tile %u: flags %u, %u refinement rays", index, pieces, fine_count);
    size_t want = HEADER_BYTES + (size_t)out->ni * out->nj * HIT_BYTES + (size_t)fine_count * FINE_BYTES + SUM_BYTES;
    if (len != want) BAD("tile blob: tile %u: %zu bytes, %zu expected (truncated or padded)", index, len, want);
    uint64_t sum = 0;
    for (int i = 0; i < 8; i++) sum |= (uint64_t)buf[len - 8 + i] << (8 * i);
    if (sum != checksum(buf, len - 8)) BAD("tile blob: tile %u: checksum mismatch (corrupted)", index);
    out->shadow_pieces = pieces;
    for (uint32_t j = 0; j < out->nj; j++)
        for (uint32_t i = 0; i < out->ni; i++) {
            vob_hit *h = &out->hits[j * (VOB_TILE + 1) + i];
            get_hit(&rd, h);
            if (!hit_ok(s, r, h)) BAD("tile blob: tile %u: lattice ray %u,%u is not a traced ray", index, i, j);
        }
    // Refined cells inside the tile, only for Mirage's placement and spacing > 1.
    uint64_t inside = 0;
    for (uint32_t j = 0; j + 1 < out->nj; j++)
        for (uint32_t i = 0; i + 1 < out->ni; i++) inside |= 1ull << (j * VOB_TILE + i);
    if ((out->refined & ~inside) || ((r->method != VOB_MIRAGE || sp == 1) && out->refined) ||
        (uint32_t)__builtin_popcountll(out->refined) != out->refined_cells)
        BAD("tile blob: tile %u: refined cells %016llx (%u) do not fit", index, (unsigned long long)out->refined,
            out->refined_cells);
    out->fine = core_malloc((fine_count ? fine_count : 1) * sizeof *out->fine);
    out->fine_count = fine_count;
    uint32_t prev = 0;
    for (uint32_t k = 0; k < fine_count; k++) {
        vob_fine_hit *f = &out->fine[k];
        f->a = (uint16_t)get(&rd, 2);
        f->b = (uint16_t)get(&rd, 2);
        get_hit(&rd, &f->hit);
        uint32_t key = (uint32_t)f->b << 16 | f->a;
        if (f->a >= fw || f->b >= fh || (f->a % sp == 0 && f->b % sp == 0) || (k && key <= prev) ||
            !hit_ok(s, r, &f->hit))
            BAD("tile blob: tile %u: refinement ray %u at %u,%u is out of place or not a traced ray", index, k, f->a,
                f->b);
        prev = key;
        // It must lie in (or on the border of) a refined cell.
        bool in_refined = false;
        for (int dj = -1; dj <= 0 && !in_refined; dj++)
            for (int di = -1; di <= 0 && !in_refined; di++) {
                int ci = (int)(f->a / sp) + ((f->a % sp) ? 0 : di), cj = (int)(f->b / sp) + ((f->b % sp) ? 0 : dj);
                if (ci >= 0 && cj >= 0 && ci + 1 < (int)out->ni && cj + 1 < (int)out->nj)
                    in_refined = out->refined >> (cj * VOB_TILE + ci) & 1;
            }
        if (!in_refined) BAD("tile blob: tile %u: refinement ray at %u,%u is in no refined cell", index, f->a, f->b);
    }
    {
        // Every refined cell must be whole (meshing reads all its rays): the
        // rays, distinct and each in a refined cell, are as many as the
        // distinct positions the refined cells need.
        uint8_t *need = core_calloc((size_t)fw * fh, 1);
        uint32_t needed = 0;
        for (uint32_t j = 0; j + 1 < out->nj; j++)
            for (uint32_t i = 0; i + 1 < out->ni; i++) {
                if (!(out->refined >> (j * VOB_TILE + i) & 1)) continue;
                for (uint32_t b = 0; b <= sp; b++)
                    for (uint32_t a = 0; a <= sp; a++) {
                        uint32_t fa = i * sp + a, fb = j * sp + b;
                        if ((fa % sp == 0 && fb % sp == 0) || need[(size_t)fb * fw + fa]) continue;
                        need[(size_t)fb * fw + fa] = 1;
                        needed++;
                    }
            }
        core_free(need);
        if (needed != fine_count)
            BAD("tile blob: tile %u: %u refinement rays, the refined cells need %u", index, fine_count, needed);
    }
    return CORE_OK;
fail:
    vob_tile_release(out);
    memset(out, 0, sizeof *out);
    return CORE_EINVAL;
#undef BAD
}
