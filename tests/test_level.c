/* test_level: engine/level (lvl_load, lvl_resolve, the OBJ/MTL pre-scan and
 * the tinyobjloader shim).
 *
 * One good fixture (tests/data/levels/good/) is checked value by value; every
 * kind of bad input is generated into a fresh temporary folder and must fail
 * with the right code and a message naming the file and line. */
#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <stb_image_write.h>

#include "core.h"
#include "lvl.h"
#include "scn.h"
#include "t.h"

#define GOOD_DIR MIRAGE_SOURCE_DIR "/tests/data/levels/good"
#define CORNELL MIRAGE_SOURCE_DIR "/levels/cornell-sphere/cornell-sphere.json"

/* ---- helpers ------------------------------------------------------------------ */
static char g_dir[512];
static char g_err[1024];
static char g_log[1 << 16];
static scn_scene *g_scene;

static void capture(core_log_level level, const char *module, const char *message, void *user)
{
    (void)user;
    size_t n = strlen(g_log);
    snprintf(g_log + n, sizeof g_log - n, "%s %s: %s\n", core_log_level_name(level), module,
             message);
}

static void rm_tree(const char *path)
{
    DIR *d = opendir(path);
    if (!d) {
        unlink(path);
        return;
    }
    struct dirent *e;
    while ((e = readdir(d))) {
        if (strcmp(e->d_name, ".") == 0 || strcmp(e->d_name, "..") == 0) continue;
        char child[1024];
        snprintf(child, sizeof child, "%s/%s", path, e->d_name);
        struct stat st;
        if (lstat(child, &st) == 0 && S_ISDIR(st.st_mode))
            rm_tree(child);
        else
            unlink(child);
    }
    closedir(d);
    rmdir(path);
}

/* A new empty temporary folder (the previous one is removed). */
static const char *fresh_dir(void)
{
    if (g_dir[0]) rm_tree(g_dir);
    snprintf(g_dir, sizeof g_dir, "/tmp/mirage_test_level_XXXXXX");
    if (!mkdtemp(g_dir)) T_FAIL("mkdtemp failed");
    return g_dir;
}

static const char *tpath(const char *name)
{
    static char bufs[4][1024];
    static int k;
    char *b = bufs[k++ & 3];
    snprintf(b, 1024, "%s/%s", g_dir, name);
    return b;
}

static void put_bytes(const char *name, const void *data, size_t n)
{
    FILE *f = fopen(tpath(name), "wb");
    if (!f) T_FAIL("cannot write %s", tpath(name));
    fwrite(data, 1, n, f);
    fclose(f);
}

static void put(const char *name, const char *text) { put_bytes(name, text, strlen(text)); }

static int load(const char *path)
{
    scn_destroy(g_scene);
    g_scene = (scn_scene *)1; // must be reset to NULL by a failing lvl_load
    g_err[0] = '\0';
    g_log[0] = '\0';
    int rc = lvl_load(path, &g_scene, g_err, sizeof g_err);
    if (rc != 0 && g_scene != NULL) T_FAIL("lvl_load failed (%d) but *out is not NULL", rc);
    return rc;
}

static const char *const TRI_OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\no door\nf 1 2 3\n";

/* bad.json with `json`, next to m.obj (one triangle in object "door"). */
static int json_case(const char *json)
{
    fresh_dir();
    put("m.obj", TRI_OBJ);
    put("bad.json", json);
    return load(tpath("bad.json"));
}

/* level.json naming m.obj; m.mtl when mtl is not NULL. */
static int obj_case(const char *obj, const char *mtl)
{
    fresh_dir();
    put("level.json", "{ \"mesh\": \"m.obj\" }\n");
    put("m.obj", obj);
    if (mtl) put("m.mtl", mtl);
    return load(tpath("level.json"));
}

#define EXPECT_FAIL(rc, code, where, word)                                    \
    do {                                                                      \
        int r_ = (rc);                                                        \
        if (r_ != (code)) T_FAIL("rc %d, expected %d; err: %s", r_, (code), g_err); \
        T_ASSERT(g_scene == NULL);                                            \
        T_ASSERT_STR_CONTAINS(g_err, where);                                  \
        T_ASSERT_STR_CONTAINS(g_err, word);                                   \
        T_ASSERT(strchr(g_err, '\n') == NULL);                                \
    } while (0)

#define EXPECT_OK(rc)                                                         \
    do {                                                                      \
        int r_ = (rc);                                                        \
        if (r_ != 0) T_FAIL("load failed (%d): %s", r_, g_err);               \
    } while (0)

static const scn_material *material(const char *name)
{
    int32_t i = scn_find_material(g_scene, name);
    if (i < 0) T_FAIL("no material \"%s\"", name);
    return &g_scene->materials[i];
}

static int32_t object_index(const char *name)
{
    for (uint32_t i = 0; i < g_scene->object_count; i++)
        if (strcmp(g_scene->objects[i].name, name) == 0) return (int32_t)i;
    return -1;
}

static uint32_t count_tris_of_object(int32_t obj)
{
    uint32_t n = 0;
    for (uint32_t t = 0; t < g_scene->tri_count; t++) n += g_scene->tri_object[t] == (uint32_t)obj;
    return n;
}

static const scn_vertex *find_vertex(float x, float y, float z, float u, float v)
{
    for (uint32_t i = 0; i < g_scene->vertex_count; i++) {
        const scn_vertex *p = &g_scene->vertices[i];
        if (p->pos[0] == x && p->pos[1] == y && p->pos[2] == z && p->uv[0] == u && p->uv[1] == v)
            return p;
    }
    return NULL;
}

/* ---- the good level ----------------------------------------------------------------- */
T_TEST(lvl_loads_good_level_counts)
{
    EXPECT_OK(load(GOOD_DIR "/good.json"));
    scn_counts c;
    scn_count(g_scene, &c);
    T_ASSERT(g_scene->finalized);
    T_ASSERT_EQ(c.triangles, 13);  // 1 + 2 + 2 + 1 + 2 + 2 + 2 + 1 (one degenerate dropped)
    T_ASSERT_EQ(c.vertices, 31);
    T_ASSERT_EQ(g_scene->material_count, 7);
    T_ASSERT_EQ(c.diffuse, 4);     // tiles, wood, dull, default
    T_ASSERT_EQ(c.mirror, 1);      // silver
    T_ASSERT_EQ(c.glass, 2);       // glass, water
    T_ASSERT_EQ(c.textures, 1);
    T_ASSERT_EQ(c.objects, 7);     // "", floor, mirror, prism, pool, door, dull
    T_ASSERT_EQ(c.lights, 2);
    T_ASSERT_EQ(c.cameras, 3);
    T_ASSERT_EQ(c.movers, 2);
    T_ASSERT(strcmp(g_scene->name, "Good test level") == 0);
    T_ASSERT(strcmp(g_scene->path, GOOD_DIR "/good.json") == 0);
}

T_TEST(lvl_good_level_materials_by_kind_with_defaults)
{
    EXPECT_OK(load(GOOD_DIR "/good.json"));
    const scn_material *m = material("tiles");
    T_ASSERT_EQ(m->kind, SCN_MAT_DIFFUSE);
    T_ASSERT_NEAR(m->kd[0], 0.5, 1e-6);
    T_ASSERT_NEAR(m->ks[2], 0.1, 1e-6);
    T_ASSERT_NEAR(m->ns, 20, 1e-6);
    T_ASSERT_EQ(m->illum, 2);
    T_ASSERT_EQ(m->texture, 0);
    T_ASSERT(!m->smooth);

    m = material("silver");
    T_ASSERT_EQ(m->kind, SCN_MAT_MIRROR);
    T_ASSERT_NEAR(m->ks[0], 0.9, 1e-6);
    T_ASSERT_NEAR(m->ks[1], 0.8, 1e-6);
    T_ASSERT_NEAR(m->ks[2], 0.7, 1e-6);
    T_ASSERT_EQ(m->texture, -1);

    m = material("glass"); // no Ni, no Tf
    T_ASSERT_EQ(m->kind, SCN_MAT_GLASS);
    T_ASSERT_NEAR(m->ni, 1.5, 1e-6);
    T_ASSERT_NEAR(m->tf[0], 1, 0);
    T_ASSERT_NEAR(m->tf[1], 1, 0);
    T_ASSERT_NEAR(m->tf[2], 1, 0);
    T_ASSERT_NEAR(m->kd[2], 0.4, 1e-6); // kept, never shown
    T_ASSERT(m->smooth);

    m = material("water");
    T_ASSERT_EQ(m->kind, SCN_MAT_GLASS);
    T_ASSERT_NEAR(m->ni, 1.33, 1e-6);
    T_ASSERT_NEAR(m->tf[0], 0.8, 1e-6);
    T_ASSERT_NEAR(m->tf[1], 0.9, 1e-6);
    T_ASSERT(m->smooth);

    m = material("wood");
    T_ASSERT_EQ(m->kind, SCN_MAT_DIFFUSE);
    T_ASSERT_NEAR(m->ke[0], 0.1, 1e-6);
    T_ASSERT_NEAR(m->ke[1], 0.05, 1e-6);
    T_ASSERT(!m->smooth); // one of its faces has no vn

    m = material("dull"); // illum 5 but Ks 0: not a mirror
    T_ASSERT_EQ(m->kind, SCN_MAT_DIFFUSE);

    m = material("default");
    T_ASSERT_EQ(m->kind, SCN_MAT_DIFFUSE);
    T_ASSERT_NEAR(m->kd[0], 0.8, 1e-6);
    T_ASSERT_NEAR(m->kd[1], 0.8, 1e-6);
    T_ASSERT_NEAR(m->kd[2], 0.8, 1e-6);
    T_ASSERT_EQ(m->texture, -1);
}

