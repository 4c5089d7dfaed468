/* lvl_json: the level JSON (DESIGN §2) -> scene lights, cameras, movers, ...
 *
 * cJSON parses; it keeps no positions, so a small indexer walks the same
 * text in step with the parsed tree and records, for every item, the line of
 * its key (object members) and of its value. Every check then reports
 * "file:line: path: message" at the offending key, whichever of many keys of
 * the same name it is. Keys are matched exactly (cJSON's own lookup ignores
 * case); unknown and duplicate keys are errors.
 */
#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>
#include <threads.h>

#include <cjson/cJSON.h>

#include "core_math.h"
#include "lvl_local.h"

/* ---- position index ------------------------------------------------------------- */
typedef struct jpos {
    const cJSON *item;
    int key_line;   /* the member's key; 0 for array elements and the root */
    int value_line;
} jpos;

typedef struct jindex {
    jpos *slot;     /* open addressing by item pointer */
    size_t mask, count;
    bool ok;        /* false when the walk lost step with the tree: no lines */
} jindex;

static size_t ptr_hash(const void *p)
{
    uint64_t x = (uint64_t)(uintptr_t)p;
    x ^= x >> 33;
    x *= 0xff51afd7ed558ccdull;
    x ^= x >> 33;
    return (size_t)x;
}

static void index_put(jindex *ix, const cJSON *item, int key_line, int value_line)
{
    if ((ix->count + 1) * 2 > ix->mask + 1) {
        size_t size = (ix->mask + 1) * 2;
        jpos *old = ix->slot;
        size_t old_size = ix->mask + 1;
        ix->slot = core_calloc(size, sizeof *ix->slot);
        ix->mask = size - 1;
        for (size_t i = 0; i < old_size; i++) {
            if (!old[i].item) continue;
            size_t h = ptr_hash(old[i].item) & ix->mask;
            while (ix->slot[h].item) h = (h + 1) & ix->mask;
            ix->slot[h] = old[i];
        }
        core_free(old);
    }
    size_t h = ptr_hash(item) & ix->mask;
    while (ix->slot[h].item && ix->slot[h].item != item) h = (h + 1) & ix->mask;
    if (!ix->slot[h].item) ix->count++;
    ix->slot[h] = (jpos){ item, key_line, value_line };
}

static const jpos *index_get(const jindex *ix, const cJSON *item)
{
    if (!ix->ok || !ix->slot || !item) return NULL;
    size_t h = ptr_hash(item) & ix->mask;
    while (ix->slot[h].item) {
        if (ix->slot[h].item == item) return &ix->slot[h];
        h = (h + 1) & ix->mask;
    }
    return NULL;
}

typedef struct walker {
    const char *s;
    size_t n, i;
    int line;
    jindex *ix;
} walker;

// Same whitespace as cJSON: every byte <= 32.
static void skip_ws(walker *w)
{
    while (w->i < w->n && (unsigned char)w->s[w->i] <= 32) {
        if (w->s[w->i] == '\n') w->line++;
        w->i++;
    }
}

static bool skip_string(walker *w)
{
    if (w->i >= w->n || w->s[w->i] != '"') return false;
    for (w->i++; w->i < w->n; w->i++) {
        char c = w->s[w->i];
        if (c == '\\') {
            w->i++;
        } else if (c == '"') {
            w->i++;
            return true;
        } else if (c == '\n') {
            w->line++;
        }
    }
    return false;
}

static bool walk_value(walker *w, const cJSON *item, int key_line, int depth)
{
    skip_ws(w);
    if (w->i >= w->n || !item || depth > CJSON_NESTING_LIMIT + 1) return false;
    index_put(w->ix, item, key_line, w->line);
    char c = w->s[w->i];
    if (c == '{' || c == '[') {
        bool obj = c == '{';
        char close = obj ? '}' : ']';
        w->i++;
        const cJSON *child = item->child;
        skip_ws(w);
        if (w->i < w->n && w->s[w->i] == close) {
            w->i++;
            return child == NULL;
        }
        for (;;) {
            if (!child) return false;
            int kl = 0;
            if (obj) {
                skip_ws(w);
                kl = w->line;
                if (!skip_string(w)) return false;
                skip_ws(w);
                if (w->i >= w->n || w->s[w->i] != ':') return false;
                w->i++;
            }
            if (!walk_value(w, child, kl, depth + 1)) return false;
            child = child->next;
            skip_ws(w);
            if (w->i >= w->n) return false;
            if (w->s[w->i] == ',') {
                w->i++;
                continue;
            }
            if (w->s[w->i] != close) return false;
            w->i++;
            return child == NULL;
        }
    }
    if (c == '"') return skip_string(w);
    // number, true, false, null
    while (w->i < w->n && (unsigned char)w->s[w->i] > 32 && !strchr(",]}", w->s[w->i])) w->i++;
    return true;
}

