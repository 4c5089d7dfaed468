/* lvl_obj: a Wavefront OBJ + MTL mesh -> scene materials, textures, objects,
 * vertices and triangles.
 *
 * tinyobjloader reports no line numbers and lets bad input through (a "nan"
 * reads as 0, an out-of-range index is skipped with a warning), so both
 * files are pre-scanned here first, line by line, and every problem becomes
 * one "file:line: message". The pre-scan also writes the cleaned text that
 * tinyobjloader then parses (obj_shim): only the lines Mirage uses, inline
 * comments cut, a lone trailing '.' after a number blanked, one "mtllib" at
 * the top standing for all the MTL files (their cleaned text concatenated),
 * "newmtl" lines in one spelling. Line structure is kept, so both parsers
 * see the same faces in the same order.
 *
 * Classification (DESIGN §2): mirror = illum 3/5/8 with max(Ks) > 0; glass =
 * illum 4/6/7/9 (Ni <= 1 -> 1.5, Tf all zero -> 1); else diffuse. A
 * material is smooth when every face that uses it carries usable vn.
 */
#include <float.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <stb_image.h>

#include "lvl_local.h"
#include "obj_shim.h"

#define MAX_UNKNOWN_KEYWORDS 8 /* distinct unknown OBJ keywords warned about */
#define MAX_DOT_WARNINGS 5     /* lone-trailing-dot lines warned about, per file */
#define MAX_UNKNOWN_MATERIALS 8 /* usemtl names in no MTL warned about one by one */

/* ---- text: lines, tokens, numbers ------------------------------------------------ */
typedef struct line_iter {
    const char *s;
    size_t n, i;
    int no; /* 1-based number of the line last returned */
} line_iter;

/* Lines end at "\n", "\r\n" or a lone "\r", as tinyobjloader's safeGetline. */
static bool next_line(line_iter *it, const char **line, size_t *len)
{
    if (it->i >= it->n) return false;
    size_t b = it->i, e = b;
    while (e < it->n && it->s[e] != '\n' && it->s[e] != '\r') e++;
    *line = it->s + b;
    *len = e - b;
    if (e < it->n && it->s[e] == '\r' && e + 1 < it->n && it->s[e + 1] == '\n') e++;
    it->i = e < it->n ? e + 1 : e;
    it->no++;
    return true;
}

typedef struct tok {
    const char *p;
    size_t n;
    size_t off; /* from the start of the line */
} tok;

/* The next space/tab-separated token; a token starting with '#' ends the line. */
static bool next_tok(const char *line, size_t len, size_t *pos, tok *t)
{
    size_t i = *pos;
    while (i < len && (line[i] == ' ' || line[i] == '\t')) i++;
    if (i >= len || line[i] == '#') {
        *pos = len;
        return false;
    }
    size_t b = i;
    while (i < len && line[i] != ' ' && line[i] != '\t') i++;
    *t = (tok){ line + b, i - b, b };
    *pos = i;
    return true;
}

/* Where the line's content ends: before an inline comment, trailing blanks cut. */
static size_t content_end(const char *line, size_t len)
{
    size_t pos = 0, end = 0;
    tok t;
    while (next_tok(line, len, &pos, &t)) end = t.off + t.n;
    return end;
}

static bool tok_is(tok t, const char *word)
{
    return t.n == strlen(word) && memcmp(t.p, word, t.n) == 0;
}

typedef enum num_status {
    NUM_OK,
    NUM_TRAILING_DOT, /* a valid number followed by one stray '.': read without it */
    NUM_BAD,
    NUM_NONFINITE,    /* nan, inf */
    NUM_RANGE,        /* overflows a float */
} num_status;

static bool is_digit(char c) { return c >= '0' && c <= '9'; }

/* Strict decimal: [+-] digits [. digits] [e [+-] digits], at least one digit
 * before the exponent. strtod's extras (hex, "inf", "nan") are not numbers. */
static num_status scan_number(const char *p, size_t n, double *out)
{
    size_t i = 0, digits = 0;
    bool dot = false, exp = false;
    if (i < n && (p[i] == '+' || p[i] == '-')) i++;
    size_t body = i;
    while (i < n && is_digit(p[i])) i++, digits++;
    if (i < n && p[i] == '.') {
        dot = true;
        i++;
        while (i < n && is_digit(p[i])) i++, digits++;
    }
    if (digits > 0 && i < n && (p[i] == 'e' || p[i] == 'E')) {
        size_t j = i + 1;
        if (j < n && (p[j] == '+' || p[j] == '-')) j++;
        size_t ed = 0;
        while (j < n && is_digit(p[j])) j++, ed++;
        if (ed > 0) {
            exp = true;
            i = j;
        }
    }
    num_status st = NUM_OK;
    if (digits == 0 || i + 1 < n || (i + 1 == n && !(p[i] == '.' && (dot || exp)))) {
        if (n - body >= 3 && (strncmp(p + body, "nan", 3) == 0 || strncmp(p + body, "NaN", 3) == 0 ||
                              strncmp(p + body, "NAN", 3) == 0 || strncmp(p + body, "inf", 3) == 0 ||
                              strncmp(p + body, "Inf", 3) == 0 || strncmp(p + body, "INF", 3) == 0))
            return NUM_NONFINITE;
        return NUM_BAD;
    }
    if (i + 1 == n) st = NUM_TRAILING_DOT;
    char buf[128];
    if (i >= sizeof buf) return NUM_BAD; // no honest coordinate is 128 characters long
    memcpy(buf, p, i);
    buf[i] = '\0';
    double d = strtod(buf, NULL);
    if (!isfinite(d) || fabs(d) > FLT_MAX) return NUM_RANGE;
    *out = d;
    return st;
}

/* ---- growing text buffer ------------------------------------------------------------ */
typedef struct sbuf {
    char *p;
    size_t n, cap;
} sbuf;

static void sb_put(sbuf *b, const char *s, size_t n)
{
    b->p = core_grow(b->p, 1, b->n + n + 1, &b->cap);
    memcpy(b->p + b->n, s, n);
    b->n += n;
    b->p[b->n] = '\0';
}

static void sb_str(sbuf *b, const char *s) { sb_put(b, s, strlen(s)); }

/* ---- OBJ pre-scan ----------------------------------------------------------------------- */
typedef struct mtl_ref {
    char path[SCN_PATH_MAX]; /* as written, joined to the OBJ's folder (messages) */
    char real[PATH_MAX];     /* its real path (read, deduplicated by) */
    int line;                /* the mtllib line */
} mtl_ref;

