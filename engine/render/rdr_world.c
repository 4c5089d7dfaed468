/* rdr_world: the system (device), a scene's GPU copy, and its pipelines. */
#include <math.h>
#include <string.h>

#include "core.h"
#include "core_math.h"
#include "rdr_local.h"
#include "shd.h"

#include "depth_far_frag.h"
#include "overlay_frag.h"
#include "overlay_vert.h"
#include "scene_frag.h"
#include "scene_vert.h"
#include "vobj_frag.h"
#include "vobj_vert.h"

/* ---- system ------------------------------------------------------------------- */
int rdr_system_create(const rdr_init *init, rdr_system **out)
{
    *out = NULL;
    gpu_device *dev;
    int err = gpu_device_create(&(gpu_desc){
                                    .validation = init->validation,
                                    .require_validation = init->require_validation,
                                    .instance_extensions = init->instance_extensions,
                                    .instance_extension_count = init->instance_extension_count,
                                    .want_swapchain = init->window,
                                },
                                &dev);
    if (err) return err;
    rdr_system *sys = core_calloc(1, sizeof *sys);
    sys->dev = dev;
    // Anisotropic filtering where the device offers it, by default the most
    // it offers (16 at the most). On lavapipe it doubles a textured frame's
    // time, but a mirror's minified floor needs it (README, Textures).
    float most = CORE_MIN(dev->max_anisotropy, 16.0f);
    float want = init->anisotropy ? (float)init->anisotropy : most;
    sys->anisotropy = CORE_MAX(CORE_MIN(want, most), 1.0f);
    *out = sys;
    return CORE_OK;
}

float rdr_system_anisotropy(const rdr_system *sys) { return sys->anisotropy; }

void rdr_system_destroy(rdr_system *sys)
{
    if (!sys) return;
    gpu_device_destroy(sys->dev);
    core_free(sys);
}

const char *rdr_system_device_name(const rdr_system *sys) { return sys->dev->name; }

bool rdr_system_validation(const rdr_system *sys, uint32_t *messages)
{
    if (messages) *messages = gpu_validation_count();
    return sys->dev->validation;
}

/* ---- world geometry ---------------------------------------------------------------- */
/* GPU vertices are scene (or shadow-piece) vertices split by material and by
 * the set of lights that reach their polygon, so that both travel as flat
 * vertex attributes. */
typedef struct vkey {
    uint64_t lights;
    uint32_t vertex, material;
} vkey;

struct rdr_geometry {
    rdr_vertex *vertices;
    uint32_t vertex_count;
    uint32_t *indices;         /* draw order: the pieces of draw triangle t together */
    uint32_t tri_count;
    uint32_t *first_piece;     /* NULL: one piece per scene triangle */
    uint64_t pose_version;
    vob_shadow *shadow;        /* the pieces' lookup, for virtual objects' lights (NULL: unshadowed) */
};

static uint32_t vkey_hash(const vkey *k)
{
    uint64_t h = (k->lights * 0x9E3779B97F4A7C15ull) ^ (((uint64_t)k->material << 32) | k->vertex);
    h *= 0xC2B2AE3D27D4EB4Full;
    return (uint32_t)(h >> 32);
}

/* The scene's triangles as virtual objects' vertices refer to them
 * (vob_vertex.tri, loaded order), for the vobj vertex shader. */
static int receivers_upload(rdr_world *w)
{
    const scn_scene *s = w->scene;
    gpu_device *dev = w->sys->dev;
    if (s->material_count > 0xffff || s->mover_count >= 0xffff) return CORE_EINVAL; // lvl's limits are far below
    sh_receiver_vertex *rv = core_malloc((s->vertex_count ? s->vertex_count : 1) * sizeof *rv);
    for (uint32_t i = 0; i < s->vertex_count; i++) {
        const scn_vertex *v = &s->vertices[i];
        rv[i] = (sh_receiver_vertex){ { v->pos[0], v->pos[1], v->pos[2], v->uv[0] },
                                      { v->normal[0], v->normal[1], v->normal[2], v->uv[1] } };
    }
    uint32_t(*rt)[4] = core_malloc((s->tri_count ? s->tri_count : 1) * sizeof *rt);
    for (uint32_t t = 0; t < s->tri_count; t++) {
        int32_t mover = s->objects[s->tri_object[t]].mover;
        rt[t][0] = s->indices[t * 3];
        rt[t][1] = s->indices[t * 3 + 1];
        rt[t][2] = s->indices[t * 3 + 2];
        rt[t][3] = s->tri_material[t] | (uint32_t)(mover + 1) << 16;
    }
    size_t vb = (s->vertex_count ? s->vertex_count : 1) * sizeof *rv, tb = (s->tri_count ? s->tri_count : 1) * sizeof *rt;
    int err = gpu_buffer_create(dev, vb, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT, GPU_MEM_DEVICE, &w->receiver_vertices);
    if (!err) err = gpu_buffer_upload(dev, &w->receiver_vertices, rv, vb);
    if (!err) err = gpu_buffer_create(dev, tb, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT, GPU_MEM_DEVICE, &w->receiver_tris);
    if (!err) err = gpu_buffer_upload(dev, &w->receiver_tris, rt, tb);
    core_free(rv);
    core_free(rt);
    return err;
}

