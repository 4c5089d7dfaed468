/* scn: building a scene, counting it, cameras. */
#include "scn.h"

#include <math.h>
#include <string.h>

#include "core.h"
#include "core_math.h"

scn_scene *scn_create(void)
{
    scn_scene *s = core_calloc(1, sizeof *s);
    s->max_depth = 3;
    s->ambient[0] = s->ambient[1] = s->ambient[2] = 0.05f;
    return s;
}

void scn_destroy(scn_scene *s)
{
    if (!s) return;
    for (uint32_t i = 0; i < s->file_count; i++) core_free(s->files[i]);
    core_free(s->files);
    for (uint32_t i = 0; i < s->texture_count; i++) core_free(s->textures[i].rgba);
    for (uint32_t i = 0; i < s->camera_count; i++) core_free(s->cameras[i].path);
    for (uint32_t i = 0; i < s->mover_count; i++) core_free(s->movers[i].path);
    core_free(s->vertices);
    core_free(s->indices);
    core_free(s->tri_material);
    core_free(s->tri_object);
    core_free(s->materials);
    core_free(s->textures);
    core_free(s->objects);
    core_free(s->lights);
    core_free(s->cameras);
    core_free(s->movers);
    core_free(s->draw_indices);
    core_free(s->draw_tri);
    core_free(s->chunks);
    core_free(s->portals);
    core_free(s->texarray.texels);
    core_free(s->texarray.linear);
    core_free(s->texarray.stored);
    core_free(s);
}

/* core_grow with uint32_t capacities. */
static void *grow32(void *ptr, size_t elem, uint32_t need, uint32_t *cap)
{
    size_t c = *cap;
    ptr = core_grow(ptr, elem, need, &c);
    CORE_ASSERT(c <= UINT32_MAX);
    *cap = (uint32_t)c;
    return ptr;
}

uint32_t scn_add_material(scn_scene *s, const scn_material *m)
{
    CORE_ASSERT(!s->finalized);
    s->materials = grow32(s->materials, sizeof *m, s->material_count + 1, &s->cap_materials);
    s->materials[s->material_count] = *m;
    return s->material_count++;
}

uint32_t scn_add_texture(scn_scene *s, scn_texture *t)
{
    CORE_ASSERT(!s->finalized);
    s->textures = grow32(s->textures, sizeof *t, s->texture_count + 1, &s->cap_textures);
    s->textures[s->texture_count] = *t;
    t->rgba = NULL;
    return s->texture_count++;
}

uint32_t scn_add_object(scn_scene *s, const char *name)
{
    CORE_ASSERT(!s->finalized);
    s->objects = grow32(s->objects, sizeof *s->objects, s->object_count + 1, &s->cap_objects);
    scn_object *o = &s->objects[s->object_count];
    memset(o, 0, sizeof *o);
    snprintf(o->name, sizeof o->name, "%s", name ? name : "");
    o->mover = -1;
    return s->object_count++;
}

uint32_t scn_add_vertex(scn_scene *s, const scn_vertex *v)
{
    CORE_ASSERT(!s->finalized);
    s->vertices = grow32(s->vertices, sizeof *v, s->vertex_count + 1, &s->cap_vertices);
    s->vertices[s->vertex_count] = *v;
    return s->vertex_count++;
}

uint32_t scn_add_triangle(scn_scene *s, uint32_t a, uint32_t b, uint32_t c,
                          uint32_t material, uint32_t object)
{
    CORE_ASSERT(!s->finalized);
    CORE_ASSERT(a < s->vertex_count && b < s->vertex_count && c < s->vertex_count);
    CORE_ASSERT(material < s->material_count && object < s->object_count);
    if (s->tri_count + 1 > s->cap_tris) {
        uint32_t cap = s->cap_tris ? s->cap_tris * 2 : 64;
        CORE_ASSERT(cap > s->cap_tris && cap < UINT32_MAX / 3);
        s->indices = core_realloc(s->indices, (size_t)cap * 3 * sizeof(uint32_t));
        s->tri_material = core_realloc(s->tri_material, (size_t)cap * sizeof(uint32_t));
        s->tri_object = core_realloc(s->tri_object, (size_t)cap * sizeof(uint32_t));
        s->cap_tris = cap;
    }
    s->indices[s->tri_count * 3 + 0] = a;
    s->indices[s->tri_count * 3 + 1] = b;
    s->indices[s->tri_count * 3 + 2] = c;
    s->tri_material[s->tri_count] = material;
    s->tri_object[s->tri_count] = object;
    return s->tri_count++;
}