typedef struct use_ref {
    char name[SCN_NAME_MAX];
    int line;
} use_ref;

typedef struct obj_scan {
    const char *file;
    sbuf out;                /* cleaned OBJ text */
    mtl_ref *mtls;
    size_t mtl_count, mtl_cap;
    use_ref *uses;           /* first usemtl line of each distinct name */
    size_t use_count, use_cap;
    core_strmap use_names;   /* -> index into uses */
    core_strmap mtl_reals;   /* -> index into mtls */
    uint64_t v, vt, vn;      /* counts so far */
    uint64_t faces, tris;
    int dots;                /* lone trailing dots seen */
    char unknown[MAX_UNKNOWN_KEYWORDS][16];
    int unknown_count;
    char *err;
    size_t err_size;
} obj_scan;

static int scan_fail(obj_scan *sc, int line, int code, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));
static int scan_fail(obj_scan *sc, int line, int code, const char *fmt, ...)
{
    char msg[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    snprintf(sc->err, sc->err_size, "%s:%d: %s", sc->file, line, msg);
    return code;
}

/* Checks the numbers of a v/vn/vt (or MTL) line; patches lone trailing dots
 * to blanks in the copy at out[base + offset]. */
static int scan_numbers(const char *file, int line, const char *what, const char *text,
                        size_t len, size_t pos, int min, int max, double *vals, char *patch,
                        int *dots, char *err, size_t err_size)
{
    tok t;
    int n = 0;
    while (next_tok(text, len, &pos, &t)) {
        double d = 0;
        num_status st = scan_number(t.p, t.n, &d);
        switch (st) {
        case NUM_BAD:
            return lvl__fail(err, err_size, CORE_EPARSE, "%s:%d: %s: \"%.*s\" is not a number",
                             file, line, what, (int)CORE_MIN(t.n, 40), t.p);
        case NUM_NONFINITE:
            return lvl__fail(err, err_size, CORE_EPARSE, "%s:%d: %s: non-finite number \"%.*s\"",
                             file, line, what, (int)CORE_MIN(t.n, 40), t.p);
        case NUM_RANGE:
            return lvl__fail(err, err_size, CORE_ERANGE,
                             "%s:%d: %s: \"%.*s\" is out of range (not a finite float)", file,
                             line, what, (int)CORE_MIN(t.n, 40), t.p);
        case NUM_TRAILING_DOT:
            // One line each for the first few; lvl__obj_load sums up the rest.
            if ((*dots)++ < MAX_DOT_WARNINGS)
                core_log(CORE_LOG_WARN, "level",
                         "%s:%d: lone trailing '.' after the number \"%.*s\" (read as %.*s)",
                         file, line, (int)CORE_MIN(t.n, 40), t.p, (int)CORE_MIN(t.n - 1, 40), t.p);
            if (patch) patch[t.off + t.n - 1] = ' ';
            break;
        case NUM_OK:
            break;
        }
        if (n < max && vals) vals[n] = d;
        n++;
    }
    if (n < min || n > max) {
        if (min == max)
            return lvl__fail(err, err_size, CORE_EPARSE, "%s:%d: %s: expected %d number%s, got %d",
                             file, line, what, min, min == 1 ? "" : "s", n);
        return lvl__fail(err, err_size, CORE_EPARSE, "%s:%d: %s: expected %d to %d numbers, got %d",
                         file, line, what, min, max, n);
    }
    return CORE_OK;
}

/* One OBJ index: [+-]digits, non-zero, within the count so far. */
static int scan_index(obj_scan *sc, int line, const char *part, size_t n, const char *what,
                      uint64_t count, const char *plural)
{
    size_t i = 0;
    bool neg = false;
    if (i < n && (part[i] == '+' || part[i] == '-')) neg = part[i++] == '-';
    if (i >= n || n - i > 10)
        return scan_fail(sc, line, CORE_EPARSE, "f: bad %s index \"%.*s\"", what,
                         (int)CORE_MIN(n, 20), part);
    uint64_t v = 0;
    for (; i < n; i++) {
        if (!is_digit(part[i]))
            return scan_fail(sc, line, CORE_EPARSE, "f: bad %s index \"%.*s\"", what,
                             (int)CORE_MIN(n, 20), part);
        v = v * 10 + (uint64_t)(part[i] - '0');
    }
    if (v == 0)
        return scan_fail(sc, line, CORE_ERANGE, "f: %s index 0 is not allowed (OBJ counts from 1)",
                         what);
    if (v > count)
        return scan_fail(sc, line, CORE_ERANGE,
                         "f: %s index %s%llu is out of range (%llu %s so far)", what, neg ? "-" : "",
                         (unsigned long long)v, (unsigned long long)count, plural);
    return CORE_OK;
}

/* "v", "v/vt", "v//vn" or "v/vt/vn". */
static int scan_corner(obj_scan *sc, int line, tok t)
{
    const char *part[3] = { t.p, NULL, NULL };
    size_t len[3] = { t.n, 0, 0 };
    int parts = 1;
    for (size_t i = 0; i < t.n; i++) {
        if (t.p[i] != '/') continue;
        if (parts == 3)
            return scan_fail(sc, line, CORE_EPARSE, "f: \"%.*s\" is not a vertex reference",
                             (int)CORE_MIN(t.n, 40), t.p);
        len[parts - 1] = (size_t)(t.p + i - part[parts - 1]);
        part[parts] = t.p + i + 1;
        len[parts] = t.n - i - 1;
        parts++;
    }
    bool bad = len[0] == 0 || (parts == 2 && len[1] == 0) || (parts == 3 && len[2] == 0);
    if (bad)
        return scan_fail(sc, line, CORE_EPARSE, "f: \"%.*s\" is not a vertex reference",
                         (int)CORE_MIN(t.n, 40), t.p);
    int rc = scan_index(sc, line, part[0], len[0], "vertex", sc->v, "vertices");
    if (!rc && parts >= 2 && len[1])
        rc = scan_index(sc, line, part[1], len[1], "texcoord", sc->vt, "texcoords");
    if (!rc && parts == 3) rc = scan_index(sc, line, part[2], len[2], "normal", sc->vn, "normals");
    return rc;
}

static const char *const ignored_keywords[] = {
    "s", "l", "p", "vp", "cstype", "deg", "bmat", "step", "curv", "curv2", "surf", "parm",
    "trim", "hole", "scrv", "sp", "end", "con", "mg", "lod", "usemap", "maplib", "shadow_obj",
    "trace_obj", "ctech", "stech", "bevel", "c_interp", "d_interp", "call", "csh", "vw", "t",
    NULL,
};

static void warn_unknown(obj_scan *sc, int line, tok kw)
{
    for (int i = 0; i < sc->unknown_count; i++)
        if (strlen(sc->unknown[i]) == kw.n && memcmp(sc->unknown[i], kw.p, kw.n) == 0) return;
    if (sc->unknown_count >= MAX_UNKNOWN_KEYWORDS) return;
    snprintf(sc->unknown[sc->unknown_count++], sizeof sc->unknown[0], "%.*s",
             (int)CORE_MIN(kw.n, 15), kw.p);
    char name[48];
    snprintf(name, sizeof name, "%.*s", (int)CORE_MIN(kw.n, 40), kw.p);
    lvl__printable(name);
    core_log(CORE_LOG_WARN, "level", "%s:%d: unknown OBJ keyword \"%s\" ignored", sc->file, line,
             name);
}

static int scan_mtllib(obj_scan *sc, int line, const char *text, size_t len, size_t pos,
                       const char *dir)
{
    // File names split at blanks; "\ " keeps a blank in a name (as tinyobjloader).
    int names = 0;
    size_t end = content_end(text, len);
    while (pos < end) {
        while (pos < end && (text[pos] == ' ' || text[pos] == '\t')) pos++;
        if (pos >= end) break;
        char name[SCN_PATH_MAX];
        size_t k = 0;
        while (pos < end && text[pos] != ' ' && text[pos] != '\t') {
            if (text[pos] == '\\' && pos + 1 < end && text[pos + 1] == ' ') pos++;
            if (k + 1 >= sizeof name)
                return scan_fail(sc, line, CORE_ERANGE, "mtllib: file name too long");
            name[k++] = text[pos++];
        }
        name[k] = '\0';
        names++;
        char path[SCN_PATH_MAX], real[PATH_MAX], reason[PATH_MAX + 160];
        int rc = lvl__resolve(dir, name, path, sizeof path, real, sizeof real, reason, sizeof reason);
        if (rc)
            return scan_fail(sc, line, rc, "cannot open material library \"%s\": %s", path[0] ? path : name,
                             reason);
        uint32_t at = core_strmap_put(&sc->mtl_reals, real, strlen(real), (uint32_t)sc->mtl_count);
        if (at != sc->mtl_count) continue; // one file, however it is spelt
        if (sc->mtl_count >= LVL_MAX_FILES)
            return scan_fail(sc, line, CORE_ERANGE, "mtllib: more than %u material libraries", LVL_MAX_FILES);
        sc->mtls = core_grow(sc->mtls, sizeof *sc->mtls, sc->mtl_count + 1, &sc->mtl_cap);
        mtl_ref *m = &sc->mtls[sc->mtl_count++];
        snprintf(m->path, sizeof m->path, "%s", path);
        snprintf(m->real, sizeof m->real, "%s", real);
        m->line = line;
    }
    if (names == 0) return scan_fail(sc, line, CORE_EPARSE, "mtllib without a file name");
    return CORE_OK;
}

static int scan_obj(obj_scan *sc, const char *text, size_t len, const char *dir)
{
    const char *nul = memchr(text, '\0', len);
    if (nul)
        return scan_fail(sc, lvl__line_at(text, (size_t)(nul - text)), CORE_EPARSE,
                         "NUL byte (is this a binary file?)");
    line_iter it = { text, len, 0, 0 };
    const char *line;
    size_t n;
    while (next_line(&it, &line, &n)) {
        size_t pos = 0;
        tok kw;
        if (!next_tok(line, n, &pos, &kw)) {
            sb_put(&sc->out, "\n", 1);
            continue;
        }
        size_t end = content_end(line, n);
        size_t at = sc->out.n;   // where this line's copy starts
        int rc = CORE_OK;
        if (tok_is(kw, "v") || tok_is(kw, "vn") || tok_is(kw, "vt")) {
            sb_put(&sc->out, line, end);
            char *patch = sc->out.p + at;
            if (kw.n == 1) {
                rc = scan_numbers(sc->file, it.no, "v", line, end, pos, 3, 7, NULL, patch,
                                  &sc->dots, sc->err, sc->err_size);
                sc->v++;
            } else if (kw.p[1] == 'n') {
                rc = scan_numbers(sc->file, it.no, "vn", line, end, pos, 3, 3, NULL, patch,
                                  &sc->dots, sc->err, sc->err_size);
                sc->vn++;
            } else {
                rc = scan_numbers(sc->file, it.no, "vt", line, end, pos, 1, 3, NULL, patch,
                                  &sc->dots, sc->err, sc->err_size);
                sc->vt++;
            }
            if (rc) return rc;
            if (sc->v > INT32_MAX || sc->vn > INT32_MAX || sc->vt > INT32_MAX)
                return scan_fail(sc, it.no, CORE_ERANGE, "too many vertices");
        } else if (tok_is(kw, "f")) {
            uint64_t corners = 0;
            tok t;
            while (next_tok(line, end, &pos, &t)) {
                if ((rc = scan_corner(sc, it.no, t))) return rc;
                corners++;
            }
            if (corners < 3)
                return scan_fail(sc, it.no, CORE_EPARSE,
                                 "f: a face needs at least 3 vertices, got %llu",
                                 (unsigned long long)corners);
            sc->faces++;
            sc->tris += corners - 2;
            if (sc->tris > LVL_MAX_TRIANGLES)
                return scan_fail(sc, it.no, CORE_ERANGE, "more than %u triangles",
                                 LVL_MAX_TRIANGLES);
            sb_put(&sc->out, line, end);
        } else if (tok_is(kw, "o") || tok_is(kw, "g")) {
            // The name as tinyobjloader forms it: o takes the rest of the line,
            // g joins its names with single blanks.
            size_t name_len = 0;
            int names = 0;
            tok t;
            size_t p2 = pos, first = 0, last = 0;
            while (next_tok(line, end, &p2, &t)) {
                if (!names) first = t.off;
                last = t.off + t.n;
                name_len += t.n + (names ? 1 : 0);
                names++;
            }
            if (kw.p[0] == 'o' && names) name_len = last - first;
            if (name_len >= SCN_NAME_MAX)
                return scan_fail(sc, it.no, CORE_ERANGE, "%c: name longer than %d bytes",
                                 kw.p[0], SCN_NAME_MAX - 1);
            if (names)
                sb_put(&sc->out, line, end);
            else
                sb_str(&sc->out, "g "); // a nameless o or g: faces go to ""
        } else if (tok_is(kw, "usemtl")) {
            tok name, extra;
            if (!next_tok(line, end, &pos, &name))
                return scan_fail(sc, it.no, CORE_EPARSE, "usemtl without a material name");
            if (next_tok(line, end, &pos, &extra))
                return scan_fail(sc, it.no, CORE_EPARSE,
                                 "usemtl: material names with blanks are not supported");
            if (name.n >= SCN_NAME_MAX)
                return scan_fail(sc, it.no, CORE_ERANGE, "usemtl: name longer than %d bytes",
                                 SCN_NAME_MAX - 1);
            if (core_strmap_put(&sc->use_names, name.p, name.n, (uint32_t)sc->use_count) == sc->use_count) {
                sc->uses = core_grow(sc->uses, sizeof *sc->uses, sc->use_count + 1, &sc->use_cap);
                use_ref *u = &sc->uses[sc->use_count++];
                snprintf(u->name, sizeof u->name, "%.*s", (int)name.n, name.p);
                u->line = it.no;
            }
            sb_str(&sc->out, "usemtl ");
            sb_put(&sc->out, name.p, name.n);
        } else if (tok_is(kw, "mtllib")) {
            if ((rc = scan_mtllib(sc, it.no, line, n, pos, dir))) return rc;
        } else {
            bool known = false;
            for (int i = 0; ignored_keywords[i] && !known; i++) known = tok_is(kw, ignored_keywords[i]);
            if (!known) warn_unknown(sc, it.no, kw);
        }
        sb_put(&sc->out, "\n", 1);
    }
    if (sc->faces == 0)
        return lvl__fail(sc->err, sc->err_size, CORE_EINVAL,
                         "%s: no faces (a level needs at least one \"f\" line)", sc->file);
    return CORE_OK;
}

/* ---- MTL pre-scan -------------------------------------------------------------------- */
typedef struct mtl_rec {
    char name[SCN_NAME_MAX];
    uint32_t file;          /* index into obj_scan.mtls */
    int line;               /* newmtl */
    int map_line;           /* last map_Kd, 0 when none */
    bool has_kd;
} mtl_rec;

typedef struct mtl_scan {
    sbuf out;               /* all MTL files, cleaned, concatenated */
    mtl_rec *recs;
    size_t count, cap;
    core_strmap names;      /* -> index into recs */
} mtl_scan;

static int scan_mtl(mtl_scan *ms, uint32_t file_index, const char *file, const char *text,
                    size_t len, int *dots, char *err, size_t err_size)
{
    const char *nul = memchr(text, '\0', len);
    if (nul)
        return lvl__fail(err, err_size, CORE_EPARSE, "%s:%d: NUL byte (is this a binary file?)",
                         file, lvl__line_at(text, (size_t)(nul - text)));
    static const char *const colours[] = { "Kd", "Ks", "Ke", "Tf", "Kt", NULL };
    mtl_rec *cur = NULL;
    line_iter it = { text, len, 0, 0 };
    const char *line;
    size_t n;
    while (next_line(&it, &line, &n)) {
        size_t pos = 0;
        tok kw;
        if (!next_tok(line, n, &pos, &kw)) {
            sb_put(&ms->out, "\n", 1);
            continue;
        }
        size_t end = content_end(line, n);
        int rc = CORE_OK;
        bool colour = false;
        for (int i = 0; colours[i] && !colour; i++) colour = tok_is(kw, colours[i]);
        bool used = colour || tok_is(kw, "Ni") || tok_is(kw, "Ns") || tok_is(kw, "illum") ||
                    tok_is(kw, "map_Kd");
        if (used && !cur)
            return lvl__fail(err, err_size, CORE_EPARSE, "%s:%d: \"%.*s\" before any newmtl", file,
                             it.no, (int)kw.n, kw.p);
        if (tok_is(kw, "newmtl")) {
            tok name, extra;
            if (!next_tok(line, end, &pos, &name))
                return lvl__fail(err, err_size, CORE_EPARSE, "%s:%d: newmtl without a name", file,
                                 it.no);
            if (next_tok(line, end, &pos, &extra))
                return lvl__fail(err, err_size, CORE_EPARSE,
                                 "%s:%d: newmtl: material names with blanks are not supported",
                                 file, it.no);
            if (name.n >= SCN_NAME_MAX)
                return lvl__fail(err, err_size, CORE_ERANGE,
                                 "%s:%d: newmtl: name longer than %d bytes", file, it.no,
                                 SCN_NAME_MAX - 1);
            uint32_t first = core_strmap_put(&ms->names, name.p, name.n, (uint32_t)ms->count);
            if (first != ms->count)
                return lvl__fail(err, err_size, CORE_EINVAL,
                                 "%s:%d: material \"%.*s\" is defined twice", file, it.no,
                                 (int)name.n, name.p);
            if (ms->count >= LVL_MAX_MATERIALS)
                return lvl__fail(err, err_size, CORE_ERANGE, "%s:%d: more than %u materials", file, it.no,
                                 LVL_MAX_MATERIALS);
            ms->recs = core_grow(ms->recs, sizeof *ms->recs, ms->count + 1, &ms->cap);
            cur = &ms->recs[ms->count++];
            memset(cur, 0, sizeof *cur);
            snprintf(cur->name, sizeof cur->name, "%.*s", (int)name.n, name.p);
            cur->file = file_index;
            cur->line = it.no;
            sb_str(&ms->out, "newmtl ");
            sb_put(&ms->out, name.p, name.n);
        } else if (colour) {
            double v[3] = { 0, 0, 0 };
            char what[8];
            snprintf(what, sizeof what, "%.*s", (int)kw.n, kw.p);
            // "Kd r" means r r r (MTL spec); any other count but 3 is an error.
            int got = 0;
            tok t;
            size_t p2 = pos;
            while (next_tok(line, end, &p2, &t)) got++;
            int want = got == 1 ? 1 : 3;
            rc = scan_numbers(file, it.no, what, line, end, pos, want, want, v, NULL, dots, err, err_size);
            if (rc) return rc;
            if (got == 1) v[1] = v[2] = v[0];
            if (v[0] < 0 || v[1] < 0 || v[2] < 0)
                return lvl__fail(err, err_size, CORE_ERANGE, "%s:%d: %s: must be >= 0", file, it.no,
                                 what);
            if (tok_is(kw, "Kd")) cur->has_kd = true;
            char buf[160];
            snprintf(buf, sizeof buf, "%s %.9g %.9g %.9g", what, v[0], v[1], v[2]);
            sb_str(&ms->out, buf);
        } else if (tok_is(kw, "Ni") || tok_is(kw, "Ns")) {
            double v = 0;
            char what[4];
            snprintf(what, sizeof what, "%.*s", (int)kw.n, kw.p);
            rc = scan_numbers(file, it.no, what, line, end, pos, 1, 1, &v, NULL, dots, err, err_size);
            if (rc) return rc;
            if (what[1] == 's' && v < 0)
                return lvl__fail(err, err_size, CORE_ERANGE, "%s:%d: Ns: must be >= 0", file, it.no);
            char buf[64];
            snprintf(buf, sizeof buf, "%s %.9g", what, v);
            sb_str(&ms->out, buf);
        } else if (tok_is(kw, "illum")) {
            tok t, extra;
            bool ok = next_tok(line, end, &pos, &t) && !next_tok(line, end, &pos, &extra) &&
                      t.n <= 2;
            int v = 0;
            for (size_t i = 0; ok && i < t.n; i++) {
                ok = is_digit(t.p[i]);
                v = v * 10 + (t.p[i] - '0');
            }
            if (!ok || v > 10)
                return lvl__fail(err, err_size, CORE_EPARSE,
                                 "%s:%d: illum: expected one integer 0..10", file, it.no);
            char buf[32];
            snprintf(buf, sizeof buf, "illum %d", v);
            sb_str(&ms->out, buf);
        } else if (tok_is(kw, "map_Kd")) {
            tok t;
            bool name = false, options = false;
            size_t p2 = pos;
            while (next_tok(line, end, &p2, &t)) {
                if (t.p[0] == '-') options = true;
                else name = true;
            }
            if (!name)
                return lvl__fail(err, err_size, CORE_EPARSE, "%s:%d: map_Kd without a file name",
                                 file, it.no);
            if (options)
                core_log(CORE_LOG_WARN, "level", "%s:%d: map_Kd options are ignored by Mirage",
                         file, it.no);
            cur->map_line = it.no;
            sb_put(&ms->out, line + kw.off, end - kw.off);
        }
        // Everything else (Ka, d, Tr, other maps, ...) Mirage does not use.
        sb_put(&ms->out, "\n", 1);
    }
    return CORE_OK;
}

/* ---- textures ---------------------------------------------------------------------------- */
/* The texture named `name` by map_Kd at mtl_file:line (a file in folder
 * mdir) as a scene texture: one per real path, however it is spelt; at most
 * LVL_MAX_TEXTURES of them, LVL_MAX_TEXTURE_TEXELS decoded texels in all. */
static int load_texture(scn_scene *s, core_strmap *seen, const char *mdir, const char *name,
                        const char *mtl_file, int line, int32_t *index, char *err, size_t err_size)
{
    char path[SCN_PATH_MAX], real[PATH_MAX], reason[PATH_MAX + 160];
    int rc = lvl__resolve(mdir, name, path, sizeof path, real, sizeof real, reason, sizeof reason);
    if (rc)
        return lvl__fail(err, err_size, rc, "%s:%d: cannot load texture \"%s\": %s", mtl_file, line,
                         path[0] ? path : name, reason);
    uint32_t known = core_strmap_get(seen, real, strlen(real));
    if (known != CORE_STRMAP_NONE) {
        *index = (int32_t)known;
        return CORE_OK;
    }
    if (s->texture_count >= LVL_MAX_TEXTURES)
        return lvl__fail(err, err_size, CORE_ERANGE,
                         "%s:%d: texture \"%s\": more than %u distinct textures in the level", mtl_file,
                         line, path, LVL_MAX_TEXTURES);
    char *data = NULL;
    size_t len = 0;
    rc = lvl__read_file(real, &data, &len, reason, sizeof reason);
    if (rc)
        return lvl__fail(err, err_size, rc, "%s:%d: cannot load texture \"%s\": %s", mtl_file, line,
                         path, reason);
    int w = 0, h = 0, comp = 0;
    if (len > INT32_MAX || !stbi_info_from_memory((const stbi_uc *)data, (int)len, &w, &h, &comp)) {
        core_free(data);
        return lvl__fail(err, err_size, CORE_EPARSE, "%s:%d: cannot load texture \"%s\": %s",
                         mtl_file, line, path, stbi_failure_reason());
    }
    if (w > LVL_MAX_TEXTURE_DIM || h > LVL_MAX_TEXTURE_DIM) {
        core_free(data);
        return lvl__fail(err, err_size, CORE_ERANGE,
                         "%s:%d: texture \"%s\" is %dx%d, larger than %d in width or height",
                         mtl_file, line, path, w, h, LVL_MAX_TEXTURE_DIM);
    }
    uint64_t texels = (uint64_t)w * (uint64_t)h;
    for (uint32_t i = 0; i < s->texture_count; i++) texels += (uint64_t)s->textures[i].width * s->textures[i].height;
    if (texels > LVL_MAX_TEXTURE_TEXELS) {
        core_free(data);
        return lvl__fail(err, err_size, CORE_ERANGE,
                         "%s:%d: texture \"%s\" (%dx%d) takes the level's textures past %u Mi texels "
                         "decoded", mtl_file, line, path, w, h, LVL_MAX_TEXTURE_TEXELS >> 20);
    }
    stbi_uc *rgba = stbi_load_from_memory((const stbi_uc *)data, (int)len, &w, &h, &comp, 4);
    core_free(data);
    if (!rgba)
        return lvl__fail(err, err_size, CORE_EPARSE, "%s:%d: cannot load texture \"%s\": %s",
                         mtl_file, line, path, stbi_failure_reason());
    scn_texture t;
    memset(&t, 0, sizeof t);
    snprintf(t.path, sizeof t.path, "%s", path);
    t.width = (uint32_t)w;
    t.height = (uint32_t)h;
    t.rgba = rgba; // stb_image allocates with malloc: scn_destroy frees it
    *index = (int32_t)scn_add_texture(s, &t);
    core_strmap_put(seen, real, strlen(real), (uint32_t)*index);
    return CORE_OK;
}

/* ---- materials --------------------------------------------------------------------------- */
static scn_mat_kind classify(int illum, const float ks[3])
{
    float ks_max = CORE_MAX(ks[0], CORE_MAX(ks[1], ks[2]));
    if ((illum == 3 || illum == 5 || illum == 8) && ks_max > 0) return SCN_MAT_MIRROR;
    if (illum == 4 || illum == 6 || illum == 7 || illum == 9) return SCN_MAT_GLASS;
    return SCN_MAT_DIFFUSE;
}

static void material_from_mtl(scn_material *m, const obj_shim_material *sm, const mtl_rec *rec)
{
    memset(m, 0, sizeof *m); // the content hash reads every byte
    snprintf(m->name, sizeof m->name, "%s", rec->name);
    m->illum = sm->illum;
    memcpy(m->kd, sm->kd, sizeof m->kd);
    // tinyobjloader gives a textured material without Kd 0.6; Mirage shows the texture as is.
    if (!rec->has_kd && sm->map_kd) m->kd[0] = m->kd[1] = m->kd[2] = 1.0f;
    memcpy(m->ks, sm->ks, sizeof m->ks);
    memcpy(m->ke, sm->ke, sizeof m->ke);
    memcpy(m->tf, sm->tf, sizeof m->tf);
    m->ns = sm->ns;
    m->ni = sm->ni;
    m->kind = classify(m->illum, m->ks);
    if (m->tf[0] == 0 && m->tf[1] == 0 && m->tf[2] == 0) m->tf[0] = m->tf[1] = m->tf[2] = 1.0f;
    if (!(m->ni > 1.0f)) m->ni = 1.5f;
    m->texture = -1;
}

static void material_default(scn_material *m, const scn_scene *s)
{
    memset(m, 0, sizeof *m);
    // "default" unless an MTL material already has that name.
    snprintf(m->name, sizeof m->name, "%s", scn_find_material(s, "default") < 0 ? "default" : "(default)");
    m->kind = SCN_MAT_DIFFUSE;
    m->illum = 1;
    m->kd[0] = m->kd[1] = m->kd[2] = 0.8f;
    m->ns = 1.0f;
    m->tf[0] = m->tf[1] = m->tf[2] = 1.0f;
    m->ni = 1.5f;
    m->texture = -1;
}

/* ---- geometry ------------------------------------------------------------------------------- */
typedef struct vkey {
    uint32_t object;
    int32_t v, vt, vn;   /* vn = -1 for facet-normal vertices */
    uint32_t n[3];       /* facet normal bits (0 for smooth vertices) */
} vkey;

typedef struct vmap {
    uint32_t *slot;      /* vertex index + 1; 0 = empty */
    vkey *keys;          /* per vertex */
    size_t mask;
} vmap;

static uint64_t hash_key(const vkey *k)
{
    const unsigned char *b = (const unsigned char *)k;
    uint64_t h = 1469598103934665603ull;
    for (size_t i = 0; i < sizeof *k; i++) h = (h ^ b[i]) * 1099511628211ull;
    return h ^ (h >> 29);
}

static uint32_t vertex_for(scn_scene *s, vmap *vm, const vkey *k, const scn_vertex *v)
{
    size_t h = (size_t)hash_key(k) & vm->mask;
    for (;;) {
        uint32_t e = vm->slot[h];
        if (!e) break;
        if (memcmp(&vm->keys[e - 1], k, sizeof *k) == 0) return e - 1;
        h = (h + 1) & vm->mask;
    }
    uint32_t idx = scn_add_vertex(s, v);
    vm->keys[idx] = *k;
    vm->slot[h] = idx + 1;
    return idx;
}

static bool unit_normal(const float *n, float out[3])
{
    double l = sqrt((double)n[0] * n[0] + (double)n[1] * n[1] + (double)n[2] * n[2]);
    if (!(l > 1e-20) || !isfinite(l)) return false;
    for (int i = 0; i < 3; i++) {
        out[i] = (float)(n[i] / l);
        if (out[i] == 0) out[i] = 0; // -0 and +0: one vertex key
    }
    return true;
}

/* The unit facet normal, false for a degenerate triangle. */
static bool facet_normal(const float *a, const float *b, const float *c, float out[3])
{
    double e1[3], e2[3], n[3];
    for (int i = 0; i < 3; i++) e1[i] = (double)b[i] - a[i], e2[i] = (double)c[i] - a[i];
    n[0] = e1[1] * e2[2] - e1[2] * e2[1];
    n[1] = e1[2] * e2[0] - e1[0] * e2[2];
    n[2] = e1[0] * e2[1] - e1[1] * e2[0];
    double l = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    double l1 = sqrt(e1[0] * e1[0] + e1[1] * e1[1] + e1[2] * e1[2]);
    double l2 = sqrt(e2[0] * e2[0] + e2[1] * e2[1] + e2[2] * e2[2]);
    // Zero area, or so thin that the normal is noise.
    if (!(l > 1e-10 * l1 * l2) || !(l > 0)) return false;
    for (int i = 0; i < 3; i++) {
        out[i] = (float)(n[i] / l);
        if (out[i] == 0) out[i] = 0; // -0 and +0: one vertex key
    }
    return true;
}

/* Shape names -> scene objects (created on a shape's first kept triangle). */
typedef struct objmap {
    int32_t *of_shape;   /* object index per shape, -1 until created */
    uint32_t *canon;     /* per shape: the first shape with the same name */
} objmap;

/* mat_of maps the shim's material ids to scene materials; default_mat (one
 * past the MTL's) is added here when a kept triangle needs it. */
static int build_geometry(scn_scene *s, const obj_shim_mesh *m, const uint32_t *mat_of,
                          uint32_t default_mat, const char *file, char *err, size_t err_size)
{
    CORE_ASSERT(default_mat == s->material_count);
    uint32_t nmat = s->material_count + 1;
    bool *used = core_calloc(nmat, sizeof *used);
    bool *rough = core_calloc(nmat, sizeof *rough); // some face lacks usable vn
    uint8_t *drop = core_calloc(m->tri_count ? m->tri_count : 1, 1);
    float (*facet)[3] = core_try_alloc(m->tri_count ? m->tri_count : 1, sizeof *facet);
    objmap om = { core_malloc((m->shape_count ? m->shape_count : 1) * sizeof(int32_t)),
                  core_malloc((m->shape_count ? m->shape_count : 1) * sizeof(uint32_t)) };
    vmap vm = { 0 };
    int rc = CORE_OK;
    if (!facet) {
        rc = lvl__fail(err, err_size, CORE_ENOMEM, "%s: out of memory (%u triangles)", file,
                       m->tri_count);
        goto done;
    }

    // Same-named shapes are one object (tinyobjloader starts a shape per o/g line).
    {
        uint32_t size = 16;
        while (size < m->shape_count * 2u) size <<= 1;
        uint32_t *tab = core_malloc(size * sizeof *tab);
        memset(tab, 0xff, size * sizeof *tab);
        for (uint32_t i = 0; i < m->shape_count; i++) {
            om.of_shape[i] = -1;
            const char *name = m->shape_names[i];
            uint64_t h = 1469598103934665603ull;
            for (const char *p = name; *p; p++) h = (h ^ (unsigned char)*p) * 1099511628211ull;
            uint32_t k = (uint32_t)h & (size - 1);
            while (tab[k] != UINT32_MAX && strcmp(m->shape_names[tab[k]], name) != 0)
                k = (k + 1) & (size - 1);
            if (tab[k] == UINT32_MAX) tab[k] = i;
            om.canon[i] = tab[k];
        }
        core_free(tab);
    }

    // Pass 1: degenerate triangles, and which materials are smooth.
    uint32_t degenerate = 0, kept = 0;
    for (uint32_t t = 0; t < m->tri_count; t++) {
        const int32_t *c = &m->corners[t * 9];
        const float *p[3];
        for (int k = 0; k < 3; k++) {
            int32_t vi = c[k * 3];
            if (vi < 0 || (uint32_t)vi >= m->position_count) {
                rc = lvl__fail(err, err_size, CORE_EPARSE,
                               "%s: tinyobjloader returned a vertex index out of range", file);
                goto done;
            }
            p[k] = &m->positions[(size_t)vi * 3];
        }
        if (!facet_normal(p[0], p[1], p[2], facet[t])) {
            drop[t] = 1;
            degenerate++;
            continue;
        }
        kept++;
        uint32_t mat = m->tri_material[t] >= 0 ? mat_of[m->tri_material[t]] : default_mat;
        used[mat] = true;
        for (int k = 0; k < 3; k++) {
            int32_t vn = c[k * 3 + 2];
            float un[3];
            if (vn < 0 || (uint32_t)vn >= m->normal_count ||
                !unit_normal(&m->normals[(size_t)vn * 3], un))
                rough[mat] = true;
        }
    }
    if (degenerate)
        core_log(CORE_LOG_DEBUG, "level", "%s: dropped %u degenerate triangle%s", file, degenerate,
                 degenerate == 1 ? "" : "s");
    if (kept == 0) {
        rc = lvl__fail(err, err_size, CORE_EINVAL,
                       "%s: no faces left (all %u triangles are degenerate)", file, degenerate);
        goto done;
    }
    if (used[default_mat]) {
        scn_material def;
        material_default(&def, s);
        scn_add_material(s, &def);
    }
    for (uint32_t i = 0; i < s->material_count; i++) s->materials[i].smooth = used[i] && !rough[i];

    // Pass 2: vertices (shared by equal keys) and triangles.
    size_t corners = (size_t)kept * 3, size = 16;
    while (size < corners * 2) size <<= 1;
    vm.slot = core_try_alloc(size, sizeof *vm.slot);
    vm.keys = core_try_alloc(corners, sizeof *vm.keys);
    vm.mask = size - 1;
    if (!vm.slot || !vm.keys) {
        rc = lvl__fail(err, err_size, CORE_ENOMEM, "%s: out of memory (%zu vertices)", file,
                       corners);
        goto done;
    }
    memset(vm.slot, 0, size * sizeof *vm.slot);
    for (uint32_t t = 0; t < m->tri_count; t++) {
        if (drop[t]) continue;
        uint32_t shape = om.canon[m->tri_shape[t]];
        if (om.of_shape[shape] < 0)
            om.of_shape[shape] = (int32_t)scn_add_object(s, m->shape_names[shape]);
        uint32_t obj = (uint32_t)om.of_shape[shape];
        uint32_t mat = m->tri_material[t] >= 0 ? mat_of[m->tri_material[t]] : default_mat;
        bool smooth = s->materials[mat].smooth;
        const int32_t *c = &m->corners[t * 9];
        uint32_t idx[3];
        for (int k = 0; k < 3; k++) {
            int32_t vi = c[k * 3], ti = c[k * 3 + 1], ni = c[k * 3 + 2];
            if (ti >= 0 && (uint32_t)ti >= m->texcoord_count) ti = -1;
            scn_vertex v;
            memset(&v, 0, sizeof v);
            memcpy(v.pos, &m->positions[(size_t)vi * 3], sizeof v.pos);
            if (ti >= 0) {
                v.uv[0] = m->texcoords[(size_t)ti * 2];
                v.uv[1] = 1.0f - m->texcoords[(size_t)ti * 2 + 1];
            }
            vkey key;
            memset(&key, 0, sizeof key);
            key.object = obj;
            key.v = vi;
            key.vt = ti;
            if (smooth) {
                unit_normal(&m->normals[(size_t)ni * 3], v.normal);
                key.vn = ni;
            } else {
                memcpy(v.normal, facet[t], sizeof v.normal);
                key.vn = -1;
                memcpy(key.n, facet[t], sizeof key.n);
            }
            idx[k] = vertex_for(s, &vm, &key, &v);
        }
        scn_add_triangle(s, idx[0], idx[1], idx[2], mat, obj);
    }

done:
    core_free(used);
    core_free(rough);
    core_free(drop);
    core_free(facet);
    core_free(om.of_shape);
    core_free(om.canon);
    core_free(vm.slot);
    core_free(vm.keys);
    return rc;
}

/* ---- entry --------------------------------------------------------------------------------- */
static void summarise_dots(const char *file, int dots)
{
    if (dots > MAX_DOT_WARNINGS)
        core_log(CORE_LOG_WARN, "level", "%s: %d more lines with a lone trailing '.' (%d in all)",
                 file, dots - MAX_DOT_WARNINGS, dots);
}

/* A UTF-8 byte order mark (some Windows exporters write one) reads as blanks. */
static void blank_bom(char *text, size_t len)
{
    if (len >= 3 && memcmp(text, "\xEF\xBB\xBF", 3) == 0) memset(text, ' ', 3);
}

int lvl__obj_load(scn_scene *s, const char *obj_path, const char *obj_real, const char *ref, char *err,
                  size_t err_size)
{
    char reason[256];
    char *text = NULL;
    size_t len = 0;
    int rc = lvl__read_file(obj_real, &text, &len, reason, sizeof reason);
    if (rc)
        return lvl__fail(err, err_size, rc, "%s: cannot open mesh \"%s\": %s", ref, obj_path,
                         reason);

    char dir[SCN_PATH_MAX];
    core_path_dir(obj_path, dir, sizeof dir);
    obj_scan sc = { .file = obj_path, .err = err, .err_size = err_size };
    mtl_scan ms = { 0 };
    obj_shim_mesh mesh = { 0 };
    uint32_t *mat_of = NULL;
    sbuf obj_text = { 0 };
    core_strmap textures = { 0 }; /* real path -> scene texture */

    blank_bom(text, len);
    rc = scan_obj(&sc, text, len, dir);
    core_free(text);
    text = NULL;
    if (rc) goto done;
    summarise_dots(obj_path, sc.dots);

    for (size_t i = 0; i < sc.mtl_count; i++) {
        char *mtl = NULL;
        size_t mlen = 0;
        rc = lvl__read_file(sc.mtls[i].real, &mtl, &mlen, reason, sizeof reason);
        if (rc) {
            lvl__fail(err, err_size, rc, "%s:%d: cannot open material library \"%s\": %s",
                      obj_path, sc.mtls[i].line, sc.mtls[i].path, reason);
            goto done;
        }
        blank_bom(mtl, mlen);
        int dots = 0;
        rc = scan_mtl(&ms, (uint32_t)i, sc.mtls[i].path, mtl, mlen, &dots, err, err_size);
        core_free(mtl);
        if (!rc) summarise_dots(sc.mtls[i].path, dots);
        if (rc) goto done;
        sb_put(&ms.out, "\n", 1);
    }

    // usemtl names no MTL defines: warned once each (the first few), their
    // faces use the default grey.
    uint32_t unknown = 0;
    for (size_t u = 0; u < sc.use_count; u++) {
        const char *un = sc.uses[u].name;
        if (core_strmap_get(&ms.names, un, strlen(un)) != CORE_STRMAP_NONE) continue;
        if (unknown++ >= MAX_UNKNOWN_MATERIALS) continue;
        char name[SCN_NAME_MAX];
        snprintf(name, sizeof name, "%s", un);
        lvl__printable(name);
        core_log(CORE_LOG_WARN, "level",
                 "%s:%d: unknown material \"%s\" (in no mtllib): its faces are default grey",
                 obj_path, sc.uses[u].line, name);
    }
    if (unknown > MAX_UNKNOWN_MATERIALS)
        core_log(CORE_LOG_WARN, "level", "%s: %u more unknown materials (%u in all), default grey too",
                 obj_path, unknown - MAX_UNKNOWN_MATERIALS, unknown);

    // One mtllib line first stands for all the MTL text (see obj_shim.h).
    if (sc.mtl_count) sb_str(&obj_text, "mtllib mirage.mtl\n");
    sb_put(&obj_text, sc.out.p ? sc.out.p : "", sc.out.n);
    char shim_err[512];
    rc = obj_shim_parse(obj_text.p, obj_text.n, ms.out.p, ms.out.n, &mesh, shim_err,
                        sizeof shim_err);
    if (rc) {
        rc = rc == OBJ_SHIM_ENOMEM ? CORE_ENOMEM : CORE_EPARSE;
        lvl__fail(err, err_size, rc, "%s: tinyobjloader: %s", obj_path, shim_err);
        goto done;
    }
    if (mesh.warnings && mesh.warnings[0])
        core_log(CORE_LOG_DEBUG, "level", "%s: tinyobjloader: %s", obj_path, mesh.warnings);
    if (mesh.material_count < ms.count) {
        rc = lvl__fail(err, err_size, CORE_EPARSE,
                       "%s: tinyobjloader read %u materials where the MTL files define %zu",
                       obj_path, mesh.material_count, ms.count);
        goto done;
    }

    // Materials: every MTL material in order, then the default grey if used.
    mat_of = core_malloc((mesh.material_count ? mesh.material_count : 1) * sizeof *mat_of);
    for (size_t i = 0; i < ms.count; i++) {
        const obj_shim_material *sm = &mesh.materials[i];
        const mtl_rec *rec = &ms.recs[i];
        if (strcmp(sm->name, rec->name) != 0) {
            rc = lvl__fail(err, err_size, CORE_EPARSE,
                           "%s:%d: tinyobjloader read material \"%s\" here, expected \"%s\"",
                           sc.mtls[rec->file].path, rec->line, sm->name, rec->name);
            goto done;
        }
        scn_material mat;
        material_from_mtl(&mat, sm, rec);
        if (sm->map_kd) {
            char mdir[SCN_PATH_MAX];
            core_path_dir(sc.mtls[rec->file].path, mdir, sizeof mdir);
            rc = load_texture(s, &textures, mdir, sm->map_kd, sc.mtls[rec->file].path, rec->map_line,
                              &mat.texture, err, err_size);
            if (rc) goto done;
        }
        mat_of[i] = scn_add_material(s, &mat);
    }
    // Anything tinyobjloader adds beyond the MTL's own (an unnamed material
    // when the MTL text has no newmtl) is never named by a usemtl we let
    // through; map it to the default grey all the same.
    uint32_t default_mat = s->material_count; // added by build_geometry if used
    for (uint32_t i = (uint32_t)ms.count; i < mesh.material_count; i++) mat_of[i] = default_mat;

    rc = build_geometry(s, &mesh, mat_of, default_mat, obj_path, err, err_size);

done:
    core_free(text);
    core_free(sc.out.p);
    core_free(sc.mtls);
    core_free(sc.uses);
    core_strmap_free(&sc.use_names);
    core_strmap_free(&sc.mtl_reals);
    core_free(ms.out.p);
    core_free(ms.recs);
    core_strmap_free(&ms.names);
    core_strmap_free(&textures);
    core_free(obj_text.p);
    core_free(mat_of);
    obj_shim_free(&mesh);
    return rc;
}
