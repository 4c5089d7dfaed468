/* mirage walk: the first-person walkthrough window.
 *
 * The main loop: SDL events -> player movement (ray casts) -> movers posed at
 * the frame's time -> rdr_window_frame (which waits only on the fence of the
 * frame GPU_FRAMES back). A scripted mode (--frames N, --script FILE) feeds
 * the same event path with SDL events from a file and a fixed 1/60 s step,
 * so tests walk the real window under Xvfb. Each pass of the loop is a step;
 * it draws a frame unless the window is minimised (the walk pauses: nothing
 * moves, nothing is drawn, until it is restored) or has no area (no
 * swapchain: rdr_window_prepare says CORE_EAGAIN). --stats counts the steps,
 * the frames drawn and the steps skipped either way.
 *
 * Frames that wait: every place where the render thread could block in a
 * frame, other than its frame slot's fence, acquire and present, counts the
 * wait on the thread (core_waits: core_lock, gpu_fence_wait,
 * gpu_device_wait_idle). A step whose count grew from its events to its
 * present is one of `frames_waited` (--stats, F1): a rebuild of the
 * swapchain drains the device, so each step that resized counts once, even
 * one whose resize left no area to draw in. MIRAGE_TEST_BLOCK_RENDER=1
 * (tests only) makes frames wait on purpose, to show that they are counted.
 */
#include <errno.h>
#include <math.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <threads.h>
#include <time.h>

#include <SDL2/SDL.h>
#include <SDL2/SDL_vulkan.h>

#include "app.h"
#include "app_move.h"
#include "core.h"
#include "core_json.h"
#include "net.h"
#include "ray.h"

static const char k_walk_help[] =
    "usage: mirage [walk] [LEVEL] [options]\n"
    "\n"
    "Walk through LEVEL in first person (default: the level named in levels/default).\n"
    "\n"
    "Controls: W A S D move, mouse looks, Shift runs, Esc frees the mouse (again: quit),\n"
    "click to capture the mouse again, F1 overlay (fps, frame time, portals, depth,\n"
    "workers), F12 screenshot (PNG), M toggles mirrors (vobj/flat), U toggles unlit,\n"
    "H toggles shadows, [ ] depth.\n"
    "\n"
    "  --size WxH           window size (default 1280x720)\n"
    "  --fullscreen         desktop fullscreen\n"
    "  --no-vsync           present without waiting for vertical blank\n"
    "  --freeze-vobj        make each window's virtual object once and keep it (benchmarks:\n"
    "                       the same walk without regeneration)\n"
    "  --depth N            mirror recursion depth (default: level's, else 3; 0..8)\n"
    "  --method vobj|flat   mirrors as portals (default) or as ordinary surfaces\n"
    "  --shading lit|unlit  lighting (default lit)\n"
    "  --shadows on|off     lit shadows (default on): lit and shadow polygons, classified\n"
    "                       again on a thread of their own whenever a mover moves\n"
    "  --vobj mirage|paper  placement for curved portals and glass (default mirage)\n"
    "  --threads N          virtual-object worker threads (default: all cores but one; with\n"
    "                       --workers, 0 = local threads only while no worker is connected)\n"
    "  --pace RAYS_PER_S    hold the local threads to this ray rate in all (benchmarks)\n"
    "  --workers HOST:PORT,...  also trace virtual-object tiles on these mirage-worker daemons\n"
    "  --key-file FILE      the workers' pre-shared key (64 hex digits, mode 0600)\n"
    "  --scheduler mirage|paper  how tiles go to workers (default mirage; paper: PAPER.md §2)\n"
    "  --tolerance PX       screen error a virtual object's cell may show (default 0:\n"
    "                       the fixed lattice)\n"
    "  --anisotropy N       anisotropic texture filtering, 1..16 (default: the device's most;\n"
    "                       1 is cheaper on a CPU rasteriser such as lavapipe)\n"
    "  --fov DEG            vertical field of view (default 70)\n"
    "  --camera NAME        start at a level camera instead of the spawn\n"
    "  --frames N           scripted run: N steps of 1/60 s (a frame each unless the window\n"
    "                       is minimised or has no area), then exit\n"
    "  --script FILE        input for the scripted run (default: a short built-in walk)\n"
    "  --screenshot-dir DIR where F12 writes PNGs (default: the current directory)\n"
    "  --stats FILE.json    frame-time statistics at exit\n"
    "  --validation         enable the Vulkan validation layer (also MIRAGE_VALIDATION=1)\n"
    "  -h, --help           this text\n"
    "\n"
    "Script lines: FRAME key NAME down|up, FRAME tap NAME, FRAME mouse DX DY, FRAME quit,\n"
    "FRAME resize W H (the window's size), FRAME minimize, FRAME restore (the window events\n"
    "a minimise and a restore send; frames pause in between). NAME as SDL names keys:\n"
    "W, Left Shift, F1, F12, Escape. FRAME counts steps from 0.\n";

/* The built-in walk: forward, a look around, the overlay, a screenshot. */
static const char k_default_script[] =
    "0 tap F1\n"
    "1 key W down\n"
    "60 mouse 120 0\n"
    "90 key Left Shift down\n"
    "120 key Left Shift up\n"
    "150 key W up\n"
    "151 key S down\n"
    "200 key S up\n"
    "201 mouse -240 -20\n"
    "210 key D down\n"
    "240 key D up\n"
    "250 tap F12\n";

typedef struct walk_opts {
    const char *level, *camera, *script, *shot_dir, *stats;
    uint32_t width, height;
    bool fullscreen, vsync, validation, depth_given, shadows, freeze_vobj;
    long frames, threads, anisotropy;
    bool threads_given;
    app_cluster_opts cluster;
    double tolerance;
    double fov;
    double pace;
    rdr_settings set;
} walk_opts;

typedef struct script_event {
    long frame;
    enum { EV_KEY_DOWN, EV_KEY_UP, EV_TAP, EV_MOUSE, EV_QUIT, EV_RESIZE, EV_MINIMIZE, EV_RESTORE } kind;
    SDL_Scancode key;
    int dx, dy; /* mouse motion; EV_RESIZE: the size */
} script_event;

typedef struct script {
    script_event *ev;
    uint32_t count, next;
    size_t cap;
} script;