rdr_geometry *rdr_geometry_build(const scn_scene *s, const shd_mesh *m)
{
    uint32_t tris = m ? m->tri_count : s->tri_count;
    uint32_t nidx = tris * 3;
    uint32_t size = 16;
    while (size < nidx * 2u) size <<= 1;
    vkey *keys = core_malloc(size * sizeof *keys);
    uint32_t *vals = core_malloc(size * sizeof *vals);
    memset(vals, 0xff, size * sizeof *vals);
    rdr_geometry *g = core_calloc(1, sizeof *g);
    g->vertices = core_malloc((nidx ? nidx : 1) * sizeof *g->vertices);
    g->indices = core_malloc((nidx ? nidx : 1) * sizeof *g->indices);
    g->tri_count = tris;
    uint32_t nv = 0;
    for (uint32_t i = 0; i < nidx; i++) {
        const scn_vertex *sv;
        vkey key;
        if (m) {
            key = (vkey){ m->tri_lights[i / 3], m->indices[i], s->tri_material[m->tri_source[i / 3]] };
            sv = &m->vertices[key.vertex];
        } else {
            key = (vkey){ ~0ull, s->draw_indices[i], s->tri_material[s->draw_tri[i / 3]] };
            sv = &s->vertices[key.vertex];
        }
        uint32_t h = vkey_hash(&key) & (size - 1);
        while (vals[h] != UINT32_MAX && memcmp(&keys[h], &key, sizeof key) != 0) h = (h + 1) & (size - 1);
        if (vals[h] == UINT32_MAX) {
            keys[h] = key;
            vals[h] = nv;
            rdr_vertex *v = &g->vertices[nv++];
            memcpy(v->pos, sv->pos, sizeof v->pos);
            memcpy(v->normal, sv->normal, sizeof v->normal);
            memcpy(v->uv, sv->uv, sizeof v->uv);
            v->material = key.material;
            v->lights[0] = (uint32_t)key.lights;
            v->lights[1] = (uint32_t)(key.lights >> 32);
        }
        g->indices[i] = vals[h];
    }
    core_free(keys);
    core_free(vals);
    g->vertex_count = nv;
    if (m) {
        g->first_piece = core_malloc((s->tri_count + 1) * sizeof *g->first_piece);
        memcpy(g->first_piece, m->first_piece, (s->tri_count + 1) * sizeof *g->first_piece);
        g->pose_version = m->pose_version;
        g->shadow = vob_shadow_create(s, m);
    }
    return g;
}

void rdr_geometry_free(rdr_geometry *g)
{
    if (!g) return;
    core_free(g->vertices);
    core_free(g->indices);
    core_free(g->first_piece);
    vob_shadow_free(g->shadow);
    core_free(g);
}

void rdr_world_set_geometry(rdr_world *w, rdr_geometry *g)
{
    rdr_geometry_free(w->geometry_pending); // never drawn: a newer one replaces it
    w->geometry_pending = g;
}

bool rdr_world_geometry_pending(const rdr_world *w) { return w->geometry_pending != NULL; }

static void destroy_geometry_buffers(gpu_device *dev, void *object)
{
    gpu_buffer *b = object;
    gpu_buffer_destroy(dev, &b[0]);
    gpu_buffer_destroy(dev, &b[1]);
    core_free(b);
}

/* Buffers for g: device-local through a staging upload when nothing is in
 * flight yet (world creation), host-visible otherwise, so that a swap never
 * waits on the queue. */
static int geometry_buffers(gpu_device *dev, const rdr_geometry *g, bool staged, gpu_buffer out[2])
{
    VkDeviceSize vb = (VkDeviceSize)(g->vertex_count ? g->vertex_count : 1) * sizeof(rdr_vertex);
    VkDeviceSize ib = (VkDeviceSize)(g->tri_count ? g->tri_count : 1) * 3 * sizeof(uint32_t);
    gpu_mem mem = staged ? GPU_MEM_DEVICE : GPU_MEM_HOST;
    memset(out, 0, 2 * sizeof *out);
    int err = gpu_buffer_create(dev, vb, VK_BUFFER_USAGE_VERTEX_BUFFER_BIT, mem, &out[0]);
    if (!err) err = gpu_buffer_create(dev, ib, VK_BUFFER_USAGE_INDEX_BUFFER_BIT, mem, &out[1]);
    if (!err && staged) {
        if (g->vertex_count) err = gpu_buffer_upload(dev, &out[0], g->vertices, g->vertex_count * sizeof(rdr_vertex));
        if (!err && g->tri_count) err = gpu_buffer_upload(dev, &out[1], g->indices, (VkDeviceSize)g->tri_count * 3 * sizeof(uint32_t));
    } else if (!err) {
        memcpy(out[0].mapped, g->vertices, g->vertex_count * sizeof(rdr_vertex));
        memcpy(out[1].mapped, g->indices, (size_t)g->tri_count * 3 * sizeof(uint32_t));
    }
    if (err) {
        gpu_buffer_destroy(dev, &out[0]);
        gpu_buffer_destroy(dev, &out[1]);
    }
    return err;
}

/* Makes g the world's geometry (takes it). frames: where the replaced
 * buffers wait for their fence (NULL at creation). */