static void index_build(jindex *ix, const char *text, size_t len, const cJSON *root)
{
    ix->mask = 63;
    ix->slot = core_calloc(ix->mask + 1, sizeof *ix->slot);
    walker w = { text, len, 0, 1, ix };
    if (len >= 3 && memcmp(text, "\xEF\xBB\xBF", 3) == 0) w.i = 3; // UTF-8 BOM, as cJSON
    ix->ok = walk_value(&w, root, 0, 0);
}

/* ---- checking --------------------------------------------------------------------- */
typedef struct ctx {
    const char *file;
    jindex ix;
    char *err;
    size_t err_size;
} ctx;

static int line_of(const ctx *c, const cJSON *item)
{
    const jpos *p = index_get(&c->ix, item);
    if (!p) return 0;
    return p->key_line ? p->key_line : p->value_line;
}

/* "file:line: " + message; "file: " when the line is unknown (the message
 * always names the key path). */
static int fail(ctx *c, const cJSON *at, int code, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));
static int fail(ctx *c, const cJSON *at, int code, const char *fmt, ...)
{
    char msg[768];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    int line = line_of(c, at);
    if (line > 0)
        snprintf(c->err, c->err_size, "%s:%d: %s", c->file, line, msg);
    else
        snprintf(c->err, c->err_size, "%s: %s", c->file, msg);
    return code;
}

static const char *type_name(const cJSON *v)
{
    if (cJSON_IsNumber(v)) return "a number";
    if (cJSON_IsString(v)) return "a string";
    if (cJSON_IsBool(v)) return "a boolean";
    if (cJSON_IsNull(v)) return "null";
    if (cJSON_IsArray(v)) return "an array";
    if (cJSON_IsObject(v)) return "an object";
    return "an invalid value";
}

/* path + "." + key, or path + "[i]" */
static void path_key(char *out, size_t size, const char *path, const char *key)
{
    if (path[0])
        snprintf(out, size, "%s.%s", path, key);
    else
        snprintf(out, size, "%s", key);
}

static void path_index(char *out, size_t size, const char *path, int i)
{
    snprintf(out, size, "%s[%d]", path, i);
}

/* An exact-case member lookup (cJSON_GetObjectItem ignores case). */
static const cJSON *member(const cJSON *obj, const char *key)
{
    for (const cJSON *m = obj ? obj->child : NULL; m; m = m->next)
        if (m->string && strcmp(m->string, key) == 0) return m;
    return NULL;
}

static int count_children(const cJSON *v)
{
    int n = 0;
    for (const cJSON *m = v->child; m; m = m->next) n++;
    return n;
}

/* Every member of obj is in `allowed` (NULL-terminated) and appears once. */
static int check_keys(ctx *c, const cJSON *obj, const char *path, const char *const *allowed)
{
    for (const cJSON *m = obj->child; m; m = m->next) {
        bool known = false;
        for (int k = 0; allowed[k] && !known; k++) known = strcmp(m->string, allowed[k]) == 0;
        if (!known) {
            if (path[0])
                return fail(c, m, CORE_EPARSE, "unknown key \"%s\" in %s", m->string, path);
            return fail(c, m, CORE_EPARSE, "unknown key \"%s\"", m->string);
        }
        for (const cJSON *p = obj->child; p != m; p = p->next)
            if (strcmp(p->string, m->string) == 0)
                return fail(c, m, CORE_EINVAL, "duplicate key \"%s\"%s%s (first at line %d)",
                            m->string, path[0] ? " in " : "", path, line_of(c, p));
    }
    return CORE_OK;
}