static int parse(int argc, char **argv, walk_opts *o)
{
    *o = (walk_opts){ .width = 1280, .height = 720, .vsync = true, .fov = 70, .shadows = true,
                      .tolerance = VOB_DEFAULT_TOLERANCE,
                      .set = { .method = RDR_METHOD_VOBJ, .shading = RDR_SHADING_LIT, .depth = 3 } };
    o->validation = app_validation_wanted();
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v;
        long l;
#define NEXT() do { if (!(v = app_next_arg(argc, argv, &i))) return APP_EXIT_USAGE; } while (0)
        if (!strcmp(a, "-h") || !strcmp(a, "--help")) {
            fputs(k_walk_help, stdout);
            return APP_EXIT_OK;
        } else if (!strcmp(a, "--size")) {
            NEXT(); if (!app_parse_size(a, v, &o->width, &o->height)) return APP_EXIT_USAGE;
        } else if (!strcmp(a, "--fullscreen")) {
            o->fullscreen = true;
        } else if (!strcmp(a, "--freeze-vobj")) {
            o->freeze_vobj = true;
        } else if (!strcmp(a, "--no-vsync")) {
            o->vsync = false;
        } else if (!strcmp(a, "--depth")) {
            NEXT(); if (!app_parse_int(a, v, 0, SCN_MAX_DEPTH, &l)) return APP_EXIT_USAGE;
            o->set.depth = (int)l; o->depth_given = true;
        } else if (!strcmp(a, "--method")) {
            NEXT(); if (!app_parse_method(a, v, &o->set.method, NULL)) return APP_EXIT_USAGE;
        } else if (!strcmp(a, "--shading")) {
            NEXT(); if (!app_parse_shading(a, v, &o->set.shading)) return APP_EXIT_USAGE;
        } else if (!strcmp(a, "--shadows")) {
            NEXT(); if (!app_parse_on_off(a, v, &o->shadows)) return APP_EXIT_USAGE;
        } else if (!strcmp(a, "--vobj")) {
            NEXT();
            if (!strcmp(v, "paper")) o->set.vobj = VOB_PAPER;
            else if (!strcmp(v, "mirage")) o->set.vobj = VOB_MIRAGE;
            else {
                fprintf(stderr, "mirage --vobj: unknown placement \"%s\" (mirage, paper)\n", v);
                return APP_EXIT_USAGE;
            }
        } else if (!strcmp(a, "--threads")) {
            NEXT(); if (!app_parse_int(a, v, 0, 64, &o->threads)) return APP_EXIT_USAGE;
            o->threads_given = true;
        } else if (!strcmp(a, "--pace")) {
            NEXT(); if (!app_parse_float(a, v, 0, 1e9, &o->pace)) return APP_EXIT_USAGE;
        } else if (app_cluster_is_option(a)) {
            NEXT(); app_cluster_set(&o->cluster, a, v);
        } else if (!strcmp(a, "--anisotropy")) {
            NEXT(); if (!app_parse_int(a, v, 1, 16, &o->anisotropy)) return APP_EXIT_USAGE;
        } else if (!strcmp(a, "--tolerance")) {
            NEXT(); if (!app_parse_float(a, v, 0, VOB_MAX_TOLERANCE, &o->tolerance)) return APP_EXIT_USAGE;
        } else if (!strcmp(a, "--fov")) {
            NEXT(); if (!app_parse_float(a, v, 1, 179, &o->fov)) return APP_EXIT_USAGE;
        } else if (!strcmp(a, "--camera")) {
            NEXT(); o->camera = v;
        } else if (!strcmp(a, "--frames")) {
            NEXT(); if (!app_parse_int(a, v, 1, 10000000, &o->frames)) return APP_EXIT_USAGE;
        } else if (!strcmp(a, "--script")) {
            NEXT(); o->script = v;
        } else if (!strcmp(a, "--screenshot-dir")) {
            NEXT(); o->shot_dir = v;
        } else if (!strcmp(a, "--stats")) {
            NEXT(); o->stats = v;
        } else if (!strcmp(a, "--validation")) {
            o->validation = true;
        } else if (a[0] == '-' && a[1]) {
            fprintf(stderr, "mirage walk: unknown option %s (see mirage walk --help)\n", a);
            return APP_EXIT_USAGE;
        } else if (!o->level) {
            o->level = a;
        } else {
            fprintf(stderr, "mirage walk: unexpected argument \"%s\"\n", a);
            return APP_EXIT_USAGE;
        }
#undef NEXT
    }
    if (o->script && !o->frames) {
        fprintf(stderr, "mirage --script: needs --frames N\n");
        return APP_EXIT_USAGE;
    }
    if (!app_cluster_check(&o->cluster, o->threads_given && o->threads == 0)) return APP_EXIT_USAGE;
    return -1;
}

