/* mirage check: load and validate a level, print what it holds. */
#include <stdio.h>
#include <string.h>

#include "app.h"
#include "core.h"

static const char k_check_help[] =
    "usage: mirage check LEVEL\n"
    "\n"
    "Loads and validates LEVEL (a level .json, or a NAME under levels/) and prints\n"
    "its triangles, materials by kind, portals, lights, cameras and movers.\n"
    "Exit status 0 when the level is good, 1 with one file:line message when not.\n";

int app_check_main(int argc, char **argv)
{
    const char *level = NULL;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "-h") || !strcmp(argv[i], "--help")) {
            fputs(k_check_help, stdout);
            return APP_EXIT_OK;
        }
        if (argv[i][0] == '-' && argv[i][1]) {
            fprintf(stderr, "mirage check: unknown option %s (see mirage check --help)\n", argv[i]);
            return APP_EXIT_USAGE;
        }
        if (level) {
            fprintf(stderr, "mirage check: unexpected argument \"%s\"\n", argv[i]);
            return APP_EXIT_USAGE;
        }
        level = argv[i];
    }
    if (!level) {
        fprintf(stderr, "mirage check: no LEVEL given (see mirage check --help)\n");
        return APP_EXIT_USAGE;
    }
    scn_scene *s = app_load_level(level);
    if (!s) return APP_EXIT_FAIL;
    scn_counts c;
    scn_count(s, &c);
    printf("%s: %s\n", s->path, s->name);
    printf("  triangles  %u (vertices %u, objects %u, draw chunks %u)\n", c.triangles, c.vertices,
           c.objects, c.chunks);
    printf("  materials  %u: %u diffuse, %u mirror, %u glass (textures %u, %ux%u array)\n",
           s->material_count, c.diffuse, c.mirror, c.glass, c.textures, s->texarray.size,
           s->texarray.size);
    printf("  portals    %u: %u planar, %u curved\n", s->portal_count, c.portals_planar, c.portals_curved);
    for (uint32_t i = 0; i < s->portal_count; i++) {
        const scn_portal *p = &s->portals[i];
        printf("    %-24s %-6s %-6s %4u triangles, %.2f m^2\n", s->objects[p->object].name,
               p->kind == SCN_MAT_MIRROR ? "mirror" : "glass", p->planar ? "planar" : "curved",
               p->index_count / 3, (double)p->area);
    }
    printf("  lights     %u\n", c.lights);
    printf("  cameras    %u%s", c.cameras, c.cameras ? ":" : "");
    for (uint32_t i = 0; i < s->camera_count; i++) {
        const scn_camera *cam = &s->cameras[i];
        if (cam->path_count) printf(" %s (path of %u, %.1f s)", cam->name, cam->path_count, scn_camera_duration(cam));
        else printf(" %s", cam->name);
        printf(i + 1 < s->camera_count ? "," : "");
    }
    printf("\n  movers     %u%s", c.movers, c.movers ? ":" : "");
    for (uint32_t i = 0; i < s->mover_count; i++)
        printf(" %s (%s, %s)%s", s->movers[i].object,
               s->movers[i].kind == SCN_MOVER_ROTATE ? "rotate" : "translate",
               s->movers[i].mode == SCN_MODE_PINGPONG ? "pingpong" : "loop",
               i + 1 < s->mover_count ? "," : "");
    printf("\n  spawn      %s\n  max depth  %d\n", s->has_spawn ? "yes" : "no (derived from the bounds)",
           s->max_depth);
    scn_destroy(s);
    return APP_EXIT_OK;
}
