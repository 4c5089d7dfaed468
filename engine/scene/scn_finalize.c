/* scn_finalize: what every later stage derives from the loaded scene, once.
 *
 * - movers bound to objects by name;
 * - portals: connected sets of mirror/glass triangles of one material within
 *   one object (connected through shared vertex positions, so a seam in uv
 *   or normal does not split a mirror), each tested for planarity;
 * - chunks: the remaining triangles by mover and by a coarse grid cell, so
 *   that a portal's narrow frustum culls most of the level;
 * - the texture array that raster and tracer sample identically.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include <stb_image_resize.h>

#include "core.h"
#include "core_math.h"
#include "scn.h"

#define CHUNK_CELL 3.0f /* metres, grid cell of a chunk */

/* ---- welding positions ------------------------------------------------------ */
typedef struct weld {
    uint32_t *slot; /* hash table of vertex indices, UINT32_MAX = empty */
    uint32_t mask;
} weld;

static uint64_t hash_bytes(const void *p, size_t n, uint64_t h)
{
    const unsigned char *b = p;
    for (size_t i = 0; i < n; i++) h = (h ^ b[i]) * 1099511628211ull;
    return h;
}

/* For every vertex, the lowest-numbered vertex at exactly the same position. */
static uint32_t *weld_positions(const scn_scene *s)
{
    uint32_t n = s->vertex_count;
    uint32_t size = 16;
    while (size < n * 2u) size <<= 1;
    weld w = { core_malloc(size * sizeof(uint32_t)), size - 1 };
    memset(w.slot, 0xff, size * sizeof(uint32_t));
    uint32_t *canon = core_malloc((n ? n : 1) * sizeof(uint32_t));
    for (uint32_t i = 0; i < n; i++) {
        const float *p = s->vertices[i].pos;
        uint32_t h = (uint32_t)hash_bytes(p, 3 * sizeof(float), 1469598103934665603ull) & w.mask;
        for (;;) {
            uint32_t v = w.slot[h];
            if (v == UINT32_MAX) {
                w.slot[h] = i;
                canon[i] = i;
                break;
            }
            if (memcmp(s->vertices[v].pos, p, 3 * sizeof(float)) == 0) {
                canon[i] = v;
                break;
            }
            h = (h + 1) & w.mask;
        }
    }
    core_free(w.slot);
    return canon;
}

/* ---- union-find ------------------------------------------------------------- */
static uint32_t uf_find(uint32_t *parent, uint32_t x)
{
    while (parent[x] != x) {
        parent[x] = parent[parent[x]];
        x = parent[x];
    }
    return x;
}

static void uf_union(uint32_t *parent, uint32_t a, uint32_t b)
{
    a = uf_find(parent, a);
    b = uf_find(parent, b);
    if (a != b) parent[a < b ? b : a] = a < b ? a : b;
}

static void bounds_reset(float *bmin, float *bmax)
{
    for (int k = 0; k < 3; k++) {
        bmin[k] = INFINITY;
        bmax[k] = -INFINITY;
    }
}

static void bounds_add(float *bmin, float *bmax, const float *p)
{
    for (int k = 0; k < 3; k++) {
        if (p[k] < bmin[k]) bmin[k] = p[k];
        if (p[k] > bmax[k]) bmax[k] = p[k];
    }
}

static bool is_portal_material(const scn_material *m)
{
    return m->kind == SCN_MAT_MIRROR || m->kind == SCN_MAT_GLASS;
}

/* ---- sorting triangles into groups ------------------------------------------ */
typedef struct tri_key {
    uint64_t key;
    uint32_t tri;
} tri_key;

static int cmp_tri_key(const void *a, const void *b)
{
    const tri_key *x = a, *y = b;
    if (x->key != y->key) return x->key < y->key ? -1 : 1;
    return x->tri < y->tri ? -1 : x->tri > y->tri;
}