T_TEST(lvl_good_level_texture_is_rgba_top_row_first)
{
    EXPECT_OK(load(GOOD_DIR "/good.json"));
    const scn_texture *t = &g_scene->textures[0];
    T_ASSERT_EQ(t->width, 2);
    T_ASSERT_EQ(t->height, 2);
    T_ASSERT_STR_CONTAINS(t->path, "checker.png");
    static const uint8_t want[16] = { 255, 0, 0, 255, 0, 255, 0, 255, 0, 0, 255, 255, 255, 255, 255, 255 };
    // Its pixels live in the texture array once the scene is finalised.
    T_ASSERT(t->rgba == NULL);
    T_ASSERT_EQ(g_scene->texarray.size, 2);
    T_ASSERT(memcmp(g_scene->texarray.texels, want, 16) == 0);
}

T_TEST(lvl_good_level_uv_flipped_and_vertices_shared)
{
    EXPECT_OK(load(GOOD_DIR "/good.json"));
    // floor: vt (0,0) -> uv (0,1); vt (0,0.25) -> uv (0,0.75)
    const scn_vertex *v = find_vertex(-2, 0, -2, 0, 1);
    T_ASSERT(v != NULL);
    T_ASSERT_NEAR(v->normal[1], 1, 0);
    T_ASSERT(find_vertex(-2, 0, 2, 0, 0.75f) != NULL);
    // no vt -> uv (0,0)
    T_ASSERT(find_vertex(-3, 0, -3, 0, 0) != NULL);
    // pool: vn (0,2,0) normalised; 2 triangles share 4 smooth vertices
    v = find_vertex(3, 0.1f, -1, 0, 0);
    T_ASSERT(v != NULL);
    T_ASSERT_NEAR(v->normal[0], 0, 0);
    T_ASSERT_NEAR(v->normal[1], 1, 0);
    int32_t pool = object_index("pool");
    T_ASSERT(pool >= 0);
    uint32_t used[64] = { 0 }, distinct = 0;
    for (uint32_t t = 0; t < g_scene->tri_count; t++) {
        if (g_scene->tri_object[t] != (uint32_t)pool) continue;
        for (int k = 0; k < 3; k++) {
            uint32_t i = g_scene->indices[t * 3 + k];
            bool seen = false;
            for (uint32_t j = 0; j < distinct; j++) seen |= used[j] == i;
            if (!seen) used[distinct++] = i;
        }
    }
    T_ASSERT_EQ(distinct, 4);
    // the mirror quad (facet normals, negative indices): +z
    v = find_vertex(1, 2, -3, 0, 0);
    T_ASSERT(v != NULL);
    T_ASSERT_NEAR(v->normal[2], 1, 0);
}

T_TEST(lvl_good_level_objects_merge_by_name_and_default_material)
{
    EXPECT_OK(load(GOOD_DIR "/good.json"));
    T_ASSERT_EQ(object_index(""), 0);
    T_ASSERT_EQ(count_tris_of_object(object_index("floor")), 3);
    T_ASSERT_EQ(count_tris_of_object(object_index("door")), 2);
    T_ASSERT_EQ(count_tris_of_object(object_index("dull")), 2);
    // the first triangle has no usemtl; the second "dull" one names an unknown material
    int32_t def = scn_find_material(g_scene, "default");
    T_ASSERT_EQ(g_scene->tri_material[0], def);
    uint32_t n_def = 0;
    for (uint32_t t = 0; t < g_scene->tri_count; t++) n_def += g_scene->tri_material[t] == (uint32_t)def;
    T_ASSERT_EQ(n_def, 2);
    T_ASSERT_STR_CONTAINS(g_log, "good.obj:67: unknown material \"nosuch\"");
}

T_TEST(lvl_good_level_lights_spawn_render)
{
    EXPECT_OK(load(GOOD_DIR "/good.json"));
    const scn_light *l = &g_scene->lights[0];
    T_ASSERT_NEAR(l->position[1], 2.9, 1e-6);
    T_ASSERT_NEAR(l->color[2], 0.8, 1e-6);
    T_ASSERT_NEAR(l->intensity, 12, 0);
    l = &g_scene->lights[1]; // defaults
    T_ASSERT_NEAR(l->color[0], 1, 0);
    T_ASSERT_NEAR(l->color[1], 1, 0);
    T_ASSERT_NEAR(l->intensity, 1, 0);
    T_ASSERT(g_scene->has_spawn);
    T_ASSERT_NEAR(g_scene->spawn.eye[2], 4, 0);
    T_ASSERT_NEAR(g_scene->spawn.yaw_deg, 30, 0);
    T_ASSERT_NEAR(g_scene->spawn.pitch_deg, -10, 0);
    T_ASSERT_NEAR(g_scene->ambient[2], 0.3, 1e-6);
    T_ASSERT_NEAR(g_scene->background[0], 0.5, 0);
    T_ASSERT_NEAR(g_scene->background[1], 0.25, 0);
    T_ASSERT_EQ(g_scene->max_depth, 4);
}

T_TEST(lvl_good_level_cameras_with_and_without_path)
{
    EXPECT_OK(load(GOOD_DIR "/good.json"));
    const scn_camera *c = scn_find_camera(g_scene, "hall");
    T_ASSERT(c != NULL);
    T_ASSERT_NEAR(c->eye[2], 6, 0);
    T_ASSERT_NEAR(c->at[1], 1.5, 0);
    T_ASSERT_NEAR(c->fov_deg, 60, 0);
    T_ASSERT_EQ(c->path_count, 0);
    T_ASSERT(c->path == NULL);
    c = scn_find_camera(g_scene, "tour");
    T_ASSERT(c != NULL);
    T_ASSERT_EQ(c->path_count, 2);
    T_ASSERT_NEAR(c->seconds_per_point, 2, 0);
    T_ASSERT_NEAR(c->fov_deg, 70, 0);
    T_ASSERT_NEAR(c->path[1].eye[0], 4, 0);
    T_ASSERT_NEAR(c->path[1].at[2], -2, 0);
    T_ASSERT_NEAR(c->eye[2], 6, 0); // eye/at from the first path point
    T_ASSERT_NEAR(c->up[1], 1, 0);
    c = scn_find_camera(g_scene, "plain");
    T_ASSERT(c != NULL);
    T_ASSERT_NEAR(c->fov_deg, 0, 0); // not given
    T_ASSERT_NEAR(c->up[0], 0, 0);
    T_ASSERT_NEAR(c->up[1], 1, 0);
    T_ASSERT_NEAR(c->up[2], 0, 0);
}

T_TEST(lvl_good_level_movers_bound_with_fields)
{
    EXPECT_OK(load(GOOD_DIR "/good.json"));
    const scn_mover *m = &g_scene->movers[0];
    T_ASSERT(strcmp(m->object, "door") == 0);
    T_ASSERT_EQ(m->kind, SCN_MOVER_ROTATE);
    T_ASSERT_EQ(m->mode, SCN_MODE_PINGPONG);
    T_ASSERT_NEAR(m->pivot[0], 2, 0);
    T_ASSERT_NEAR(m->pivot[2], -3, 0);
    T_ASSERT_NEAR(m->axis[1], 1, 1e-6); // normalised from (0, 2, 0)
    T_ASSERT_NEAR(m->degrees_per_second, 20, 0);
    T_ASSERT_NEAR(m->range_deg[0], 0, 0);
    T_ASSERT_NEAR(m->range_deg[1], 90, 0);
    m = &g_scene->movers[1];
    T_ASSERT(strcmp(m->object, "dull") == 0);
    T_ASSERT_EQ(m->kind, SCN_MOVER_TRANSLATE);
    T_ASSERT_EQ(m->mode, SCN_MODE_LOOP);
    T_ASSERT_EQ(m->path_count, 3);
    T_ASSERT_NEAR(m->path[2][2], 2, 0);
    T_ASSERT_NEAR(m->metres_per_second, 0.5, 0);
    T_ASSERT_EQ(g_scene->objects[object_index("door")].mover, 0);
    T_ASSERT_EQ(g_scene->objects[object_index("dull")].mover, 1);
    T_ASSERT_EQ(g_scene->objects[object_index("floor")].mover, -1);
}

/* ---- JSON: defaults and paths ------------------------------------------------------ */
T_TEST(lvl_defaults_when_only_mesh_given)
{
    EXPECT_OK(json_case("{ \"mesh\": \"m.obj\" }"));
    T_ASSERT(strcmp(g_scene->name, "bad") == 0); // the file's base name
    T_ASSERT(!g_scene->has_spawn);
    T_ASSERT_EQ(g_scene->max_depth, 3);
    for (int i = 0; i < 3; i++) {
        T_ASSERT_NEAR(g_scene->ambient[i], 0.05, 1e-7);
        T_ASSERT_NEAR(g_scene->background[i], 0, 0);
    }
    T_ASSERT_EQ(g_scene->light_count, 0);
    T_ASSERT_EQ(g_scene->camera_count, 0);
    T_ASSERT_EQ(g_scene->mover_count, 0);
    T_ASSERT_EQ(g_scene->tri_count, 1);
}

/* ---- a level names only files inside its own folder ---------------------------- */
/* A private file beside the level's folder (g_dir/secret.txt) and the level
 * in g_dir/lv/: what an escaping path would reach. */
