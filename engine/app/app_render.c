/* mirage render: one frame (or a camera path) headless, as PNG. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "app.h"
#include "core.h"
#include "core_json.h"
#include "core_math.h"
#include "net.h"
#include "trc.h"

static const char k_render_help[] =
    "usage: mirage render LEVEL [options] -o OUT.png\n"
    "\n"
    "Renders LEVEL headless (offscreen Vulkan; lavapipe when there is no GPU).\n"
    "\n"
    "  -o, --output FILE       the PNG to write; with --frames a printf pattern (out_%04d.png)\n"
    "  --camera NAME           a camera named in the level (default: the spawn view)\n"
    "  --eye X,Y,Z --at X,Y,Z [--up X,Y,Z]  an explicit camera (up defaults to 0,1,0)\n"
    "  --fov DEG               full vertical field of view (default: camera's, else 60)\n"
    "  --size WxH              image size (default 1280x720)\n"
    "  --method vobj|flat|raytrace\n"
    "                          vobj: mirrors through stencil portals (default);\n"
    "                          flat: mirrors and glass as ordinary surfaces;\n"
    "                          raytrace: the Embree reference, same shading model\n"
    "                          (envmap is not in this build yet)\n"
    "  --vobj mirage|paper     placement for curved portals and glass: Mirage's ray grid\n"
    "                          (default) or the paper's nearest-vertex snapping\n"
    "  --spacing N             pixels between a virtual object's lattice rays (default 2: no\n"
    "                          object 2 pixels wide falls between them)\n"
    "  --tolerance PX          screen error a virtual object's cell may show, in pixels\n"
    "                          (default 0: the fixed lattice, no merging; 0.5: merge cells\n"
    "                          within half a pixel, refine where the error asks)\n"
    "  --shading lit|unlit     lit: Blinn-Phong, sRGB output (default); unlit: Kd x texel, raw\n"
    "  --shadows on|off        lit shadows (default on): the raster splits polygons along\n"
    "                          shadow edges and classifies them from each light (virtual\n"
    "                          objects: the same pieces' lights at their hits); raytrace:\n"
    "                          shadow rays\n"
    "  --depth N               maximum specular events along a path (default: level's, else 3; 0..8)\n"
    "  --aa N                  N x N supersampling (default 1)\n"
    "  --time SECONDS          pose of moving objects at that time (default 0)\n"
    "  --frames N --fps F      N frames along the camera's path from --time on, movers animated\n"
    "  --stats FILE.json       timings and counts of the (last) frame\n"
    "  --mask FILE.png         raytrace only: where the centre ray first meets a portal\n"
    "                          (85 planar mirror, 170 curved mirror, 255 glass)\n"
    "  --float FILE.pfm        the frame before its rounding to 8 bits (PFM, for comparisons)\n"
    "  --threads N             tracing threads (raytrace: default all cores; virtual objects:\n"
    "                          default all but one; with --workers, 0 = local threads only\n"
    "                          while no worker is connected)\n"
    "  --workers HOST:PORT,... also trace virtual-object tiles on these mirage-worker daemons\n"
    "                          (render waits up to 5 s for them to be ready)\n"
    "  --key-file FILE         the workers' pre-shared key (64 hex digits, mode 0600)\n"
    "  --scheduler mirage|paper how tiles go to workers (default mirage; paper: PAPER.md §2)\n"
    "  --anisotropy N          anisotropic texture filtering, 1..16 (default: the device's most;\n"
    "                          1 is cheaper on a CPU rasteriser such as lavapipe)\n"
    "  --validation            enable the Vulkan validation layer (also MIRAGE_VALIDATION=1)\n"
    "  -h, --help              this text\n";

typedef struct render_opts {
    const char *level, *out, *camera, *stats;
    app_cluster_opts cluster;
    float eye[3], at[3], up[3];
    bool has_eye, has_at, has_up;
    double fov;
    uint32_t width, height;
    rdr_settings set;
    bool depth_given, raytrace, shadows;
    const char *mask, *pfm;
    long aa, frames, threads, spacing, anisotropy;
    bool threads_given;
    double tolerance;
    double fps, time;
    bool validation;
} render_opts;

/* Returns -1 to go on, else an exit status. */
static int parse(int argc, char **argv, render_opts *o)
{
    *o = (render_opts){ .width = 1280, .height = 720, .aa = 1, .frames = 0, .fps = 30, .spacing = 2,
                        .tolerance = VOB_DEFAULT_TOLERANCE,
                        .set = { .method = RDR_METHOD_VOBJ, .shading = RDR_SHADING_LIT, .depth = 3 },
                        .shadows = true };
    o->validation = app_validation_wanted();
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v;
        long l;
        double d;
#define NEXT() do { if (!(v = app_next_arg(argc, argv, &i))) return APP_EXIT_USAGE; } while (0)
        if (!strcmp(a, "-h") || !strcmp(a, "--help")) {
            fputs(k_render_help, stdout);
            return APP_EXIT_OK;
        } else if (!strcmp(a, "-o") || !strcmp(a, "--output")) {
            NEXT(); o->out = v;
        } else if (!strcmp(a, "--camera")) {
            NEXT(); o->camera = v;
        } else if (!strcmp(a, "--eye")) {
            NEXT(); if (!app_parse_vec3(a, v, o->eye)) return APP_EXIT_USAGE; o->has_eye = true;
        } else if (!strcmp(a, "--at")) {
            NEXT(); if (!app_parse_vec3(a, v, o->at)) return APP_EXIT_USAGE; o->has_at = true;
        } else if (!strcmp(a, "--up")) {
            NEXT(); if (!app_parse_vec3(a, v, o->up)) return APP_EXIT_USAGE; o->has_up = true;
        } else if (!strcmp(a, "--fov")) {
            NEXT(); if (!app_parse_float(a, v, 1, 179, &o->fov)) return APP_EXIT_USAGE;
        } else if (!strcmp(a, "--size")) {
            NEXT(); if (!app_parse_size(a, v, &o->width, &o->height)) return APP_EXIT_USAGE;
        } else if (!strcmp(a, "--method")) {
            NEXT(); if (!app_parse_method(a, v, &o->set.method, &o->raytrace)) return APP_EXIT_USAGE;
        } else if (!strcmp(a, "--vobj")) {
            NEXT();
            if (!strcmp(v, "paper")) {
                o->set.vobj = VOB_PAPER;
            } else if (!strcmp(v, "mirage")) {
                o->set.vobj = VOB_MIRAGE;
            } else {
                fprintf(stderr, "mirage --vobj: unknown placement \"%s\" (mirage, paper)\n", v);
                return APP_EXIT_USAGE;
            }
        } else if (!strcmp(a, "--spacing")) {
            NEXT(); if (!app_parse_int(a, v, 1, 64, &o->spacing)) return APP_EXIT_USAGE;
        } else if (!strcmp(a, "--tolerance")) {
            NEXT(); if (!app_parse_float(a, v, 0, VOB_MAX_TOLERANCE, &o->tolerance)) return APP_EXIT_USAGE;
        } else if (!strcmp(a, "--shading")) {
            NEXT(); if (!app_parse_shading(a, v, &o->set.shading)) return APP_EXIT_USAGE;
        } else if (!strcmp(a, "--shadows")) {
            NEXT(); if (!app_parse_on_off(a, v, &o->shadows)) return APP_EXIT_USAGE;
        } else if (!strcmp(a, "--mask")) {
            NEXT(); o->mask = v;
        } else if (!strcmp(a, "--float")) {
            NEXT(); o->pfm = v;
        } else if (!strcmp(a, "--threads")) {
            NEXT(); if (!app_parse_int(a, v, 0, 64, &o->threads)) return APP_EXIT_USAGE;
            o->threads_given = true;
        } else if (!strcmp(a, "--anisotropy")) {
            NEXT(); if (!app_parse_int(a, v, 1, 16, &o->anisotropy)) return APP_EXIT_USAGE;
        } else if (!strcmp(a, "--depth")) {
            NEXT(); if (!app_parse_int(a, v, 0, SCN_MAX_DEPTH, &l)) return APP_EXIT_USAGE;
            o->set.depth = (int)l; o->depth_given = true;
        } else if (!strcmp(a, "--aa")) {
            NEXT(); if (!app_parse_int(a, v, 1, 8, &o->aa)) return APP_EXIT_USAGE;
        } else if (!strcmp(a, "--time")) {
            NEXT(); if (!app_parse_float(a, v, 0, 1e7, &o->time)) return APP_EXIT_USAGE;
        } else if (!strcmp(a, "--frames")) {
            NEXT(); if (!app_parse_int(a, v, 1, 1000000, &o->frames)) return APP_EXIT_USAGE;
        } else if (!strcmp(a, "--fps")) {
            NEXT(); if (!app_parse_float(a, v, 0.001, 1000, &d)) return APP_EXIT_USAGE; o->fps = d;
        } else if (!strcmp(a, "--stats")) {
            NEXT(); o->stats = v;
        } else if (!strcmp(a, "--validation")) {
            o->validation = true;
        } else if (app_cluster_is_option(a)) {
            NEXT(); app_cluster_set(&o->cluster, a, v);
        } else if (a[0] == '-' && a[1] != '\0') {
            fprintf(stderr, "mirage render: unknown option %s (see mirage render --help)\n", a);
            return APP_EXIT_USAGE;
        } else if (!o->level) {
            o->level = a;
        } else {
            fprintf(stderr, "mirage render: unexpected argument \"%s\"\n", a);
            return APP_EXIT_USAGE;
        }
#undef NEXT
    }
    if (!o->level) {
        fprintf(stderr, "mirage render: no LEVEL given (see mirage render --help)\n");
        return APP_EXIT_USAGE;
    }
    if (!o->out) {
        fprintf(stderr, "mirage render: no -o OUT.png given\n");
        return APP_EXIT_USAGE;
    }
    if (!app_cluster_check(&o->cluster, o->threads_given && o->threads == 0)) return APP_EXIT_USAGE;
    if (o->cluster.workers && (o->raytrace || o->set.method != RDR_METHOD_VOBJ)) {
        fprintf(stderr, "mirage --workers: only with --method vobj (workers trace virtual objects)\n");
        return APP_EXIT_USAGE;
    }
    if (o->has_eye != o->has_at) {
        fprintf(stderr, "mirage %s: --eye and --at go together\n", o->has_eye ? "--eye" : "--at");
        return APP_EXIT_USAGE;
    }
    if (o->has_up && !o->has_eye) {
        fprintf(stderr, "mirage --up: goes with --eye and --at\n");
        return APP_EXIT_USAGE;
    }
    if (o->camera && o->has_eye) {
        fprintf(stderr, "mirage --camera: give either --camera or --eye/--at\n");
        return APP_EXIT_USAGE;
    }
    if (o->has_eye) {
        // gluLookAt needs a direction, and an up that is not along it.
        vec3 dir, up = { 0, 1, 0 };
        glm_vec3_sub(o->at, o->eye, dir);
        if (o->has_up) glm_vec3_copy(o->up, up);
        if (glm_vec3_eqv(o->eye, o->at)) {
            fprintf(stderr, "mirage --eye, --at: the same point, so no view direction\n");
            return APP_EXIT_USAGE;
        }
        if (o->has_up && glm_vec3_norm(up) == 0.0f) {
            fprintf(stderr, "mirage --up: must not be zero\n");
            return APP_EXIT_USAGE;
        }
        if (core_vec3_nearly_parallel(dir, up)) {
            if (o->has_up)
                fprintf(stderr, "mirage --up: parallel to the view direction from --eye to --at\n");
            else
                fprintf(stderr, "mirage --eye, --at: the view is along the default up 0,1,0 (give --up)\n");
            return APP_EXIT_USAGE;
        }
    }
    if (o->frames > 0 && !app_check_frame_pattern("-o", o->out)) return APP_EXIT_USAGE;
    o->set.shadows = o->shadows && o->set.shading == RDR_SHADING_LIT;
    if (o->mask && !o->raytrace) {
        fprintf(stderr, "mirage --mask: goes with --method raytrace\n");
        return APP_EXIT_USAGE;
    }
    if (o->mask && o->frames > 0 && !app_check_frame_pattern("--mask", o->mask)) return APP_EXIT_USAGE;
    if (o->pfm && o->frames > 0 && !app_check_frame_pattern("--float", o->pfm)) return APP_EXIT_USAGE;
    return -1;
}

