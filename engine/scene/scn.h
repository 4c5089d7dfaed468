/* scn: the scene, as every later stage sees it.
 *
 * A scene is built once (by lvl_load, or by hand in tests through the
 * builder calls below), then finalised and never changed: geometry,
 * materials, textures, lights, cameras and movers. Finalising derives what
 * rendering and ray casting need: portals (connected sets of mirror/glass
 * triangles of one material within one object), draw chunks with bounds, and
 * the canonical texture array that raster and tracer both sample.
 *
 * Moving objects do not edit the scene: scn_pose_at() gives the transform of
 * every mover at a time t, and that pose (with its version) is what travels
 * down the pipeline. Depends on core alone; no GPU, Embree or SDL types.
 * A finalised scene may be read from any thread.
 */
#ifndef MIRAGE_SCN_H
#define MIRAGE_SCN_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define SCN_NAME_MAX 64
#define SCN_PATH_MAX 512
#define SCN_MAX_DEPTH 8       /* specular events along a path, at most */
#define SCN_MAX_LIGHTS 64
#define SCN_TEXTURE_MAX_SIZE 1024
/* Texels of the texture array's level 0 (layers x size x size), at most:
 * about 25 bytes a texel in memory with its copies and mips (scn_texture_array),
 * so 420 MB at worst. A level past it gets a smaller array (scn_finalize). */
#define SCN_TEXARRAY_MAX_TEXELS (16u << 20)
#define SCN_PLANAR_EPS 1e-5f  /* metres: a portal within this of a plane is planar */

typedef enum scn_mat_kind {
    SCN_MAT_DIFFUSE,
    SCN_MAT_MIRROR,
    SCN_MAT_GLASS,
} scn_mat_kind;

typedef struct scn_material {
    char name[SCN_NAME_MAX];
    scn_mat_kind kind;
    int illum;
    float kd[3];        /* diffuse albedo, linear; multiplied by the texture */
    float ks[3];        /* diffuse: highlight colour; mirror: reflectivity (RGB) */
    float ns;           /* Blinn-Phong exponent */
    float ke[3];        /* emission, lit shading only */
    float tf[3];        /* glass transmittance (1,1,1 when absent) */
    float ni;           /* glass index of refraction (1.5 when absent or <= 1) */
    int32_t texture;    /* index into scn_scene.textures, -1 for none */
    bool smooth;        /* every face carries vn: shading/reflection use vertex normals */
} scn_material;

typedef struct scn_texture {
    char path[SCN_PATH_MAX]; /* as resolved from the MTL, for messages */
    uint32_t width, height;
    uint8_t *rgba;           /* width*height*4 bytes, stored values (sRGB-encoded);
                                NULL once finalised (the texture array holds them) */
} scn_texture;

/* 32 bytes, the GPU vertex layout too. */
typedef struct scn_vertex {
    float pos[3];
    float normal[3]; /* unit; the facet normal where the material is not smooth */
    float uv[2];     /* image space: v = 0 is the top row (OBJ's v flipped) */
} scn_vertex;

typedef struct scn_object {
    char name[SCN_NAME_MAX]; /* OBJ "o"/"g" name ("" for faces before any) */
    int32_t mover;           /* index into movers, -1 when static */
} scn_object;

typedef struct scn_light {
    float position[3];
    float color[3];
    float intensity; /* radiance scale: colour * intensity / distance^2 */
} scn_light;

typedef struct scn_path_point {
    float eye[3], at[3];
} scn_path_point;

typedef struct scn_camera {
    char name[SCN_NAME_MAX];
    float eye[3], at[3], up[3];
    float fov_deg;            /* full vertical; 0 = not given */
    scn_path_point *path;     /* NULL or path_count points */
    uint32_t path_count;
    float seconds_per_point;  /* time between consecutive path points */
} scn_camera;

typedef enum scn_mover_kind { SCN_MOVER_ROTATE, SCN_MOVER_TRANSLATE } scn_mover_kind;
typedef enum scn_mover_mode { SCN_MODE_LOOP, SCN_MODE_PINGPONG } scn_mover_mode;