static void secret_beside_level(void)
{
    fresh_dir();
    T_ASSERT_EQ(mkdir(tpath("lv"), 0755), 0);
    put("secret.txt", "newmtl stolen\nKd 1 1 1\n");
    put("m.obj", TRI_OBJ);
}

T_TEST(lvl_refuses_mesh_outside_level_folder)
{
    secret_beside_level();
    put("lv/up.json", "{\n  \"mesh\": \"../m.obj\"\n}");
    EXPECT_FAIL(load(tpath("lv/up.json")), CORE_EINVAL, "up.json:2: cannot open mesh", "outside the level's folder");
    char json[1200];
    snprintf(json, sizeof json, "{\n\n  \"mesh\": \"%s\"\n}", tpath("m.obj"));
    put("lv/abs.json", json);
    EXPECT_FAIL(load(tpath("lv/abs.json")), CORE_EINVAL, "abs.json:3: cannot open mesh", "an absolute path");
}

T_TEST(obj_refuses_mtllib_outside_level_folder)
{
    secret_beside_level();
    put("lv/level.json", "{ \"mesh\": \"m.obj\" }");
    put("lv/m.obj", "v 0 0 0\nv 1 0 0\nmtllib ../secret.txt\nv 0 1 0\nf 1 2 3\n");
    EXPECT_FAIL(load(tpath("lv/level.json")), CORE_EINVAL, "m.obj:3: cannot open material library",
                "outside the level's folder");
    char obj[1400];
    snprintf(obj, sizeof obj, "v 0 0 0\nv 1 0 0\nv 0 1 0\nmtllib %s\nf 1 2 3\n", tpath("secret.txt"));
    put("lv/m.obj", obj);
    EXPECT_FAIL(load(tpath("lv/level.json")), CORE_EINVAL, "m.obj:4: cannot open material library",
                "an absolute path");
    T_ASSERT(strstr(g_log, "stolen") == NULL);
}

T_TEST(obj_refuses_symlink_out_of_level_folder)
{
    // A link inside the folder to a file outside it: its real path decides.
    secret_beside_level();
    put("lv/level.json", "{ \"mesh\": \"m.obj\" }");
    put("lv/m.obj", "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl stolen\nf 1 2 3\n");
    T_ASSERT_EQ(symlink(tpath("secret.txt"), tpath("lv/m.mtl")), 0);
    EXPECT_FAIL(load(tpath("lv/level.json")), CORE_EINVAL, "m.obj:1: cannot open material library",
                "outside the level's folder");
    // A folder linked from outside is outside too.
    T_ASSERT_EQ(mkdir(tpath("elsewhere"), 0755), 0);
    put("elsewhere/t.png", "not read");
    T_ASSERT_EQ(symlink(tpath("elsewhere"), tpath("lv/tex")), 0);
    unlink(tpath("lv/m.mtl"));
    put("lv/m.mtl", "newmtl stolen\nKd 1 1 1\n\nmap_Kd tex/t.png\n");
    EXPECT_FAIL(load(tpath("lv/level.json")), CORE_EINVAL, "m.mtl:4: cannot load texture", "outside the level's folder");
}

T_TEST(mtl_refuses_texture_outside_level_folder)
{
    secret_beside_level();
    put("lv/level.json", "{ \"mesh\": \"m.obj\" }");
    put("lv/m.obj", "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n");
    put("lv/m.mtl", "newmtl a\nmap_Kd ../secret.txt\n");
    EXPECT_FAIL(load(tpath("lv/level.json")), CORE_EINVAL, "m.mtl:2: cannot load texture", "outside the level's folder");
    put("lv/m.mtl", "newmtl a\nKd 1 1 1\nmap_Kd /etc/hostname\n");
    EXPECT_FAIL(load(tpath("lv/level.json")), CORE_EINVAL, "m.mtl:3: cannot load texture", "an absolute path");
}

T_TEST(lvl_accepts_paths_that_stay_inside_and_links_within)
{
    // "..", "." and a link that stay inside the folder are fine: the real path decides.
    fresh_dir();
    T_ASSERT_EQ(mkdir(tpath("sub"), 0755), 0);
    put("level.json", "{ \"mesh\": \"sub/../m.obj\" }");
    put("m.obj", "mtllib ./sub/../m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n");
    put("m.mtl", "newmtl a\nKd 0.5 0.5 0.5\n");
    T_ASSERT_EQ(symlink("../m.obj", tpath("sub/linked.obj")), 0);
    EXPECT_OK(load(tpath("level.json")));
    T_ASSERT_EQ(g_scene->tri_count, 1);
    T_ASSERT_NEAR(material("a")->kd[0], 0.5, 1e-7);
    put("level.json", "{ \"mesh\": \"sub/linked.obj\" }");
    put("m.obj", "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n");
    put("sub/m.mtl", "newmtl a\nKd 0.25 0.25 0.25\n");
    EXPECT_OK(load(tpath("level.json")));
    // mtllib resolves against the OBJ's path as named (sub/), as tinyobjloader's users expect.
    T_ASSERT_NEAR(material("a")->kd[0], 0.25, 1e-7);
}

T_TEST(lvl_refuses_fifo_texture_at_once)
{
    // A FIFO (or /dev/stdin) as a file would block a loading thread for good.
    fresh_dir();
    put("level.json", "{ \"mesh\": \"m.obj\" }");
    put("m.obj", "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n");
    put("m.mtl", "newmtl a\nmap_Kd pipe.png\n");
    T_ASSERT_EQ(mkfifo(tpath("pipe.png"), 0600), 0);
    EXPECT_FAIL(load(tpath("level.json")), CORE_EIO, "m.mtl:2: cannot load texture", "not a regular file");
    put("m.mtl", "newmtl a\nKd 1 1 1\n");
    unlink(tpath("m.obj"));
    T_ASSERT_EQ(mkfifo(tpath("m.obj"), 0600), 0);
    EXPECT_FAIL(load(tpath("level.json")), CORE_EIO, "level.json:1: cannot open mesh", "not a regular file");
}

T_TEST(lvl_files_are_real_paths_inside_the_folder)
{
    // Every file a scene says it read (what a pack carries to the workers) lies in the folder.
    fresh_dir();
    put("level.json", "{ \"mesh\": \"./m.obj\" }");
    put("m.obj", "mtllib m.mtl ./m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n");
    put("m.mtl", "newmtl a\nKd 1 1 1\n");
    EXPECT_OK(load(tpath("level.json")));
    T_ASSERT_EQ(g_scene->file_count, 3); // one MTL, however it is spelt
    char *root = realpath(g_dir, NULL);
    T_ASSERT(root != NULL);
    for (uint32_t i = 1; i < g_scene->file_count; i++) {
        T_ASSERT(strncmp(g_scene->files[i], root, strlen(root)) == 0);
        T_ASSERT_EQ(g_scene->files[i][strlen(root)], '/');
    }
    free(root);
}

T_TEST(lvl_accepts_design_example)
{
    // DESIGN §2's example, verbatim.
    fresh_dir();
    put("gallery.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\no door\nf 1 2 3\no cart\nf 1 3 2\n");
    put("gallery.json",
        "{\n"
        "  \"name\": \"Gallery\",\n"
        "  \"mesh\": \"gallery.obj\",\n"
        "  \"spawn\": { \"eye\": [0, 1.7, 6], \"yaw_deg\": 0, \"pitch_deg\": 0 },\n"
        "  \"ambient\": [0.08, 0.08, 0.08],\n"
        "  \"background\": [0, 0, 0],\n"
        "  \"lights\": [ { \"position\": [0, 2.9, 0], \"color\": [1, 1, 1], \"intensity\": 12 } ],\n"
        "  \"cameras\": {\n"
        "    \"hall\": { \"eye\": [0, 1.7, 6], \"at\": [0, 1.5, 0], \"up\": [0, 1, 0], \"fov\": 60 },\n"
        "    \"tour\": { \"fov\": 70, \"path\": [ { \"eye\": [0, 1.7, 6], \"at\": [0, 1.6, 0] },\n"
        "                                   { \"eye\": [4, 1.7, 2], \"at\": [6, 1.6, -2] } ],\n"
        "              \"seconds_per_point\": 2 } },\n"
        "  \"movers\": [\n"
        "    { \"object\": \"door\", \"rotate\": { \"pivot\": [1, 0, 0], \"axis\": [0, 1, 0],\n"
        "      \"degrees_per_second\": 20, \"range_deg\": [0, 90] }, \"mode\": \"pingpong\" },\n"
        "    { \"object\": \"cart\", \"translate\": { \"path\": [[0, 0, 0], [3, 0, 0]],\n"
        "      \"metres_per_second\": 0.5 }, \"mode\": \"loop\" } ],\n"
        "  \"render\": { \"max_depth\": 3 }\n"
        "}\n");
    EXPECT_OK(load(tpath("gallery.json")));
    T_ASSERT(strcmp(g_scene->name, "Gallery") == 0);
    T_ASSERT_EQ(g_scene->camera_count, 2);
    T_ASSERT_EQ(g_scene->mover_count, 2);
    T_ASSERT_EQ(g_scene->objects[object_index("cart")].mover, 1);
}

/* ---- JSON: errors --------------------------------------------------------------------- */
T_TEST(lvl_rejects_missing_level_file)
{
    fresh_dir();
    EXPECT_FAIL(load(tpath("nope.json")), CORE_ENOENT, "nope.json: cannot open level",
                "No such file or directory");
}

