/* mirage walk: the first-person walkthrough window.
 *
 * The main loop: SDL events -> player movement (ray casts) -> movers posed at
 * the frame's time -> rdr_window_frame (which waits only on the fence of the
 * frame GPU_FRAMES back). A scripted mode (--frames N, --script FILE) feeds
 * the same event path with SDL events from a file and a fixed 1/60 s step,
 * so tests walk the real window under Xvfb.
 */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <SDL2/SDL.h>
#include <SDL2/SDL_vulkan.h>

#include "app.h"
#include "app_move.h"
#include "core.h"
#include "ray.h"

static const char k_walk_help[] =
    "usage: mirage [walk] [LEVEL] [options]\n"
    "\n"
    "Walk through LEVEL in first person (default: the level named in levels/default).\n"
    "\n"
    "Controls: W A S D move, mouse looks, Shift runs, Esc frees the mouse (again: quit),\n"
    "click to capture the mouse again, F1 overlay (fps, frame time, portals, depth),\n"
    "F12 screenshot (PNG), M toggles mirrors (vobj/flat), U toggles unlit, H toggles\n"
    "shadows, [ ] depth.\n"
    "\n"
    "  --size WxH           window size (default 1280x720)\n"
    "  --fullscreen         desktop fullscreen\n"
    "  --no-vsync           present without waiting for vertical blank\n"
    "  --depth N            mirror recursion depth (default: level's, else 3; 0..8)\n"
    "  --method vobj|flat   mirrors as portals (default) or as ordinary surfaces\n"
    "  --shading lit|unlit  lighting (default lit)\n"
    "  --shadows on|off     lit shadows (default on): lit and shadow polygons, classified\n"
    "                       again on a thread of their own whenever a mover moves\n"
    "  --vobj mirage|paper  placement for curved portals and glass (default mirage)\n"
    "  --threads N          virtual-object worker threads (default: all cores but one)\n"
    "  --fov DEG            vertical field of view (default 70)\n"
    "  --camera NAME        start at a level camera instead of the spawn\n"
    "  --frames N           scripted run: N frames at a fixed 1/60 s step, then exit\n"
    "  --script FILE        input for the scripted run (default: a short built-in walk)\n"
    "  --screenshot-dir DIR where F12 writes PNGs (default: the current directory)\n"
    "  --stats FILE.json    frame-time statistics at exit\n"
    "  --validation         enable the Vulkan validation layer (also MIRAGE_VALIDATION=1)\n"
    "  -h, --help           this text\n"
    "\n"
    "Script lines: FRAME key NAME down|up, FRAME tap NAME, FRAME mouse DX DY, FRAME quit\n"
    "(NAME as SDL names keys: W, Left Shift, F1, F12, Escape).\n";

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
    bool fullscreen, vsync, validation, depth_given, shadows;
    long frames, threads;
    double fov;
    rdr_settings set;
} walk_opts;

typedef struct script_event {
    long frame;
    enum { EV_KEY_DOWN, EV_KEY_UP, EV_TAP, EV_MOUSE, EV_QUIT } kind;
    SDL_Scancode key;
    int dx, dy;
} script_event;

typedef struct script {
    script_event *ev;
    uint32_t count, next;
    size_t cap;
} script;