/* The grid cell of coordinate x, within the 20 bits a sort key gives it:
 * beyond them (over 1500 km out) every cell is the outermost one. Clamped
 * before the cast, since a float out of int's range (or infinite, where three
 * coordinates near FLT_MAX sum past it) has no defined conversion. */
static int32_t chunk_cell(float x)
{
    return (int32_t)fminf(fmaxf(floorf(x / CHUNK_CELL), -0x80000), 0x7ffff);
}

static void tri_centroid(const scn_scene *s, uint32_t t, vec3 c)
{
    const uint32_t *ix = &s->indices[t * 3];
    glm_vec3_zero(c);
    for (int k = 0; k < 3; k++) glm_vec3_add(c, (float *)s->vertices[ix[k]].pos, c);
    glm_vec3_scale(c, 1.0f / 3.0f, c);
}

static void fit_portal_plane(const scn_scene *s, scn_portal *p, const uint32_t *tris, uint32_t count)
{
    vec3 sum = { 0, 0, 0 }, first = { 0, 0, 0 }, centroid = { 0, 0, 0 };
    float area = 0;
    for (uint32_t i = 0; i < count; i++) {
        const uint32_t *ix = &s->indices[tris[i] * 3];
        vec3 e1, e2, cr, c;
        glm_vec3_sub((float *)s->vertices[ix[1]].pos, (float *)s->vertices[ix[0]].pos, e1);
        glm_vec3_sub((float *)s->vertices[ix[2]].pos, (float *)s->vertices[ix[0]].pos, e2);
        glm_vec3_cross(e1, e2, cr);
        float a = glm_vec3_norm(cr) * 0.5f;
        if (i == 0 || glm_vec3_norm(first) == 0.0f) glm_vec3_copy(cr, first);
        glm_vec3_add(sum, cr, sum);
        tri_centroid(s, tris[i], c);
        glm_vec3_muladds(c, a, centroid);
        area += a;
    }
    p->area = area;
    if (area > 0) glm_vec3_scale(centroid, 1.0f / area, centroid);
    // A closed or strongly curved surface sums to ~0: fall back to one face.
    vec3 n;
    if (glm_vec3_norm(sum) > 1e-3f * area * 2.0f) glm_vec3_normalize_to(sum, n);
    else if (glm_vec3_norm(first) > 0) glm_vec3_normalize_to(first, n);
    else glm_vec3_copy((vec3){ 0, 0, 1 }, n);
    float d = -glm_vec3_dot(n, centroid);
    p->plane[0] = n[0];
    p->plane[1] = n[1];
    p->plane[2] = n[2];
    p->plane[3] = d;
    float maxdist = 0;
    for (uint32_t i = 0; i < count; i++) {
        for (int c = 0; c < 3; c++) {
            const float *q = s->vertices[s->indices[tris[i] * 3 + c]].pos;
            maxdist = fmaxf(maxdist, fabsf(core_plane_dist(p->plane, q)));
        }
    }
    p->planar = area > 0 && maxdist <= SCN_PLANAR_EPS;
}

/* ---- the texture array -------------------------------------------------------- */
/* The next mip level of `layers` square RGBA16 layers of side n (> 1): each
 * texel the rounded mean of the 2 x 2 above it. */
static void downsample(const uint16_t *src, uint32_t n, uint32_t layers, uint16_t *dst)
{
    uint32_t h = n / 2;
    for (uint32_t l = 0; l < layers; l++) {
        const uint16_t *a = src + (size_t)l * n * n * 4;
        uint16_t *o = dst + (size_t)l * h * h * 4;
        for (uint32_t y = 0; y < h; y++)
            for (uint32_t x = 0; x < h; x++)
                for (int k = 0; k < 4; k++) {
                    const uint16_t *r0 = a + ((size_t)(2 * y) * n + 2 * x) * 4 + k, *r1 = r0 + (size_t)n * 4;
                    uint32_t sum = (uint32_t)r0[0] + r0[4] + r1[0] + r1[4];
                    o[((size_t)y * h + x) * 4 + k] = (uint16_t)((sum + 2) / 4);
                }
    }
}