typedef struct scn_mover {
    char object[SCN_NAME_MAX]; /* the OBJ object/group it moves */
    scn_mover_kind kind;
    scn_mover_mode mode;
    float pivot[3], axis[3];   /* rotate: about axis through pivot */
    float degrees_per_second;
    float range_deg[2];        /* rotate: from, to */
    float (*path)[3];          /* translate: offsets, path_count points */
    uint32_t path_count;
    float metres_per_second;
} scn_mover;

/* A portal: a connected set of triangles of one mirror or glass material
 * within one object. Planar portals (all vertices within SCN_PLANAR_EPS of a
 * plane) of mirror material use the exact reflection transform. */
typedef struct scn_portal {
    uint32_t material, object;
    int32_t mover;              /* -1 when static */
    scn_mat_kind kind;
    bool planar;
    float plane[4];             /* n.p + d = 0 at rest pose; planar portals only */
    float bmin[3], bmax[3];     /* bounds at rest pose */
    uint32_t first_index;       /* range in scn_scene.draw_indices */
    uint32_t index_count;
    float area;                 /* m^2 */
} scn_portal;

/* A chunk: a contiguous range of draw_indices, not part of any portal, of
 * one mover (or of the static world) within one grid cell, small enough in
 * space for frustum culling to pay. */
typedef struct scn_chunk {
    uint32_t object;            /* the first object in it (for messages) */
    int32_t mover;
    uint32_t first_index, index_count;
    float bmin[3], bmax[3];     /* bounds at rest pose */
} scn_chunk;

/* All textures resampled to one square size, one layer each, so the raster
 * (a 2D array texture) and the tracer sample the same texels. Layer i is
 * scn_scene.textures[i]. Both sides filter 16-bit copies, so that no 8-bit
 * rounding inside a sampler makes them differ: the stored values (unlit
 * shading shows them as they are, 257 * texel = texel / 255 exactly) and the
 * same decoded from sRGB to linear (lit shading filters those: decoding
 * happens once, before filtering, identically on both sides).
 *
 * Each copy holds a full mip chain, level-major: level 0 of every layer,
 * then level 1 of every layer, down to 1 x 1. Level l + 1 is the 2 x 2 box
 * average of level l (in linear light for the decoded copy), so the raster
 * filters minified textures trilinearly as a real-time renderer does; the
 * reference tracer samples level 0 at every one of its samples and gets the
 * pixel's integral by supersampling (--aa). */
typedef struct scn_texture_array {
    uint32_t size, layers;
    uint32_t levels;  /* mip levels: log2(size) + 1 */
    uint8_t *texels;  /* layers * size * size * 4, stored values, level 0 only */
    uint16_t *stored; /* the same, 257 * texel, every level */
    uint16_t *linear; /* round(65535 * srgb_decode(texel)); alpha 257 * texel; every level */
} scn_texture_array;

/* Where level `level` starts in stored/linear (in uint16 units), and the
 * count of all levels' values (4 per texel). */
size_t scn_texture_level_offset(const scn_texture_array *t, uint32_t level);
size_t scn_texture_values(const scn_texture_array *t);

/* The sRGB decoding of an 8-bit value, as both sides use it. */
float scn_srgb_decode(uint8_t v);

typedef struct scn_spawn {
    float eye[3];
    float yaw_deg, pitch_deg;
} scn_spawn;

typedef struct scn_scene {
    char path[SCN_PATH_MAX];  /* the level file */
    char name[SCN_NAME_MAX];
    char **files;             /* every file it was loaded from, in the order read (lvl; NULL when built) */
    uint32_t file_count;

    scn_vertex *vertices;
    uint32_t vertex_count;
    uint32_t *indices;        /* 3 per triangle, as loaded */
    uint32_t *tri_material;   /* per triangle */
    uint32_t *tri_object;     /* per triangle */
    uint32_t tri_count;

    scn_material *materials;
    uint32_t material_count;
    scn_texture *textures;
    uint32_t texture_count;
    scn_object *objects;
    uint32_t object_count;
    scn_light *lights;
    uint32_t light_count;
    scn_camera *cameras;
    uint32_t camera_count;
    scn_mover *movers;
    uint32_t mover_count;

    scn_spawn spawn;
    bool has_spawn;
    float ambient[3];
    float background[3];
    int max_depth;            /* render.max_depth; 3 when absent */

    /* Derived by scn_finalize. */
    bool finalized;
    uint32_t *draw_indices;   /* all triangles regrouped: chunks, then portals */
    uint32_t *draw_tri;       /* per draw triangle: its index in the loaded order */
    scn_chunk *chunks;
    uint32_t chunk_count;
    scn_portal *portals;
    uint32_t portal_count;
    scn_texture_array texarray;
    float bmin[3], bmax[3];   /* bounds of everything at rest pose */
    uint64_t content_hash;    /* FNV-1a of geometry and materials */

    /* Builder bookkeeping. */
    uint32_t cap_vertices, cap_tris, cap_materials, cap_textures, cap_objects,
        cap_lights, cap_cameras, cap_movers;
} scn_scene;