void scn_add_light(scn_scene *s, const scn_light *l)
{
    CORE_ASSERT(!s->finalized);
    s->lights = grow32(s->lights, sizeof *l, s->light_count + 1, &s->cap_lights);
    s->lights[s->light_count++] = *l;
}

void scn_add_camera(scn_scene *s, const scn_camera *c)
{
    CORE_ASSERT(!s->finalized);
    s->cameras = grow32(s->cameras, sizeof *c, s->camera_count + 1, &s->cap_cameras);
    scn_camera *d = &s->cameras[s->camera_count++];
    *d = *c;
    if (c->path_count) {
        d->path = core_malloc(c->path_count * sizeof *c->path);
        memcpy(d->path, c->path, c->path_count * sizeof *c->path);
    } else {
        d->path = NULL;
    }
}

void scn_add_mover(scn_scene *s, const scn_mover *m)
{
    CORE_ASSERT(!s->finalized);
    s->movers = grow32(s->movers, sizeof *m, s->mover_count + 1, &s->cap_movers);
    scn_mover *d = &s->movers[s->mover_count++];
    *d = *m;
    if (m->path_count) {
        d->path = core_malloc(m->path_count * sizeof *m->path);
        memcpy(d->path, m->path, m->path_count * sizeof *m->path);
    } else {
        d->path = NULL;
    }
}

int32_t scn_find_material(const scn_scene *s, const char *name)
{
    for (uint32_t i = 0; i < s->material_count; i++)
        if (strcmp(s->materials[i].name, name) == 0) return (int32_t)i;
    return -1;
}

const scn_camera *scn_find_camera(const scn_scene *s, const char *name)
{
    for (uint32_t i = 0; i < s->camera_count; i++)
        if (strcmp(s->cameras[i].name, name) == 0) return &s->cameras[i];
    return NULL;
}

scn_scene *scn_copy_raw(const scn_scene *s)
{
    scn_scene *d = scn_create();
    memcpy(d->path, s->path, sizeof d->path);
    memcpy(d->name, s->name, sizeof d->name);
    for (uint32_t i = 0; i < s->material_count; i++) scn_add_material(d, &s->materials[i]);
    for (uint32_t i = 0; i < s->texture_count; i++) {
        // A finalised scene's textures live in its array (each layer as drawn).
        scn_texture t = s->textures[i];
        const uint8_t *src = t.rgba;
        if (!src) {
            t.width = t.height = s->texarray.size;
            src = s->texarray.texels + (size_t)i * t.width * t.height * 4;
        }
        size_t bytes = (size_t)t.width * t.height * 4;
        t.rgba = memcpy(core_malloc(bytes), src, bytes);
        scn_add_texture(d, &t);
    }
    for (uint32_t i = 0; i < s->object_count; i++) scn_add_object(d, s->objects[i].name);
    for (uint32_t i = 0; i < s->vertex_count; i++) scn_add_vertex(d, &s->vertices[i]);
    for (uint32_t t = 0; t < s->tri_count; t++)
        scn_add_triangle(d, s->indices[t * 3], s->indices[t * 3 + 1], s->indices[t * 3 + 2], s->tri_material[t],
                         s->tri_object[t]);
    for (uint32_t i = 0; i < s->light_count; i++) scn_add_light(d, &s->lights[i]);
    for (uint32_t i = 0; i < s->camera_count; i++) scn_add_camera(d, &s->cameras[i]);
    for (uint32_t i = 0; i < s->mover_count; i++) scn_add_mover(d, &s->movers[i]);
    d->spawn = s->spawn;
    d->has_spawn = s->has_spawn;
    memcpy(d->ambient, s->ambient, sizeof d->ambient);
    memcpy(d->background, s->background, sizeof d->background);
    d->max_depth = s->max_depth;
    return d;
}