T_TEST(lvl_rejects_level_file_over_size_cap)
{
    fresh_dir();
    FILE *f = fopen(tpath("huge.json"), "wb");
    T_ASSERT(f != NULL);
    // Sparse: no disk is used, and lvl_load must refuse before reading it.
    T_ASSERT_EQ(ftruncate(fileno(f), (off_t)LVL_MAX_FILE_BYTES + 1), 0);
    fclose(f);
    EXPECT_FAIL(load(tpath("huge.json")), CORE_ERANGE, "huge.json: cannot open level", "too large");
}

T_TEST(lvl_rejects_json_syntax_error_with_line)
{
    EXPECT_FAIL(json_case("{\n  \"mesh\": \"m.obj\",\n  \"ambient\": [0, 0 0]\n}\n"), CORE_EPARSE,
                "bad.json:3:", "syntax error");
}

T_TEST(lvl_rejects_truncated_json_with_line)
{
    EXPECT_FAIL(json_case("{\n  \"mesh\": \"m.obj\",\n  \"lights\": [\n"), CORE_EPARSE,
                "bad.json:", "syntax error");
}

T_TEST(lvl_rejects_nul_byte_with_line)
{
    fresh_dir();
    put("m.obj", TRI_OBJ);
    put_bytes("bad.json", "{ \"mesh\": \"m.obj\"\n\0 }", 21);
    EXPECT_FAIL(load(tpath("bad.json")), CORE_EPARSE, "bad.json:2:", "NUL");
}

T_TEST(lvl_rejects_non_object_level)
{
    EXPECT_FAIL(json_case("\n[ \"m.obj\" ]\n"), CORE_EPARSE, "bad.json:2:", "JSON object");
}

T_TEST(lvl_rejects_unknown_key_with_line)
{
    // "color" is right three times; the fourth light says "colour" on line 7.
    EXPECT_FAIL(json_case("{\n"
                          "  \"mesh\": \"m.obj\",\n"
                          "  \"lights\": [\n"
                          "    { \"position\": [0, 1, 0], \"color\": [1, 1, 1] },\n"
                          "    { \"position\": [0, 2, 0], \"color\": [1, 1, 1] },\n"
                          "    { \"position\": [0, 3, 0], \"color\": [1, 1, 1] },\n"
                          "    { \"position\": [0, 4, 0],\n"
                          "      \"colour\": [1, 1, 1] }\n"
                          "  ]\n"
                          "}\n"),
                CORE_EPARSE, "bad.json:8: unknown key \"colour\"", "lights[3]");
}

T_TEST(lvl_rejects_unknown_top_level_key_with_line)
{
    EXPECT_FAIL(json_case("{\n  \"mesh\": \"m.obj\",\n\n  \"Mesh\": \"m.obj\"\n}"), CORE_EPARSE,
                "bad.json:4: unknown key \"Mesh\"", "unknown");
}

T_TEST(lvl_rejects_duplicate_key_with_line)
{
    EXPECT_FAIL(json_case("{\n  \"mesh\": \"m.obj\",\n  \"ambient\": [0, 0, 0],\n"
                          "  \"ambient\": [1, 1, 1]\n}"),
                CORE_EINVAL, "bad.json:4: duplicate key \"ambient\"", "line 3");
}

T_TEST(lvl_rejects_duplicate_camera_name_with_line)
{
    EXPECT_FAIL(json_case("{ \"mesh\": \"m.obj\", \"cameras\": {\n"
                          "  \"a\": { \"eye\": [0, 0, 1], \"at\": [0, 0, 0] },\n"
                          "  \"a\": { \"eye\": [0, 0, 2], \"at\": [0, 0, 0] } } }"),
                CORE_EINVAL, "bad.json:3: duplicate key \"a\"", "cameras");
}

T_TEST(lvl_rejects_missing_mesh_key)
{
    EXPECT_FAIL(json_case("{\n  \"name\": \"x\"\n}"), CORE_EINVAL, "bad.json:1:", "\"mesh\"");
}

T_TEST(lvl_rejects_wrong_type_with_line)
{
    EXPECT_FAIL(json_case("{\n  \"mesh\": \"m.obj\",\n  \"lights\": [ { \"position\": [0, 1, 0],\n"
                          "    \"intensity\": \"bright\" } ]\n}"),
                CORE_EPARSE, "bad.json:4: lights[0].intensity", "expected a number, got a string");
}

T_TEST(lvl_rejects_mesh_of_wrong_type_with_line)
{
    EXPECT_FAIL(json_case("{\n  \"mesh\": 3\n}"), CORE_EPARSE, "bad.json:2: mesh", "expected a string");
}

T_TEST(lvl_rejects_wrong_vector_length_with_line)
{
    EXPECT_FAIL(json_case("{\n  \"mesh\": \"m.obj\",\n  \"spawn\": {\n    \"eye\": [0, 1.7]\n  }\n}"),
                CORE_EPARSE, "bad.json:4: spawn.eye", "expected 3 numbers, got 2");
}

T_TEST(lvl_rejects_non_numeric_vector_element_with_line)
{
    EXPECT_FAIL(json_case("{\n  \"mesh\": \"m.obj\",\n  \"background\":\n [0, null, 0]\n}"),
                CORE_EPARSE, "bad.json:4: background[1]", "expected a number, got null");
}

T_TEST(lvl_rejects_non_finite_number_with_line)
{
    EXPECT_FAIL(json_case("{\n  \"mesh\": \"m.obj\",\n  \"ambient\": [0, 1e999, 0]\n}"), CORE_EPARSE,
                "bad.json:3: ambient[1]", "not finite");
}

T_TEST(lvl_rejects_negative_colour_with_line)
{
    EXPECT_FAIL(json_case("{\n  \"mesh\": \"m.obj\",\n  \"ambient\": [0, -1, 0]\n}"), CORE_ERANGE,
                "bad.json:3: ambient", ">= 0");
}

T_TEST(lvl_rejects_max_depth_out_of_range_with_line)
{
    EXPECT_FAIL(json_case("{\n  \"mesh\": \"m.obj\",\n  \"render\": {\n    \"max_depth\": 9 }\n}"),
                CORE_ERANGE, "bad.json:4: render.max_depth", "0..8");
    EXPECT_FAIL(json_case("{\n  \"mesh\": \"m.obj\",\n  \"render\": { \"max_depth\": -1 }\n}"),
                CORE_ERANGE, "bad.json:3: render.max_depth", "0..8");
}

T_TEST(lvl_rejects_fractional_max_depth_with_line)
{
    EXPECT_FAIL(json_case("{\n  \"mesh\": \"m.obj\",\n  \"render\": { \"max_depth\": 2.5 }\n}"),
                CORE_EPARSE, "bad.json:3: render.max_depth", "integer");
}

T_TEST(lvl_rejects_fov_out_of_range_with_line)
{
    static const char *const fovs[] = { "0", "180", "-5", "270" };
    for (size_t i = 0; i < CORE_COUNTOF(fovs); i++) {
        char json[256];
        snprintf(json, sizeof json,
                 "{ \"mesh\": \"m.obj\", \"cameras\": {\n \"c\": { \"eye\": [0, 0, 1], "
                 "\"at\": [0, 0, 0],\n \"fov\": %s } } }",
                 fovs[i]);
        EXPECT_FAIL(json_case(json), CORE_ERANGE, "bad.json:3: cameras.c.fov", "(0, 180)");
    }
}

T_TEST(lvl_rejects_negative_intensity_with_line)
{
    EXPECT_FAIL(json_case("{ \"mesh\": \"m.obj\",\n \"lights\": [\n { \"position\": [0, 1, 0] },\n"
                          " { \"position\": [0, 1, 0], \"intensity\": -2 } ] }"),
                CORE_ERANGE, "bad.json:4: lights[1].intensity", ">= 0");
}

T_TEST(lvl_rejects_light_without_position_with_line)
{
    EXPECT_FAIL(json_case("{ \"mesh\": \"m.obj\",\n \"lights\": [\n { \"intensity\": 2 } ] }"),
                CORE_EINVAL, "bad.json:3: lights[0]", "missing \"position\"");
}

T_TEST(lvl_rejects_too_many_lights_with_line)
{
    size_t cap = 200 + (SCN_MAX_LIGHTS + 1) * 32;
    char *json = malloc(cap);
    size_t n = (size_t)snprintf(json, cap, "{ \"mesh\": \"m.obj\",\n \"lights\": [");
    for (int i = 0; i <= SCN_MAX_LIGHTS; i++)
        n += (size_t)snprintf(json + n, cap - n, "%s{ \"position\": [0, 1, 0] }", i ? ", " : "");
    snprintf(json + n, cap - n, "] }");
    int rc = json_case(json);
    free(json);
    EXPECT_FAIL(rc, CORE_ERANGE, "bad.json:2: lights", "too many");
}

T_TEST(lvl_rejects_too_many_path_points_with_line)
{
    size_t cap = 200 + (LVL_MAX_ENTRIES + 1) * 48;
    char *json = malloc(cap);
    size_t n = (size_t)snprintf(json, cap, "{ \"mesh\": \"m.obj\", \"cameras\": { \"t\": {\n \"path\": [");
    for (int i = 0; i <= LVL_MAX_ENTRIES; i++)
        n += (size_t)snprintf(json + n, cap - n, "%s{ \"eye\": [0, 0, 1], \"at\": [0, 0, 0] }",
                              i ? ", " : "");
    snprintf(json + n, cap - n, "] } } }");
    int rc = json_case(json);
    free(json);
    EXPECT_FAIL(rc, CORE_ERANGE, "bad.json:2: cameras.t.path", "too many");
}

