/* mirage: the walkthrough engine's one program.
 *
 *   mirage [walk] [LEVEL]   first-person walkthrough (SDL2 window)
 *   mirage render LEVEL ... headless frames as PNG
 *   mirage check LEVEL      validate a level and print what it holds
 */
#include <stdio.h>
#include <string.h>

#include "app.h"
#include "core.h"

static const char k_help[] =
    "usage: mirage [walk] [LEVEL] [options]\n"
    "       mirage render LEVEL [options] -o OUT.png\n"
    "       mirage check LEVEL\n"
    "\n"
    "Mirage walks you through a building with correct mirrors, rendered with\n"
    "optical-mapping virtual objects (Li & Qin 2003) in stencil portals.\n"
    "LEVEL is a level .json file, or a NAME meaning levels/NAME/NAME.json;\n"
    "without one, levels/default chooses.\n"
    "\n"
    "  walk      the walkthrough window (default)   mirage walk --help\n"
    "  render    headless rendering to PNG          mirage render --help\n"
    "  check     validate a level                   mirage check --help\n"
    "  --version print the version\n"
    "  --help    this text\n";

int main(int argc, char **argv)
{
    if (argc >= 2 && (!strcmp(argv[1], "--help") || !strcmp(argv[1], "-h"))) {
        fputs(k_help, stdout);
        return APP_EXIT_OK;
    }
    if (argc >= 2 && !strcmp(argv[1], "--version")) {
        printf("mirage %s\n", MIRAGE_VERSION);
        return APP_EXIT_OK;
    }
    if (argc >= 2 && !strcmp(argv[1], "render")) return app_render_main(argc - 1, argv + 1);
    if (argc >= 2 && !strcmp(argv[1], "check")) return app_check_main(argc - 1, argv + 1);
    if (argc >= 2 && !strcmp(argv[1], "walk")) return app_walk_main(argc - 1, argv + 1);
    return app_walk_main(argc, argv);
}