static int parse(int argc, char **argv, walk_opts *o)
{
    *o = (walk_opts){ .width = 1280, .height = 720, .vsync = true, .fov = 70, .shadows = true,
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
            NEXT(); if (!app_parse_int(a, v, 1, 64, &o->threads)) return APP_EXIT_USAGE;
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
        } else if (!strcmp(verb, "quit")) {
            ev.kind = EV_QUIT;
        } else {
            fprintf(stderr, "%s:%d: unknown verb \"%s\" (key, tap, mouse, quit)\n", name, line, verb);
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

/* Feeds this frame's scripted input through SDL's own queue. */
static void script_feed(script *sc, long frame, SDL_Scancode *tap_release)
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
    if (rdr_system_create(&(rdr_init){ .validation = o->validation, .require_validation = o->validation }, &sys))
        goto done;
    if (rdr_world_create(sys, s, &world) || rdr_offscreen_create(sys, o->width, o->height, 1, &off)) goto done;
    if (!(vsys = app_vobj_start(world, s, (uint32_t)o->threads, 0, true))) goto done;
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

int app_walk_main(int argc, char **argv)
{
    walk_opts o;
    int rc = parse(argc, argv, &o);
    if (rc >= 0) return rc;
    script sc = { 0 };
    if (o.frames) {
        bool ok;
        if (o.script) {
            int err;
            char *text = core_read_file(o.script, NULL, &err);
            if (!text) {
                fprintf(stderr, "%s: cannot read script: %s\n", o.script, core_strerror(err));
                return APP_EXIT_FAIL;
            }
            ok = script_parse(&sc, text, o.script);
            core_free(text);
        } else {
            ok = script_parse(&sc, k_default_script, "(built-in script)");
        }
        if (!ok) {
            core_free(sc.ev);
            return APP_EXIT_FAIL;
        }
    }
    scn_scene *s = app_load_level(o.level);
    if (!s) {
        core_free(sc.ev);
        return APP_EXIT_FAIL;
    }
    if (!o.depth_given) o.set.depth = s->max_depth;
    scn_view view;
    if (o.camera) {
        const scn_camera *cam = scn_find_camera(s, o.camera);
        if (!cam) {
            fprintf(stderr, "mirage --camera: %s has no camera named \"%s\"\n", s->path, o.camera);
            scn_destroy(s);
            core_free(sc.ev);
            return APP_EXIT_USAGE;
        }
        scn_camera_view(cam, 0, &view);
    } else {
        scn_spawn_view(s, &view);
    }

    const char *display = getenv("DISPLAY"), *wayland = getenv("WAYLAND_DISPLAY");
    if ((!display || !*display) && (!wayland || !*wayland)) {
        rc = no_display(&o, s, &view, "neither DISPLAY nor WAYLAND_DISPLAY is set");
        scn_destroy(s);
        core_free(sc.ev);
        return rc;
    }
    if (SDL_Init(SDL_INIT_VIDEO) != 0) {
        char why[256];
        snprintf(why, sizeof why, "SDL: %s", SDL_GetError());
        rc = no_display(&o, s, &view, why);
        scn_destroy(s);
        core_free(sc.ev);
        return rc;
    }
    rc = APP_EXIT_FAIL;
    SDL_Window *win = NULL;
    rdr_system *sys = NULL;
    rdr_world *world = NULL;
    rdr_window *rw = NULL;
    ray_world *rays = NULL;
    vob_system *vsys = NULL;
    app_shadows *shadows = NULL;
    uint8_t *shot = NULL;
    double *frame_ms = NULL;
    scn_pose pose;
    scn_pose_init(&pose, s);

    char title[256];
    snprintf(title, sizeof title, "Mirage - %s", s->name);
    win = SDL_CreateWindow(title, SDL_WINDOWPOS_CENTERED, SDL_WINDOWPOS_CENTERED, (int)o.width, (int)o.height,
                           SDL_WINDOW_VULKAN | SDL_WINDOW_RESIZABLE |
                               (o.fullscreen ? SDL_WINDOW_FULLSCREEN_DESKTOP : 0));
    if (!win) {
        fprintf(stderr, "mirage walk: cannot open a window: %s\n", SDL_GetError());
        goto done;
    }
    unsigned next = 0;
    const char *exts[16];
    if (!SDL_Vulkan_GetInstanceExtensions(win, &next, NULL) || next > 16 ||
        !SDL_Vulkan_GetInstanceExtensions(win, &next, exts)) {
        fprintf(stderr, "mirage walk: SDL cannot use Vulkan here: %s\n", SDL_GetError());
        goto done;
    }
    if (rdr_system_create(&(rdr_init){ .validation = o.validation, .require_validation = o.validation,
                                       .instance_extensions = exts, .instance_extension_count = next,
                                       .window = true },
                          &sys))
        goto done;
    if (rdr_world_create(sys, s, &world)) goto done;
    // Virtual objects regenerate on worker threads; frames never wait for them.
    if (!(vsys = app_vobj_start(world, s, (uint32_t)o.threads, 0, false))) goto done;

    int dw, dh;
    SDL_Vulkan_GetDrawableSize(win, &dw, &dh);
    if (rdr_window_create(sys, make_surface, win, (uint32_t)dw, (uint32_t)dh, o.vsync, &rw)) goto done;
    char err[512];
    if (ray_world_create(s, 1, &rays, err, sizeof err)) {
        fprintf(stderr, "mirage walk: %s\n", err);
        goto done;
    }
    ray_thread_init();

    app_player player;
    app_player_spawn(&player, &view, rays);
    bool captured = SDL_SetRelativeMouseMode(SDL_TRUE) == 0;
    if (!captured) core_log(CORE_LOG_WARN, "walk", "cannot capture the mouse: %s", SDL_GetError());
    bool overlay_on = false, running = true, want_shot = false;
    static bool held[SDL_NUM_SCANCODES];
    long blocked_frames = 0, landed = 0, hidden_skips = 0;
    double latency_sum_ms = 0, latency_sum_frames = 0, latency_max_ms = 0;
    int shots = 0;
    long frame = 0;
    size_t frame_cap = 0;
    SDL_Scancode tap_release = SDL_SCANCODE_UNKNOWN;
    double t_game = 0, fps_smooth = 0;
    uint64_t t_prev = core_time_ns(), t_begin = t_prev;
    rdr_stats st = { 0 };
    const float mouse_deg = 0.15f;
    while (running) {
        if (o.frames) script_feed(&sc, frame, &tap_release);
        SDL_Event e;
        while (SDL_PollEvent(&e)) {
            switch (e.type) {
            case SDL_QUIT: running = false; break;
            case SDL_WINDOWEVENT:
                if (e.window.event == SDL_WINDOWEVENT_FOCUS_LOST) memset(held, 0, sizeof held);
                if (e.window.event == SDL_WINDOWEVENT_SIZE_CHANGED) {
                    SDL_Vulkan_GetDrawableSize(win, &dw, &dh);
                    rdr_window_resize(rw, (uint32_t)dw, (uint32_t)dh);
                }
                break;
            case SDL_MOUSEBUTTONDOWN:
                if (!captured) captured = SDL_SetRelativeMouseMode(SDL_TRUE) == 0;
                break;
            case SDL_MOUSEMOTION:
                if (captured || o.frames) app_player_look(&player, -(float)e.motion.xrel * mouse_deg,
                                                          -(float)e.motion.yrel * mouse_deg);
                break;
            case SDL_KEYUP:
                held[e.key.keysym.scancode] = false;
                break;
            case SDL_KEYDOWN:
                held[e.key.keysym.scancode] = true;
                if (e.key.repeat) break;
                switch (e.key.keysym.scancode) {
                case SDL_SCANCODE_ESCAPE:
                    if (captured) {
                        SDL_SetRelativeMouseMode(SDL_FALSE);
                        captured = false;
                    } else {
                        running = false;
                    }
                    break;
                case SDL_SCANCODE_F1: overlay_on = !overlay_on; break;
                case SDL_SCANCODE_F12: want_shot = true; break;
                case SDL_SCANCODE_M:
                    o.set.method = o.set.method == RDR_METHOD_FLAT ? RDR_METHOD_VOBJ : RDR_METHOD_FLAT;
                    break;
                case SDL_SCANCODE_U:
                    o.set.shading = o.set.shading == RDR_SHADING_LIT ? RDR_SHADING_UNLIT : RDR_SHADING_LIT;
                    break;
                case SDL_SCANCODE_H: o.shadows = !o.shadows; break;
                case SDL_SCANCODE_LEFTBRACKET: if (o.set.depth > 0) o.set.depth--; break;
                case SDL_SCANCODE_RIGHTBRACKET: if (o.set.depth < SCN_MAX_DEPTH) o.set.depth++; break;
                default: break;
                }
                break;
            default: break;
            }
        }
        if (!running) break;

        uint64_t now = core_time_ns();
        double dt = o.frames ? 1.0 / 60.0 : (double)(now - t_prev) * 1e-9;
        double real_ms = (double)(now - t_prev) * 1e-6;
        t_prev = now;
        if (frame > 0) {
            frame_ms = core_grow(frame_ms, sizeof *frame_ms, (size_t)frame, &frame_cap);
            frame_ms[frame - 1] = real_ms;
            fps_smooth = fps_smooth ? fps_smooth * 0.9 + 0.1 * (1000.0 / fmax(real_ms, 1e-3)) : 1000.0 / fmax(real_ms, 1e-3);
        }
        t_game += dt;

        // Held keys come from the events themselves, so that scripted input
        // (pushed events) and a real keyboard take the same path.
        float fwd = (float)((int)held[SDL_SCANCODE_W] - (int)held[SDL_SCANCODE_S]);
        float right = (float)((int)held[SDL_SCANCODE_D] - (int)held[SDL_SCANCODE_A]);
        bool run = held[SDL_SCANCODE_LSHIFT] || held[SDL_SCANCODE_RSHIFT];
        scn_pose_at(&pose, s, t_game);
        ray_world_set_pose(rays, &pose);
        app_player_move(&player, rays, fwd, right, run, (float)dt);
        app_player_view(&player, (float)o.fov, &view);

        o.set.shadows = o.shadows && o.set.shading == RDR_SHADING_LIT;
        // Lit and shadow polygons are classified on a thread of their own,
        // started the first time shadows are wanted; until its first
        // classification lands the world is drawn unshadowed.
        if (o.set.shadows && !shadows && !(shadows = app_shadows_start(world, s, core_cpu_count(), true))) goto done;
        if (o.set.shadows) app_shadows_update(shadows, &pose);
        char l0[96], l1[96], l2[96], l3[96], l4[128], l5[128];
        rdr_overlay ov = { .count = 0 };
        if (overlay_on) {
            snprintf(l0, sizeof l0, "%.1f fps   %.2f ms/frame", fps_smooth, fps_smooth > 0 ? 1000.0 / fps_smooth : 0.0);
            snprintf(l1, sizeof l1, "portals %u drawn (%u views), depth %u of %d%s", st.portals_visible,
                     st.portal_nodes, st.depth_reached, o.set.depth, st.truncated ? ", cut" : "");
            snprintf(l2, sizeof l2, "%s, %s, %llu triangles", o.set.method == RDR_METHOD_FLAT ? "flat" : "vobj",
                     o.set.shading == RDR_SHADING_UNLIT ? "unlit" : "lit", (unsigned long long)st.triangles_drawn);
            snprintf(l3, sizeof l3, "at %.2f %.2f %.2f  yaw %.0f", (double)player.feet[0], (double)player.feet[1],
                     (double)player.feet[2], (double)player.yaw_deg);
            snprintf(l4, sizeof l4, "virtual objects: %u windows%s, %u hidden, regeneration latency %u frames %.0f ms",
                     st.vobj_windows, st.vobj_missing ? " (some pending)" : "", st.vobj_hidden, st.latency_frames,
                     st.latency_ms);
            app_shadow_stats ss = { 0 };
            app_shadows_stats(shadows, &ss);
            if (!o.set.shadows) snprintf(l5, sizeof l5, "shadows off");
            else if (!ss.classifications) snprintf(l5, sizeof l5, "shadows: classifying...");
            else
                snprintf(l5, sizeof l5, "shadows: %u pieces; last update %u triangles in %.0f ms%s", ss.triangles,
                         ss.reclassified, ss.total_ms, ss.pose_version != pose.version ? " (movers moved: updating)" : "");
            ov = (rdr_overlay){ .lines = { l0, l1, l2, l3, l4, l5 }, .count = 6 };
        }
        uint32_t ww, wh;
        rdr_window_size(rw, &ww, &wh);
        if (want_shot) shot = core_realloc(shot, (size_t)ww * wh * 4);
        if (rdr_window_frame(rw, world, &view, &pose, &o.set, &ov, want_shot ? shot : NULL, &st)) goto done;
        if (st.waited) blocked_frames++;
        hidden_skips += st.vobj_hidden;
        if (st.results) {
            landed++;
            latency_sum_ms += st.latency_ms;
            latency_sum_frames += st.latency_frames;
            if (st.latency_ms > latency_max_ms) latency_max_ms = st.latency_ms;
        }
        if (want_shot) {
            save_screenshot(&o, shot, ww, wh, &shots);
            want_shot = false;
        }
        frame++;
        if (o.frames && frame >= o.frames) running = false;
    }
    rc = APP_EXIT_OK;
    if (o.stats) {
        FILE *f = fopen(o.stats, "w");
        long n = frame > 1 ? frame - 1 : 0;
        double med = 0, p99 = 0, total_s = (double)(core_time_ns() - t_begin) * 1e-9;
        if (n > 0) {
            qsort(frame_ms, (size_t)n, sizeof *frame_ms, cmp_double);
            med = frame_ms[n / 2];
            p99 = frame_ms[(size_t)((double)(n - 1) * 0.99)];
        }
        uint32_t vm = 0, fw, fh;
        bool vl = rdr_system_validation(sys, &vm);
        app_shadow_stats shadow_st = { 0 };
        app_shadows_stats(shadows, &shadow_st);
        rdr_window_size(rw, &fw, &fh);
        if (f) {
            fprintf(f,
                    "{\n  \"frames\": %ld,\n  \"seconds\": %.3f,\n  \"fps\": %.2f,\n  \"median_ms\": %.3f,\n"
                    "  \"p99_ms\": %.3f,\n  \"width\": %u,\n  \"height\": %u,\n  \"feet\": [%.4f, %.4f, %.4f],\n"
                    "  \"yaw_deg\": %.3f,\n  \"screenshots\": %d,\n  \"portals_visible\": %u,\n"
                    "  \"regen_threads\": %u,\n  \"regen_results\": %ld,\n  \"regen_latency_ms\": %.3f,\n"
                    "  \"regen_latency_max_ms\": %.3f,\n  \"regen_latency_frames\": %.3f,\n"
                    "  \"frames_blocked_on_regen\": %ld,\n  \"regen_hidden_skips\": %ld,\n"
                    "  \"shadow_classifications\": %u,\n  \"shadow_ms\": %.3f,\n"
                    "  \"validation_layer\": %s,\n  \"validation_messages\": %u,\n  \"device\": \"%s\"\n}\n",
                    frame, total_s, med > 0 ? 1000.0 / med : 0.0, med, p99, fw, fh,
                    (double)player.feet[0], (double)player.feet[1], (double)player.feet[2],
                    (double)player.yaw_deg, shots, st.portals_visible, vob_system_threads(vsys), landed,
                    landed ? latency_sum_ms / (double)landed : 0.0, latency_max_ms,
                    landed ? latency_sum_frames / (double)landed : 0.0, blocked_frames, hidden_skips,
                    shadow_st.classifications, shadow_st.total_ms, vl ? "true" : "false", vm,
                    rdr_system_device_name(sys));
            fclose(f);
        } else {
            fprintf(stderr, "%s: cannot write stats: %s\n", o.stats, strerror(errno ? errno : EIO));
            rc = APP_EXIT_FAIL;
        }
    }
done:
    core_free(shot);
    core_free(frame_ms);
    core_free(sc.ev);
    ray_world_destroy(rays);
    app_shadows_stop(shadows);
    rdr_window_destroy(rw);
    rdr_world_destroy(world);
    vob_system_destroy(vsys);
    if (!app_validation_clean(sys)) rc = APP_EXIT_FAIL;
    rdr_system_destroy(sys);
    if (win) SDL_DestroyWindow(win);
    SDL_Quit();
    scn_pose_deinit(&pose);
    scn_destroy(s);
    return rc;
}