/* The array's side: a power of two covering the largest texture, at most
 * SCN_TEXTURE_MAX_SIZE, halved until every layer fits SCN_TEXARRAY_MAX_TEXELS. */
static uint32_t texarray_size(const scn_scene *s, uint32_t layers)
{
    uint32_t maxdim = 1;
    for (uint32_t i = 0; i < s->texture_count; i++) {
        maxdim = CORE_MAX(maxdim, s->textures[i].width);
        maxdim = CORE_MAX(maxdim, s->textures[i].height);
    }
    uint32_t size = 1;
    while (size < maxdim && size < SCN_TEXTURE_MAX_SIZE) size <<= 1;
    uint32_t fit = size;
    while (fit > 1 && (uint64_t)fit * fit * layers > SCN_TEXARRAY_MAX_TEXELS) fit >>= 1;
    if (fit < size)
        core_log(CORE_LOG_WARN, "scene",
                 "%s: %u textures at %ux%u would pass the texture budget (%u Mi texels): "
                 "all drawn at %ux%u", s->path, layers, size, size, SCN_TEXARRAY_MAX_TEXELS >> 20, fit, fit);
    return fit;
}

/* Level 0 of every layer (stored values): each texture copied or resampled. */
static void fill_layers(const scn_scene *s, uint32_t size, uint8_t *texels)
{
    size_t layer_bytes = (size_t)size * size * 4;
    for (uint32_t i = 0; i < s->texture_count; i++) {
        const scn_texture *t = &s->textures[i];
        uint8_t *dst = texels + layer_bytes * i;
        if (t->width == size && t->height == size) {
            memcpy(dst, t->rgba, layer_bytes);
        } else {
            // A texture of another size is resampled by the triangle filter
            // (bilinear at the new texel centres), wrapping at its edges as it repeats,
            // on its values as stored: what unlit shading shows. Mitsuba's truth
            // measured the default (sharpening, edge-clamped, in linear light) as the
            // largest difference in the funhouse's mirrors.
            stbir_resize_uint8_generic(t->rgba, (int)t->width, (int)t->height, 0, dst, (int)size, (int)size, 0, 4, 3, 0,
                                       STBIR_EDGE_WRAP, STBIR_FILTER_TRIANGLE, STBIR_COLORSPACE_LINEAR, NULL);
        }
    }
}

/* The texture array (scn_texture_array); the textures' own pixels are freed
 * once it holds them. CORE_ENOMEM (one message) when it cannot be had. */
static int build_texarray(scn_scene *s, char *err, size_t err_size)
{
    uint32_t layers = s->texture_count ? s->texture_count : 1;
    uint32_t size = texarray_size(s, layers);
    uint32_t levels = 1;
    while ((size >> (levels - 1)) > 1) levels++;
    scn_texture_array ta = { .size = size, .layers = layers, .levels = levels };
    size_t n = scn_texture_values(&ta), n0 = (size_t)size * size * 4 * layers;
    uint8_t *texels = core_try_alloc(n0, 1);
    uint16_t *linear = core_try_alloc(n, sizeof *linear), *stored = core_try_alloc(n, sizeof *stored);
    if (!texels || !linear || !stored) {
        core_free(texels);
        core_free(linear);
        core_free(stored);
        snprintf(err, err_size, "%s: out of memory for the texture array (%u layers of %ux%u)", s->path, layers,
                 size, size);
        return CORE_ENOMEM;
    }
    memset(texels, 255, n0);
    fill_layers(s, size, texels);
    for (uint32_t i = 0; i < s->texture_count; i++) {
        core_free(s->textures[i].rgba);
        s->textures[i].rgba = NULL;
    }
    uint16_t lut[256];
    for (int i = 0; i < 256; i++) lut[i] = (uint16_t)lrintf(scn_srgb_decode((uint8_t)i) * 65535.0f);
    for (size_t i = 0; i < n0; i++) {
        stored[i] = (uint16_t)(texels[i] * 257u);
        linear[i] = (i & 3) == 3 ? stored[i] : lut[texels[i]];
    }
    ta.texels = texels;
    ta.stored = stored;
    ta.linear = linear;
    for (uint32_t l = 1; l < levels; l++) {
        downsample(stored + scn_texture_level_offset(&ta, l - 1), size >> (l - 1), layers,
                   stored + scn_texture_level_offset(&ta, l));
        downsample(linear + scn_texture_level_offset(&ta, l - 1), size >> (l - 1), layers,
                   linear + scn_texture_level_offset(&ta, l));
    }
    s->texarray = ta;
    return CORE_OK;
}

