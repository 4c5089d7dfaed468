/* lvl: level files -> a finalised scn_scene.
 *
 * A level is a JSON file (cJSON) naming one Wavefront OBJ/MTL mesh
 * (tinyobjloader, behind the C shim obj_shim.h) with PNG/JPEG textures
 * (stb_image). See DESIGN §2 for the format. Every problem a user can make
 * in these files -- unknown keys, wrong types, wrong vector lengths,
 * malformed or non-finite numbers, out-of-range indices, missing files,
 * absurd sizes -- is reported as ONE message starting with "file:line: "
 * (or "file: key.path: " where no line can be known), and lvl_load returns
 * an error instead of crashing. Warnings (a lone trailing '.' after a number,
 * as in CornellBox-Sphere) go to core_log and loading goes on.
 *
 * A level is untrusted input: every file it names (the JSON's mesh, the
 * OBJ's mtllib, the MTL's map_Kd) must be a regular file whose real path
 * lies inside the folder of the level's JSON, and what it may ask for is
 * bounded below (files, textures and their texels, materials, triangles).
 *
 * Any thread; no global state.
 */
#ifndef MIRAGE_LVL_H
#define MIRAGE_LVL_H

#include <stddef.h>

#include "scn.h"

/* Hard limits against absurd input (each a clear error, not an allocation). */
#define LVL_MAX_FILE_BYTES (512u << 20)   /* OBJ/MTL/JSON files */
#define LVL_MAX_TRIANGLES (8u << 20)
#define LVL_MAX_TEXTURE_DIM 8192
#define LVL_MAX_ENTRIES 4096             /* lights, cameras, movers, path points */
#define LVL_MAX_FILES 2048               /* files a level reads: JSON, OBJ, MTLs, textures */
#define LVL_MAX_TEXTURES 256             /* distinct textures (Vulkan's least maxImageArrayLayers) */
#define LVL_MAX_TEXTURE_TEXELS (32u << 20) /* decoded texels of all textures (128 MiB RGBA8) */
#define LVL_MAX_MATERIALS 65535          /* MTL materials (the default grey makes 2^16) */

/* Loads and finalises the level at `path`. On success returns 0 and *out
 * owns a finalised scene (scn_destroy), whose `files` name every file read
 * (the JSON first, then the OBJ, MTL files and textures, as opened). On failure returns a negative
 * CORE_E* code, *out is NULL and err holds one line such as
 * "levels/atrium/atrium.json:42: unknown key \"colour\"". */
int lvl_load(const char *path, scn_scene **out, char *err, size_t err_size);

/* Turns a LEVEL argument into a path (DESIGN §1): a path is kept as given; a
 * bare NAME (no '/', no ".json") becomes levels/NAME/NAME.json, looked up in
 * the current directory, then in the source tree Mirage was built from;
 * NULL or "" reads the NAME from levels/default. Returns 0, or an error with
 * one message in err. */
int lvl_resolve(const char *arg, char *out, size_t out_size, char *err, size_t err_size);

#endif