static int geometry_install(rdr_world *w, rdr_geometry *g, gpu_frames *frames)
{
    gpu_buffer nb[2];
    int err = geometry_buffers(w->sys->dev, g, frames == NULL, nb);
    if (err) {
        rdr_geometry_free(g);
        return err;
    }
    if (w->vertices.buffer) {
        gpu_buffer *old = core_malloc(2 * sizeof *old);
        old[0] = w->vertices;
        old[1] = w->indices;
        if (frames) gpu_frames_retire(frames, destroy_geometry_buffers, old);
        else destroy_geometry_buffers(w->sys->dev, old);
    }
    w->vertices = nb[0];
    w->indices = nb[1];
    core_free(w->first_piece);
    w->first_piece = g->first_piece;
    g->first_piece = NULL;
    w->geometry_tris = g->tri_count;
    w->geometry_pose = g->pose_version;
    w->geometry_shadowed = w->first_piece != NULL;
    // The virtual objects' workers take the same pieces for their lights.
    w->vo_shadow_version = vob_shadow_version(g->shadow);
    if (w->vo.system) vob_system_set_shadow(w->vo.system, g->shadow);
    else vob_shadow_free(g->shadow);
    g->shadow = NULL;
    rdr_geometry_free(g);
    return CORE_OK;
}

void rdr__geometry_swap(rdr_world *w, gpu_frames *frames, rdr_stats *stats)
{
    if (w->geometry_pending) {
        rdr_geometry *g = w->geometry_pending;
        w->geometry_pending = NULL;
        uint64_t t0 = core_time_ns();
        if (geometry_install(w, g, frames) == CORE_OK) stats->geometry_swapped = true;
        stats->upload_ms += (double)(core_time_ns() - t0) * 1e-6;
    }
    stats->world_triangles = w->geometry_tris;
    stats->shadowed = w->geometry_shadowed;
    stats->shadow_pose = w->geometry_pose;
}

/* Curved mirrors and all glass: drawn through virtual objects. */
static void build_curved_index(rdr_world *w)
{
    const scn_scene *s = w->scene;
    w->curved_of_portal = core_malloc((s->portal_count ? s->portal_count : 1) * sizeof(int32_t));
    w->curved = core_calloc(s->portal_count ? s->portal_count : 1, sizeof *w->curved);
    w->curved_count = 0;
    for (uint32_t i = 0; i < s->portal_count; i++) {
        w->curved_of_portal[i] = -1;
        if (scn_portal_is_planar_mirror(&s->portals[i])) continue;
        w->curved_of_portal[i] = (int32_t)w->curved_count;
        w->curved[w->curved_count++].portal = i;
    }
}

static void build_mirror_index(rdr_world *w)
{
    const scn_scene *s = w->scene;
    w->mirror_of_portal = core_malloc((s->portal_count ? s->portal_count : 1) * sizeof(int32_t));
    uint32_t n = 0, tris = 0;
    for (uint32_t i = 0; i < s->portal_count; i++) {
        w->mirror_of_portal[i] = -1;
        if (scn_portal_is_planar_mirror(&s->portals[i])) {
            w->mirror_of_portal[i] = (int32_t)n++;
            tris += s->portals[i].index_count / 3;
        }
    }
    w->mirror_count = n;
    w->mirrors = core_calloc(n ? n : 1, sizeof *w->mirrors);
    w->mirror_tris = core_malloc((tris ? tris : 1) * 9 * sizeof(float));
    w->mirror_pose_version = UINT64_MAX;
    float *at = w->mirror_tris;
    for (uint32_t i = 0; i < s->portal_count; i++) {
        int32_t m = w->mirror_of_portal[i];
        if (m < 0) continue;
        const scn_portal *p = &s->portals[i];
        rdr_mirror *mr = &w->mirrors[m];
        mr->portal = i;
        mr->tris = at;
        mr->tri_count = p->index_count / 3;
        memcpy(mr->ks, s->materials[p->material].ks, sizeof mr->ks);
        at += mr->tri_count * 9;
    }
}

