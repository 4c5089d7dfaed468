/* app_cli: parsing option values, PNG output, level loading, validation. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <stb_image_write.h>

#include "app.h"
#include "core.h"
#include "lvl.h"

const char *app_next_arg(int argc, char **argv, int *i)
{
    if (*i + 1 >= argc) {
        fprintf(stderr, "mirage %s: missing value\n", argv[*i]);
        return NULL;
    }
    return argv[++*i];
}

static bool parse_double(const char *s, double *out)
{
    char *end;
    errno = 0;
    double v = strtod(s, &end);
    if (end == s || *end != '\0' || errno == ERANGE || !isfinite(v)) return false;
    *out = v;
    return true;
}

bool app_parse_float(const char *opt, const char *s, double lo, double hi, double *out)
{
    double v;
    if (!parse_double(s, &v)) {
        fprintf(stderr, "mirage %s: \"%s\" is not a number\n", opt, s);
        return false;
    }
    if (v < lo || v > hi) {
        fprintf(stderr, "mirage %s: %s is outside %g..%g\n", opt, s, lo, hi);
        return false;
    }
    *out = v;
    return true;
}

bool app_parse_int(const char *opt, const char *s, long lo, long hi, long *out)
{
    char *end;
    errno = 0;
    long v = strtol(s, &end, 10);
    if (end == s || *end != '\0' || errno == ERANGE) {
        fprintf(stderr, "mirage %s: \"%s\" is not an integer\n", opt, s);
        return false;
    }
    if (v < lo || v > hi) {
        fprintf(stderr, "mirage %s: %ld is outside %ld..%ld\n", opt, v, lo, hi);
        return false;
    }
    *out = v;
    return true;
}

bool app_parse_vec3(const char *opt, const char *s, float out[3])
{
    char buf[256];
    snprintf(buf, sizeof buf, "%s", s);
    char *parts[4];
    int n = 0;
    for (char *tok = buf, *save = NULL; n < 4; tok = NULL) {
        char *p = strtok_r(tok, ",", &save);
        if (!p) break;
        parts[n++] = p;
    }
    double v[3];
    if (n != 3 || !parse_double(parts[0], &v[0]) || !parse_double(parts[1], &v[1]) ||
        !parse_double(parts[2], &v[2])) {
        fprintf(stderr, "mirage %s: \"%s\" is not X,Y,Z\n", opt, s);
        return false;
    }
    for (int i = 0; i < 3; i++) out[i] = (float)v[i];
    return true;
}

bool app_parse_size(const char *opt, const char *s, uint32_t *w, uint32_t *h)
{
    unsigned a, b;
    char tail;
    if (sscanf(s, "%ux%u%c", &a, &b, &tail) != 2 || a < 1 || b < 1 || a > 16384 || b > 16384) {
        fprintf(stderr, "mirage %s: \"%s\" is not WIDTHxHEIGHT (1..16384)\n", opt, s);
        return false;
    }
    *w = a;
    *h = b;
    return true;
}

bool app_parse_method(const char *opt, const char *s, rdr_method *out, bool *raytrace)
{
    const char *known = raytrace ? "vobj, flat, raytrace" : "vobj, flat";
    if (raytrace) *raytrace = false;
    if (!strcmp(s, "vobj")) {
        *out = RDR_METHOD_VOBJ;
    } else if (!strcmp(s, "flat")) {
        *out = RDR_METHOD_FLAT;
    } else if (!strcmp(s, "raytrace") && raytrace) {
        *raytrace = true;
    } else if (!strcmp(s, "raytrace")) {
        fprintf(stderr, "mirage %s: \"raytrace\" is for mirage render, not the window (%s)\n", opt, known);
        return false;
    } else if (!strcmp(s, "envmap")) {
        fprintf(stderr, "mirage %s: \"%s\" is not in this build yet (%s)\n", opt, s, known);
        return false;
    } else {
        fprintf(stderr, "mirage %s: unknown method \"%s\" (%s)\n", opt, s, known);
        return false;
    }
    return true;
}

bool app_parse_shading(const char *opt, const char *s, rdr_shading *out)
{
    if (!strcmp(s, "lit")) {
        *out = RDR_SHADING_LIT;
    } else if (!strcmp(s, "unlit")) {
        *out = RDR_SHADING_UNLIT;
    } else {
        fprintf(stderr, "mirage %s: unknown shading \"%s\" (lit, unlit)\n", opt, s);
        return false;
    }
    return true;
}

bool app_parse_on_off(const char *opt, const char *s, bool *out)
{
    if (!strcmp(s, "on")) {
        *out = true;
    } else if (!strcmp(s, "off")) {
        *out = false;
    } else {
        fprintf(stderr, "mirage %s: \"%s\" is not on or off\n", opt, s);
        return false;
    }
    return true;
}

bool app_check_frame_pattern(const char *opt, const char *pattern)
{
    int conversions = 0;
    for (const char *p = pattern; *p; p++) {
        if (*p != '%') continue;
        if (p[1] == '%') {
            p++;
            continue;
        }
        const char *q = p + 1;
        while (*q >= '0' && *q <= '9') q++;
        if (*q != 'd') {
            fprintf(stderr, "mirage %s: \"%s\": only %%d-style conversions are allowed\n", opt, pattern);
            return false;
        }
        conversions++;
        p = q;
    }
    if (conversions != 1) {
        fprintf(stderr, "mirage %s: \"%s\" needs exactly one frame number (e.g. out_%%04d.png)\n", opt,
                pattern);
        return false;
    }
    return true;
}

bool app_validation_wanted(void)
{
    const char *v = getenv("MIRAGE_VALIDATION");
    return v && *v && strcmp(v, "0") != 0;
}

bool app_validation_clean(rdr_system *sys)
{
    uint32_t n = 0;
    if (!sys || !rdr_system_validation(sys, &n) || n == 0) return true;
    core_log(CORE_LOG_ERROR, "gpu", "the validation layer reported %u warning(s) or error(s)", n);
    return false;
}

bool app_output_writable(const char *path, const char *what)
{
    char dir[4096];
    core_path_dir(path, dir, sizeof dir);
    struct stat st;
    int e = stat(dir, &st) != 0 ? errno : !S_ISDIR(st.st_mode) ? ENOTDIR : access(dir, W_OK | X_OK) != 0 ? errno : 0;
    if (e) fprintf(stderr, "%s: cannot write %s: %s\n", path, what, strerror(e));
    return e == 0;
}

bool app_write_png(const char *path, const uint8_t *rgba, uint32_t w, uint32_t h)
{
    if (!stbi_write_png(path, (int)w, (int)h, 4, rgba, (int)w * 4)) {
        fprintf(stderr, "%s: cannot write PNG: %s\n", path, strerror(errno ? errno : EIO));
        return false;
    }
    return true;
}

bool app_write_pfm(const char *path, const float *rgb, uint32_t w, uint32_t h)
{
    FILE *f = fopen(path, "wb");
    if (!f) {
        fprintf(stderr, "%s: cannot write PFM: %s\n", path, strerror(errno ? errno : EIO));
        return false;
    }
    // PFM: rows bottom to top; a negative scale means little-endian.
    fprintf(f, "PF\n%u %u\n-1.0\n", w, h);
    bool ok = true;
    for (uint32_t y = h; y-- > 0;) ok &= fwrite(rgb + (size_t)y * w * 3, sizeof(float) * 3, w, f) == w;
    ok &= fclose(f) == 0;
    if (!ok) fprintf(stderr, "%s: cannot write PFM: %s\n", path, strerror(errno ? errno : EIO));
    return ok;
}

bool app_write_gray_png(const char *path, const uint8_t *gray, uint32_t w, uint32_t h)
{
    if (!stbi_write_png(path, (int)w, (int)h, 1, gray, (int)w)) {
        fprintf(stderr, "%s: cannot write PNG: %s\n", path, strerror(errno ? errno : EIO));
        return false;
    }
    return true;
}

vob_system *app_vobj_start(rdr_world *w, const scn_scene *s, const app_vobj_desc *d)
{
    char err[512];
    vob_system *v = NULL;
    vob_system_desc sd = { .threads = d->threads, .remote_only = d->remote_only, .pace = d->pace };
    if (vob_system_create(s, &sd, &v, err, sizeof err)) {
        fprintf(stderr, "%s: %s\n", s->path, err);
        return NULL;
    }
    rdr_world_set_vobj(w, &(rdr_vobj_desc){ .system = v, .sync = d->sync, .spacing = d->spacing,
                                            .tolerance = d->tolerance, .frozen = d->frozen });
    return v;
}

scn_scene *app_load_level(const char *arg)
{
    char path[SCN_PATH_MAX], err[1024];
    if (lvl_resolve(arg, path, sizeof path, err, sizeof err) != 0) {
        fprintf(stderr, "%s\n", err);
        return NULL;
    }
    scn_scene *s = NULL;
    if (lvl_load(path, &s, err, sizeof err) != 0) {
        fprintf(stderr, "%s\n", err);
        return NULL;
    }
    return s;
}