size_t scn_texture_level_offset(const scn_texture_array *t, uint32_t level)
{
    size_t off = 0;
    for (uint32_t l = 0; l < level; l++) off += (size_t)(t->size >> l) * (t->size >> l) * 4 * t->layers;
    return off;
}

size_t scn_texture_values(const scn_texture_array *t) { return scn_texture_level_offset(t, t->levels); }

float scn_srgb_decode(uint8_t v)
{
    double c = v / 255.0;
    return (float)(c <= 0.04045 ? c / 12.92 : pow((c + 0.055) / 1.055, 2.4));
}

/* ---- finalize ------------------------------------------------------------------ */
int scn_finalize(scn_scene *s, char *err, size_t err_size)
{
    CORE_ASSERT(!s->finalized);
    if (s->tri_count == 0) {
        snprintf(err, err_size, "%s: the level has no triangles", s->path);
        return CORE_EINVAL;
    }
    for (uint32_t m = 0; m < s->mover_count; m++) {
        bool found = false;
        for (uint32_t o = 0; o < s->object_count; o++) {
            if (strcmp(s->objects[o].name, s->movers[m].object) != 0) continue;
            s->objects[o].mover = (int32_t)m;
            found = true;
        }
        if (!found) {
            snprintf(err, err_size, "%s: movers[%u]: no object named \"%s\" in the mesh", s->path,
                     m, s->movers[m].object);
            return CORE_EINVAL;
        }
    }

    // Portal triangles: components of (object, material) through welded positions.
    uint32_t *canon = weld_positions(s);
    uint32_t *parent = core_malloc(s->vertex_count * sizeof(uint32_t));
    for (uint32_t i = 0; i < s->vertex_count; i++) parent[i] = i;
    for (uint32_t t = 0; t < s->tri_count; t++) {
        if (!is_portal_material(&s->materials[s->tri_material[t]])) continue;
        const uint32_t *ix = &s->indices[t * 3];
        uf_union(parent, canon[ix[0]], canon[ix[1]]);
        uf_union(parent, canon[ix[0]], canon[ix[2]]);
    }

    // Sort keys: chunks first (bit 63 clear), grouped by mover and grid cell;
    // portals after (bit 63 set), grouped by object, material and component.
    tri_key *keys = core_malloc(s->tri_count * sizeof *keys);
    for (uint32_t t = 0; t < s->tri_count; t++) {
        uint32_t obj = s->tri_object[t], mat = s->tri_material[t];
        uint64_t key;
        if (is_portal_material(&s->materials[mat])) {
            uint32_t comp = uf_find(parent, canon[s->indices[t * 3]]);
            key = (1ull << 63) | ((uint64_t)(obj & 0xffff) << 47) | ((uint64_t)(mat & 0xffff) << 31) |
                  (comp & 0x7fffffffu);
        } else {
            vec3 c;
            tri_centroid(s, t, c);
            int32_t cx = chunk_cell(c[0]), cz = chunk_cell(c[2]);
            uint32_t mv = (uint32_t)(s->objects[obj].mover + 1);
            key = ((uint64_t)(mv & 0xffff) << 40) | ((uint64_t)((uint32_t)(cx + 0x80000) & 0xfffff) << 20) |
                  ((uint32_t)(cz + 0x80000) & 0xfffff);
        }
        keys[t] = (tri_key){ key, t };
    }
    qsort(keys, s->tri_count, sizeof *keys, cmp_tri_key);

    s->draw_indices = core_malloc((size_t)s->tri_count * 3 * sizeof(uint32_t));
    s->draw_tri = core_malloc(s->tri_count * sizeof(uint32_t));
    uint32_t *group_tris = core_malloc(s->tri_count * sizeof(uint32_t));
    size_t cap_chunks = 0, cap_portals = 0;
    bounds_reset(s->bmin, s->bmax);
    for (uint32_t i = 0; i < s->tri_count;) {
        uint32_t j = i;
        while (j < s->tri_count && keys[j].key == keys[i].key) j++;
        uint32_t first = i * 3;
        float bmin[3], bmax[3];
        bounds_reset(bmin, bmax);
        for (uint32_t k = i; k < j; k++) {
            uint32_t t = keys[k].tri;
            s->draw_tri[k] = t;
            group_tris[k - i] = t;
            for (int c = 0; c < 3; c++) {
                uint32_t v = s->indices[t * 3 + c];
                s->draw_indices[k * 3 + c] = v;
                bounds_add(bmin, bmax, s->vertices[v].pos);
            }
        }
        bounds_add(s->bmin, s->bmax, bmin);
        bounds_add(s->bmin, s->bmax, bmax);
        uint32_t t0 = keys[i].tri;
        uint32_t obj = s->tri_object[t0];
        if (keys[i].key >> 63) {
            s->portals = core_grow(s->portals, sizeof *s->portals, s->portal_count + 1, &cap_portals);
            scn_portal *p = &s->portals[s->portal_count++];
            memset(p, 0, sizeof *p);
            p->material = s->tri_material[t0];
            p->object = obj;
            p->mover = s->objects[obj].mover;
            p->kind = s->materials[p->material].kind;
            p->first_index = first;
            p->index_count = (j - i) * 3;
            memcpy(p->bmin, bmin, sizeof bmin);
            memcpy(p->bmax, bmax, sizeof bmax);
            fit_portal_plane(s, p, group_tris, j - i);
        } else {
            s->chunks = core_grow(s->chunks, sizeof *s->chunks, s->chunk_count + 1, &cap_chunks);
            scn_chunk *c = &s->chunks[s->chunk_count++];
            *c = (scn_chunk){ .object = obj, .mover = s->objects[obj].mover, .first_index = first,
                              .index_count = (j - i) * 3 };
            memcpy(c->bmin, bmin, sizeof bmin);
            memcpy(c->bmax, bmax, sizeof bmax);
        }
        i = j;
    }
    core_free(group_tris);
    core_free(keys);
    core_free(parent);
    core_free(canon);

    int rc = build_texarray(s, err, err_size);
    if (rc) return rc;

    uint64_t h = 1469598103934665603ull;
    h = hash_bytes(s->vertices, (size_t)s->vertex_count * sizeof *s->vertices, h);
    h = hash_bytes(s->indices, (size_t)s->tri_count * 3 * sizeof(uint32_t), h);
    h = hash_bytes(s->tri_material, (size_t)s->tri_count * sizeof(uint32_t), h);
    h = hash_bytes(s->materials, (size_t)s->material_count * sizeof *s->materials, h);
    h = hash_bytes(s->texarray.texels,
                   (size_t)s->texarray.size * s->texarray.size * 4 * s->texarray.layers, h);
    s->content_hash = h;
    s->finalized = true;
    return CORE_OK;
}