int rdr_world_create(rdr_system *sys, const scn_scene *scene, rdr_world **out)
{
    CORE_ASSERT(scene->finalized);
    *out = NULL;
    gpu_device *dev = sys->dev;
    rdr_world *w = core_calloc(1, sizeof *w);
    w->sys = sys;
    w->scene = scene;
    w->tree = core_malloc(sizeof *w->tree);

    int err = geometry_install(w, rdr_geometry_build(scene, NULL), NULL);

    // One material past the level's: the background, for rays that leave it.
    sh_material *mats = core_calloc(scene->material_count + 1, sizeof *mats);
    memcpy(mats[scene->material_count].kd, scene->background, 3 * sizeof(float));
    mats[scene->material_count].kd[3] = -1.0f;
    mats[scene->material_count].ke[3] = (float)SH_KIND_BACKGROUND;
    for (uint32_t i = 0; i < scene->material_count; i++) {
        const scn_material *m = &scene->materials[i];
        sh_material *g = &mats[i];
        memcpy(g->kd, m->kd, 3 * sizeof(float));
        g->kd[3] = m->texture >= 0 ? (float)m->texture : -1.0f;
        memcpy(g->ks, m->ks, 3 * sizeof(float));
        g->ks[3] = m->ns;
        memcpy(g->ke, m->ke, 3 * sizeof(float));
        g->ke[3] = (float)(m->kind == SCN_MAT_MIRROR ? SH_KIND_MIRROR
                           : m->kind == SCN_MAT_GLASS ? SH_KIND_GLASS : SH_KIND_DIFFUSE);
        memcpy(g->tf, m->tf, 3 * sizeof(float));
        g->tf[3] = m->ni;
    }
    if (!err)
        err = gpu_buffer_create(dev, (scene->material_count + 1) * sizeof *mats, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT,
                                GPU_MEM_DEVICE, &w->materials);
    if (!err) err = gpu_buffer_upload(dev, &w->materials, mats, (scene->material_count + 1) * sizeof *mats);
    core_free(mats);
    if (!err) err = receivers_upload(w);

    const scn_texture_array *ta = &scene->texarray;
    VkDeviceSize values = scn_texture_values(ta);
    for (int lin = 0; lin < 2 && !err; lin++) {
        gpu_image *img = lin ? &w->textures_linear : &w->textures;
        err = gpu_image_create(dev,
                               &(gpu_image_desc){
                                   .width = ta->size,
                                   .height = ta->size,
                                   .layers = ta->layers,
                                   .levels = ta->levels,
                                   .format = VK_FORMAT_R16G16B16A16_UNORM,
                                   .usage = VK_IMAGE_USAGE_SAMPLED_BIT | VK_IMAGE_USAGE_TRANSFER_DST_BIT,
                                   .aspect = VK_IMAGE_ASPECT_COLOR_BIT,
                                   .array_view = true,
                               },
                               img);
        if (!err) err = gpu_image_upload(dev, img, lin ? ta->linear : ta->stored, values * sizeof(uint16_t));
    }
    if (err) {
        rdr_world_destroy(w);
        return err;
    }
    // Two samplers. Filtered (trilinear, anisotropic as the system says):
    // where one sample stands for a whole pixel, as in the walkthrough,
    // textures are prefiltered as a real-time renderer filters them. Exact
    // (bilinear, level 0): supersampled frames (--aa N > 1) estimate each
    // pixel's integral from N x N point samples, the reference tracer's own
    // estimator, so that the two differ only by what the methods do (scn.h).
    float aniso = sys->anisotropy;
    for (int exact = 0; exact < 2; exact++)
        GPU_CHECK(vkCreateSampler(dev->device,
                                  &(VkSamplerCreateInfo){
                                      .sType = VK_STRUCTURE_TYPE_SAMPLER_CREATE_INFO,
                                      .magFilter = VK_FILTER_LINEAR,
                                      .minFilter = VK_FILTER_LINEAR,
                                      .mipmapMode = exact ? VK_SAMPLER_MIPMAP_MODE_NEAREST
                                                          : VK_SAMPLER_MIPMAP_MODE_LINEAR,
                                      .addressModeU = VK_SAMPLER_ADDRESS_MODE_REPEAT,
                                      .addressModeV = VK_SAMPLER_ADDRESS_MODE_REPEAT,
                                      .addressModeW = VK_SAMPLER_ADDRESS_MODE_CLAMP_TO_EDGE,
                                      .anisotropyEnable = !exact && aniso > 1.0f,
                                      .maxAnisotropy = !exact && aniso > 1.0f ? aniso : 1.0f,
                                      .maxLod = exact ? 0.0f : VK_LOD_CLAMP_NONE,
                                  },
                                  NULL, &w->sampler[exact]));

    VkDescriptorSetLayoutBinding b[7] = {
        { 0, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1, VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT, NULL },
        { 1, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1, VK_SHADER_STAGE_VERTEX_BIT, NULL },
        { 2, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1, VK_SHADER_STAGE_FRAGMENT_BIT, NULL },
        { 3, VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER, 1, VK_SHADER_STAGE_FRAGMENT_BIT, NULL },
        { 4, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER, 1, VK_SHADER_STAGE_FRAGMENT_BIT, NULL },
        { 5, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1, VK_SHADER_STAGE_VERTEX_BIT, NULL }, // receivers' vertices
        { 6, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1, VK_SHADER_STAGE_VERTEX_BIT, NULL }, // ... and triangles
    };
    GPU_CHECK(vkCreateDescriptorSetLayout(dev->device,
                                          &(VkDescriptorSetLayoutCreateInfo){
                                              .sType = VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO,
                                              .bindingCount = CORE_COUNTOF(b),
                                              .pBindings = b,
                                          },
                                          NULL, &w->set_layout));
    GPU_CHECK(vkCreatePipelineLayout(dev->device,
                                     &(VkPipelineLayoutCreateInfo){
                                         .sType = VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO,
                                         .setLayoutCount = 1,
                                         .pSetLayouts = &w->set_layout,
                                         .pushConstantRangeCount = 1,
                                         .pPushConstantRanges = &(VkPushConstantRange){
                                             VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT, 0,
                                             sizeof(sh_vobj_draw) }, // world draws push its first 16 bytes
                                     },
                                     NULL, &w->layout));
    GPU_CHECK(vkCreatePipelineLayout(dev->device,
                                     &(VkPipelineLayoutCreateInfo){
                                         .sType = VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO,
                                         .pushConstantRangeCount = 1,
                                         .pPushConstantRanges = &(VkPushConstantRange){
                                             VK_SHADER_STAGE_VERTEX_BIT, 0, 2 * sizeof(float) },
                                     },
                                     NULL, &w->overlay_layout));
    const uint32_t max_sets = 16;
    VkDescriptorPoolSize sizes[] = {
        { VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 5 * max_sets },
        { VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER, max_sets },
        { VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER, max_sets },
    };
    GPU_CHECK(vkCreateDescriptorPool(dev->device,
                                     &(VkDescriptorPoolCreateInfo){
                                         .sType = VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO,
                                         .flags = VK_DESCRIPTOR_POOL_CREATE_FREE_DESCRIPTOR_SET_BIT,
                                         .maxSets = max_sets,
                                         .poolSizeCount = CORE_COUNTOF(sizes),
                                         .pPoolSizes = sizes,
                                     },
                                     NULL, &w->pool));
    w->vs = gpu_shader_create(dev, scene_vert, sizeof scene_vert);
    w->fs = gpu_shader_create(dev, scene_frag, sizeof scene_frag);
    w->fs_far = gpu_shader_create(dev, depth_far_frag, sizeof depth_far_frag);
    w->vs_vobj = gpu_shader_create(dev, vobj_vert, sizeof vobj_vert);
    w->fs_vobj = gpu_shader_create(dev, vobj_frag, sizeof vobj_frag);
    w->vs_overlay = gpu_shader_create(dev, overlay_vert, sizeof overlay_vert);
    w->fs_overlay = gpu_shader_create(dev, overlay_frag, sizeof overlay_frag);
    build_mirror_index(w);
    build_curved_index(w);
    *out = w;
    return CORE_OK;
}