/* ---- scripts ----------------------------------------------------------------------- */
static bool script_parse(script *sc, const char *text, const char *name)
{
    int line = 0;
    const char *p = text;
    while (*p) {
        line++;
        const char *end = strchr(p, '\n');
        size_t n = end ? (size_t)(end - p) : strlen(p);
        char buf[256];
        snprintf(buf, sizeof buf, "%.*s", (int)CORE_MIN(n, sizeof buf - 1), p);
        p = end ? end + 1 : p + n;
        char *hash = strchr(buf, '#');
        if (hash) *hash = '\0';
        char verb[16] = "", arg[64] = "";
        long frame;
        int used = 0;
        if (sscanf(buf, " %ld %15s %n", &frame, verb, &used) < 2) {
            bool blank = true;
            for (char *c = buf; *c; c++)
                if (*c != ' ' && *c != '\t' && *c != '\r') blank = false;
            if (blank) continue;
            fprintf(stderr, "%s:%d: expected FRAME VERB ...\n", name, line);
            return false;
        }
        script_event ev = { .frame = frame };
        const char *rest = buf + used;
        if (!strcmp(verb, "key") || !strcmp(verb, "tap")) {
            // Key names may contain spaces ("Left Shift"): the state is the last word.
            snprintf(arg, sizeof arg, "%s", rest);
            size_t len = strlen(arg);
            while (len && (arg[len - 1] == ' ' || arg[len - 1] == '\r' || arg[len - 1] == '\t')) arg[--len] = '\0';
            if (!strcmp(verb, "key")) {
                char *sp = strrchr(arg, ' ');
                if (!sp || (strcmp(sp + 1, "down") && strcmp(sp + 1, "up"))) {
                    fprintf(stderr, "%s:%d: key NAME down|up\n", name, line);
                    return false;
                }
                ev.kind = !strcmp(sp + 1, "down") ? EV_KEY_DOWN : EV_KEY_UP;
                *sp = '\0';
            } else {
                ev.kind = EV_TAP;
            }
            ev.key = SDL_GetScancodeFromName(arg);
            if (ev.key == SDL_SCANCODE_UNKNOWN) {
                fprintf(stderr, "%s:%d: unknown key \"%s\"\n", name, line, arg);
                return false;
            }
        } else if (!strcmp(verb, "mouse")) {
            ev.kind = EV_MOUSE;
            if (sscanf(rest, "%d %d", &ev.dx, &ev.dy) != 2) {
                fprintf(stderr, "%s:%d: mouse DX DY\n", name, line);
                return false;
            }
        } else if (!strcmp(verb, "resize")) {
            ev.kind = EV_RESIZE;
            if (sscanf(rest, "%d %d", &ev.dx, &ev.dy) != 2 || ev.dx < 1 || ev.dy < 1 || ev.dx > 16384 ||
                ev.dy > 16384) {
                fprintf(stderr, "%s:%d: resize W H (1..16384)\n", name, line);
                return false;
            }
        } else if (!strcmp(verb, "minimize")) {
            ev.kind = EV_MINIMIZE;
        } else if (!strcmp(verb, "restore")) {
            ev.kind = EV_RESTORE;
        } else if (!strcmp(verb, "quit")) {
            ev.kind = EV_QUIT;
        } else {
            fprintf(stderr, "%s:%d: unknown verb \"%s\" (key, tap, mouse, resize, minimize, restore, quit)\n",
                    name, line, verb);
            return false;
        }
        sc->ev = core_grow(sc->ev, sizeof *sc->ev, sc->count + 1, &sc->cap);
        sc->ev[sc->count++] = ev;
    }
    return true;
}

static void push_key(SDL_Scancode sc, bool down)
{
    SDL_Event e = { 0 };
    e.type = down ? SDL_KEYDOWN : SDL_KEYUP;
    e.key.state = down ? SDL_PRESSED : SDL_RELEASED;
    e.key.keysym.scancode = sc;
    e.key.keysym.sym = SDL_GetKeyFromScancode(sc);
    SDL_PushEvent(&e);
}

/* A window event as SDL sends it to the window's owner. */
static void push_window_event(SDL_Window *win, SDL_WindowEventID id)
{
    SDL_Event e = { 0 };
    e.type = SDL_WINDOWEVENT;
    e.window.event = (Uint8)id;
    e.window.windowID = SDL_GetWindowID(win);
    SDL_PushEvent(&e);
}

/* Feeds this step's scripted input through SDL's own queue. A resize asks
 * the window system for the size (its SIZE_CHANGED event comes back through
 * the queue); a minimise and a restore are the events SDL would send, pushed
 * as they are, since a display without a window manager (Xvfb) minimises
 * nothing. */
static void script_feed(script *sc, long frame, SDL_Scancode *tap_release, SDL_Window *win)
{
    if (*tap_release != SDL_SCANCODE_UNKNOWN) {
        push_key(*tap_release, false);
        *tap_release = SDL_SCANCODE_UNKNOWN;
    }
    while (sc->next < sc->count && sc->ev[sc->next].frame <= frame) {
        script_event *ev = &sc->ev[sc->next++];
        SDL_Event e = { 0 };
        switch (ev->kind) {
        case EV_KEY_DOWN: push_key(ev->key, true); break;
        case EV_KEY_UP: push_key(ev->key, false); break;
        case EV_TAP:
            push_key(ev->key, true);
            *tap_release = ev->key;
            break;
        case EV_MOUSE:
            e.type = SDL_MOUSEMOTION;
            e.motion.xrel = ev->dx;
            e.motion.yrel = ev->dy;
            SDL_PushEvent(&e);
            break;
        case EV_QUIT:
            e.type = SDL_QUIT;
            SDL_PushEvent(&e);
            break;
        case EV_RESIZE: SDL_SetWindowSize(win, ev->dx, ev->dy); break;
        case EV_MINIMIZE: push_window_event(win, SDL_WINDOWEVENT_MINIMIZED); break;
        case EV_RESTORE: push_window_event(win, SDL_WINDOWEVENT_RESTORED); break;
        }
    }
}

/* ---- the fallback without a display --------------------------------------------------- */
static int no_display(const walk_opts *o, scn_scene *s, const scn_view *view, const char *why)
{
    const char *out = "mirage-spawn.png";
    fprintf(stderr, "mirage walk: no display (%s): writing the spawn view to %s instead\n", why, out);
    rdr_system *sys = NULL;
    rdr_world *world = NULL;
    rdr_offscreen *off = NULL;
    vob_system *vsys = NULL;
    app_shadows *shadows = NULL;
    uint8_t *rgba = NULL;
    scn_pose pose;
    scn_pose_init(&pose, s);
    int rc = APP_EXIT_FAIL;
    if (rdr_system_create(&(rdr_init){ .validation = o->validation, .require_validation = o->validation,
                                       .anisotropy = (uint32_t)o->anisotropy },
                          &sys))
        goto done;
    if (rdr_world_create(sys, s, &world) || rdr_offscreen_create(sys, o->width, o->height, 1, &off)) goto done;
    if (!(vsys = app_vobj_start(world, s,
                                &(app_vobj_desc){ .threads = (uint32_t)o->threads, .sync = true,
                                                  .tolerance = (float)o->tolerance })))
        goto done;
    rdr_settings set = o->set;
    set.shadows = o->shadows && set.shading == RDR_SHADING_LIT;
    if (set.shadows && !(shadows = app_shadows_start(world, s, core_cpu_count(), false))) goto done;
    app_shadows_update(shadows, &pose);
    rgba = core_malloc((size_t)o->width * o->height * 4);
    rdr_stats st;
    if (rdr_offscreen_render(off, world, view, &pose, &set, rgba, &st)) goto done;
    if (!app_write_png(out, rgba, o->width, o->height)) goto done;
    rc = APP_EXIT_OK;
done:
    core_free(rgba);
    app_shadows_stop(shadows);
    rdr_offscreen_destroy(off);
    rdr_world_destroy(world);
    vob_system_destroy(vsys);
    if (!app_validation_clean(sys)) rc = APP_EXIT_FAIL;
    rdr_system_destroy(sys);
    scn_pose_deinit(&pose);
    return rc;
}