/* The --stats document of the (last) frame: what it drew and did. */
static bool write_stats(const char *path, const render_opts *o, const rdr_stats *st, const app_shadows *shadows,
                        net_client *cluster, vob_system *vsys,
                        const trc_image_stats *ts, double total_ms, bool validation, uint32_t vmsgs,
                        const char *device)
{
    cJSON *j = cJSON_CreateObject();
    bool vobj = !o->raytrace && o->set.method == RDR_METHOD_VOBJ;
    cJSON_AddStringToObject(j, "method", o->raytrace ? "raytrace" : o->set.method == RDR_METHOD_FLAT ? "flat" : "vobj");
    cJSON_AddStringToObject(j, "shading", o->set.shading == RDR_SHADING_UNLIT ? "unlit" : "lit");
    core_json_count(j, "width", o->width);
    core_json_count(j, "height", o->height);
    cJSON_AddNumberToObject(j, "depth", o->set.depth);
    core_json_count(j, "aa", (uint64_t)o->aa);
    if (o->raytrace) {
        core_json_count(j, "rays", ts->rays);
        if (o->mask) { // by the mask's classes: what each kind of window costs the reference
            static const char *const kind[4] = { "none", "planar", "curved", "glass" };
            char key[64];
            for (int k = 1; k < 4; k++) {
                snprintf(key, sizeof key, "portal_pixels_%s", kind[k]);
                core_json_count(j, key, ts->class_pixels[k]);
                snprintf(key, sizeof key, "rays_%s", kind[k]);
                core_json_count(j, key, ts->class_rays[k]);
            }
            core_json_count(j, "portal_pixels", ts->class_pixels[1] + ts->class_pixels[2] + ts->class_pixels[3]);
        }
    } else {
        core_json_count(j, "portals_visible", st->portals_visible);
        core_json_count(j, "portal_nodes", st->portal_nodes);
        core_json_count(j, "portal_pixels", st->portal_pixels);
        core_json_count(j, "portal_pixels_planar", st->portal_pixels_planar);
        core_json_count(j, "portal_pixels_curved", st->portal_pixels_curved);
        core_json_count(j, "portal_pixels_glass", st->portal_pixels_glass);
        core_json_count(j, "rays", st->rays);
        core_json_count(j, "virtual_vertices", st->virtual_vertices);
        core_json_count(j, "triangles_drawn", st->triangles_drawn);
        core_json_count(j, "draws", st->draws);
        core_json_count(j, "chunks_drawn", st->chunks_drawn);
        core_json_count(j, "chunks_culled", st->chunks_culled);
        core_json_count(j, "depth_reached", st->depth_reached);
        cJSON_AddBoolToObject(j, "truncated", st->truncated);
        core_json_count(j, "world_triangles", st->world_triangles);
    }
    if (vobj) {
        cJSON_AddStringToObject(j, "vobj", o->set.vobj == VOB_PAPER ? "paper" : "mirage");
        core_json_count(j, "vobj_windows", st->vobj_windows);
        core_json_real(j, "vobj_tolerance_px", o->tolerance, 3);
        core_json_count(j, "vobj_leaves", st->leaves);
        cJSON_AddBoolToObject(j, "vobj_shadow_pieces", st->shadow_pieces_results > 0 &&
                                                           st->shadow_pieces_results == st->results);
        core_json_count(j, "vobj_rays", st->rays);
        core_json_count(j, "vobj_paths", st->paths);
        core_json_count(j, "vobj_vertices", st->vobj_vertices);
        core_json_count(j, "vobj_triangles", st->vobj_triangles);
        core_json_count(j, "vobj_bytes", st->vobj_bytes);
        core_json_count(j, "vobj_layers", st->vobj_layers);
        core_json_count(j, "vobj_upload_bytes", st->upload_bytes);
        core_json_count(j, "cells", st->cells);
        core_json_count(j, "torn_cells", st->torn_cells);
        core_json_count(j, "refined_cells", st->refined_cells);
        core_json_count(j, "coarsened_cells", st->coarsened_cells);
    }
    if (vobj) app_cluster_json(j, cluster, vsys);
    if (!o->raytrace) {
        core_json_real(j, "anisotropy", st->anisotropy, 0);
        core_json_real(j, "regen_ms", st->regen_ms, 3);
        core_json_real(j, "record_ms", st->record_ms, 3);
    }
    core_json_real(j, "draw_ms", st->gpu_ms, 3);
    core_json_real(j, "total_ms", total_ms, 3);
    cJSON_AddBoolToObject(j, "validation_layer", validation);
    core_json_count(j, "validation_messages", vmsgs);
    cJSON_AddStringToObject(j, "device", device);
    bool shadowed = o->raytrace ? o->shadows && o->set.shading == RDR_SHADING_LIT : st->shadowed;
    cJSON_AddBoolToObject(j, "shadows", shadowed);
    app_shadow_stats ss = { 0 };
    if (app_shadows_stats(shadows, &ss)) {
        core_json_count(j, "shadow_triangles", ss.triangles);
        core_json_count(j, "shadow_split", ss.split);
        core_json_count(j, "shadow_capped", ss.capped);
        core_json_count(j, "shadow_rays", ss.rays);
        core_json_real(j, "shadow_ms", ss.total_ms, 3);
    }
    int err = core_json_write(path, j);
    cJSON_Delete(j);
    return err == CORE_OK;
}