void rdr_world_set_vobj(rdr_world *w, const rdr_vobj_desc *d) { w->vo = *d; }

void rdr_world_destroy(rdr_world *w)
{
    if (!w) return;
    gpu_device *dev = w->sys->dev;
    vkDeviceWaitIdle(dev->device); // teardown only
    for (uint32_t i = 0; i < w->pipes_count; i++)
        for (int k = 0; k < PIPE_COUNT; k++) vkDestroyPipeline(dev->device, w->pipes[i].pipe[k], NULL);
    rdr__vo_destroy_all(w);
    VkShaderModule mods[] = { w->vs, w->fs, w->fs_far, w->vs_vobj, w->fs_vobj, w->vs_overlay, w->fs_overlay };
    for (size_t i = 0; i < CORE_COUNTOF(mods); i++)
        if (mods[i]) vkDestroyShaderModule(dev->device, mods[i], NULL);
    if (w->pool) vkDestroyDescriptorPool(dev->device, w->pool, NULL);
    if (w->layout) vkDestroyPipelineLayout(dev->device, w->layout, NULL);
    if (w->overlay_layout) vkDestroyPipelineLayout(dev->device, w->overlay_layout, NULL);
    if (w->set_layout) vkDestroyDescriptorSetLayout(dev->device, w->set_layout, NULL);
    for (int i = 0; i < 2; i++)
        if (w->sampler[i]) vkDestroySampler(dev->device, w->sampler[i], NULL);
    gpu_image_destroy(dev, &w->textures);
    gpu_image_destroy(dev, &w->textures_linear);
    gpu_buffer_destroy(dev, &w->materials);
    gpu_buffer_destroy(dev, &w->receiver_vertices);
    gpu_buffer_destroy(dev, &w->receiver_tris);
    gpu_buffer_destroy(dev, &w->indices);
    gpu_buffer_destroy(dev, &w->vertices);
    core_free(w->first_piece);
    rdr_geometry_free(w->geometry_pending);
    core_free(w->mirrors);
    core_free(w->mirror_tris);
    core_free(w->mirror_of_portal);
    core_free(w->curved);
    core_free(w->curved_of_portal);
    core_free(w->tree);
    core_free(w);
}

/* ---- pipelines ---------------------------------------------------------------------- */
typedef struct pipe_state {
    bool color_write, blend_const, blend_add, depth_write, depth_test_off, depth_clamp, far_shader, overlay, vobj;
    VkCompareOp depth_op;
    VkStencilOp stencil_pass;
} pipe_state;

static const pipe_state k_pipe_states[PIPE_COUNT] = {
    [PIPE_SCENE] = { .color_write = true, .depth_write = true, .depth_op = VK_COMPARE_OP_GREATER,
                     .stencil_pass = VK_STENCIL_OP_KEEP },
    [PIPE_MIRROR_LIMIT] = { .color_write = true, .depth_write = true, .depth_clamp = true,
                            .depth_op = VK_COMPARE_OP_GREATER, .stencil_pass = VK_STENCIL_OP_KEEP },
    [PIPE_MIRROR_MARK] = { .depth_clamp = true, .depth_op = VK_COMPARE_OP_GREATER,
                           .stencil_pass = VK_STENCIL_OP_INCREMENT_AND_CLAMP },
    [PIPE_MIRROR_FAR] = { .color_write = true, .depth_write = true, .depth_clamp = true, .far_shader = true,
                          .depth_op = VK_COMPARE_OP_ALWAYS, .stencil_pass = VK_STENCIL_OP_KEEP },
    [PIPE_MIRROR_RESOLVE] = { .color_write = true, .blend_const = true, .depth_write = true,
                              .depth_clamp = true, .depth_op = VK_COMPARE_OP_ALWAYS,
                              .stencil_pass = VK_STENCIL_OP_DECREMENT_AND_CLAMP },
    // A virtual object covers its window once, cell by cell in screen space:
    // no depth test is needed within it, and the window is the stencil's.
    [PIPE_VOBJ] = { .color_write = true, .vobj = true, .depth_test_off = true, .depth_op = VK_COMPARE_OP_ALWAYS,
                    .stencil_pass = VK_STENCIL_OP_KEEP },
    [PIPE_VOBJ_ADD] = { .color_write = true, .vobj = true, .blend_add = true, .depth_test_off = true,
                        .depth_op = VK_COMPARE_OP_ALWAYS, .stencil_pass = VK_STENCIL_OP_KEEP },
    [PIPE_OVERLAY] = { .color_write = true, .overlay = true, .depth_op = VK_COMPARE_OP_ALWAYS,
                       .stencil_pass = VK_STENCIL_OP_KEEP },
};