static int want_type(ctx *c, const cJSON *v, const char *path, bool ok, const char *what)
{
    if (ok) return CORE_OK;
    return fail(c, v, CORE_EPARSE, "%s: expected %s, got %s", path, what, type_name(v));
}

static int want_object(ctx *c, const cJSON *v, const char *path)
{
    return want_type(c, v, path, cJSON_IsObject(v), "an object");
}

static int want_number(ctx *c, const cJSON *v, const char *path, double *out)
{
    int rc = want_type(c, v, path, cJSON_IsNumber(v), "a number");
    if (rc) return rc;
    double d = v->valuedouble;
    if (!isfinite(d) || fabs(d) > FLT_MAX)
        return fail(c, v, CORE_EPARSE, "%s: number is not finite (or too large for a float)",
                    path);
    *out = d;
    return CORE_OK;
}

static int want_float(ctx *c, const cJSON *v, const char *path, float *out)
{
    double d = 0;
    int rc = want_number(c, v, path, &d);
    if (!rc) *out = (float)d;
    return rc;
}

static int want_floats(ctx *c, const cJSON *v, const char *path, float *out, int n)
{
    char what[32];
    snprintf(what, sizeof what, "an array of %d numbers", n);
    int rc = want_type(c, v, path, cJSON_IsArray(v), what);
    if (rc) return rc;
    int got = count_children(v);
    if (got != n)
        return fail(c, v, CORE_EPARSE, "%s: expected %d numbers, got %d", path, n, got);
    int i = 0;
    for (const cJSON *e = v->child; e; e = e->next, i++) {
        char p[256];
        path_index(p, sizeof p, path, i);
        rc = want_float(c, e, p, &out[i]);
        if (rc) return rc;
    }
    return CORE_OK;
}

static int want_vec3(ctx *c, const cJSON *v, const char *path, float out[3])
{
    return want_floats(c, v, path, out, 3);
}

static int want_colour(ctx *c, const cJSON *v, const char *path, float out[3])
{
    int rc = want_vec3(c, v, path, out);
    if (rc) return rc;
    if (out[0] < 0 || out[1] < 0 || out[2] < 0)
        return fail(c, v, CORE_ERANGE, "%s: colour components must be >= 0", path);
    return CORE_OK;
}

static int want_string(ctx *c, const cJSON *v, const char *path, char *out, size_t size)
{
    int rc = want_type(c, v, path, cJSON_IsString(v), "a string");
    if (rc) return rc;
    size_t n = strlen(v->valuestring);
    if (n == 0) return fail(c, v, CORE_EINVAL, "%s: must not be empty", path);
    if (n >= size)
        return fail(c, v, CORE_ERANGE, "%s: longer than %zu bytes", path, size - 1);
    memcpy(out, v->valuestring, n + 1);
    return CORE_OK;
}

static int want_array(ctx *c, const cJSON *v, const char *path, int min, int max, int *count)
{
    int rc = want_type(c, v, path, cJSON_IsArray(v), "an array");
    if (rc) return rc;
    int n = count_children(v);
    if (n > max) return fail(c, v, CORE_ERANGE, "%s: too many entries (%d, at most %d)", path, n, max);
    if (n < min)
        return fail(c, v, CORE_EINVAL, "%s: needs at least %d entr%s, got %d", path, min,
                    min == 1 ? "y" : "ies", n);
    *count = n;
    return CORE_OK;
}

/* The view direction closest to "up" on a path segment. Between two points
 * the eye and the point looked at move by the same fraction (scn_camera_view),
 * so the direction runs along the line from d0 to d1; its part across up is
 * smallest where that line comes nearest the up axis. */
static void segment_nearest_up(const float d0[3], const float d1[3], const float up[3], float out[3])
{
    vec3 u, p0, p1, dp;
    glm_vec3_normalize_to((float *)up, u);
    glm_vec3_copy((float *)d0, p0);
    glm_vec3_copy((float *)d1, p1);
    glm_vec3_muladds(u, -glm_vec3_dot(p0, u), p0);
    glm_vec3_muladds(u, -glm_vec3_dot(p1, u), p1);
    glm_vec3_sub(p1, p0, dp);
    float len2 = glm_vec3_dot(dp, dp);
    float f = len2 > 0 ? glm_clamp(-glm_vec3_dot(p0, dp) / len2, 0.0f, 1.0f) : 0.0f;
    glm_vec3_lerp((float *)d0, (float *)d1, f, out);
}