int app_render_main(int argc, char **argv)
{
    uint64_t t_start = core_time_ns();
    render_opts o;
    int rc = parse(argc, argv, &o);
    if (rc >= 0) return rc;
    if (!app_output_writable(o.out, "PNG") || (o.stats && !app_output_writable(o.stats, "stats")) ||
        (o.pfm && !app_output_writable(o.pfm, "PFM")) || (o.mask && !app_output_writable(o.mask, "PNG")))
        return APP_EXIT_FAIL;
    scn_scene *s = app_load_level(o.level);
    if (!s) return APP_EXIT_FAIL;
    if (!o.depth_given) o.set.depth = s->max_depth;

    const scn_camera *cam = NULL;
    if (o.camera) {
        cam = scn_find_camera(s, o.camera);
        if (!cam) {
            fprintf(stderr, "mirage --camera: %s has no camera named \"%s\"\n", s->path, o.camera);
            scn_destroy(s);
            return APP_EXIT_USAGE;
        }
    }
    rdr_system *sys = NULL;
    rdr_world *world = NULL;
    rdr_offscreen *off = NULL;
    ray_world *rays = NULL;
    vob_system *vsys = NULL;
    net_client *cluster = NULL;
    app_shadows *shadows = NULL;
    uint8_t *rgba = NULL, *mask = NULL;
    float *frgb = NULL;
    scn_pose pose;
    scn_pose_init(&pose, s);
    rc = APP_EXIT_FAIL;
    if (o.raytrace) {
        char err[512];
        if (ray_world_create(s, 0, &rays, err, sizeof err)) {
            fprintf(stderr, "%s: %s\n", s->path, err);
            goto done;
        }
        if (o.mask) mask = core_malloc((size_t)o.width * o.height);
    } else {
        if (rdr_system_create(&(rdr_init){ .validation = o.validation, .require_validation = o.validation,
                                           .anisotropy = (uint32_t)o.anisotropy },
                              &sys))
            goto done;
        if (rdr_world_create(sys, s, &world)) goto done;
        if (rdr_offscreen_create(sys, o.width, o.height, (uint32_t)o.aa, &off)) goto done;
        // Supersampled frames trace their virtual objects at the same density per output pixel.
        vsys = app_vobj_start(world, s,
                              &(app_vobj_desc){ .threads = (uint32_t)o.threads,
                                                .spacing = (uint32_t)(o.spacing * o.aa),
                                                .tolerance = (float)(o.tolerance * o.aa),
                                                .sync = true, .remote_only = o.threads_given && o.threads == 0 });
        if (!vsys) goto done;
        int crc = app_cluster_start(vsys, s, &o.cluster, &cluster);
        if (crc) {
            rc = crc;
            goto done;
        }
        // Before the first frame: the workers' handshakes and the level's
        // transfer (the frames themselves never wait on the network).
        // Under ThreadSanitizer a worker loads a level about ten times
        // slower: four at once on two cores took 4 to 7 s (build-tsan/'s
        // net test, whose every worker must do tiles).
#if MIRAGE_TSAN
        if (cluster) net_client_wait(cluster, 20000);
#else
        if (cluster) net_client_wait(cluster, 5000);
#endif
        if (o.set.shadows) {
            shadows = app_shadows_start(world, s, (uint32_t)(o.threads > 0 ? o.threads : core_cpu_count()), false);
            if (!shadows) goto done;
        }
    }
    rgba = core_malloc((size_t)o.width * o.height * 4);
    if (o.pfm) frgb = core_malloc((size_t)o.width * o.height * 3 * sizeof(float));

    long frames = o.frames > 0 ? o.frames : 1;
    core_progress prog;
    core_progress_begin(&prog, o.raytrace ? "trace" : "render", (uint64_t)frames);
    rdr_stats st = { 0 };
    trc_image_stats ts = { 0 };
    bool ok = true;
    for (long f = 0; f < frames && ok; f++) {
        double t = o.time + (o.frames > 0 ? (double)f / o.fps : 0.0);
        scn_view view;
        if (cam) {
            scn_camera_view(cam, t, &view);
        } else if (o.has_eye) {
            memcpy(view.eye, o.eye, sizeof view.eye);
            memcpy(view.at, o.at, sizeof view.at);
            memcpy(view.up, o.has_up ? o.up : (float[3]){ 0, 1, 0 }, sizeof view.up);
            view.fov_deg = 60;
        } else {
            scn_spawn_view(s, &view);
        }
        if (o.fov > 0) view.fov_deg = (float)o.fov;
        scn_pose_at(&pose, s, t);
        if (o.raytrace) {
            ray_world_set_pose(rays, &pose);
            trc_ctx tc = { .scene = s, .rays = rays, .pose = &pose, .lit = o.set.shading == RDR_SHADING_LIT,
                           .shadows = o.shadows, .max_depth = o.set.depth };
            trc_render(&tc, &view,
                       &(trc_image_desc){ .width = o.width, .height = o.height, .aa = (uint32_t)o.aa,
                                          .threads = (uint32_t)o.threads, .rgba = rgba, .rgb = frgb,
                                          .portal_mask = mask },
                       &ts);
            st.gpu_ms = ts.ms;
        } else if (app_shadows_update(shadows, &pose), rdr_offscreen_render(off, world, &view, &pose, &o.set, rgba, &st)) {
            ok = false;
            break;
        } else if (frgb) {
            rdr_offscreen_float(off, o.set.shading == RDR_SHADING_LIT, frgb);
        }
        char path[1024];
        if (o.frames > 0) snprintf(path, sizeof path, o.out, (int)f);
        else snprintf(path, sizeof path, "%s", o.out);
        if (!app_write_png(path, rgba, o.width, o.height)) ok = false;
        if (frgb) {
            if (o.frames > 0) snprintf(path, sizeof path, o.pfm, (int)f);
            else snprintf(path, sizeof path, "%s", o.pfm);
            if (!app_write_pfm(path, frgb, o.width, o.height)) ok = false;
        }
        if (mask) {
            if (o.frames > 0) snprintf(path, sizeof path, o.mask, (int)f);
            else snprintf(path, sizeof path, "%s", o.mask);
            if (!app_write_gray_png(path, mask, o.width, o.height)) ok = false;
        }
        core_progress_step(&prog, (uint64_t)f + 1);
    }
    core_progress_end(&prog);
    if (!ok) goto done;
    uint32_t vmsgs = 0;
    bool vlayer = sys && rdr_system_validation(sys, &vmsgs);
    if (o.stats && !write_stats(o.stats, &o, &st, shadows, cluster, vsys, &ts, (double)(core_time_ns() - t_start) * 1e-6, vlayer,
                                vmsgs, sys ? rdr_system_device_name(sys) : "Embree (CPU)"))
        goto done;
    rc = APP_EXIT_OK;
done:
    core_free(rgba);
    core_free(frgb);
    core_free(mask);
    ray_world_destroy(rays);
    rdr_offscreen_destroy(off);
    rdr_world_destroy(world);
    net_client_stop(cluster);
    vob_system_destroy(vsys);
    app_shadows_stop(shadows);
    if (!app_validation_clean(sys)) rc = APP_EXIT_FAIL;
    rdr_system_destroy(sys);
    scn_pose_deinit(&pose);
    scn_destroy(s);
    return rc;
}