static VkPipeline make_pipeline(rdr_world *w, VkFormat format, bool unlit, const pipe_state *ps)
{
    gpu_device *dev = w->sys->dev;
    uint32_t spec_values[2] = { unlit ? 1u : 0u, CORE_MIN(w->scene->light_count, (uint32_t)SH_MAX_LIGHTS) };
    VkSpecializationMapEntry spec_entries[2] = { { 0, 0, sizeof(uint32_t) }, { 1, 4, sizeof(uint32_t) } };
    VkSpecializationInfo spec = {
        .mapEntryCount = 2,
        .pMapEntries = spec_entries,
        .dataSize = sizeof spec_values,
        .pData = spec_values,
    };
    VkPipelineShaderStageCreateInfo stages[2] = {
        { .sType = VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO, .stage = VK_SHADER_STAGE_VERTEX_BIT,
          .module = ps->overlay ? w->vs_overlay : ps->vobj ? w->vs_vobj : w->vs, .pName = "main" },
        { .sType = VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO, .stage = VK_SHADER_STAGE_FRAGMENT_BIT,
          .module = ps->overlay ? w->fs_overlay : ps->far_shader ? w->fs_far : ps->vobj ? w->fs_vobj : w->fs,
          .pName = "main", .pSpecializationInfo = (ps->overlay || ps->far_shader) ? NULL : &spec },
    };
    VkVertexInputAttributeDescription scene_attrs[5] = {
        { 0, 0, VK_FORMAT_R32G32B32_SFLOAT, offsetof(rdr_vertex, pos) },
        { 1, 0, VK_FORMAT_R32G32B32_SFLOAT, offsetof(rdr_vertex, normal) },
        { 2, 0, VK_FORMAT_R32G32_SFLOAT, offsetof(rdr_vertex, uv) },
        { 3, 0, VK_FORMAT_R32_UINT, offsetof(rdr_vertex, material) },
        { 4, 0, VK_FORMAT_R32G32_UINT, offsetof(rdr_vertex, lights) },
    };
    // Formats every Vulkan device reads as vertex attributes.
    VkVertexInputAttributeDescription vobj_attrs[8] = {
        { 0, 0, VK_FORMAT_R32_UINT, offsetof(vob_vertex, x) },
        { 1, 0, VK_FORMAT_R32_SFLOAT, offsetof(vob_vertex, length) },
        { 2, 0, VK_FORMAT_R32_UINT, offsetof(vob_vertex, tri) },
        { 3, 0, VK_FORMAT_R16G16_UNORM, offsetof(vob_vertex, bary) },
        { 4, 0, VK_FORMAT_R16G16_SNORM, offsetof(vob_vertex, to_viewer) },
        { 5, 0, VK_FORMAT_A2B10G10R10_UNORM_PACK32, offsetof(vob_vertex, weight) },
        { 6, 0, VK_FORMAT_R32_UINT, offsetof(vob_vertex, add) },
        { 7, 0, VK_FORMAT_R32_UINT, offsetof(vob_vertex, lights) },
    };
    VkVertexInputAttributeDescription overlay_attrs[2] = {
        { 0, 0, VK_FORMAT_R32G32_SFLOAT, 0 },
        { 1, 0, VK_FORMAT_R8G8B8A8_UNORM, 8 },
    };
    VkPipelineVertexInputStateCreateInfo vi = {
        .sType = VK_STRUCTURE_TYPE_PIPELINE_VERTEX_INPUT_STATE_CREATE_INFO,
        .vertexBindingDescriptionCount = 1,
        .pVertexBindingDescriptions = &(VkVertexInputBindingDescription){
            0, ps->overlay ? 12u : ps->vobj ? (uint32_t)sizeof(vob_vertex) : (uint32_t)sizeof(rdr_vertex),
            VK_VERTEX_INPUT_RATE_VERTEX },
        .vertexAttributeDescriptionCount = ps->overlay ? 2 : ps->vobj ? 8 : 5,
        .pVertexAttributeDescriptions = ps->overlay ? overlay_attrs : ps->vobj ? vobj_attrs : scene_attrs,
    };
    VkStencilOpState st = {
        .failOp = VK_STENCIL_OP_KEEP,
        .passOp = ps->stencil_pass,
        .depthFailOp = VK_STENCIL_OP_KEEP,
        .compareOp = ps->overlay ? VK_COMPARE_OP_ALWAYS : VK_COMPARE_OP_EQUAL,
        .compareMask = 0xff,
        .writeMask = 0xff,
    };
    VkPipelineColorBlendAttachmentState blend = {
        .colorWriteMask = ps->color_write ? 0xf : 0,
    };
    if (ps->blend_const) {
        // out = (1 - Ks) * own + Ks * reflected, Ks in the blend constants.
        blend.blendEnable = VK_TRUE;
        blend.srcColorBlendFactor = VK_BLEND_FACTOR_ONE_MINUS_CONSTANT_COLOR;
        blend.dstColorBlendFactor = VK_BLEND_FACTOR_CONSTANT_COLOR;
        blend.colorBlendOp = VK_BLEND_OP_ADD;
        blend.srcAlphaBlendFactor = VK_BLEND_FACTOR_ONE;
        blend.dstAlphaBlendFactor = VK_BLEND_FACTOR_ZERO;
        blend.alphaBlendOp = VK_BLEND_OP_ADD;
    } else if (ps->blend_add) {
        blend.blendEnable = VK_TRUE;
        blend.srcColorBlendFactor = VK_BLEND_FACTOR_ONE;
        blend.dstColorBlendFactor = VK_BLEND_FACTOR_ONE;
        blend.colorBlendOp = VK_BLEND_OP_ADD;
        blend.srcAlphaBlendFactor = VK_BLEND_FACTOR_ONE;
        blend.dstAlphaBlendFactor = VK_BLEND_FACTOR_ZERO;
        blend.alphaBlendOp = VK_BLEND_OP_ADD;
    } else if (ps->overlay) {
        blend.blendEnable = VK_TRUE;
        blend.srcColorBlendFactor = VK_BLEND_FACTOR_SRC_ALPHA;
        blend.dstColorBlendFactor = VK_BLEND_FACTOR_ONE_MINUS_SRC_ALPHA;
        blend.colorBlendOp = VK_BLEND_OP_ADD;
        blend.srcAlphaBlendFactor = VK_BLEND_FACTOR_ONE;
        blend.dstAlphaBlendFactor = VK_BLEND_FACTOR_ZERO;
        blend.alphaBlendOp = VK_BLEND_OP_ADD;
    }
    VkDynamicState dyn[] = { VK_DYNAMIC_STATE_VIEWPORT, VK_DYNAMIC_STATE_SCISSOR,
                             VK_DYNAMIC_STATE_STENCIL_REFERENCE, VK_DYNAMIC_STATE_BLEND_CONSTANTS };
    VkGraphicsPipelineCreateInfo ci = {
        .sType = VK_STRUCTURE_TYPE_GRAPHICS_PIPELINE_CREATE_INFO,
        .pNext = &(VkPipelineRenderingCreateInfo){
            .sType = VK_STRUCTURE_TYPE_PIPELINE_RENDERING_CREATE_INFO,
            .colorAttachmentCount = 1,
            .pColorAttachmentFormats = &format,
            .depthAttachmentFormat = dev->depth_format,
            .stencilAttachmentFormat = dev->depth_format,
        },
        .stageCount = 2,
        .pStages = stages,
        .pVertexInputState = &vi,
        .pInputAssemblyState = &(VkPipelineInputAssemblyStateCreateInfo){
            .sType = VK_STRUCTURE_TYPE_PIPELINE_INPUT_ASSEMBLY_STATE_CREATE_INFO,
            .topology = VK_PRIMITIVE_TOPOLOGY_TRIANGLE_LIST,
        },
        .pViewportState = &(VkPipelineViewportStateCreateInfo){
            .sType = VK_STRUCTURE_TYPE_PIPELINE_VIEWPORT_STATE_CREATE_INFO,
            .viewportCount = 1,
            .scissorCount = 1,
        },
        .pRasterizationState = &(VkPipelineRasterizationStateCreateInfo){
            .sType = VK_STRUCTURE_TYPE_PIPELINE_RASTERIZATION_STATE_CREATE_INFO,
            .depthClampEnable = ps->depth_clamp,
            .polygonMode = VK_POLYGON_MODE_FILL,
            // Both faces: mirrors reflect on both sides, and OBJ winding is
            // whatever the modeller left; lighting is two-sided.
            .cullMode = VK_CULL_MODE_NONE,
            .frontFace = VK_FRONT_FACE_COUNTER_CLOCKWISE,
            .lineWidth = 1.0f,
        },
        .pMultisampleState = &(VkPipelineMultisampleStateCreateInfo){
            .sType = VK_STRUCTURE_TYPE_PIPELINE_MULTISAMPLE_STATE_CREATE_INFO,
            .rasterizationSamples = VK_SAMPLE_COUNT_1_BIT,
        },
        .pDepthStencilState = &(VkPipelineDepthStencilStateCreateInfo){
            .sType = VK_STRUCTURE_TYPE_PIPELINE_DEPTH_STENCIL_STATE_CREATE_INFO,
            .depthTestEnable = !ps->overlay && !ps->depth_test_off,
            .depthWriteEnable = ps->depth_write,
            .depthCompareOp = ps->depth_op,
            .stencilTestEnable = !ps->overlay,
            .front = st,
            .back = st,
        },
        .pColorBlendState = &(VkPipelineColorBlendStateCreateInfo){
            .sType = VK_STRUCTURE_TYPE_PIPELINE_COLOR_BLEND_STATE_CREATE_INFO,
            .attachmentCount = 1,
            .pAttachments = &blend,
        },
        .pDynamicState = &(VkPipelineDynamicStateCreateInfo){
            .sType = VK_STRUCTURE_TYPE_PIPELINE_DYNAMIC_STATE_CREATE_INFO,
            .dynamicStateCount = CORE_COUNTOF(dyn),
            .pDynamicStates = dyn,
        },
        .layout = ps->overlay ? w->overlay_layout : w->layout,
    };
    VkPipeline p;
    GPU_CHECK(vkCreateGraphicsPipelines(dev->device, VK_NULL_HANDLE, 1, &ci, NULL, &p));
    return p;
}