/* ---- sections ------------------------------------------------------------------------ */
static int read_spawn(ctx *c, const cJSON *v, scn_scene *s)
{
    static const char *const keys[] = { "eye", "yaw_deg", "pitch_deg", NULL };
    int rc = want_object(c, v, "spawn");
    if (!rc) rc = check_keys(c, v, "spawn", keys);
    if (rc) return rc;
    const cJSON *eye = member(v, "eye"), *yaw = member(v, "yaw_deg"), *pitch = member(v, "pitch_deg");
    if (!eye) return fail(c, v, CORE_EINVAL, "spawn: missing \"eye\"");
    rc = want_vec3(c, eye, "spawn.eye", s->spawn.eye);
    if (!rc && yaw) rc = want_float(c, yaw, "spawn.yaw_deg", &s->spawn.yaw_deg);
    if (!rc && pitch) {
        rc = want_float(c, pitch, "spawn.pitch_deg", &s->spawn.pitch_deg);
        vec3 dir;
        core_yaw_pitch_dir(s->spawn.yaw_deg, s->spawn.pitch_deg, dir);
        // At +-90 the spawn view (up 0,1,0) would look along its own up.
        if (!rc && (fabsf(s->spawn.pitch_deg) > 90.0f || core_vec3_nearly_parallel(dir, (vec3){ 0, 1, 0 })))
            rc = fail(c, pitch, CORE_ERANGE,
                      "spawn.pitch_deg: must be within (-90, 90) (straight up or down has no sideways axis)");
    }
    if (!rc) s->has_spawn = true;
    return rc;
}

static int read_lights(ctx *c, const cJSON *v, scn_scene *s)
{
    static const char *const keys[] = { "position", "color", "intensity", NULL };
    int n = 0;
    int max = SCN_MAX_LIGHTS < LVL_MAX_ENTRIES ? SCN_MAX_LIGHTS : LVL_MAX_ENTRIES;
    int rc = want_array(c, v, "lights", 0, max, &n);
    if (rc) return rc;
    int i = 0;
    for (const cJSON *e = v->child; e; e = e->next, i++) {
        char p[64], q[96];
        path_index(p, sizeof p, "lights", i);
        rc = want_object(c, e, p);
        if (!rc) rc = check_keys(c, e, p, keys);
        if (rc) return rc;
        scn_light l = { .color = { 1, 1, 1 }, .intensity = 1 };
        const cJSON *pos = member(e, "position"), *col = member(e, "color"),
                    *in = member(e, "intensity");
        if (!pos) return fail(c, e, CORE_EINVAL, "%s: missing \"position\"", p);
        path_key(q, sizeof q, p, "position");
        rc = want_vec3(c, pos, q, l.position);
        if (rc) return rc;
        if (col) {
            path_key(q, sizeof q, p, "color");
            rc = want_colour(c, col, q, l.color);
            if (rc) return rc;
        }
        if (in) {
            path_key(q, sizeof q, p, "intensity");
            rc = want_float(c, in, q, &l.intensity);
            if (rc) return rc;
            if (l.intensity < 0) return fail(c, in, CORE_ERANGE, "%s: must be >= 0", q);
        }
        scn_add_light(s, &l);
    }
    return CORE_OK;
}

static int read_eye_at(ctx *c, const cJSON *e, const char *p, float eye[3], float at[3])
{
    char q[160];
    const cJSON *ve = member(e, "eye"), *va = member(e, "at");
    if (!ve || !va)
        return fail(c, e, CORE_EINVAL, "%s: needs both \"eye\" and \"at\"", p);
    path_key(q, sizeof q, p, "eye");
    int rc = want_vec3(c, ve, q, eye);
    if (rc) return rc;
    path_key(q, sizeof q, p, "at");
    rc = want_vec3(c, va, q, at);
    if (rc) return rc;
    if (glm_vec3_eqv(eye, at)) return fail(c, va, CORE_EINVAL, "%s: \"at\" equals \"eye\"", p);
    return CORE_OK;
}