void scn_count(const scn_scene *s, scn_counts *out)
{
    memset(out, 0, sizeof *out);
    out->triangles = s->tri_count;
    out->vertices = s->vertex_count;
    for (uint32_t i = 0; i < s->material_count; i++) {
        switch (s->materials[i].kind) {
        case SCN_MAT_DIFFUSE: out->diffuse++; break;
        case SCN_MAT_MIRROR: out->mirror++; break;
        case SCN_MAT_GLASS: out->glass++; break;
        }
    }
    for (uint32_t i = 0; i < s->portal_count; i++) {
        if (s->portals[i].planar) out->portals_planar++;
        else out->portals_curved++;
    }
    out->textures = s->texture_count;
    out->lights = s->light_count;
    out->cameras = s->camera_count;
    out->movers = s->mover_count;
    out->objects = s->object_count;
    out->chunks = s->chunk_count;
}

/* ---- cameras ----------------------------------------------------------------- */
double scn_camera_duration(const scn_camera *c)
{
    if (c->path_count < 2) return 0.0;
    return (double)(c->path_count - 1) * (double)c->seconds_per_point;
}

void scn_camera_view(const scn_camera *c, double t, scn_view *out)
{
    memcpy(out->eye, c->eye, sizeof out->eye);
    memcpy(out->at, c->at, sizeof out->at);
    memcpy(out->up, c->up, sizeof out->up);
    if (glm_vec3_norm(out->up) == 0.0f) glm_vec3_copy((vec3){ 0, 1, 0 }, out->up);
    out->fov_deg = c->fov_deg > 0 ? c->fov_deg : 60.0f;
    if (c->path_count == 0) return;
    if (c->path_count == 1 || c->seconds_per_point <= 0 || t <= 0) {
        memcpy(out->eye, c->path[0].eye, sizeof out->eye);
        memcpy(out->at, c->path[0].at, sizeof out->at);
        return;
    }
    double u = t / c->seconds_per_point;
    uint32_t seg = (uint32_t)u;
    if (seg >= c->path_count - 1) {
        memcpy(out->eye, c->path[c->path_count - 1].eye, sizeof out->eye);
        memcpy(out->at, c->path[c->path_count - 1].at, sizeof out->at);
        return;
    }
    float f = (float)(u - seg);
    // Smoothstep between points: the walk eases in and out of each one.
    f = f * f * (3.0f - 2.0f * f);
    glm_vec3_lerp((float *)c->path[seg].eye, (float *)c->path[seg + 1].eye, f, out->eye);
    glm_vec3_lerp((float *)c->path[seg].at, (float *)c->path[seg + 1].at, f, out->at);
}

void scn_spawn_view(const scn_scene *s, scn_view *out)
{
    glm_vec3_copy((vec3){ 0, 1, 0 }, out->up);
    out->fov_deg = 60.0f;
    if (s->has_spawn) {
        vec3 dir;
        core_yaw_pitch_dir(s->spawn.yaw_deg, s->spawn.pitch_deg, dir);
        glm_vec3_copy((float *)s->spawn.eye, out->eye);
        glm_vec3_add(out->eye, dir, out->at);
        return;
    }
    // No spawn: stand back from the middle of the bounds, looking at it.
    vec3 c, ext;
    glm_vec3_add((float *)s->bmin, (float *)s->bmax, c);
    glm_vec3_scale(c, 0.5f, c);
    glm_vec3_sub((float *)s->bmax, (float *)s->bmin, ext);
    float r = glm_vec3_norm(ext) * 0.5f;
    glm_vec3_copy(c, out->at);
    glm_vec3_copy(c, out->eye);
    out->eye[2] += r * 1.8f + 0.1f;
}