/* ---- building (one thread) ------------------------------------------------ */
scn_scene *scn_create(void);
void scn_destroy(scn_scene *s); /* NULL is a no-op */

uint32_t scn_add_material(scn_scene *s, const scn_material *m);
/* Takes ownership of t->rgba (malloc'd). */
uint32_t scn_add_texture(scn_scene *s, scn_texture *t);
uint32_t scn_add_object(scn_scene *s, const char *name);
uint32_t scn_add_vertex(scn_scene *s, const scn_vertex *v);
uint32_t scn_add_triangle(scn_scene *s, uint32_t a, uint32_t b, uint32_t c,
                          uint32_t material, uint32_t object);
void scn_add_light(scn_scene *s, const scn_light *l);
/* Copies the path. */
void scn_add_camera(scn_scene *s, const scn_camera *c);
/* Copies the path. */
void scn_add_mover(scn_scene *s, const scn_mover *m);
/* The material "name", or -1. */
int32_t scn_find_material(const scn_scene *s, const char *name);
/* The camera "name", or NULL. */
const scn_camera *scn_find_camera(const scn_scene *s, const char *name);

/* A new, unfinalised scene holding the same loaded data as s (geometry,
 * materials, textures, lights, cameras, movers, settings), to which more can
 * be added before scn_finalize: tests add sentinels to shipped levels. */
scn_scene *scn_copy_raw(const scn_scene *s);

/* Binds movers to objects, finds portals, builds chunks and the texture
 * array, computes bounds and the content hash. Returns 0, or CORE_EINVAL with
 * one message in err (a mover naming no object, no triangles). */
int scn_finalize(scn_scene *s, char *err, size_t err_size);

/* ---- queries (any thread, finalised scene) -------------------------------- */
typedef struct scn_counts {
    uint32_t triangles, vertices;
    uint32_t diffuse, mirror, glass;        /* materials by kind */
    uint32_t portals_planar, portals_curved;
    uint32_t textures, lights, cameras, movers, objects, chunks;
} scn_counts;
void scn_count(const scn_scene *s, scn_counts *out);

/* Where a portal's triangles are drawn for this method: true when the
 * renderer treats it with the exact reflection transform. */
static inline bool scn_portal_is_planar_mirror(const scn_portal *p)
{
    return p->planar && p->kind == SCN_MAT_MIRROR;
}

/* ---- poses of movers ----------------------------------------------------- */
typedef struct scn_pose {
    double time;
    uint64_t version;         /* changes whenever any mover matrix changes */
    uint32_t mover_count;
    float (*matrix)[16];      /* per mover, column-major object->world */
} scn_pose;

void scn_pose_init(scn_pose *p, const scn_scene *s);
void scn_pose_deinit(scn_pose *p);
/* Poses every mover at time t (seconds). Bumps version if anything moved. */
void scn_pose_at(scn_pose *p, const scn_scene *s, double t);
/* object->world of an object (identity when static). */
void scn_pose_object_matrix(const scn_pose *p, const scn_scene *s, uint32_t object,
                            float out[16]);
void scn_pose_mover_matrix(const scn_pose *p, int32_t mover, float out[16]);

/* ---- cameras --------------------------------------------------------------- */
typedef struct scn_view {
    float eye[3], at[3], up[3];
    float fov_deg;
} scn_view;

/* A camera's view at time t along its path (clamped at the path's end);
 * the static eye/at when it has none. fov falls back to 60. */
void scn_camera_view(const scn_camera *c, double t, scn_view *out);
/* The spawn view (or, without a spawn, one derived from the bounds). */
void scn_spawn_view(const scn_scene *s, scn_view *out);
/* Seconds the camera's path lasts (0 without a path). */
double scn_camera_duration(const scn_camera *c);

#endif