static int read_camera(ctx *c, const cJSON *v, scn_scene *s)
{
    static const char *const keys[] = { "eye", "at", "up", "fov", "path", "seconds_per_point", NULL };
    static const char *const point_keys[] = { "eye", "at", NULL };
    char p[SCN_NAME_MAX + 16], q[SCN_NAME_MAX + 64];
    if (!v->string[0]) return fail(c, v, CORE_EINVAL, "cameras: a camera name must not be empty");
    if (strlen(v->string) >= SCN_NAME_MAX)
        return fail(c, v, CORE_ERANGE, "cameras: camera name \"%.20s...\" longer than %d bytes",
                    v->string, SCN_NAME_MAX - 1);
    path_key(p, sizeof p, "cameras", v->string);
    int rc = want_object(c, v, p);
    if (!rc) rc = check_keys(c, v, p, keys);
    if (rc) return rc;

    scn_camera cam = { .up = { 0, 1, 0 }, .seconds_per_point = 1 };
    snprintf(cam.name, sizeof cam.name, "%s", v->string);
    const cJSON *eye = member(v, "eye"), *at = member(v, "at"), *up = member(v, "up"),
                *fov = member(v, "fov"), *path = member(v, "path"),
                *spp = member(v, "seconds_per_point");
    if (!path && !eye && !at)
        return fail(c, v, CORE_EINVAL, "%s: needs \"eye\" and \"at\", or a \"path\"", p);
    if (eye || at) {
        rc = read_eye_at(c, v, p, cam.eye, cam.at);
        if (rc) return rc;
    }
    if (up) {
        path_key(q, sizeof q, p, "up");
        rc = want_vec3(c, up, q, cam.up);
        if (rc) return rc;
        if (glm_vec3_norm(cam.up) == 0.0f) return fail(c, up, CORE_ERANGE, "%s: must not be zero", q);
    }
    if (fov) {
        path_key(q, sizeof q, p, "fov");
        rc = want_float(c, fov, q, &cam.fov_deg);
        if (rc) return rc;
        if (!(cam.fov_deg > 0 && cam.fov_deg < 180))
            return fail(c, fov, CORE_ERANGE, "%s: must be within (0, 180) degrees", q);
    }
    if (spp && !path)
        return fail(c, spp, CORE_EINVAL, "%s: \"seconds_per_point\" without a \"path\"", p);
    if (spp) {
        path_key(q, sizeof q, p, "seconds_per_point");
        rc = want_float(c, spp, q, &cam.seconds_per_point);
        if (rc) return rc;
        if (!(cam.seconds_per_point > 0)) return fail(c, spp, CORE_ERANGE, "%s: must be > 0", q);
    }
    scn_path_point *pts = NULL;
    if (path) {
        int n = 0;
        path_key(q, sizeof q, p, "path");
        rc = want_array(c, path, q, 1, LVL_MAX_ENTRIES, &n);
        if (rc) return rc;
        pts = core_calloc((size_t)n, sizeof *pts);
        int i = 0;
        for (const cJSON *e = path->child; e; e = e->next, i++) {
            char r[SCN_NAME_MAX + 96];
            path_index(r, sizeof r, q, i);
            rc = want_object(c, e, r);
            if (!rc) rc = check_keys(c, e, r, point_keys);
            if (!rc) rc = read_eye_at(c, e, r, pts[i].eye, pts[i].at);
            if (rc) {
                core_free(pts);
                return rc;
            }
        }
        cam.path = pts;
        cam.path_count = (uint32_t)n;
        if (!eye) {
            memcpy(cam.eye, pts[0].eye, sizeof cam.eye);
            memcpy(cam.at, pts[0].at, sizeof cam.at);
        }
    }
    // gluLookAt degenerates when up is along the view direction.
    const cJSON *bad = NULL;
    float dir[3];
    glm_vec3_sub(cam.at, cam.eye, dir);
    if (core_vec3_nearly_parallel(cam.up, dir)) bad = up ? up : v;
    for (uint32_t i = 0; !bad && i < cam.path_count; i++) {
        glm_vec3_sub(pts[i].at, pts[i].eye, dir);
        if (core_vec3_nearly_parallel(cam.up, dir)) bad = up ? up : v;
    }
    if (bad) {
        core_free(pts);
        return fail(c, bad, CORE_EINVAL, "%s: \"up\" is parallel to the view direction", p);
    }
    // Each point may be fine and the way between them not: a camera that
    // turns about by moving "at" through "eye", or tilts over the vertical.
    const cJSON *e = path ? path->child : NULL;
    for (uint32_t i = 0; e && e->next && i + 1 < cam.path_count; i++, e = e->next) {
        float d0[3], d1[3];
        glm_vec3_sub(pts[i].at, pts[i].eye, d0);
        glm_vec3_sub(pts[i + 1].at, pts[i + 1].eye, d1);
        segment_nearest_up(d0, d1, cam.up, dir);
        if (core_vec3_nearly_parallel(cam.up, dir)) {
            core_free(pts);
            return fail(c, e->next, CORE_EINVAL,
                        "%s.path[%u]: on the way from path[%u] the view meets \"up\" (eye reaches at, or it "
                        "looks straight along up)",
                        p, i + 1, i);
        }
    }
    scn_add_camera(s, &cam);
    core_free(pts);
    return CORE_OK;
}

