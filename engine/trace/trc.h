/* trc: optics on the CPU -- the shading model, specular events, and the
 * Embree (ray.h) Whitted reference renderer that every accuracy figure of
 * Mirage is measured against.
 *
 * The shading model is the raster's exactly (DESIGN §1, shaders/scene.frag):
 * Blinn-Phong from point lights with intensity / d^2, ambient x Kd, Kd x
 * texel (texels bilinear at the finest level, repeat, sampled from the scene's
 * texture array; sRGB-decoded before filtering when lit, raw when unlit),
 * Ke, two-sided normals facing the viewer; mirrors (1 - Ks) own + Ks
 * reflected; glass (1 - F) Tf refracted + F reflected lit (Schlick), Tf
 * refracted unlit, total internal reflection reflecting; a path cut by the
 * depth limit shows the last portal's own share (mirror (1 - Ks) own, glass
 * black); rays leaving the level show the background.
 *
 * Threads: everything here may run on any number of threads at once for one
 * context, as long as nobody changes its pose meanwhile.
 */
#ifndef MIRAGE_TRC_H
#define MIRAGE_TRC_H

#include <stdbool.h>
#include <stdint.h>

#include "ray.h"
#include "scn.h"

/* metres: secondary rays start this far off a surface. 0.1 mm shifted a path
 * through the atrium's glass sphere by a texel on the wall behind it (Mitsuba's
 * truth, tools/mitsuba_truth.py, found it); 10 um is still well above float
 * rounding at a level's scale. */
#define TRC_EPS 1e-5f
#define TRC_FAR 1e5f         /* metres: rays end here */

struct trc_surface;

typedef struct trc_ctx {
    const scn_scene *scene;
    const ray_world *rays;   /* posed like `pose` */
    const scn_pose *pose;
    bool lit;                /* lit or unlit shading */
    bool shadows;            /* lit only: trace shadow rays to each light */
    int max_depth;           /* specular events along a path, 0..SCN_MAX_DEPTH */
    float min_weight;        /* branches (reflections, refractions) whose weight in the result falls
                              * below this are left out; 0, the reference's: none */
    /* With shadows: the lights that reach a surface point, known without
     * shadow rays (virtual objects: the classified pieces); NULL: cast them. */
    uint64_t (*lights)(const void *user, const struct trc_surface *s);
    const void *lights_user;
} trc_ctx;

/* What a ray hit, in world space at the context's pose. */
typedef struct trc_surface {
    uint32_t tri, material, object;
    float t;                 /* distance along the ray */
    float pos[3];
    float ng[3];             /* geometric normal (unit, Embree's winding) */
    float ns[3];             /* shading normal: interpolated vn if the material is smooth, else ng */
    float uv[2];
} trc_surface;

/* Nearest surface along org + t dir (dir unit), t in [tmin, tmax]. */
bool trc_hit(const trc_ctx *c, const float org[3], const float dir[3], float tmin, float tmax, trc_surface *out);

/* Kd x texel of a surface (linear when lit, stored values when unlit). */
void trc_albedo(const trc_ctx *c, const trc_surface *s, float out[3]);
/* A texel of layer `layer` at (u, v): bilinear, repeat, like the raster's
 * sampler; decoded from sRGB before filtering when srgb. */
void trc_texture(const scn_scene *s, int layer, float u, float v, bool srgb, float out[3]);

/* The colour a surface shows by itself towards `to_viewer` (unit, from the
 * surface): the full diffuse model for diffuse materials, and a portal's own
 * shading (no highlight) for mirrors and glass. */
void trc_shade(const trc_ctx *c, const trc_surface *s, const float to_viewer[3], float out[3]);
/* The lights that reach a surface seen from `to_viewer`, as trc_shade's
 * shadow rays decide: bit i for light i (the first 64). Every bit is set
 * when the context is unlit or has no shadows, and for lights behind the
 * surface (which shade nothing there either). */
/* Rays cast on the calling thread so far (trc_hit and shadow rays), for counts
 * taken as a difference. */
uint64_t trc_thread_rays(void);
uint64_t trc_reaches(const trc_ctx *c, const trc_surface *s, const float to_viewer[3]);

/* ---- specular events ---------------------------------------------------------- */
typedef struct trc_bounce {
    float dir[3];            /* the continuing ray (unit) */
    float org[3];            /* its origin, just off the surface */
    bool reflected;          /* mirror, or glass by reflection (Fresnel or total) */
    bool total;              /* total internal reflection */
    float fresnel;           /* glass: Schlick reflectance of this event (1 when total) */
} trc_bounce;

/* The mirror reflection of dir at s. */
void trc_reflect(const trc_surface *s, const float dir[3], trc_bounce *out);
/* Glass at s: the refracted continuation (or the total reflection). Its
 * `fresnel` is the Schlick reflectance for the lit model. */
void trc_refract(const trc_ctx *c, const trc_surface *s, const float dir[3], trc_bounce *out);
/* Glass at s: the reflected continuation, with the same `fresnel`. */
void trc_glass_reflect(const trc_ctx *c, const trc_surface *s, const float dir[3], trc_bounce *out);

/* The primary ray of pixel sample (px, py) in pixels (centres at i + 0.5),
 * for a view of width x height: gluLookAt / gluPerspective as the raster.
 * *tnear is where the near plane cuts the ray. */
void trc_primary(const scn_view *v, uint32_t width, uint32_t height, float px, float py, float org[3],
                 float dir[3], float *tnear);

/* Whitted radiance (linear) of a ray with `events` specular events behind it,
 * whose result the caller multiplies by `weight` (1 for a pixel's ray). */
void trc_radiance(const trc_ctx *c, const float org[3], const float dir[3], float tmin, int events, float weight,
                  float out[3]);

/* ---- the reference renderer --------------------------------------------------------- */
typedef struct trc_image_desc {
    uint32_t width, height;
    uint32_t aa;             /* aa x aa samples per pixel on a regular grid (1 = the centre) */
    uint32_t threads;        /* 0 = as many as the machine has */
    uint8_t *rgba;           /* width * height * 4, top row first (may be NULL) */
    float *rgb;              /* optional, width * height * 3: the same before rounding (encoded, in [0, 1]) */
    uint8_t *portal_mask;    /* optional, width * height: the hardest portal the centre ray meets on its
                              * main path: 85 planar mirrors only, 170 a curved mirror, 255 glass; else 0 */
} trc_image_desc;

typedef struct trc_image_stats {
    uint64_t rays;           /* all rays cast, shadow rays included (the mask's own excluded) */
    /* With a portal mask: pixels of each mask class (0 none, 1 planar, 2 curved,
     * 3 glass) and the rays their samples cast. */
    uint64_t class_pixels[4], class_rays[4];
    double ms;
} trc_image_stats;

/* Renders the view. Returns 0. */
int trc_render(const trc_ctx *c, const scn_view *v, const trc_image_desc *d, trc_image_stats *stats);

/* Linear colour to an 8-bit channel: sRGB-encoded when lit, round(255 c) when unlit. */
uint8_t trc_encode(float linear, bool lit);
/* The same before rounding: clamped to [0, 1], sRGB-encoded when lit. */
float trc_encode_float(float linear, bool lit);

#endif
