/* Structs shared by GLSL and C (std430 / std140 compatible: only vec4, mat4
 * and scalar quadruples). C sees them through shaders/shared/mirage_shared.h
 * too, with _Static_assert on every size (engine/render/rdr_local.h). */
#ifndef MIRAGE_SHARED_H
#define MIRAGE_SHARED_H

#ifdef VULKAN
#define SH_VEC4(n) vec4 n
#define SH_UVEC4(n) uvec4 n
#define SH_MAT4(n) mat4 n
#else
#define SH_VEC4(n) float n[4]
#define SH_UVEC4(n) uint32_t n[4]
#define SH_MAT4(n) float n[16]
#endif

#ifndef VULKAN
typedef struct sh_pass sh_pass;
typedef struct sh_material sh_material;
typedef struct sh_light sh_light;
typedef struct sh_frame sh_frame;
typedef struct sh_receiver_vertex sh_receiver_vertex;
typedef struct sh_vobj_draw sh_vobj_draw;
#endif

#define SH_MAX_LIGHTS 64

#define SH_VOB_SUBPIXEL 4   /* a virtual vertex's screen position: steps per pixel (vob.h VOB_SUBPIXEL) */

#define SH_KIND_DIFFUSE 0
#define SH_KIND_MIRROR 1
#define SH_KIND_GLASS 2
#define SH_KIND_BACKGROUND 3 /* the sky: shows its Kd, unlit */

/* Push-constant draw modes (sh_draw.mode). */
#define SH_MODE_SHADE 0     /* ordinary shading */
#define SH_MODE_PORTAL_OWN 1 /* a portal's own share: (1 - Ks) * own shading */

/* One node of the portal tree: how the world is seen at that level. */
struct sh_pass {
    SH_MAT4(viewproj);    /* projection * view * (reflections down to this level) */
    SH_VEC4(clip_plane);  /* real-space plane; keep points with dot >= 0 (w = d) */
    SH_VEC4(eye);         /* the eye in real-space coordinates of this level */
};

struct sh_material {
    SH_VEC4(kd);          /* rgb, w = texture layer or -1 */
    SH_VEC4(ks);          /* rgb, w = Ns */
    SH_VEC4(ke);          /* rgb, w = kind (SH_KIND_*) */
    SH_VEC4(tf);          /* rgb, w = Ni */
};

struct sh_light {
    SH_VEC4(position);    /* xyz, w unused */
    SH_VEC4(radiance);    /* colour * intensity, w unused */
};

struct sh_frame {
    SH_VEC4(ambient);     /* rgb */
    SH_VEC4(background);  /* rgb, linear (lit) or as stored (unlit) */
    SH_UVEC4(counts);     /* x = light count, y = 1: shadows (polygon light masks apply) */
    sh_light lights[SH_MAX_LIGHTS];
};

/* A scene vertex, for virtual objects' receivers (loaded order, object
 * space: movers at rest). Triangles are uvec4: three vertex indices and
 * material | instance << 16 (instance: 0 static, 1 + the mover). */
struct sh_receiver_vertex {
    SH_VEC4(pos_u);       /* position, uv.x */
    SH_VEC4(normal_v);    /* shading normal, uv.y */
};

/* A virtual object's draw (push constants): the request it answers, from
 * which the vertex shader rebuilds each vertex's virtual position. */
struct sh_vobj_draw {
    SH_UVEC4(draw);       /* pass, instance (unused), mode, the sky's material */
    SH_MAT4(inv_viewproj); /* the request's view-projection, inverted */
    SH_VEC4(eye);         /* the request's eye */
    SH_VEC4(window);      /* its window's corner (x0, y0) and the target's size */
};

#endif