T_TEST(lvl_rejects_too_many_movers_with_line)
{
    size_t cap = 200 + (LVL_MAX_ENTRIES + 1) * 120;
    char *json = malloc(cap);
    size_t n = (size_t)snprintf(json, cap, "{ \"mesh\": \"m.obj\",\n\n \"movers\": [");
    for (int i = 0; i <= LVL_MAX_ENTRIES; i++)
        n += (size_t)snprintf(json + n, cap - n,
                              "%s{ \"object\": \"door\", \"rotate\": { \"axis\": [0, 1, 0], "
                              "\"degrees_per_second\": 1 } }",
                              i ? ", " : "");
    snprintf(json + n, cap - n, "] }");
    int rc = json_case(json);
    free(json);
    EXPECT_FAIL(rc, CORE_ERANGE, "bad.json:3: movers", "too many");
}

T_TEST(lvl_rejects_zero_rotation_axis_with_line)
{
    EXPECT_FAIL(json_case("{ \"mesh\": \"m.obj\", \"movers\": [ { \"object\": \"door\",\n"
                          "  \"rotate\": { \"degrees_per_second\": 10,\n"
                          "    \"axis\": [0, 0, 0] } } ] }"),
                CORE_ERANGE, "bad.json:3: movers[0].rotate.axis", "zero");
}

T_TEST(lvl_rejects_unknown_mover_mode_with_line)
{
    EXPECT_FAIL(json_case("{ \"mesh\": \"m.obj\", \"movers\": [ { \"object\": \"door\",\n"
                          "  \"rotate\": { \"degrees_per_second\": 10, \"axis\": [0, 1, 0] },\n"
                          "  \"mode\": \"bounce\" } ] }"),
                CORE_EPARSE, "bad.json:3: movers[0].mode", "unknown mode \"bounce\"");
}

T_TEST(lvl_rejects_mover_with_both_rotate_and_translate)
{
    EXPECT_FAIL(json_case("{ \"mesh\": \"m.obj\", \"movers\": [ { \"object\": \"door\",\n"
                          "  \"rotate\": { \"degrees_per_second\": 10, \"axis\": [0, 1, 0] },\n"
                          "  \"translate\": { \"path\": [[0, 0, 0], [1, 0, 0]], "
                          "\"metres_per_second\": 1 } } ] }"),
                CORE_EINVAL, "bad.json:3: movers[0]", "both \"rotate\" and \"translate\"");
}

T_TEST(lvl_rejects_mover_with_neither_rotate_nor_translate)
{
    EXPECT_FAIL(json_case("{ \"mesh\": \"m.obj\", \"movers\": [\n"
                          "  { \"object\": \"door\", \"mode\": \"loop\" } ] }"),
                CORE_EINVAL, "bad.json:2: movers[0]", "needs \"rotate\" or \"translate\"");
}

T_TEST(lvl_rejects_translate_with_one_point_with_line)
{
    EXPECT_FAIL(json_case("{ \"mesh\": \"m.obj\", \"movers\": [ { \"object\": \"door\",\n"
                          "  \"translate\": { \"metres_per_second\": 1,\n"
                          "  \"path\": [[0, 0, 0]] } } ] }"),
                CORE_EINVAL, "bad.json:3: movers[0].translate.path", "at least 2");
}

T_TEST(lvl_rejects_mover_naming_unknown_object_with_line)
{
    EXPECT_FAIL(json_case("{ \"mesh\": \"m.obj\", \"movers\": [\n"
                          "  { \"rotate\": { \"degrees_per_second\": 10, \"axis\": [0, 1, 0] },\n"
                          "    \"object\": \"dor\" } ] }"),
                CORE_EINVAL, "bad.json:3: mover object \"dor\"", "m.obj");
}

T_TEST(lvl_rejects_two_movers_on_one_object_with_line)
{
    EXPECT_FAIL(json_case("{ \"mesh\": \"m.obj\", \"movers\": [\n"
                          "  { \"object\": \"door\", \"rotate\": { \"degrees_per_second\": 10, \"axis\": [0, 1, 0] } },\n"
                          "  { \"object\": \"door\", \"rotate\": { \"degrees_per_second\": 10, \"axis\": [1, 0, 0] } } ] }"),
                CORE_EINVAL, "bad.json:3: object \"door\"", "already has a mover");
}

T_TEST(lvl_rejects_camera_without_eye_or_path_with_line)
{
    EXPECT_FAIL(json_case("{ \"mesh\": \"m.obj\", \"cameras\": {\n  \"c\": { \"fov\": 50 } } }"),
                CORE_EINVAL, "bad.json:2: cameras.c", "\"path\"");
}

T_TEST(lvl_rejects_camera_with_eye_but_no_at_with_line)
{
    EXPECT_FAIL(json_case("{ \"mesh\": \"m.obj\", \"cameras\": {\n  \"c\": { \"eye\": [0, 0, 1] } } }"),
                CORE_EINVAL, "bad.json:2: cameras.c", "both \"eye\" and \"at\"");
}

T_TEST(lvl_rejects_camera_up_along_view_with_line)
{
    EXPECT_FAIL(json_case("{ \"mesh\": \"m.obj\", \"cameras\": { \"c\": { \"eye\": [0, 5, 0],\n"
                          "  \"at\": [0, 0, 0],\n  \"up\": [0, 1, 0] } } }"),
                CORE_EINVAL, "bad.json:3: cameras.c", "parallel");
}

T_TEST(lvl_rejects_camera_path_turning_through_eye_with_line)
{
    // Each point looks along a fine direction; half-way "at" is at "eye".
    EXPECT_FAIL(json_case("{ \"mesh\": \"m.obj\", \"cameras\": { \"c\": { \"path\": [\n"
                          "  { \"eye\": [0, 1, 0], \"at\": [1, 1, 0] },\n"
                          "  { \"eye\": [0, 1, 0], \"at\": [-1, 1, 0] } ] } } }"),
                CORE_EINVAL, "bad.json:3: cameras.c.path[1]", "from path[0]");
}

T_TEST(lvl_rejects_camera_path_tilting_over_the_vertical_with_line)
{
    EXPECT_FAIL(json_case("{ \"mesh\": \"m.obj\", \"cameras\": { \"c\": { \"path\": [\n"
                          "  { \"eye\": [0, 1, 0], \"at\": [0, 2, -1] },\n"
                          "  { \"eye\": [0, 1, 0], \"at\": [0, 2, -0.5] },\n"
                          "  { \"eye\": [0, 1, 0], \"at\": [0, 2, 1] } ] } } }"),
                CORE_EINVAL, "bad.json:4: cameras.c.path[2]", "\"up\"");
}

T_TEST(lvl_accepts_camera_path_turning_beside_eye)
{
    fresh_dir();
    put("m.obj", TRI_OBJ);
    put("ok.json", "{ \"mesh\": \"m.obj\", \"cameras\": { \"c\": { \"path\": [\n"
                   "  { \"eye\": [0, 1, 0], \"at\": [1, 1, 0] },\n"
                   "  { \"eye\": [0, 1, 0], \"at\": [-1, 1, 0.01] } ] } } }");
    EXPECT_OK(load(tpath("ok.json")));
    scn_destroy(g_scene);
    g_scene = NULL;
}

T_TEST(lvl_rejects_spawn_looking_straight_up_with_line)
{
    EXPECT_FAIL(json_case("{ \"mesh\": \"m.obj\",\n  \"spawn\": { \"eye\": [0, 1, 0],\n"
                          "    \"pitch_deg\": 90 } }"),
                CORE_ERANGE, "bad.json:3: spawn.pitch_deg", "(-90, 90)");
    EXPECT_FAIL(json_case("{ \"mesh\": \"m.obj\",\n  \"spawn\": { \"eye\": [0, 1, 0],\n"
                          "    \"pitch_deg\": -90.5 } }"),
                CORE_ERANGE, "bad.json:3: spawn.pitch_deg", "(-90, 90)");
}

T_TEST(lvl_rejects_missing_mesh_file_with_json_line)
{
    EXPECT_FAIL(json_case("{\n  \"name\": \"x\",\n  \"mesh\": \"missing.obj\"\n}"), CORE_ENOENT,
                "bad.json:3: cannot open mesh", "No such file or directory");
}

/* ---- OBJ: errors ------------------------------------------------------------------------ */
T_TEST(obj_rejects_non_numeric_coordinate_with_line)
{
    EXPECT_FAIL(obj_case("v 0 0 0\nv 1 0 0\nv 0 abc 0\nf 1 2 3\n", NULL), CORE_EPARSE,
                "m.obj:3: v:", "\"abc\" is not a number");
}

T_TEST(obj_rejects_nan_and_inf_coordinates_with_line)
{
    EXPECT_FAIL(obj_case("v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n", NULL), CORE_EPARSE, "m.obj:2: v:",
                "non-finite");
    EXPECT_FAIL(obj_case("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn -inf 0 1\nf 1 2 3\n", NULL), CORE_EPARSE,
                "m.obj:4: vn:", "non-finite");
}

T_TEST(obj_rejects_coordinate_overflow_with_line)
{
    EXPECT_FAIL(obj_case("v 0 0 0\nv 1 0 0\nv 0 1e39 0\nf 1 2 3\n", NULL), CORE_ERANGE,
                "m.obj:3: v:", "out of range");
    EXPECT_FAIL(obj_case("v 0 0 0\nvt 1e999 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", NULL), CORE_ERANGE,
                "m.obj:2: vt:", "out of range");
}