/* ---- the window ------------------------------------------------------------------------- */
static bool make_surface(void *instance, void *user, uint64_t *surface)
{
    VkSurfaceKHR s = 0;
    if (!SDL_Vulkan_CreateSurface((SDL_Window *)user, (VkInstance)instance, &s)) {
        core_log(CORE_LOG_ERROR, "walk", "SDL_Vulkan_CreateSurface: %s", SDL_GetError());
        return false;
    }
    *surface = (uint64_t)(uintptr_t)s;
    return true;
}

static void save_screenshot(const walk_opts *o, const uint8_t *rgba, uint32_t w, uint32_t h, int *count)
{
    char name[256], path[1024];
    time_t now = time(NULL);
    struct tm tmv;
    localtime_r(&now, &tmv);
    strftime(name, sizeof name, "mirage-%Y%m%d-%H%M%S", &tmv);
    snprintf(path, sizeof path, "%s/%s-%03d.png", o->shot_dir ? o->shot_dir : ".", name, (*count)++);
    if (app_write_png(path, rgba, w, h)) core_log(CORE_LOG_INFO, "walk", "saved screenshot %s", path);
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

/* ---- test only: a lock the render thread has to wait for -------------------------------
 * MIRAGE_TEST_BLOCK_RENDER=1 is for tests/test_window.py, never for users:
 * a thread of its own holds a mutex 20 ms out of every 40, and the render
 * thread takes that mutex once a frame through core_lock, as any lock in
 * the frame path is taken. Frames that find it held wait, and
 * frames_waited must count them (the test asserts it is not 0). */
typedef struct test_blocker {
    thrd_t thread;
    mtx_t mtx;
    atomic_bool stop;
} test_blocker;

static int blocker_main(void *arg)
{
    test_blocker *b = arg;
    while (!atomic_load(&b->stop)) {
        mtx_lock(&b->mtx);
        core_sleep_ms(20);
        mtx_unlock(&b->mtx);
        core_sleep_ms(20);
    }
    return 0;
}

static test_blocker *blocker_start(void)
{
    const char *e = getenv("MIRAGE_TEST_BLOCK_RENDER");
    if (!e || strcmp(e, "1")) return NULL;
    test_blocker *b = core_calloc(1, sizeof *b);
    atomic_init(&b->stop, false);
    if (mtx_init(&b->mtx, mtx_plain) != thrd_success || thrd_create(&b->thread, blocker_main, b) != thrd_success)
        core_panic("MIRAGE_TEST_BLOCK_RENDER: cannot start the blocking thread");
    core_log(CORE_LOG_WARN, "walk", "MIRAGE_TEST_BLOCK_RENDER=1: frames wait on a test lock on purpose");
    return b;
}

static void blocker_stop(test_blocker *b)
{
    if (!b) return;
    atomic_store(&b->stop, true);
    thrd_join(b->thread, NULL);
    mtx_destroy(&b->mtx);
    core_free(b);
}

/* ---- the walkthrough, phase by phase over one state ------------------------------------ */
typedef struct walk {
    walk_opts o;
    script sc;
    scn_scene *s;
    scn_view view;
    scn_pose pose;
    SDL_Window *win;
    rdr_system *sys;
    rdr_world *world;
    rdr_window *rw;
    ray_world *rays;          /* the player's collisions */
    vob_system *vsys;
    net_client *cluster;          /* --workers */
    net_worker_stats *cluster_st; /* the overlay's copy of the workers' stats (64), the last one got */
    uint32_t cluster_n;
    uint64_t cluster_local;       /* tiles traced here, at that copy */
    int exit_status;              /* walk_open's, when not APP_EXIT_FAIL */
    app_shadows *shadows;
    app_player player;
    /* input */
    bool captured, overlay_on, running, want_shot;
    bool minimized;           /* paused: no step, no frame, until restored */
    bool held[SDL_NUM_SCANCODES];
    SDL_Scancode tap_release;
    /* time: each pass of the loop is a step (the script's clock, --frames);
     * a step draws a frame unless the window is minimised or has no area */
    long step, frame;
    long frames_minimized, frames_no_area, last_frame_step;
    bool timed;               /* the last step drew: the next one records its frame time */
    long frame_ms_count;
    double t_game, dt, fps_smooth;
    uint64_t t_prev, t_begin;
    /* what the frames did */
    rdr_stats st;
    double *frame_ms;
    size_t frame_cap;
    uint8_t *shot;
    int shots;
    long frames_waited, landed, hidden_skips, lost; /* frames_waited: see the file's top */
    double wait_ms;           /* the render thread's time blocked in those frames */
    test_blocker *blocker;    /* MIRAGE_TEST_BLOCK_RENDER=1 only */
    double latency_sum_ms, latency_sum_frames, latency_max_ms;
    double *lat_ms, *lat_frames;  /* per landed result, for medians */
    size_t lat_cap[2];
    uint64_t upload_max, vobj_rays, vobj_paths;
    uint64_t landed_ns;       /* when the last frame that landed results drew */
    double gap_max_ms;        /* the longest time between two such frames */
    double gap_max_at_s;      /* when it ended, seconds since the window opened */
} walk;

/* Options, script, level and the first view. Returns -1 to go on, else an exit status. */
static int walk_load(walk *w, int argc, char **argv)
{
    int rc = parse(argc, argv, &w->o);
    if (rc >= 0) return rc;
    if (w->o.frames) {
        bool ok;
        if (w->o.script) {
            int err;
            char *text = core_read_file(w->o.script, NULL, &err);
            if (!text) {
                fprintf(stderr, "%s: cannot read script: %s\n", w->o.script, core_strerror(err));
                return APP_EXIT_FAIL;
            }
            ok = script_parse(&w->sc, text, w->o.script);
            core_free(text);
        } else {
            ok = script_parse(&w->sc, k_default_script, "(built-in script)");
        }
        if (!ok) return APP_EXIT_FAIL;
    }
    if (!(w->s = app_load_level(w->o.level))) return APP_EXIT_FAIL;
    if (!w->o.depth_given) w->o.set.depth = w->s->max_depth;
    scn_pose_init(&w->pose, w->s);
    if (w->o.camera) {
        const scn_camera *cam = scn_find_camera(w->s, w->o.camera);
        if (!cam) {
            fprintf(stderr, "mirage --camera: %s has no camera named \"%s\"\n", w->s->path, w->o.camera);
            return APP_EXIT_USAGE;
        }
        scn_camera_view(cam, 0, &w->view);
    } else {
        scn_spawn_view(w->s, &w->view);
    }
    return -1;
}

/* The window, the renderer, the regeneration workers and the player. Returns false with one line said. */
static bool walk_open(walk *w)
{
    char title[256];
    snprintf(title, sizeof title, "Mirage - %s", w->s->name);
    w->win = SDL_CreateWindow(title, SDL_WINDOWPOS_CENTERED, SDL_WINDOWPOS_CENTERED, (int)w->o.width,
                              (int)w->o.height,
                              SDL_WINDOW_VULKAN | SDL_WINDOW_RESIZABLE |
                                  (w->o.fullscreen ? SDL_WINDOW_FULLSCREEN_DESKTOP : 0));
    if (!w->win) {
        fprintf(stderr, "mirage walk: cannot open a window: %s\n", SDL_GetError());
        return false;
    }
    unsigned next = 0;
    const char *exts[16];
    if (!SDL_Vulkan_GetInstanceExtensions(w->win, &next, NULL) || next > 16 ||
        !SDL_Vulkan_GetInstanceExtensions(w->win, &next, exts)) {
        fprintf(stderr, "mirage walk: SDL cannot use Vulkan here: %s\n", SDL_GetError());
        return false;
    }
    if (rdr_system_create(&(rdr_init){ .validation = w->o.validation, .require_validation = w->o.validation,
                                       .instance_extensions = exts, .instance_extension_count = next,
                                       .window = true, .anisotropy = (uint32_t)w->o.anisotropy },
                          &w->sys))
        return false;
    if (rdr_world_create(w->sys, w->s, &w->world)) return false;
    // Virtual objects regenerate on worker threads; frames never wait for them.
    if (!(w->vsys = app_vobj_start(w->world, w->s,
                                   &(app_vobj_desc){ .threads = (uint32_t)w->o.threads,
                                                     .tolerance = (float)w->o.tolerance,
                                                     .frozen = w->o.freeze_vobj, .pace = w->o.pace,
                                                     .remote_only = w->o.threads_given && w->o.threads == 0 })))
        return false;
    // The workers connect in the background: frames go on with local
    // threads (or none, with --threads 0) until they are ready.
    if ((w->exit_status = app_cluster_start(w->vsys, w->s, &w->o.cluster, &w->cluster))) return false;
    int dw, dh;
    SDL_Vulkan_GetDrawableSize(w->win, &dw, &dh);
    if (rdr_window_create(w->sys, make_surface, w->win, (uint32_t)dw, (uint32_t)dh, w->o.vsync, &w->rw)) return false;
    char err[512];
    if (ray_world_create(w->s, 1, &w->rays, err, sizeof err)) {
        fprintf(stderr, "mirage walk: %s\n", err);
        return false;
    }
    ray_thread_init();
    app_player_spawn(&w->player, &w->view, w->rays);
    w->captured = SDL_SetRelativeMouseMode(SDL_TRUE) == 0;
    if (!w->captured) core_log(CORE_LOG_WARN, "walk", "cannot capture the mouse: %s", SDL_GetError());
    w->blocker = blocker_start();
    w->running = true;
    w->tap_release = SDL_SCANCODE_UNKNOWN;
    w->t_prev = w->t_begin = core_time_ns();
    return true;
}

static void walk_key(walk *w, SDL_Scancode key)
{
    rdr_settings *set = &w->o.set;
    switch (key) {
    case SDL_SCANCODE_ESCAPE:
        if (w->captured) {
            SDL_SetRelativeMouseMode(SDL_FALSE);
            w->captured = false;
        } else {
            w->running = false;
        }
        break;
    case SDL_SCANCODE_F1: w->overlay_on = !w->overlay_on; break;
    case SDL_SCANCODE_F12: w->want_shot = true; break;
    case SDL_SCANCODE_M: set->method = set->method == RDR_METHOD_FLAT ? RDR_METHOD_VOBJ : RDR_METHOD_FLAT; break;
    case SDL_SCANCODE_U: set->shading = set->shading == RDR_SHADING_LIT ? RDR_SHADING_UNLIT : RDR_SHADING_LIT; break;
    case SDL_SCANCODE_H: w->o.shadows = !w->o.shadows; break;
    case SDL_SCANCODE_LEFTBRACKET: if (set->depth > 0) set->depth--; break;
    case SDL_SCANCODE_RIGHTBRACKET: if (set->depth < SCN_MAX_DEPTH) set->depth++; break;
    default: break;
    }
}

/* This frame's input: scripted events first, then SDL's queue. */
static void walk_events(walk *w)
{
    const float mouse_deg = 0.15f;
    if (w->o.frames) script_feed(&w->sc, w->step, &w->tap_release, w->win);
    SDL_Event e;
    while (SDL_PollEvent(&e)) {
        switch (e.type) {
        case SDL_QUIT: w->running = false; break;
        case SDL_WINDOWEVENT:
            if (e.window.event == SDL_WINDOWEVENT_FOCUS_LOST) memset(w->held, 0, sizeof w->held);
            if (e.window.event == SDL_WINDOWEVENT_MINIMIZED) w->minimized = true;
            if (e.window.event == SDL_WINDOWEVENT_RESTORED || e.window.event == SDL_WINDOWEVENT_MAXIMIZED)
                w->minimized = false;
            if (e.window.event == SDL_WINDOWEVENT_SIZE_CHANGED) {
                int dw, dh;
                SDL_Vulkan_GetDrawableSize(w->win, &dw, &dh);
                rdr_window_resize(w->rw, (uint32_t)dw, (uint32_t)dh);
            }
            break;
        case SDL_MOUSEBUTTONDOWN:
            if (!w->captured) w->captured = SDL_SetRelativeMouseMode(SDL_TRUE) == 0;
            break;
        case SDL_MOUSEMOTION:
            if (w->captured || w->o.frames)
                app_player_look(&w->player, -(float)e.motion.xrel * mouse_deg, -(float)e.motion.yrel * mouse_deg);
            break;
        case SDL_KEYUP: w->held[e.key.keysym.scancode] = false; break;
        case SDL_KEYDOWN:
            w->held[e.key.keysym.scancode] = true;
            if (!e.key.repeat) walk_key(w, e.key.keysym.scancode);
            break;
        default: break;
        }
    }
}

/* Time, movement, movers and shadows for this frame. Returns false on failure. */
static bool walk_step(walk *w)
{
    uint64_t now = core_time_ns();
    double real_ms = (double)(now - w->t_prev) * 1e-6;
    w->dt = w->o.frames ? 1.0 / 60.0 : real_ms * 1e-3;
    w->t_prev = now;
    if (w->timed) {
        w->frame_ms = core_grow(w->frame_ms, sizeof *w->frame_ms, (size_t)w->frame_ms_count + 1, &w->frame_cap);
        w->frame_ms[w->frame_ms_count++] = real_ms;
        double fps = 1000.0 / fmax(real_ms, 1e-3);
        w->fps_smooth = w->fps_smooth ? w->fps_smooth * 0.9 + 0.1 * fps : fps;
    }
    w->t_game += w->dt;
    // Held keys come from the events themselves, so that scripted input
    // (pushed events) and a real keyboard take the same path.
    const bool *h = w->held;
    float fwd = (float)((int)h[SDL_SCANCODE_W] - (int)h[SDL_SCANCODE_S]);
    float right = (float)((int)h[SDL_SCANCODE_D] - (int)h[SDL_SCANCODE_A]);
    bool run = h[SDL_SCANCODE_LSHIFT] || h[SDL_SCANCODE_RSHIFT];
    scn_pose_at(&w->pose, w->s, w->t_game);
    ray_world_set_pose(w->rays, &w->pose);
    app_player_move(&w->player, w->rays, fwd, right, run, (float)w->dt);
    app_player_view(&w->player, (float)w->o.fov, &w->view);
    w->o.set.shadows = w->o.shadows && w->o.set.shading == RDR_SHADING_LIT;
    // Lit and shadow polygons are classified on a thread of their own,
    // started the first time shadows are wanted; until its first
    // classification lands the world is drawn unshadowed.
    if (w->o.set.shadows && !w->shadows && !(w->shadows = app_shadows_start(w->world, w->s, core_cpu_count(), true)))
        return false;
    if (w->o.set.shadows) app_shadows_update(w->shadows, &w->pose);
    return true;
}

#define OVERLAY_BASE_LINES 7
#define OVERLAY_WORKERS_SHOWN 8 /* --workers: one line each, then one for the rest */
#define OVERLAY_LINES (OVERLAY_BASE_LINES + OVERLAY_WORKERS_SHOWN + 2)
#define OVERLAY_LINE_CHARS 160
_Static_assert(OVERLAY_LINES <= RDR_OVERLAY_MAX_LINES, "the overlay's lines must fit rdr_overlay");

/* With --workers: a line with how many are ready and the share of tiles
 * traced here against theirs (counted over the run), then one per worker
 * (the first OVERLAY_WORKERS_SHOWN, then one line for the rest). The counts
 * are taken without waiting (a frame never waits on the network thread or
 * a worker thread): when their locks are held this instant, the last copy
 * is shown. Returns the lines written. */
static int overlay_workers(walk *w, char (*lines)[OVERLAY_LINE_CHARS])
{
    if (!w->cluster_st) w->cluster_st = core_calloc(64, sizeof *w->cluster_st);
    uint32_t got;
    if (net_client_stats_try(w->cluster, w->cluster_st, 64, &got)) w->cluster_n = CORE_MIN(got, 64u);
    vob_system_counts counts;
    if (vob_system_try_counts(w->vsys, &counts)) w->cluster_local = counts.local_tiles;
    const net_worker_stats *st = w->cluster_st;
    uint32_t n = w->cluster_n, ready = 0, rest_ready = 0;
    uint64_t remote = 0;
    int k = 1;
    for (uint32_t i = 0; i < n; i++) {
        const net_worker_stats *ws = &st[i];
        bool up = !strcmp(ws->state, "ready");
        ready += up;
        remote += ws->tiles;
        if (i >= OVERLAY_WORKERS_SHOWN) {
            rest_ready += up;
            continue;
        }
        char rtt[32] = "rtt -", index[40] = "index -";
        if (ws->rtt_ms > 0) snprintf(rtt, sizeof rtt, "rtt %.1f ms", ws->rtt_ms);
        // The performance index: the paper's T_i, else the time per ray while busy.
        double t = ws->t_per_ray_us > 0 ? ws->t_per_ray_us : ws->busy_rate > 0 ? 1e6 / ws->busy_rate : 0;
        if (t > 0) snprintf(index, sizeof index, "index %.1f us/ray", t);
        snprintf(lines[k++], OVERLAY_LINE_CHARS,
                 "  %s %s: %.0f rays/s, %s, %u in flight of %u, %s, %llu bad, %llu tiles", ws->address, ws->state,
                 ws->perf_index, index, ws->in_flight, ws->window, rtt, (unsigned long long)ws->bad_results,
                 (unsigned long long)ws->tiles);
    }
    if (n > OVERLAY_WORKERS_SHOWN)
        snprintf(lines[k++], OVERLAY_LINE_CHARS, "  and %u more (%u ready)", n - OVERLAY_WORKERS_SHOWN, rest_ready);
    uint64_t local = w->cluster_local, all_tiles = local + remote;
    snprintf(lines[0], OVERLAY_LINE_CHARS, "workers: %u of %u ready; tiles %.0f%% here (%llu), %.0f%% on workers (%llu)",
             ready, n, all_tiles ? 100.0 * (double)local / (double)all_tiles : 0.0, (unsigned long long)local,
             all_tiles ? 100.0 * (double)remote / (double)all_tiles : 0.0, (unsigned long long)remote);
    return k;
}

/* The F1 overlay's lines, from the last frame's counts. */
static void walk_overlay(walk *w, char lines[OVERLAY_LINES][OVERLAY_LINE_CHARS], rdr_overlay *ov)
{
    const rdr_stats *st = &w->st;
    const rdr_settings *set = &w->o.set;
    const int c = OVERLAY_LINE_CHARS;
    snprintf(lines[0], c, "%.1f fps   %.2f ms/frame   %ld frames waited (%.0f ms)", w->fps_smooth,
             w->fps_smooth > 0 ? 1000.0 / w->fps_smooth : 0.0, w->frames_waited, w->wait_ms);
    snprintf(lines[1], c, "portals %u drawn (%u views), depth %u of %d%s; pixels: planar %u, curved %u, glass %u",
             st->portals_visible, st->portal_nodes, st->depth_reached, set->depth, st->truncated ? ", cut" : "",
             st->portal_pixels_planar, st->portal_pixels_curved, st->portal_pixels_glass);
    snprintf(lines[2], c, "%s, %s, %llu triangles, textures trilinear x%.0f anisotropic",
             set->method == RDR_METHOD_FLAT ? "flat" : "vobj", set->shading == RDR_SHADING_UNLIT ? "unlit" : "lit",
             (unsigned long long)st->triangles_drawn, (double)st->anisotropy);
    snprintf(lines[3], c, "at %.2f %.2f %.2f  yaw %.0f", (double)w->player.feet[0], (double)w->player.feet[1],
             (double)w->player.feet[2], (double)w->player.yaw_deg);
    snprintf(lines[4], c, "virtual objects: %u windows%s, %u hidden, regeneration latency %u frames %.0f ms",
             st->vobj_windows, st->vobj_missing ? " (some pending)" : "", st->vobj_hidden, st->latency_frames,
             st->latency_ms);
    snprintf(lines[5], c, "  meshes: %u layers %llu vertices %llu triangles %.1f MB; landed %u: %llu casts %llu paths",
             st->vobj_layers, (unsigned long long)st->vobj_vertices, (unsigned long long)st->vobj_triangles,
             (double)st->vobj_bytes / 1e6, st->results, (unsigned long long)st->rays, (unsigned long long)st->paths);
    app_shadow_stats ss = { 0 };
    app_shadows_stats(w->shadows, &ss);
    if (!set->shadows) snprintf(lines[6], c, "shadows off");
    else if (!ss.classifications) snprintf(lines[6], c, "shadows: classifying...");
    else
        snprintf(lines[6], c, "shadows: %u pieces; last update %u triangles in %.0f ms%s", ss.triangles,
                 ss.reclassified, ss.total_ms, ss.pose_version != w->pose.version ? " (movers moved: updating)" : "");
    int count = OVERLAY_BASE_LINES;
    if (w->cluster) count += overlay_workers(w, lines + OVERLAY_BASE_LINES);
    *ov = (rdr_overlay){ .count = (uint32_t)count };
    for (int i = 0; i < count; i++) ov->lines[i] = lines[i];
}

/* Draws and presents one frame and keeps its counts; a window with no area
 * (or an out-of-date swapchain) draws nothing this step. Returns false on
 * failure. */
static bool walk_frame(walk *w)
{
    char lines[OVERLAY_LINES][OVERLAY_LINE_CHARS];
    rdr_overlay ov = { .count = 0 };
    w->timed = false;
    int err = rdr_window_prepare(w->rw); // a pending resize first: the screenshot takes its size
    if (err == CORE_EAGAIN) {
        w->frames_no_area++;
        return true;
    }
    if (err) return false;
    if (w->overlay_on) walk_overlay(w, lines, &ov);
    uint32_t ww, wh;
    rdr_window_size(w->rw, &ww, &wh);
    if (w->want_shot) w->shot = core_realloc(w->shot, (size_t)ww * wh * 4);
    rdr_stats *st = &w->st;
    if (w->blocker) {
        core_lock(&w->blocker->mtx);
        mtx_unlock(&w->blocker->mtx);
    }
    err = rdr_window_frame(w->rw, w->world, &w->view, &w->pose, &w->o.set, &ov, w->want_shot ? w->shot : NULL, st);
    if (err == CORE_EAGAIN) { // out of date: rebuilt next step, the screenshot with it
        w->frames_no_area++;
        return true;
    }
    if (err) return false;
    w->hidden_skips += st->vobj_hidden;
    w->lost += st->lost;
    w->upload_max = CORE_MAX(w->upload_max, st->upload_bytes);
    w->vobj_rays += st->rays;
    w->vobj_paths += st->paths;
    if (st->results) {
        // The longest wait between two frames that landed results: a tile
        // lost with a worker holds its request (and those behind it) up.
        uint64_t now = core_time_ns();
        if (w->landed) {
            double gap = (double)(now - w->landed_ns) * 1e-6;
            if (gap > w->gap_max_ms) {
                w->gap_max_ms = gap;
                w->gap_max_at_s = (double)(now - w->t_begin) * 1e-9;
            }
        }
        w->landed_ns = now;
        w->landed++;
        w->latency_sum_ms += st->latency_ms;
        w->latency_sum_frames += st->latency_frames;
        w->latency_max_ms = fmax(w->latency_max_ms, st->latency_ms);
        w->lat_ms = core_grow(w->lat_ms, sizeof *w->lat_ms, (size_t)w->landed, &w->lat_cap[0]);
        w->lat_frames = core_grow(w->lat_frames, sizeof *w->lat_frames, (size_t)w->landed, &w->lat_cap[1]);
        w->lat_ms[w->landed - 1] = st->latency_ms;
        w->lat_frames[w->landed - 1] = st->latency_frames;
    }
    if (w->want_shot) {
        save_screenshot(&w->o, w->shot, ww, wh, &w->shots);
        w->want_shot = false;
    }
    w->frame++;
    w->last_frame_step = w->step;
    w->timed = true;
    return true;
}

/* A step while minimised: nothing moves and nothing is drawn. A real
 * session sleeps until an event comes; a scripted one goes on at once. */
static void walk_pause(walk *w)
{
    w->frames_minimized++;
    w->timed = false;
    if (!w->o.frames) SDL_WaitEventTimeout(NULL, 100);
    w->t_prev = core_time_ns();
}

/* --stats: frame times and what regeneration did over the run. */
static bool walk_write_stats(walk *w)
{
    long n = w->frame_ms_count;
    double med = 0, p99 = 0, total_s = (double)(core_time_ns() - w->t_begin) * 1e-9;
    if (n > 0) {
        qsort(w->frame_ms, (size_t)n, sizeof *w->frame_ms, cmp_double);
        med = w->frame_ms[n / 2];
        p99 = w->frame_ms[(size_t)((double)(n - 1) * 0.99)];
    }
    uint32_t vm = 0, fw, fh;
    bool vl = rdr_system_validation(w->sys, &vm);
    app_shadow_stats ss = { 0 };
    app_shadows_stats(w->shadows, &ss);
    rdr_window_size(w->rw, &fw, &fh);
    cJSON *j = cJSON_CreateObject();
    core_json_count(j, "frames", (uint64_t)w->frame);
    core_json_count(j, "steps", (uint64_t)w->step);
    core_json_count(j, "frames_minimized", (uint64_t)w->frames_minimized);
    core_json_count(j, "frames_no_area", (uint64_t)w->frames_no_area);
    if (w->frame) core_json_count(j, "last_frame_step", (uint64_t)w->last_frame_step);
    else cJSON_AddNullToObject(j, "last_frame_step");
    core_json_real(j, "seconds", total_s, 3);
    core_json_real(j, "fps", med > 0 ? 1000.0 / med : 0.0, 2);
    core_json_real(j, "median_ms", med, 3);
    core_json_real(j, "p99_ms", p99, 3);
    core_json_count(j, "width", fw);
    core_json_count(j, "height", fh);
    cJSON *feet = cJSON_AddArrayToObject(j, "feet");
    for (int k = 0; k < 3; k++) cJSON_AddItemToArray(feet, cJSON_CreateNumber(round(w->player.feet[k] * 1e4) / 1e4));
    core_json_real(j, "yaw_deg", w->player.yaw_deg, 3);
    core_json_count(j, "screenshots", (uint64_t)w->shots);
    core_json_count(j, "portals_visible", w->st.portals_visible);
    core_json_count(j, "regen_threads", vob_system_threads(w->vsys));
    app_cluster_json(j, w->cluster, w->vsys);
    core_json_count(j, "regen_results", (uint64_t)w->landed);
    core_json_real(j, "regen_latency_ms", w->landed ? w->latency_sum_ms / (double)w->landed : 0.0, 3);
    core_json_real(j, "regen_latency_max_ms", w->latency_max_ms, 3);
    core_json_real(j, "vobj_gap_max_ms", w->gap_max_ms, 3);
    core_json_real(j, "vobj_gap_max_at_s", w->gap_max_at_s, 3);
    core_json_real(j, "regen_latency_frames", w->landed ? w->latency_sum_frames / (double)w->landed : 0.0, 3);
    if (w->landed) {
        qsort(w->lat_ms, (size_t)w->landed, sizeof *w->lat_ms, cmp_double);
        qsort(w->lat_frames, (size_t)w->landed, sizeof *w->lat_frames, cmp_double);
    }
    core_json_real(j, "regen_latency_ms_median", w->landed ? w->lat_ms[w->landed / 2] : 0.0, 3);
    core_json_real(j, "regen_latency_frames_median", w->landed ? w->lat_frames[w->landed / 2] : 0.0, 3);
    cJSON_AddBoolToObject(j, "vobj_frozen", w->o.freeze_vobj);
    core_json_count(j, "frames_waited", (uint64_t)w->frames_waited);
    core_json_real(j, "wait_ms", w->wait_ms, 3);
    core_json_count(j, "regen_hidden_skips", (uint64_t)w->hidden_skips);
    core_json_count(j, "regen_lost", (uint64_t)w->lost);
    core_json_count(j, "vobj_rays", w->vobj_rays);
    core_json_count(j, "vobj_paths", w->vobj_paths);
    core_json_count(j, "vobj_upload_max_bytes", w->upload_max);
    core_json_count(j, "shadow_classifications", ss.classifications);
    core_json_real(j, "shadow_ms", ss.total_ms, 3);
    cJSON_AddBoolToObject(j, "validation_layer", vl);
    core_json_count(j, "validation_messages", vm);
    cJSON_AddStringToObject(j, "device", rdr_system_device_name(w->sys));
    int err = core_json_write(w->o.stats, j);
    cJSON_Delete(j);
    return err == CORE_OK;
}

static void walk_close(walk *w)
{
    core_free(w->shot);
    core_free(w->frame_ms);
    core_free(w->lat_ms);
    core_free(w->lat_frames);
    blocker_stop(w->blocker);
    ray_world_destroy(w->rays);
    app_shadows_stop(w->shadows);
    rdr_window_destroy(w->rw);
    rdr_world_destroy(w->world);
    net_client_stop(w->cluster);
    core_free(w->cluster_st);
    vob_system_destroy(w->vsys);
}

int app_walk_main(int argc, char **argv)
{
    walk *w = core_calloc(1, sizeof *w);
    int rc = walk_load(w, argc, argv);
    if (rc >= 0) goto out;
    const char *display = getenv("DISPLAY"), *wayland = getenv("WAYLAND_DISPLAY");
    if ((!display || !*display) && (!wayland || !*wayland)) {
        rc = no_display(&w->o, w->s, &w->view, "neither DISPLAY nor WAYLAND_DISPLAY is set");
        goto out;
    }
    if (SDL_Init(SDL_INIT_VIDEO) != 0) {
        char why[256];
        snprintf(why, sizeof why, "SDL: %s", SDL_GetError());
        rc = no_display(&w->o, w->s, &w->view, why);
        goto out;
    }
    rc = APP_EXIT_FAIL;
    if (walk_open(w)) {
        bool ok = true;
        while (ok && w->running) {
            // A frame is its events, its step and its draw: a wait anywhere in
            // them makes it one of frames_waited.
            core_waits before = core_waits_get();
            walk_events(w);
            if (!w->running) break;
            if (w->minimized) walk_pause(w);
            else ok = walk_step(w) && walk_frame(w);
            core_waits after = core_waits_get();
            if (after.count > before.count) {
                w->frames_waited++;
                w->wait_ms += (double)(after.ns - before.ns) * 1e-6;
            }
            w->step++;
            if (w->o.frames && w->step >= w->o.frames) w->running = false;
        }
        if (ok) rc = APP_EXIT_OK;
        if (ok && w->o.stats && !walk_write_stats(w)) rc = APP_EXIT_FAIL;
    } else if (w->exit_status) {
        rc = w->exit_status;
    }
    walk_close(w);
    if (!app_validation_clean(w->sys)) rc = APP_EXIT_FAIL;
    rdr_system_destroy(w->sys);
    if (w->win) SDL_DestroyWindow(w->win);
    SDL_Quit();
out:
    core_free(w->sc.ev);
    scn_pose_deinit(&w->pose);
    scn_destroy(w->s);
    core_free(w);
    return rc;
}