static int read_cameras(ctx *c, const cJSON *v, scn_scene *s)
{
    int rc = want_object(c, v, "cameras");
    if (rc) return rc;
    int n = count_children(v);
    if (n > LVL_MAX_ENTRIES)
        return fail(c, v, CORE_ERANGE, "cameras: too many entries (%d, at most %d)", n,
                    LVL_MAX_ENTRIES);
    for (const cJSON *m = v->child; m; m = m->next)
        for (const cJSON *p = v->child; p != m; p = p->next)
            if (strcmp(p->string, m->string) == 0)
                return fail(c, m, CORE_EINVAL, "duplicate key \"%s\" in cameras (first at line %d)",
                            m->string, line_of(c, p));
    for (const cJSON *m = v->child; m; m = m->next) {
        rc = read_camera(c, m, s);
        if (rc) return rc;
    }
    return CORE_OK;
}

static int read_rotate(ctx *c, const cJSON *v, const char *p, scn_mover *m)
{
    static const char *const keys[] = { "pivot", "axis", "degrees_per_second", "range_deg", NULL };
    char q[128];
    int rc = want_object(c, v, p);
    if (!rc) rc = check_keys(c, v, p, keys);
    if (rc) return rc;
    const cJSON *pivot = member(v, "pivot"), *axis = member(v, "axis"),
                *dps = member(v, "degrees_per_second"), *range = member(v, "range_deg");
    m->kind = SCN_MOVER_ROTATE;
    m->range_deg[0] = 0;
    m->range_deg[1] = 360;
    if (!axis) return fail(c, v, CORE_EINVAL, "%s: missing \"axis\"", p);
    if (!dps) return fail(c, v, CORE_EINVAL, "%s: missing \"degrees_per_second\"", p);
    if (pivot) {
        path_key(q, sizeof q, p, "pivot");
        rc = want_vec3(c, pivot, q, m->pivot);
        if (rc) return rc;
    }
    path_key(q, sizeof q, p, "axis");
    rc = want_vec3(c, axis, q, m->axis);
    if (rc) return rc;
    float len = glm_vec3_norm(m->axis);
    if (!(len > 0) || !isfinite(len)) return fail(c, axis, CORE_ERANGE, "%s: must not be zero", q);
    glm_vec3_scale(m->axis, 1.0f / len, m->axis);
    path_key(q, sizeof q, p, "degrees_per_second");
    rc = want_float(c, dps, q, &m->degrees_per_second);
    if (rc) return rc;
    if (!(m->degrees_per_second > 0)) return fail(c, dps, CORE_ERANGE, "%s: must be > 0", q);
    if (range) {
        path_key(q, sizeof q, p, "range_deg");
        rc = want_floats(c, range, q, m->range_deg, 2);
        if (rc) return rc;
        if (m->range_deg[0] == m->range_deg[1])
            return fail(c, range, CORE_ERANGE, "%s: from and to are equal", q);
    }
    return CORE_OK;
}