T_TEST(obj_rejects_too_few_components_with_line)
{
    EXPECT_FAIL(obj_case("v 0 0 0\nv 1 0\nv 0 1 0\nf 1 2 3\n", NULL), CORE_EPARSE, "m.obj:2: v:",
                "got 2");
    EXPECT_FAIL(obj_case("v 0 0 0\nv 1 0 0\nv 0 1 0\n\nvn 0 1\nf 1 2 3\n", NULL), CORE_EPARSE,
                "m.obj:5: vn:", "expected 3 numbers, got 2");
    EXPECT_FAIL(obj_case("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt\nf 1 2 3\n", NULL), CORE_EPARSE,
                "m.obj:4: vt:", "got 0");
}

T_TEST(obj_rejects_zero_index_with_line)
{
    EXPECT_FAIL(obj_case("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", NULL), CORE_ERANGE, "m.obj:4: f:",
                "index 0");
}

T_TEST(obj_rejects_index_out_of_range_with_line)
{
    EXPECT_FAIL(obj_case("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\nv 0 0 1\n", NULL), CORE_ERANGE,
                "m.obj:4: f: vertex index 4", "out of range (3 vertices so far)");
}

T_TEST(obj_rejects_negative_index_out_of_range_with_line)
{
    EXPECT_FAIL(obj_case("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4\n", NULL), CORE_ERANGE,
                "m.obj:4: f: vertex index -4", "out of range");
}

T_TEST(obj_rejects_texcoord_and_normal_index_out_of_range_with_line)
{
    EXPECT_FAIL(obj_case("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/2\n", NULL), CORE_ERANGE,
                "m.obj:5: f: texcoord index 2", "1 texcoords so far");
    EXPECT_FAIL(obj_case("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//-2 3//1\n", NULL),
                CORE_ERANGE, "m.obj:5: f: normal index -2", "out of range");
}

T_TEST(obj_rejects_malformed_face_vertex_with_line)
{
    EXPECT_FAIL(obj_case("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3x\n", NULL), CORE_EPARSE, "m.obj:4: f:",
                "bad vertex index");
    EXPECT_FAIL(obj_case("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/ 2 3\n", NULL), CORE_EPARSE, "m.obj:4: f:",
                "not a vertex reference");
}

T_TEST(obj_rejects_face_with_two_vertices_with_line)
{
    EXPECT_FAIL(obj_case("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2\n", NULL), CORE_EPARSE,
                "m.obj:5: f:", "at least 3 vertices");
}

T_TEST(obj_rejects_mesh_without_faces)
{
    EXPECT_FAIL(obj_case("# nothing\nv 0 0 0\nv 1 0 0\nv 0 1 0\n", NULL), CORE_EINVAL, "m.obj:",
                "no faces");
}

T_TEST(obj_rejects_mesh_of_only_degenerate_triangles)
{
    EXPECT_FAIL(obj_case("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\nf 1 1 2\n", NULL), CORE_EINVAL,
                "m.obj:", "degenerate");
}