const rdr_pipes *rdr__pipes(rdr_world *w, VkFormat format, bool unlit)
{
    for (uint32_t i = 0; i < w->pipes_count; i++)
        if (w->pipes[i].format == format && w->pipes[i].unlit == unlit) return &w->pipes[i];
    CORE_ASSERT(w->pipes_count < CORE_COUNTOF(w->pipes));
    rdr_pipes *p = &w->pipes[w->pipes_count++];
    p->format = format;
    p->unlit = unlit;
    for (int k = 0; k < PIPE_COUNT; k++) p->pipe[k] = make_pipeline(w, format, unlit, &k_pipe_states[k]);
    return p;
}

/* ---- per-frame slots ------------------------------------------------------------------- */
// RDR_OVERLAY_MAX_LINES lines of 160 characters at about 3.4 quads each
// (stb_easy_font on the walk's overlay), 6 vertices of 12 bytes a quad.
#define OVERLAY_BYTES (1024 * 1024)

int rdr__slot_init(rdr_world *w, rdr_slot *s, bool exact_textures)
{
    gpu_device *dev = w->sys->dev;
    memset(s, 0, sizeof *s);
    s->world = w;
    s->exact_textures = exact_textures;
    int err = gpu_buffer_create(dev, sizeof(sh_pass) * RDR_MAX_NODES, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT,
                                GPU_MEM_HOST, &s->passes);
    if (!err)
        err = gpu_buffer_create(dev, sizeof(float) * 16 * (1 + w->scene->mover_count),
                                VK_BUFFER_USAGE_STORAGE_BUFFER_BIT, GPU_MEM_HOST, &s->instances);
    if (!err)
        err = gpu_buffer_create(dev, sizeof(sh_frame), VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT, GPU_MEM_HOST,
                                &s->frame);
    if (!err)
        err = gpu_buffer_create(dev, OVERLAY_BYTES, VK_BUFFER_USAGE_VERTEX_BUFFER_BIT, GPU_MEM_HOST,
                                &s->overlay);
    if (err) {
        rdr__slot_deinit(w, s);
        return err;
    }
    VkDescriptorSetLayout layouts[2] = { w->set_layout, w->set_layout };
    GPU_CHECK(vkAllocateDescriptorSets(dev->device,
                                       &(VkDescriptorSetAllocateInfo){
                                           .sType = VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO,
                                           .descriptorPool = w->pool,
                                           .descriptorSetCount = 2,
                                           .pSetLayouts = layouts,
                                       },
                                       s->set));
    for (int i = 0; i < 2; i++) {
        VkDescriptorBufferInfo bi[7] = {
            { s->passes.buffer, 0, VK_WHOLE_SIZE },
            { s->instances.buffer, 0, VK_WHOLE_SIZE },
            { w->materials.buffer, 0, VK_WHOLE_SIZE },
            { s->frame.buffer, 0, VK_WHOLE_SIZE },
            { VK_NULL_HANDLE, 0, 0 }, // the textures
            { w->receiver_vertices.buffer, 0, VK_WHOLE_SIZE },
            { w->receiver_tris.buffer, 0, VK_WHOLE_SIZE },
        };
        VkDescriptorImageInfo ii = { w->sampler[exact_textures], i ? w->textures.view : w->textures_linear.view,
                                     VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL };
        VkWriteDescriptorSet wr[7];
        for (uint32_t k = 0; k < 7; k++) {
            wr[k] = (VkWriteDescriptorSet){
                .sType = VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET,
                .dstSet = s->set[i],
                .dstBinding = k,
                .descriptorCount = 1,
                .descriptorType = k == 3 ? VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER
                                  : k == 4 ? VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER
                                           : VK_DESCRIPTOR_TYPE_STORAGE_BUFFER,
                .pBufferInfo = k != 4 ? &bi[k] : NULL,
                .pImageInfo = k == 4 ? &ii : NULL,
            };
        }
        vkUpdateDescriptorSets(dev->device, 7, wr, 0, NULL);
    }
    GPU_CHECK(vkCreateQueryPool(dev->device,
                                &(VkQueryPoolCreateInfo){
                                    .sType = VK_STRUCTURE_TYPE_QUERY_POOL_CREATE_INFO,
                                    .queryType = VK_QUERY_TYPE_OCCLUSION,
                                    .queryCount = RDR_MAX_NODES,
                                },
                                NULL, &s->queries));
    return CORE_OK;
}

void rdr__slot_deinit(rdr_world *w, rdr_slot *s)
{
    gpu_device *dev = w->sys->dev;
    if (s->set[0]) vkFreeDescriptorSets(dev->device, w->pool, 2, s->set);
    if (s->queries) vkDestroyQueryPool(dev->device, s->queries, NULL);
    gpu_buffer_destroy(dev, &s->passes);
    gpu_buffer_destroy(dev, &s->instances);
    gpu_buffer_destroy(dev, &s->frame);
    gpu_buffer_destroy(dev, &s->overlay);
    memset(s, 0, sizeof *s);
}