static int read_translate(ctx *c, const cJSON *v, const char *p, scn_mover *m, float (**path)[3])
{
    static const char *const keys[] = { "path", "metres_per_second", NULL };
    char q[128];
    int rc = want_object(c, v, p);
    if (!rc) rc = check_keys(c, v, p, keys);
    if (rc) return rc;
    const cJSON *pv = member(v, "path"), *mps = member(v, "metres_per_second");
    m->kind = SCN_MOVER_TRANSLATE;
    if (!pv) return fail(c, v, CORE_EINVAL, "%s: missing \"path\"", p);
    if (!mps) return fail(c, v, CORE_EINVAL, "%s: missing \"metres_per_second\"", p);
    path_key(q, sizeof q, p, "metres_per_second");
    rc = want_float(c, mps, q, &m->metres_per_second);
    if (rc) return rc;
    if (!(m->metres_per_second > 0)) return fail(c, mps, CORE_ERANGE, "%s: must be > 0", q);
    int n = 0;
    path_key(q, sizeof q, p, "path");
    rc = want_array(c, pv, q, 2, LVL_MAX_ENTRIES, &n);
    if (rc) return rc;
    *path = core_calloc((size_t)n, sizeof **path);
    int i = 0;
    for (const cJSON *e = pv->child; e; e = e->next, i++) {
        char r[160];
        path_index(r, sizeof r, q, i);
        rc = want_vec3(c, e, r, (*path)[i]);
        if (rc) return rc;
    }
    m->path = *path;
    m->path_count = (uint32_t)n;
    return CORE_OK;
}

static int read_movers(ctx *c, const cJSON *v, scn_scene *s, lvl__json_info *info)
{
    static const char *const keys[] = { "object", "rotate", "translate", "mode", NULL };
    int n = 0;
    int rc = want_array(c, v, "movers", 0, LVL_MAX_ENTRIES, &n);
    if (rc) return rc;
    info->mover_lines = core_calloc((size_t)(n ? n : 1), sizeof *info->mover_lines);
    int i = 0;
    for (const cJSON *e = v->child; e; e = e->next, i++) {
        char p[64], q[96];
        path_index(p, sizeof p, "movers", i);
        rc = want_object(c, e, p);
        if (!rc) rc = check_keys(c, e, p, keys);
        if (rc) return rc;
        const cJSON *obj = member(e, "object"), *rot = member(e, "rotate"),
                    *tr = member(e, "translate"), *mode = member(e, "mode");
        if (!obj) return fail(c, e, CORE_EINVAL, "%s: missing \"object\"", p);
        if (rot && tr)
            return fail(c, tr, CORE_EINVAL, "%s: has both \"rotate\" and \"translate\"", p);
        if (!rot && !tr)
            return fail(c, e, CORE_EINVAL, "%s: needs \"rotate\" or \"translate\"", p);
        scn_mover m = { .mode = SCN_MODE_LOOP };
        path_key(q, sizeof q, p, "object");
        rc = want_string(c, obj, q, m.object, sizeof m.object);
        if (rc) return rc;
        if (mode) {
            path_key(q, sizeof q, p, "mode");
            rc = want_type(c, mode, q, cJSON_IsString(mode), "a string");
            if (rc) return rc;
            if (strcmp(mode->valuestring, "loop") == 0)
                m.mode = SCN_MODE_LOOP;
            else if (strcmp(mode->valuestring, "pingpong") == 0)
                m.mode = SCN_MODE_PINGPONG;
            else
                return fail(c, mode, CORE_EPARSE,
                            "%s: unknown mode \"%s\" (expected \"loop\" or \"pingpong\")", q,
                            mode->valuestring);
        }
        float(*path)[3] = NULL;
        if (rot) {
            path_key(q, sizeof q, p, "rotate");
            rc = read_rotate(c, rot, q, &m);
        } else {
            path_key(q, sizeof q, p, "translate");
            rc = read_translate(c, tr, q, &m, &path);
        }
        if (!rc) {
            scn_add_mover(s, &m);
            info->mover_lines[i] = line_of(c, obj);
        }
        core_free(path);
        if (rc) return rc;
    }
    return CORE_OK;
}

static int read_render(ctx *c, const cJSON *v, scn_scene *s)
{
    static const char *const keys[] = { "max_depth", NULL };
    int rc = want_object(c, v, "render");
    if (!rc) rc = check_keys(c, v, "render", keys);
    if (rc) return rc;
    const cJSON *md = member(v, "max_depth");
    if (!md) return CORE_OK;
    double d = 0;
    rc = want_number(c, md, "render.max_depth", &d);
    if (rc) return rc;
    if (d != floor(d)) return fail(c, md, CORE_EPARSE, "render.max_depth: expected an integer");
    if (d < 0 || d > SCN_MAX_DEPTH)
        return fail(c, md, CORE_ERANGE, "render.max_depth: must be within 0..%d", SCN_MAX_DEPTH);
    s->max_depth = (int)d;
    return CORE_OK;
}