T_TEST(obj_rejects_too_many_triangles_with_line)
{
    // One polygon of LVL_MAX_TRIANGLES + 3 corners is LVL_MAX_TRIANGLES + 1 triangles.
    size_t corners = (size_t)LVL_MAX_TRIANGLES + 3;
    size_t cap = 64 + corners * 2;
    char *obj = malloc(cap);
    size_t n = (size_t)snprintf(obj, cap, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf");
    for (size_t i = 0; i < corners; i++) obj[n++] = ' ', obj[n++] = '1';
    obj[n++] = '\n';
    obj[n] = '\0';
    int rc = obj_case(obj, NULL);
    free(obj);
    EXPECT_FAIL(rc, CORE_ERANGE, "m.obj:5:", "more than");
}

T_TEST(obj_rejects_mesh_file_over_size_cap)
{
    fresh_dir();
    put("level.json", "{\n \"mesh\": \"m.obj\" }");
    FILE *f = fopen(tpath("m.obj"), "wb");
    T_ASSERT(f != NULL);
    T_ASSERT_EQ(ftruncate(fileno(f), (off_t)LVL_MAX_FILE_BYTES + 1), 0);
    fclose(f);
    EXPECT_FAIL(load(tpath("level.json")), CORE_ERANGE, "level.json:2: cannot open mesh", "too large");
}

T_TEST(obj_rejects_missing_mtl_with_obj_line)
{
    EXPECT_FAIL(obj_case("# x\nmtllib nope.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", NULL),
                CORE_ENOENT, "m.obj:2: cannot open material library", "nope.mtl");
}

T_TEST(obj_rejects_usemtl_without_name_with_line)
{
    EXPECT_FAIL(obj_case("v 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl\nf 1 2 3\n", NULL), CORE_EPARSE,
                "m.obj:4:", "usemtl without a material name");
}

/* ---- OBJ: accepted oddities ------------------------------------------------------------ */
T_TEST(obj_reads_lone_trailing_dot_with_warning)
{
    EXPECT_OK(obj_case("v 0 0 0\nv 1 0 0\nv  0.2300 1.9900 -0.2200.\nf 1 2 3\n", NULL));
    T_ASSERT_STR_CONTAINS(g_log, "warn level: ");
    T_ASSERT_STR_CONTAINS(g_log, "m.obj:3: lone trailing '.'");
    T_ASSERT(find_vertex(0.23f, 1.99f, -0.22f, 0, 0) != NULL);
}

T_TEST(obj_lone_trailing_dot_warnings_are_capped_per_file)
{
    char obj[512] = "";
    for (int i = 0; i < 8; i++) strcat(obj, "v 1. 2.5. 3\n");
    strcat(obj, "f 1 2 3\n");
    EXPECT_FAIL(obj_case(obj, NULL), CORE_EINVAL, "m.obj:", "degenerate"); // all at one point
    T_ASSERT_STR_CONTAINS(g_log, "m.obj:5: lone trailing");
    T_ASSERT(strstr(g_log, "m.obj:6: lone trailing") == NULL);
    T_ASSERT_STR_CONTAINS(g_log, "m.obj: 3 more lines with a lone trailing '.' (8 in all)");
}

T_TEST(obj_reads_negative_indices_quads_and_ngons)
{
    EXPECT_OK(obj_case("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf -4 -3 -2 -1\n"
                       "v 2 0 0\nv 3 0 0\nv 3.5 1 0\nv 2.5 2 0\nv 1.5 1 0\nf 5 6 7 8 9\n",
                       NULL));
    T_ASSERT_EQ(g_scene->tri_count, 5); // quad -> 2, pentagon -> 3
}

T_TEST(obj_ignores_inline_comments_lines_and_unknown_keywords)
{
    EXPECT_OK(obj_case("v 0 0 0 # origin\nv 1 0 0\nv 0 1 0\nl 1 2\ns off\nfoo bar\nf 1 2 3 # tri\n",
                       NULL));
    T_ASSERT_EQ(g_scene->tri_count, 1);
    T_ASSERT_STR_CONTAINS(g_log, "m.obj:6: unknown OBJ keyword \"foo\"");
}

T_TEST(obj_crlf_and_cr_line_ends_count_lines)
{
    EXPECT_FAIL(obj_case("v 0 0 0\r\nv 1 0 0\rv 0 1 0\r\nv x 0 0\r\nf 1 2 3\r\n", NULL), CORE_EPARSE,
                "m.obj:4: v:", "\"x\"");
}

T_TEST(obj_and_mtl_may_start_with_utf8_bom)
{
    EXPECT_OK(obj_case("\xEF\xBB\xBFmtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n",
                       "\xEF\xBB\xBFnewmtl a\nKd 0.5 0.5 0.5\n"));
    T_ASSERT_NEAR(material("a")->kd[0], 0.5, 0);
}

T_TEST(obj_faces_without_usemtl_get_default_grey)
{
    EXPECT_OK(obj_case("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", NULL));
    T_ASSERT_EQ(g_scene->material_count, 1);
    const scn_material *m = material("default");
    T_ASSERT_EQ(m->kind, SCN_MAT_DIFFUSE);
    T_ASSERT_NEAR(m->kd[1], 0.8, 1e-6);
    T_ASSERT(!m->smooth);
    T_ASSERT_EQ(g_scene->object_count, 1);
    T_ASSERT(strcmp(g_scene->objects[0].name, "") == 0);
    T_ASSERT_NEAR(g_scene->vertices[0].normal[2], 1, 0); // facet normal
}

T_TEST(obj_unknown_usemtl_gets_default_grey_with_warning)
{
    EXPECT_OK(obj_case("mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl red\nf 1 2 3\n"
                       "usemtl blue\nf 1 3 2\n",
                       "newmtl red\nKd 1 0 0\n"));
    T_ASSERT_STR_CONTAINS(g_log, "m.obj:7: unknown material \"blue\"");
    T_ASSERT_EQ(g_scene->material_count, 2);
    T_ASSERT_EQ(g_scene->tri_material[0], scn_find_material(g_scene, "red"));
    T_ASSERT_EQ(g_scene->tri_material[1], scn_find_material(g_scene, "default"));
}

T_TEST(obj_same_group_name_twice_is_one_object)
{
    EXPECT_OK(obj_case("v 0 0 0\nv 1 0 0\nv 0 1 0\ng a\nf 1 2 3\ng b\nf 1 3 2\ng a\nf 2 3 1\n", NULL));
    T_ASSERT_EQ(g_scene->object_count, 2);
    T_ASSERT_EQ(count_tris_of_object(object_index("a")), 2);
    T_ASSERT_EQ(count_tris_of_object(object_index("b")), 1);
}

T_TEST(obj_drops_degenerate_triangles)
{
    EXPECT_OK(obj_case("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nf 1 2 3\nf 1 2 4\nf 1 1 3\n", NULL));
    T_ASSERT_EQ(g_scene->tri_count, 1);
}

T_TEST(obj_default_material_only_when_a_kept_face_needs_it)
{
    // The only face without usemtl is degenerate: no "default" material.
    EXPECT_OK(obj_case("mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 1 2\nusemtl a\nf 1 2 3\n",
                       "newmtl a\nKd 1 1 1\n"));
    T_ASSERT_EQ(g_scene->material_count, 1);
    T_ASSERT_EQ(scn_find_material(g_scene, "default"), -1);
}

T_TEST(obj_smooth_dedups_by_index_triple)
{
    EXPECT_OK(obj_case("mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\nvt 0 0\n"
                       "usemtl s\nf 1/1/1 2/1/1 3/1/1\nf 1/1/1 3/1/1 4/1/1\n",
                       "newmtl s\nKd 1 1 1\n"));
    T_ASSERT(material("s")->smooth);
    T_ASSERT_EQ(g_scene->vertex_count, 4);
    T_ASSERT_EQ(g_scene->tri_count, 2);
}

/* ---- MTL ----------------------------------------------------------------------------------- */
T_TEST(mtl_rejects_non_numeric_values_with_line)
{
    static const struct { const char *line, *what; int code; } cases[] = {
        { "Kd 1 x 0", "Kd: \"x\" is not a number", CORE_EPARSE },
        { "Ks 1 1", "Ks: expected 3 numbers, got 2", CORE_EPARSE },
        { "Ke 1 1 nan", "non-finite", CORE_EPARSE },
        { "Tf 1 1 1 1", "Tf: expected 3 numbers, got 4", CORE_EPARSE },
        { "Ni one", "Ni: \"one\" is not a number", CORE_EPARSE },
        { "Ns 1e999", "Ns: \"1e999\" is out of range", CORE_ERANGE },
        { "illum 2.5", "illum: expected one integer", CORE_EPARSE },
        { "illum", "illum: expected one integer", CORE_EPARSE },
        { "Kd -1 0 0", "Kd: must be >= 0", CORE_ERANGE },
    };
    for (size_t i = 0; i < CORE_COUNTOF(cases); i++) {
        char mtl[128];
        snprintf(mtl, sizeof mtl, "# m\nnewmtl a\nKd 1 1 1\n%s\n", cases[i].line);
        int rc = obj_case("mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n", mtl);
        EXPECT_FAIL(rc, cases[i].code, "m.mtl:4: ", cases[i].what);
    }
}

T_TEST(mtl_rejects_keys_before_newmtl_and_duplicates_with_line)
{
    const char *obj = "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n";
    EXPECT_FAIL(obj_case(obj, "Kd 1 1 1\nnewmtl a\n"), CORE_EPARSE, "m.mtl:1:", "before any newmtl");
    EXPECT_FAIL(obj_case(obj, "newmtl a\nKd 1 1 1\nnewmtl a\n"), CORE_EINVAL, "m.mtl:3:",
                "defined twice");
    EXPECT_FAIL(obj_case(obj, "newmtl a b\n"), CORE_EPARSE, "m.mtl:1:", "blanks");
}

T_TEST(mtl_single_value_colour_means_grey)
{
    EXPECT_OK(obj_case("mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n",
                       "newmtl a\nKd 0.25\n"));
    const scn_material *m = material("a");
    T_ASSERT_NEAR(m->kd[0], 0.25, 0);
    T_ASSERT_NEAR(m->kd[1], 0.25, 0);
    T_ASSERT_NEAR(m->kd[2], 0.25, 0);
}

T_TEST(mtl_glass_defaults_apply_to_zero_tf_and_low_ni)
{
    EXPECT_OK(obj_case("mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl g\nf 1 2 3\n",
                       "newmtl g\nKd 1 1 1\nTf 0 0 0\nNi 0.8\nillum 6\n"));
    const scn_material *m = material("g");
    T_ASSERT_EQ(m->kind, SCN_MAT_GLASS);
    T_ASSERT_NEAR(m->ni, 1.5, 1e-6);
    T_ASSERT_NEAR(m->tf[0], 1, 0);
    T_ASSERT_NEAR(m->tf[2], 1, 0);
}

T_TEST(mtl_mirror_needs_illum_and_ks)
{
    EXPECT_OK(obj_case("mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\nusemtl b\nf 1 3 2\n"
                       "usemtl c\nf 2 3 1\n",
                       "newmtl a\nKs 0 0.5 0\nillum 8\nnewmtl b\nKs 1 1 1\nillum 2\n"
                       "newmtl c\nKs 0 0 0\nillum 3\n"));
    T_ASSERT_EQ(material("a")->kind, SCN_MAT_MIRROR);
    T_ASSERT_EQ(material("b")->kind, SCN_MAT_DIFFUSE);
    T_ASSERT_EQ(material("c")->kind, SCN_MAT_DIFFUSE);
}

T_TEST(mtl_rejects_missing_texture_with_line)
{
    EXPECT_FAIL(obj_case("mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n",
                         "newmtl a\nKd 1 1 1\n\nmap_Kd gone.png\n"),
                CORE_ENOENT, "m.mtl:4: cannot load texture", "gone.png\": No such file or directory");
}

T_TEST(mtl_rejects_corrupt_texture_with_line)
{
    fresh_dir();
    put("level.json", "{ \"mesh\": \"m.obj\" }");
    put("m.obj", "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n");
    put("m.mtl", "newmtl a\nmap_Kd bad.png\n");
    put("bad.png", "\x89PNG\r\n\x1a\nthis is not really a png");
    EXPECT_FAIL(load(tpath("level.json")), CORE_EPARSE, "m.mtl:2: cannot load texture", "bad.png");
}

T_TEST(mtl_rejects_oversized_texture_with_line)
{
    fresh_dir();
    put("level.json", "{ \"mesh\": \"m.obj\" }");
    put("m.obj", "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n");
    put("m.mtl", "newmtl a\nKd 1 1 1\nmap_Kd wide.png\n");
    int w = LVL_MAX_TEXTURE_DIM + 1;
    unsigned char *px = calloc((size_t)w, 4);
    T_ASSERT(stbi_write_png(tpath("wide.png"), w, 1, 4, px, w * 4) != 0);
    free(px);
    EXPECT_FAIL(load(tpath("level.json")), CORE_ERANGE, "m.mtl:3: texture", "larger than 8192");
}

T_TEST(mtl_loads_jpeg_texture_and_shares_textures_by_path)
{
    fresh_dir();
    T_ASSERT_EQ(mkdir(tpath("tex"), 0755), 0);
    put("level.json", "{ \"mesh\": \"m.obj\" }");
    put("m.obj", "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\nusemtl b\nf 1 3 2\n");
    // map_Kd paths are relative to the MTL's folder; no Kd with a map means Kd 1.
    put("m.mtl", "newmtl a\nmap_Kd tex/t.jpg\nnewmtl b\nKd 0.5 0.5 0.5\nmap_Kd tex/t.jpg\n");
    unsigned char px[4 * 3 * 3];
    for (size_t i = 0; i < sizeof px; i++) px[i] = 200;
    T_ASSERT(stbi_write_jpg(tpath("tex/t.jpg"), 4, 3, 3, px, 90) != 0);
    EXPECT_OK(load(tpath("level.json")));
    T_ASSERT_EQ(g_scene->texture_count, 1);
    T_ASSERT_EQ(g_scene->textures[0].width, 4);
    T_ASSERT_EQ(g_scene->textures[0].height, 3);
    T_ASSERT_EQ(material("a")->texture, 0);
    T_ASSERT_EQ(material("b")->texture, 0);
    T_ASSERT_NEAR(material("a")->kd[0], 1, 0);
    T_ASSERT_NEAR(material("b")->kd[0], 0.5, 0);
}

/* ---- a small level cannot exhaust memory or time ------------------------------------ */
/* m.mtl with `count` materials m0.. each mapping tex/tK.png (K = i), next to
 * level.json and a one-triangle m.obj. */
static void many_textures_level(int count)
{
    fresh_dir();
    T_ASSERT_EQ(mkdir(tpath("tex"), 0755), 0);
    put("level.json", "{ \"mesh\": \"m.obj\" }");
    put("m.obj", "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl m0\nf 1 2 3\n");
    size_t cap = (size_t)count * 48 + 1, n = 0;
    char *mtl = malloc(cap);
    for (int i = 0; i < count; i++) n += (size_t)snprintf(mtl + n, cap - n, "newmtl m%d\nmap_Kd tex/t%d.png\n", i, i);
    put("m.mtl", mtl);
    free(mtl);
}

static void write_png(const char *name, int w, int h, uint8_t value)
{
    uint8_t *px = malloc((size_t)w * h * 4);
    memset(px, value, (size_t)w * h * 4);
    T_ASSERT(stbi_write_png(tpath(name), w, h, 4, px, w * 4) != 0);
    free(px);
}

T_TEST(lvl_texture_bomb_refused_with_line)
{
    // One 1024^2 PNG and 300 of 1 x 1 (42 KB of files) once asked for 3.4 GB.
    many_textures_level(301);
    write_png("tex/t0.png", 1024, 1024, 90);
    for (int i = 1; i < 301; i++) {
        char name[32];
        snprintf(name, sizeof name, "tex/t%d.png", i);
        write_png(name, 1, 1, (uint8_t)i);
    }
    EXPECT_FAIL(load(tpath("level.json")), CORE_ERANGE, "m.mtl:514: texture", "more than 256 distinct textures");
}

T_TEST(lvl_texture_array_kept_within_budget)
{
    // As many layers as may be, one of them 1024^2: the array shrinks to fit, with a warning.
    many_textures_level(LVL_MAX_TEXTURES);
    write_png("tex/t0.png", 1024, 1024, 90);
    for (int i = 1; i < LVL_MAX_TEXTURES; i++) {
        char name[32];
        snprintf(name, sizeof name, "tex/t%d.png", i);
        write_png(name, 1, 1, (uint8_t)i);
    }
    EXPECT_OK(load(tpath("level.json")));
    const scn_texture_array *ta = &g_scene->texarray;
    T_ASSERT_EQ(ta->layers, LVL_MAX_TEXTURES);
    T_ASSERT((uint64_t)ta->size * ta->size * ta->layers <= SCN_TEXARRAY_MAX_TEXELS);
    T_ASSERT_EQ(ta->size, 256);
    T_ASSERT_STR_CONTAINS(g_log, "texture budget");
    T_ASSERT_EQ(ta->stored[0], 90 * 257); // the big one, scaled down
    for (uint32_t i = 0; i < g_scene->texture_count; i++) T_ASSERT(g_scene->textures[i].rgba == NULL);
}

T_TEST(lvl_decoded_texels_bounded)
{
    // Hard links are distinct files (a link by another name to one real file is one texture).
    many_textures_level(9);
    write_png("tex/t0.png", 2048, 2048, 7);
    for (int i = 1; i < 9; i++) {
        char name[32];
        snprintf(name, sizeof name, "tex/t%d.png", i);
        T_ASSERT_EQ(link(tpath("tex/t0.png"), tpath(name)), 0);
    }
    EXPECT_FAIL(load(tpath("level.json")), CORE_ERANGE, "m.mtl:18: texture", "past 32 Mi texels");
}

T_TEST(lvl_textures_shared_by_real_path)
{
    fresh_dir();
    T_ASSERT_EQ(mkdir(tpath("tex"), 0755), 0);
    put("level.json", "{ \"mesh\": \"m.obj\" }");
    put("m.obj", "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n");
    put("m.mtl", "newmtl a\nmap_Kd ./t.png\nnewmtl b\nmap_Kd ././t.png\nnewmtl c\nmap_Kd tex/../t.png\n"
                 "newmtl d\nmap_Kd tex/link.png\n");
    write_png("t.png", 2, 2, 100);
    T_ASSERT_EQ(symlink("../t.png", tpath("tex/link.png")), 0);
    EXPECT_OK(load(tpath("level.json")));
    T_ASSERT_EQ(g_scene->texture_count, 1);
    T_ASSERT_EQ(material("d")->texture, 0);
}

/* Seconds to load a level of n distinct material names, all used on one triangle. */
static double names_load_s(int n)
{
    fresh_dir();
    size_t cap = (size_t)n * 40 + 256, a = 0, b = 0;
    char *obj = malloc(cap), *mtl = malloc(cap);
    a += (size_t)snprintf(obj, cap, "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\n");
    for (int i = 0; i < n; i++) {
        a += (size_t)snprintf(obj + a, cap - a, "usemtl name_%d\n", i);
        b += (size_t)snprintf(mtl + b, cap - b, "newmtl name_%d\nKd 0.5 0.5 0.5\n", i);
    }
    snprintf(obj + a, cap - a, "f 1 2 3\n");
    put("level.json", "{ \"mesh\": \"m.obj\" }");
    put("m.obj", obj);
    put("m.mtl", mtl);
    free(obj);
    free(mtl);
    double best = 1e9;
    for (int k = 0; k < 2; k++) {
        double t0 = core_time_s();
        EXPECT_OK(load(tpath("level.json")));
        best = CORE_MIN(best, core_time_s() - t0);
    }
    T_ASSERT_EQ(g_scene->material_count, (uint32_t)n);
    return best;
}

T_TEST(lvl_material_names_load_in_linear_time)
{
    // Linear in the names, whatever the machine: five times the names, at most
    // 12 times the time (a linear search per name gives 25; 50,000 names took
    // 19.8 s with one; 0.3 s here now).
    double small = names_load_s(10000), big = names_load_s(50000);
    printf("# 10,000 names %.1f ms, 50,000 names %.1f ms (%.1fx)\n", small * 1e3, big * 1e3, big / small);
    T_ASSERT(big < 12 * small + 0.05);
}

/* ---- the shipped Cornell box ------------------------------------------------------------ */
T_TEST(lvl_loads_cornell_sphere_with_trailing_dot_warning)
{
    EXPECT_OK(load(CORNELL));
    T_ASSERT_STR_CONTAINS(g_log, "CornellBox-Sphere.obj:5753: lone trailing '.'");
    scn_counts c;
    scn_count(g_scene, &c);
    T_ASSERT_EQ(c.triangles, 2188);
    T_ASSERT_EQ(c.mirror, 1);
    T_ASSERT_EQ(c.glass, 1);
    T_ASSERT_EQ(c.diffuse, 6);
    T_ASSERT_EQ(c.objects, 8);
    T_ASSERT_EQ(c.lights, 1);
    const scn_material *m = material("leftSphere");
    T_ASSERT_EQ(m->kind, SCN_MAT_MIRROR);
    T_ASSERT(m->smooth);
    m = material("rightSphere");
    T_ASSERT_EQ(m->kind, SCN_MAT_GLASS);
    T_ASSERT_NEAR(m->ni, 1.6, 1e-6);
    m = material("light");
    T_ASSERT_NEAR(m->ke[0], 17, 0);
    // the lamp corner with the stray dot reads -0.22
    bool found = false;
    for (uint32_t i = 0; i < g_scene->vertex_count && !found; i++) {
        const float *p = g_scene->vertices[i].pos;
        found = p[0] == 0.23f && p[1] == 1.99f && p[2] == -0.22f;
    }
    T_ASSERT(found);
    const scn_camera *cam = scn_find_camera(g_scene, "front");
    T_ASSERT(cam != NULL);
    T_ASSERT_NEAR(cam->fov_deg, 34.38, 1e-4);
    T_ASSERT_NEAR(cam->eye[2], 4.42, 1e-6);
}

/* ---- lvl_resolve --------------------------------------------------------------------------- */
T_TEST(lvl_resolve_keeps_paths)
{
    char out[SCN_PATH_MAX];
    T_ASSERT_EQ(lvl_resolve("some/where/x.json", out, sizeof out, g_err, sizeof g_err), 0);
    T_ASSERT(strcmp(out, "some/where/x.json") == 0);
    T_ASSERT_EQ(lvl_resolve("x.json", out, sizeof out, g_err, sizeof g_err), 0);
    T_ASSERT(strcmp(out, "x.json") == 0);
    T_ASSERT_EQ(lvl_resolve("dir/noext", out, sizeof out, g_err, sizeof g_err), 0);
    T_ASSERT(strcmp(out, "dir/noext") == 0);
}

T_TEST(lvl_resolve_bare_name_finds_source_tree_level)
{
    char out[SCN_PATH_MAX];
    T_ASSERT_EQ(lvl_resolve("cornell-sphere", out, sizeof out, g_err, sizeof g_err), 0);
    T_ASSERT_STR_CONTAINS(out, "levels/cornell-sphere/cornell-sphere.json");
    T_ASSERT(access(out, R_OK) == 0);
}

T_TEST(lvl_resolve_unknown_name_fails)
{
    char out[SCN_PATH_MAX];
    int rc = lvl_resolve("no-such-level-here", out, sizeof out, g_err, sizeof g_err);
    T_ASSERT_EQ(rc, CORE_ENOENT);
    T_ASSERT_STR_CONTAINS(g_err, "no-such-level-here: no such level");
    T_ASSERT_STR_CONTAINS(g_err, "levels/no-such-level-here/no-such-level-here.json");
}

T_TEST(lvl_resolve_default_reads_levels_default_trimmed)
{
    char cwd[1024], out[SCN_PATH_MAX], out2[SCN_PATH_MAX];
    T_ASSERT(getcwd(cwd, sizeof cwd) != NULL);
    fresh_dir();
    T_ASSERT_EQ(mkdir(tpath("levels"), 0755), 0);
    T_ASSERT_EQ(mkdir(tpath("levels/here"), 0755), 0);
    put("levels/here/here.json", "{ \"mesh\": \"x.obj\" }");
    put("levels/default", "  here \n\n");
    T_ASSERT_EQ(chdir(g_dir), 0);
    int rc = lvl_resolve(NULL, out, sizeof out, g_err, sizeof g_err);
    int rc2 = lvl_resolve("", out2, sizeof out2, g_err, sizeof g_err);
    put("levels/default", "here there\n");
    char err3[256];
    int rc3 = lvl_resolve(NULL, out2, sizeof out2, err3, sizeof err3);
    T_ASSERT_EQ(chdir(cwd), 0);
    T_ASSERT_EQ(rc, 0);
    T_ASSERT(strcmp(out, "levels/here/here.json") == 0);
    T_ASSERT_EQ(rc2, 0);
    T_ASSERT_EQ(rc3, CORE_EINVAL);
    T_ASSERT_STR_CONTAINS(err3, "levels/default:1:");
    T_ASSERT_STR_CONTAINS(err3, "level name");
}

int main(int argc, char **argv)
{
    core_log_set_sink(capture, NULL);
    core_log_set_level(CORE_LOG_DEBUG);
    int rc = t_main(argc, argv);
    scn_destroy(g_scene);
    g_scene = NULL;
    if (g_dir[0]) rm_tree(g_dir);
    core_log_set_sink(NULL, NULL);
    return rc;
}
