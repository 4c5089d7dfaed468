/* obj_shim: tinyobjloader behind a plain C API (obj_shim.cpp is the only C++
 * in Mirage).
 *
 * The shim parses OBJ and MTL text that the caller has already read and
 * checked (lvl_obj.c pre-scans both for file:line errors, which tinyobjloader
 * cannot give), with triangulation on, and copies the result into malloc'd
 * C arrays. It catches every C++ exception. It knows nothing of scn_ types
 * and logs nothing: tinyobjloader's own warnings come back as text.
 *
 * Any thread; no global state.
 */
#ifndef MIRAGE_OBJ_SHIM_H
#define MIRAGE_OBJ_SHIM_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Return values of obj_shim_parse (the C side maps them to CORE_E*). */
#define OBJ_SHIM_OK 0
#define OBJ_SHIM_EPARSE (-1) /* tinyobjloader failed, or threw */
#define OBJ_SHIM_ENOMEM (-2) /* std::bad_alloc */

typedef struct obj_shim_material {
    char *name;        /* as after "newmtl" */
    int illum;
    float kd[3], ks[3], ke[3];
    float tf[3];       /* Tf / Kt: transmittance */
    float ns;          /* shininess */
    float ni;          /* index of refraction (tinyobjloader's default: 1) */
    char *map_kd;      /* texture file name as written (options stripped), NULL when none */
} obj_shim_material;

typedef struct obj_shim_mesh {
    float *positions;         /* 3 per position ("v") */
    uint32_t position_count;
    float *normals;           /* 3 per normal ("vn"), as written (not normalised) */
    uint32_t normal_count;
    float *texcoords;         /* 2 per texcoord ("vt"), OBJ convention (v up) */
    uint32_t texcoord_count;

    /* Triangles after triangulation. Corner c of triangle t has the
     * zero-based indices corners[(t*3 + c)*3 + 0..2] = position, texcoord,
     * normal; -1 where absent (only texcoord and normal can be). */
    int32_t *corners;
    int32_t *tri_material;    /* index into materials, -1 when none/unknown */
    uint32_t *tri_shape;      /* index into shape_names */
    uint32_t tri_count;

    /* One entry per tinyobjloader shape ("o"/"g" run), whitespace-trimmed;
     * the same name may appear more than once. "" before any o/g. */
    char **shape_names;
    uint32_t shape_count;

    obj_shim_material *materials; /* in MTL order */
    uint32_t material_count;

    char *warnings;           /* tinyobjloader's warning text, "" when none */
} obj_shim_mesh;

/* Parses obj_text (obj_len bytes) with mtl_text (mtl_len bytes, may be 0) as
 * the material library that the OBJ's first "mtllib" line stands for (the
 * file names on that line are ignored). Returns OBJ_SHIM_OK and fills *out,
 * which the caller frees with obj_shim_free; or a negative OBJ_SHIM_E* with
 * one message in err and *out zeroed. */
int obj_shim_parse(const char *obj_text, size_t obj_len, const char *mtl_text, size_t mtl_len,
                   obj_shim_mesh *out, char *err, size_t err_size);

/* Frees everything obj_shim_parse allocated and zeroes *m. NULL is a no-op. */
void obj_shim_free(obj_shim_mesh *m);

#ifdef __cplusplus
}
#endif

#endif