/* ---- entry ----------------------------------------------------------------------------- */
static int load_root(ctx *c, const cJSON *root, scn_scene *s, lvl__json_info *info)
{
    static const char *const keys[] = { "name",    "mesh",   "spawn",  "ambient", "background",
                                        "lights",  "cameras", "movers", "render",  NULL };
    if (!cJSON_IsObject(root))
        return fail(c, root, CORE_EPARSE, "a level is a JSON object, got %s", type_name(root));
    int rc = check_keys(c, root, "", keys);
    if (rc) return rc;
    const cJSON *v;
    if ((v = member(root, "name")) && (rc = want_string(c, v, "name", s->name, sizeof s->name)))
        return rc;
    if (!(v = member(root, "mesh")))
        return fail(c, root, CORE_EINVAL, "missing required key \"mesh\"");
    if ((rc = want_string(c, v, "mesh", info->mesh, sizeof info->mesh))) return rc;
    info->mesh_line = line_of(c, v);
    if ((v = member(root, "spawn")) && (rc = read_spawn(c, v, s))) return rc;
    if ((v = member(root, "ambient")) && (rc = want_colour(c, v, "ambient", s->ambient))) return rc;
    if ((v = member(root, "background")) && (rc = want_colour(c, v, "background", s->background)))
        return rc;
    if ((v = member(root, "lights")) && (rc = read_lights(c, v, s))) return rc;
    if ((v = member(root, "cameras")) && (rc = read_cameras(c, v, s))) return rc;
    if ((v = member(root, "movers")) && (rc = read_movers(c, v, s, info))) return rc;
    if ((v = member(root, "render")) && (rc = read_render(c, v, s))) return rc;
    return CORE_OK;
}

static mtx_t g_cjson_mtx;
static once_flag g_cjson_once = ONCE_FLAG_INIT;
static void cjson_lock_init(void) { mtx_init(&g_cjson_mtx, mtx_plain); }

int lvl__json_load(const char *path, const char *text, size_t len, scn_scene *s,
                   lvl__json_info *info, char *err, size_t err_size)
{
    memset(info, 0, sizeof *info);
    // cJSON would stop at a NUL and call the rest the end of the text.
    const char *nul = memchr(text, '\0', len);
    if (nul)
        return lvl__fail(err, err_size, CORE_EPARSE, "%s:%d: NUL byte in the level file", path,
                         lvl__line_at(text, (size_t)(nul - text)));
    // cJSON 1.7 writes a global error position on every parse: one at a time.
    call_once(&g_cjson_once, cjson_lock_init);
    const char *end = NULL;
    mtx_lock(&g_cjson_mtx);
    cJSON *root = cJSON_ParseWithLengthOpts(text, len + 1, &end, /* require_null_terminated= */ 1);
    mtx_unlock(&g_cjson_mtx);
    if (!root) {
        size_t off = end && end >= text && end <= text + len ? (size_t)(end - text) : 0;
        char near[24] = "";
        size_t k = 0;
        for (size_t i = off; i < len && k + 1 < sizeof near && text[i] != '\n' && text[i] != '\r'; i++)
            near[k++] = (unsigned char)text[i] < 32 ? ' ' : text[i];
        near[k] = '\0';
        if (off >= len || !near[0])
            return lvl__fail(err, err_size, CORE_EPARSE, "%s:%d: JSON syntax error at the end of the file",
                             path, lvl__line_at(text, off));
        return lvl__fail(err, err_size, CORE_EPARSE, "%s:%d: JSON syntax error near \"%s\"", path,
                         lvl__line_at(text, off), near);
    }
    ctx c = { .file = path, .err = err, .err_size = err_size };
    index_build(&c.ix, text, len, root);
    int rc = load_root(&c, root, s, info);
    core_free(c.ix.slot);
    cJSON_Delete(root);
    return rc;
}

void lvl__json_info_free(lvl__json_info *info)
{
    core_free(info->mover_lines);
    info->mover_lines = NULL;
}
