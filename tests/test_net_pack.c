#define _GNU_SOURCE /* memmem */
/* net_pack: a level's pack carries only the files inside its folder, and
 * only regular files, whatever the scene's file list says. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "core.h"
#include "lvl.h"
#include "net_pack.h"
#include "t.h"

static char g_dir[256];

static const char *tpath(const char *name)
{
    static char bufs[4][512];
    static int k;
    char *b = bufs[k++ & 3];
    snprintf(b, 512, "%s/%s", g_dir, name);
    return b;
}

static void put(const char *name, const char *text)
{
    FILE *f = fopen(tpath(name), "wb");
    if (!f) T_FAIL("cannot write %s", tpath(name));
    fputs(text, f);
    fclose(f);
}

/* g_dir/lv/level.json (a triangle, one MTL) and g_dir/secret.txt beside it, loaded. */
static scn_scene *level(void)
{
    snprintf(g_dir, sizeof g_dir, "/tmp/mirage_test_pack_XXXXXX");
    if (!mkdtemp(g_dir)) T_FAIL("mkdtemp failed");
    T_ASSERT_EQ(mkdir(tpath("lv"), 0755), 0);
    put("secret.txt", "private\n");
    put("lv/level.json", "{ \"mesh\": \"m.obj\" }");
    put("lv/m.obj", "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n");
    put("lv/m.mtl", "newmtl a\nKd 1 1 1\n");
    scn_scene *s = NULL;
    char err[512];
    if (lvl_load(tpath("lv/level.json"), &s, err, sizeof err)) T_FAIL("%s", err);
    return s;
}

static void cleanup(scn_scene *s)
{
    scn_destroy(s);
    const char *names[] = { "lv/level.json", "lv/m.obj", "lv/m.mtl", "lv/fifo", "secret.txt" };
    for (size_t i = 0; i < CORE_COUNTOF(names); i++) unlink(tpath(names[i]));
    rmdir(tpath("lv"));
    rmdir(g_dir);
}

T_TEST(pack_holds_the_level_files_relative_to_its_folder)
{
    scn_scene *s = level();
    net_pack p;
    char err[512];
    T_ASSERT_EQ(net_pack_level(s, &p, err, sizeof err), 0);
    // Its paths are the files' own names in the folder, the JSON first.
    T_ASSERT(memmem(p.bytes, p.size, "level.json", 10) != NULL);
    T_ASSERT(memmem(p.bytes, p.size, "m.mtl", 5) != NULL);
    T_ASSERT(memmem(p.bytes, p.size, "private", 7) == NULL);
    core_free(p.bytes);
    cleanup(s);
}

T_TEST(pack_refuses_a_file_outside_the_level_folder)
{
    // The loader never lists one; a pack refuses it all the same (a scene
    // built otherwise, or a file list changed after loading).
    scn_scene *s = level();
    core_free(s->files[2]);
    s->files[2] = core_strdup(tpath("lv/../secret.txt"));
    net_pack p;
    char err[512];
    T_ASSERT_EQ(net_pack_level(s, &p, err, sizeof err), CORE_EINVAL);
    T_ASSERT_STR_CONTAINS(err, "secret.txt: outside the level's folder");
    T_ASSERT(p.bytes == NULL);
    cleanup(s);
}

T_TEST(pack_refuses_what_is_not_a_regular_file)
{
    scn_scene *s = level();
    T_ASSERT_EQ(mkfifo(tpath("lv/fifo"), 0600), 0);
    core_free(s->files[1]);
    s->files[1] = core_strdup(tpath("lv/fifo"));
    net_pack p;
    char err[512];
    T_ASSERT_EQ(net_pack_level(s, &p, err, sizeof err), CORE_EIO);
    T_ASSERT_STR_CONTAINS(err, "fifo: not a regular file");
    cleanup(s);
}

int main(int argc, char **argv) { return t_main(argc, argv); }
