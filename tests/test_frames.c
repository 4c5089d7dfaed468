/* GPU frame tests on lavapipe, validation layer on: planar mirrors against an
 * independent construction, blending and the depth limit, exact unlit
 * values, image orientation, and leaks behind mirrors.
 *
 * The independent construction: the world seen in a planar mirror must equal
 * the world explicitly reflected on the CPU (by this file's own z -> -z in
 * the mirror's frame, then a rigid transform), seen through an opening of the
 * mirror's shape cut in the wall. It shares no reflection, clip or stencil
 * code with the renderer. For two parallel facing mirrors the explicit
 * construction is the unfolded corridor: copies of the room tiling space,
 * each seen through the previous one's opening, the last opening closed in
 * black (the depth limit shows a Ks = 1 mirror's own share: nothing). For a
 * free-standing mirror panel, open hall around it and objects behind its
 * plane, the construction is the hall cut at the panel's plane and
 * reflected, composited through the panel's silhouette (cast by rays): the
 * stencil window and the clip plane both have to be right.
 */
#include <stdio.h>

#include "gpu_util.h"
#include "lvl.h"
#include "trc.h"

#define FW 320
#define FH 240

static const rdr_settings k_unlit = { .method = RDR_METHOD_VOBJ, .shading = RDR_SHADING_UNLIT, .depth = 1 };

/* ---- the mirror room ------------------------------------------------------------
 * Local frame: the mirror wall is the plane z = 0, the room is z in [0, 5]. */
typedef struct room_mats {
    uint32_t floor_a, floor_b, ceiling, left, right, back[3], red, green, yellow, ring, mirror, black;
} room_mats;

static room_mats room_materials(bld *b)
{
    room_mats m;
    m.floor_a = bld_mat(b, "floor_a", SCN_MAT_DIFFUSE, 0.8f, 0.8f, 0.7f, 0);
    m.floor_b = bld_mat(b, "floor_b", SCN_MAT_DIFFUSE, 0.2f, 0.25f, 0.3f, 0);
    m.ceiling = bld_mat(b, "ceiling", SCN_MAT_DIFFUSE, 0.9f, 0.9f, 0.95f, 0);
    m.left = bld_mat(b, "left", SCN_MAT_DIFFUSE, 0.6f, 0.3f, 0.1f, 0);
    m.right = bld_mat(b, "right", SCN_MAT_DIFFUSE, 0.1f, 0.4f, 0.6f, 0);
    m.back[0] = bld_mat(b, "back0", SCN_MAT_DIFFUSE, 0.7f, 0.7f, 0.2f, 0);
    m.back[1] = bld_mat(b, "back1", SCN_MAT_DIFFUSE, 0.3f, 0.7f, 0.3f, 0);
    m.back[2] = bld_mat(b, "back2", SCN_MAT_DIFFUSE, 0.5f, 0.2f, 0.6f, 0);
    m.red = bld_mat(b, "red", SCN_MAT_DIFFUSE, 0.9f, 0.1f, 0.1f, 0);
    m.green = bld_mat(b, "green", SCN_MAT_DIFFUSE, 0.1f, 0.8f, 0.2f, 0);
    m.yellow = bld_mat(b, "yellow", SCN_MAT_DIFFUSE, 0.95f, 0.85f, 0.1f, 0);
    m.ring = bld_mat(b, "ring", SCN_MAT_DIFFUSE, 0.45f, 0.45f, 0.45f, 0);
    m.mirror = bld_mat(b, "mirror", SCN_MAT_MIRROR, 0.3f, 0.6f, 0.9f, 1.0f);
    m.black = bld_mat(b, "black", SCN_MAT_DIFFUSE, 0, 0, 0, 0);
    return m;
}

/* Everything of a room of length len except its end walls, mapped by b's z map. */
static void room_contents(bld *b, const room_mats *m, uint32_t obj, float hw, float len)
{
    // A checkered floor, so that a wrong reflection shows.
    int nx = 6, nz = (int)len;
    for (int i = 0; i < nx; i++)
        for (int k = 0; k < nz; k++) {
            float x0 = -hw + 2 * hw * (float)i / (float)nx, x1 = -hw + 2 * hw * (float)(i + 1) / (float)nx;
            float z0 = len * (float)k / (float)nz, z1 = len * (float)(k + 1) / (float)nz;
            bld_quad(b, (i + k) % 2 ? m->floor_a : m->floor_b, obj, (float[3]){ x0, 0, z0 }, (float[3]){ x1, 0, z0 },
                     (float[3]){ x1, 0, z1 }, (float[3]){ x0, 0, z1 });
        }
    bld_quad(b, m->ceiling, obj, (float[3]){ -hw, 3, 0 }, (float[3]){ hw, 3, 0 }, (float[3]){ hw, 3, len },
             (float[3]){ -hw, 3, len });
    bld_quad(b, m->left, obj, (float[3]){ -hw, 0, 0 }, (float[3]){ -hw, 3, 0 }, (float[3]){ -hw, 3, len },
             (float[3]){ -hw, 0, len });
    // The right wall in three bands, so that depth in the mirror is visible.
    for (int k = 0; k < 3; k++) {
        float y0 = (float)k, y1 = (float)k + 1;
        bld_quad(b, m->back[k], obj, (float[3]){ hw, y0, 0 }, (float[3]){ hw, y1, 0 }, (float[3]){ hw, y1, len },
                 (float[3]){ hw, y0, len });
    }
    bld_box(b, m->red, obj, -hw + 1.2f, 0, 1.5f, -hw + 2.0f, 0.8f, 2.3f);
    bld_box(b, m->green, obj, hw - 0.5f, 0, len - 2.0f, hw - 0.2f, 2.6f, len - 1.7f);
    bld_box(b, m->yellow, obj, -hw + 0.3f, 1.9f, 1.0f, -hw + 1.1f, 2.5f, 1.8f);
}

/* The far end wall (z = len) of a single-mirror room: vertical stripes. */
static void room_back(bld *b, const room_mats *m, uint32_t obj, float hw, float len)
{
    for (int i = 0; i < 6; i++) {
        float x0 = -hw + 2 * hw * (float)i / 6, x1 = -hw + 2 * hw * (float)(i + 1) / 6;
        bld_quad(b, m->back[i % 3], obj, (float[3]){ x0, 0, len }, (float[3]){ x1, 0, len }, (float[3]){ x1, 3, len },
                 (float[3]){ x0, 3, len });
    }
}

static void tilt(mat4 xf)
{
    glm_mat4_identity(xf);
    glm_translate(xf, (vec3){ 1.0f, 0.2f, -2.0f });
    glm_rotate(xf, glm_rad(25), (vec3){ 0, 1, 0 });
    glm_rotate(xf, glm_rad(4), (vec3){ 1, 0, 0 });
}

#define HEX_N 6
#define HEX_R 1.1f
#define HEX_CY 1.5f

/* A: the room with a hexagonal mirror in the wall z = 0. B: the same room
 * with a hexagonal opening there, and the room reflected behind it. */
static scn_scene *single_mirror_scene(bool explicit_copy)
{
    scn_scene *s = scn_create();
    snprintf(s->path, sizeof s->path, "single-mirror-%s", explicit_copy ? "explicit" : "mirror");
    bld b;
    bld_init(&b, s);
    tilt(b.xf);
    room_mats m = room_materials(&b);
    uint32_t obj = scn_add_object(s, "room");
    room_contents(&b, &m, obj, 3, 5);
    room_back(&b, &m, obj, 3, 5);
    bld_ring(&b, m.ring, obj, -3, 0, 3, 3, HEX_N, 0, HEX_CY, HEX_R, 0);
    if (explicit_copy) {
        b.zs = -1; // the reflection, by construction
        uint32_t copy = scn_add_object(s, "reflected");
        room_contents(&b, &m, copy, 3, 5);
        room_back(&b, &m, copy, 3, 5);
    } else {
        uint32_t mo = scn_add_object(s, "mirror");
        bld_polygon(&b, m.mirror, mo, HEX_N, 0, HEX_CY, HEX_R, 0);
    }
    char err[256];
    CORE_ASSERT(scn_finalize(s, err, sizeof err) == CORE_OK);
    return s;
}

/* Local (room frame) point to world. */
static void to_world(const float l[3], float w[3])
{
    mat4 xf;
    tilt(xf);
    glm_mat4_mulv3(xf, (float *)l, 1.0f, w);
}

static scn_view local_view(const float eye[3], const float at[3], float fov)
{
    scn_view v;
    to_world(eye, v.eye);
    to_world(at, v.at);
    mat4 xf;
    tilt(xf);
    glm_mat4_mulv3(xf, (vec3){ 0, 1, 0 }, 0.0f, v.up);
    v.fov_deg = fov;
    return v;
}

/* Poses in the room frame looking towards the mirror wall z = 0. */
static const float k_poses[][6] = {
    { 0, 1.6f, 4.0f, 0, 1.5f, 0 },        { 0.8f, 1.7f, 3.0f, -0.3f, 1.4f, 0 },
    { -2.0f, 1.2f, 2.0f, 0.5f, 1.6f, 0 }, { 2.5f, 2.5f, 4.5f, -1.0f, 1.0f, 0 },
    { 0.2f, 1.5f, 1.0f, 0.1f, 1.5f, 0 },  { -1.0f, 0.5f, 3.5f, 0.5f, 2.0f, 0 },
    { 1.5f, 1.6f, 0.6f, -2.5f, 1.4f, 0 }, // oblique, close to the wall
    { 0, 1.5f, 0.001f, 0, 1.5f, -1 },     // a millimetre from the mirror
    { 2.8f, 1.5f, 0.3f, -2.8f, 1.5f, 0.05f }, // grazing along the wall
};

/* The tolerance of every planar-mirror construction below (room, panel,
 * facing mirrors), against 320 x 240 frames: a pixel is off when a channel
 * differs by more than 16 levels. */
#define MIRROR_MAX_FRAC_OVER 1e-4 /* 7 pixels; measured 1 at worst */
#define MIRROR_MAX_MEAN 0.01      /* levels; measured 0.0025 at worst (facing, depth 1 to 3) */

T_TEST(planar_mirror_equals_the_explicitly_reflected_room)
{
    scn_scene *a = single_mirror_scene(false), *b = single_mirror_scene(true);
    gpu_ctx ca, cb;
    gpu_ctx_begin(&ca, a, FW, FH, 1);
    gpu_ctx_begin(&cb, b, FW, FH, 1);
    rdr_settings flat_b = { .method = RDR_METHOD_FLAT, .shading = RDR_SHADING_UNLIT, .depth = 0 };
    double worst_mean = 0, worst_frac = 0;
    for (size_t i = 0; i < CORE_COUNTOF(k_poses); i++) {
        scn_view v = local_view(k_poses[i], k_poses[i] + 3, 60);
        rdr_stats st;
        img ia = gpu_ctx_render(&ca, &v, k_unlit, &st), ib = gpu_ctx_render(&cb, &v, flat_b, NULL);
        if (i < 7) T_ASSERT(st.portals_visible == 1);
        T_ASSERT(img_distinct_colours(&ia, 8) >= (i == 7 ? 2u : 6u)); // not a blank frame
        char name[64];
        snprintf(name, sizeof name, "mirror_%zu_a", i);
        img_dump(&ia, name);
        snprintf(name, sizeof name, "mirror_%zu_b", i);
        img_dump(&ib, name);
        img_diff d = img_compare(&ia, &ib, 16);
        if (d.mean_abs > worst_mean) worst_mean = d.mean_abs;
        if (d.frac_over > worst_frac) worst_frac = d.frac_over;
        // Stated tolerance: at most 0.01 % of the pixels (7 of 76,800) off by
        // more than 16 levels (edge pixels whose coverage flips under float
        // rounding of the two constructions), mean under 0.01 levels.
        // Measured (lavapipe): 1 pixel at worst, worst mean 0.0007.
        T_ASSERT_LE(d.frac_over, MIRROR_MAX_FRAC_OVER);
        T_ASSERT_LE(d.mean_abs, MIRROR_MAX_MEAN);
        img_free(&ia);
        img_free(&ib);
    }
    printf("# single mirror: worst mean |diff| %.4f levels, worst %.4f %% pixels over 16\n", worst_mean,
           worst_frac * 100);
    gpu_ctx_end(&ca);
    gpu_ctx_end(&cb);
    scn_destroy(a);
    scn_destroy(b);
    gpu_assert_no_validation_messages();
}

/* ---- a free-standing mirror panel -----------------------------------------------
 * Local frame (tilted as the room): a hall x in [-4, 4], y in [0, 3.5], z in
 * [-6, 6], a rectangular mirror panel standing free in the plane z = 0 facing
 * +z, open hall all around it, objects on both sides of its plane and two
 * crossing it. The renderer must show, inside the panel's outline, the world
 * in front of the plane reflected (what lies behind the plane must not appear
 * in it), and around the panel the world directly.
 *
 * The construction, all by this file's code: W, the hall with the panel a
 * diffuse surface of a key colour; R, the hall clipped to z >= 0 (quads and
 * boxes cut at the plane by hand) and reflected by z -> -z, both drawn flat
 * (no portal in either); the panel's silhouette, the pixels whose centre ray
 * meets the panel first (cast by Embree against W, not rasterised: the eye
 * may stand closer to the panel than the near plane); the frame is R inside
 * the silhouette, W outside. */
#define PANEL_X0 -1.0f
#define PANEL_X1 1.2f
#define PANEL_Y0 0.5f
#define PANEL_Y1 2.6f
#define HALL_HW 4.0f
#define HALL_H 3.5f
#define HALL_L 6.0f

typedef struct hall_mats {
    room_mats r;
    uint32_t cyan, purple, orange, bar, beam, end_back[2], key;
} hall_mats;

static hall_mats hall_materials(bld *b)
{
    hall_mats m;
    m.r = room_materials(b);
    m.cyan = bld_mat(b, "cyan", SCN_MAT_DIFFUSE, 0.1f, 0.8f, 0.8f, 0);
    m.purple = bld_mat(b, "purple", SCN_MAT_DIFFUSE, 0.5f, 0.1f, 0.7f, 0);
    m.orange = bld_mat(b, "orange", SCN_MAT_DIFFUSE, 0.95f, 0.5f, 0.1f, 0);
    m.bar = bld_mat(b, "bar", SCN_MAT_DIFFUSE, 0.35f, 0.3f, 0.25f, 0);
    m.beam = bld_mat(b, "beam", SCN_MAT_DIFFUSE, 0.7f, 0.35f, 0.4f, 0);
    m.end_back[0] = bld_mat(b, "end_back0", SCN_MAT_DIFFUSE, 0.25f, 0.5f, 0.15f, 0);
    m.end_back[1] = bld_mat(b, "end_back1", SCN_MAT_DIFFUSE, 0.6f, 0.55f, 0.5f, 0);
    m.key = bld_mat(b, "key", SCN_MAT_DIFFUSE, 1, 0, 1, 0); // unlit: (255, 0, 255), no other surface's
    return m;
}

/* A box, kept where z >= zmin (cut there: the cut face closes it). */
static void hall_box(bld *b, uint32_t mat, uint32_t obj, float zmin, float x0, float y0, float z0, float x1,
                     float y1, float z1)
{
    z0 = fmaxf(z0, zmin);
    if (z0 < z1) bld_box(b, mat, obj, x0, y0, z0, x1, y1, z1);
}

/* A rectangle spanning z0..z1 (cut at zmin): horizontal at height y (x0..x1),
 * or vertical in the plane x = x0 (heights y..y1). */
static void hall_strip(bld *b, uint32_t mat, uint32_t obj, float zmin, bool vertical, float x0, float x1, float y,
                       float y1, float z0, float z1)
{
    z0 = fmaxf(z0, zmin);
    if (z0 >= z1) return;
    if (vertical)
        bld_quad(b, mat, obj, (float[3]){ x0, y, z0 }, (float[3]){ x0, y1, z0 }, (float[3]){ x0, y1, z1 },
                 (float[3]){ x0, y, z1 });
    else
        bld_quad(b, mat, obj, (float[3]){ x0, y, z0 }, (float[3]){ x1, y, z0 }, (float[3]){ x1, y, z1 },
                 (float[3]){ x0, y, z1 });
}

/* The hall and everything in it but the panel, where z >= zmin. Tiles and
 * stripes run across z = 0, so that the cut goes through polygons. */
static void hall_contents(bld *b, const hall_mats *m, uint32_t obj, float zmin)
{
    const float hw = HALL_HW, h = HALL_H, L = HALL_L;
    for (int i = 0; i < 8; i++)
        for (int k = 0; k < 8; k++) {
            float x0 = -hw + (float)i, z0 = -L + 1.6f * (float)k, z1 = fminf(z0 + 1.6f, L);
            hall_strip(b, (i + k) % 2 ? m->r.floor_a : m->r.floor_b, obj, zmin, false, x0, x0 + 1, 0, 0, z0, z1);
        }
    hall_strip(b, m->r.ceiling, obj, zmin, false, -hw, hw, h, h, -L, L);
    for (int k = 0; k < 8; k++) {
        float z0 = -L + 1.7f * (float)k, z1 = fminf(z0 + 1.7f, L);
        hall_strip(b, k % 2 ? m->r.left : m->r.ring, obj, zmin, true, -hw, -hw, 0, h, z0, z1);
    }
    for (int k = 0; k < 3; k++) {
        float y0 = (float)k * h / 3, y1 = (float)(k + 1) * h / 3;
        hall_strip(b, m->r.back[k], obj, zmin, true, hw, hw, y0, y1, -L, L);
    }
    // The end walls: stripes behind the viewer, two halves beyond the panel.
    for (int i = 0; i < 8; i++) {
        float x0 = -hw + (float)i;
        bld_quad(b, m->r.back[i % 3], obj, (float[3]){ x0, 0, L }, (float[3]){ x0 + 1, 0, L },
                 (float[3]){ x0 + 1, h, L }, (float[3]){ x0, h, L });
    }
    if (-L >= zmin)
        for (int k = 0; k < 2; k++)
            bld_quad(b, m->end_back[k], obj, (float[3]){ -hw, h * (float)k / 2, -L },
                     (float[3]){ hw, h * (float)k / 2, -L }, (float[3]){ hw, h * (float)(k + 1) / 2, -L },
                     (float[3]){ -hw, h * (float)(k + 1) / 2, -L });
    // In front of the panel's plane.
    hall_box(b, m->r.red, obj, zmin, -2.5f, 0, 1.5f, -1.7f, 0.8f, 2.3f);
    hall_box(b, m->r.green, obj, zmin, 2.6f, 0, 3.5f, 3.0f, 2.8f, 3.9f);
    hall_box(b, m->r.yellow, obj, zmin, -1.6f, 1.9f, 2.6f, -0.9f, 2.5f, 3.2f);
    // Behind it: a box right behind the panel (its mirror image would stand
    // between the eye and the panel), a column and a low box beside it.
    hall_box(b, m->cyan, obj, zmin, -0.5f, 1.0f, -1.4f, 0.6f, 2.1f, -0.5f);
    hall_box(b, m->purple, obj, zmin, 1.8f, 0, -3.0f, 2.4f, 3.0f, -2.4f);
    hall_box(b, m->orange, obj, zmin, -2.2f, 0, -2.6f, -1.4f, 0.9f, -1.8f);
    // Across it: a bar on the floor beside the panel, a beam above it.
    hall_box(b, m->bar, obj, zmin, -3.4f, 0, -2.5f, -2.8f, 1.3f, 1.0f);
    hall_box(b, m->beam, obj, zmin, -1.0f, 2.8f, -1.5f, 1.0f, 3.0f, 0.8f);
}

typedef enum { PANEL_MIRROR, PANEL_KEY, PANEL_REFLECTED, PANEL_REFLECTED_UNCLIPPED } panel_kind;

/* PANEL_MIRROR: the hall with the mirror panel. PANEL_KEY: the panel in the
 * key colour. PANEL_REFLECTED: the hall's front half reflected, no panel.
 * PANEL_REFLECTED_UNCLIPPED: the whole hall reflected (a renderer without the
 * clip plane), only to show that the poses tell the two apart. */
static scn_scene *panel_scene(panel_kind kind)
{
    scn_scene *s = scn_create();
    snprintf(s->path, sizeof s->path, "mirror-panel-%d", (int)kind);
    bld b;
    bld_init(&b, s);
    tilt(b.xf);
    hall_mats m = hall_materials(&b);
    uint32_t obj = scn_add_object(s, "hall");
    bool reflected = kind == PANEL_REFLECTED || kind == PANEL_REFLECTED_UNCLIPPED;
    if (reflected) b.zs = -1; // the reflection, by construction
    hall_contents(&b, &m, obj, kind == PANEL_REFLECTED ? 0.0f : -INFINITY);
    if (!reflected) {
        uint32_t po = scn_add_object(s, "panel");
        bld_quad(&b, kind == PANEL_MIRROR ? m.r.mirror : m.key, po, (float[3]){ PANEL_X0, PANEL_Y0, 0 },
                 (float[3]){ PANEL_X1, PANEL_Y0, 0 }, (float[3]){ PANEL_X1, PANEL_Y1, 0 },
                 (float[3]){ PANEL_X0, PANEL_Y1, 0 });
    }
    char err[256];
    CORE_ASSERT(scn_finalize(s, err, sizeof err) == CORE_OK);
    return s;
}

/* The panel's silhouette: pixels whose centre ray first meets object
 * `panel` of the ray world. Returns its pixel count. */
static uint32_t panel_silhouette(const ray_world *rw, uint32_t panel, const scn_view *v, uint8_t *mask)
{
    uint32_t n = 0;
    for (uint32_t y = 0; y < FH; y++)
        for (uint32_t x = 0; x < FW; x++) {
            float org[3], dir[3], tnear;
            trc_primary(v, FW, FH, (float)x + 0.5f, (float)y + 0.5f, org, dir, &tnear);
            ray_hit h;
            bool in = ray_cast(rw, org, dir, 0, TRC_FAR, &h) && h.object == panel;
            mask[y * FW + x] = in;
            n += in;
        }
    return n;
}

/* r inside the mask, w outside. */
static img panel_composite(const img *w, const img *r, const uint8_t *mask)
{
    img out = { w->w, w->h, core_malloc((size_t)w->w * w->h * 4) };
    for (size_t i = 0; i < (size_t)w->w * w->h; i++) memcpy(&out.px[i * 4], mask[i] ? &r->px[i * 4] : &w->px[i * 4], 4);
    return out;
}

/* Pixels where the mask and w's key colour (the rasterised panel) disagree. */
static uint32_t key_disagreements(const img *w, const uint8_t *mask)
{
    uint32_t n = 0;
    for (size_t i = 0; i < (size_t)w->w * w->h; i++) {
        const uint8_t *p = &w->px[i * 4];
        n += (p[0] == 255 && p[1] == 0 && p[2] == 255) != (mask[i] != 0);
    }
    return n;
}

/* Poses in the hall frame, in front of the panel's plane. */
static const float k_panel_poses[][6] = {
    { 0, 1.6f, 4.5f, 0, 1.5f, 0 },             // straight on: the box behind would stand before the panel
    { 1.5f, 1.7f, 3.0f, -0.5f, 1.4f, -1.0f },  // oblique, the column beside the panel
    { -2.5f, 1.2f, 2.5f, 0.5f, 1.6f, 0 },      // from the left: the bar, directly and reflected
    { 2.8f, 2.8f, 5.0f, -0.8f, 1.0f, -0.5f },  // high, looking down
    { 0.3f, 1.4f, 1.2f, 0.1f, 1.5f, 0 },       // close: the panel fills most of the frame
    { -0.8f, 0.4f, 3.5f, 0.3f, 2.0f, 0 },      // low, looking up at the beam
    { 3.5f, 1.5f, 0.4f, -2.0f, 1.5f, -0.6f },  // from the side, near the plane
    { 0.1f, 1.5f, 0.001f, 0.1f, 1.5f, -1 },    // a millimetre before the panel
    { 3.8f, 1.5f, 0.2f, -3.8f, 1.5f, 0.05f },  // grazing along the plane
    { 2.0f, 1.6f, 1.5f, -3.0f, 1.2f, -3.0f },  // past the panel's edge into the hall behind it
};

T_TEST(free_standing_mirror_panel_equals_the_clipped_reflection_seen_through_its_outline)
{
    scn_scene *a = panel_scene(PANEL_MIRROR), *w = panel_scene(PANEL_KEY), *r = panel_scene(PANEL_REFLECTED),
              *u = panel_scene(PANEL_REFLECTED_UNCLIPPED);
    gpu_ctx ca, cw, cr, cu;
    gpu_ctx_begin(&ca, a, FW, FH, 1);
    gpu_ctx_begin(&cw, w, FW, FH, 1);
    gpu_ctx_begin(&cr, r, FW, FH, 1);
    gpu_ctx_begin(&cu, u, FW, FH, 1);
    ray_world *rw = NULL;
    char err[256];
    T_ASSERT_EQ(ray_world_create(w, 0, &rw, err, sizeof err), CORE_OK);
    ray_thread_init();
    uint32_t panel_obj = 1;
    T_ASSERT(strcmp(w->objects[panel_obj].name, "panel") == 0);
    uint8_t *mask = core_malloc((size_t)FW * FH);
    const rdr_settings flat = { .method = RDR_METHOD_FLAT, .shading = RDR_SHADING_UNLIT, .depth = 0 };
    double worst_mean = 0, worst_frac = 0;
    uint32_t clip_shows = 0, around = 0, worst_key = 0;
    const size_t n = CORE_COUNTOF(k_panel_poses);
    for (size_t i = 0; i < n; i++) {
        scn_view v = local_view(k_panel_poses[i], k_panel_poses[i] + 3, 60);
        img ia = gpu_ctx_render(&ca, &v, k_unlit, NULL), iw = gpu_ctx_render(&cw, &v, flat, NULL),
            ir = gpu_ctx_render(&cr, &v, flat, NULL), iu = gpu_ctx_render(&cu, &v, flat, NULL);
        uint32_t key = panel_silhouette(rw, panel_obj, &v, mask);
        img ib = panel_composite(&iw, &ir, mask), ibu = panel_composite(&iw, &iu, mask);
        uint32_t kd = key_disagreements(&iw, mask);
        T_ASSERT(img_distinct_colours(&ia, 8) >= 6u); // not a blank frame
        char name[64];
        snprintf(name, sizeof name, "panel_%zu_a", i);
        img_dump(&ia, name);
        snprintf(name, sizeof name, "panel_%zu_b", i);
        img_dump(&ib, name);
        img_diff d = img_compare(&ia, &ib, 16), du = img_compare(&ia, &ibu, 16);
        double key_frac = (double)key / (FW * FH);
        printf("# panel pose %zu: %.1f %% of the frame in the panel (%u pixels off the rasterised key); mean |diff| "
               "%.4f, %.4f %% over 16; unclipped reflection %.2f %% over 16\n",
               i, key_frac * 100, kd, d.mean_abs, d.frac_over * 100, du.frac_over * 100);
        // Nearer than the near plane, the rasterised key is clipped away; the mirror is not.
        if (k_panel_poses[i][2] >= CORE_NEAR && kd > worst_key) worst_key = kd;
        if (d.mean_abs > worst_mean) worst_mean = d.mean_abs;
        if (d.frac_over > worst_frac) worst_frac = d.frac_over;
        if (du.frac_over > 0.01) clip_shows++;
        if (key_frac > 0.02 && key_frac < 0.8) around++;
        // Stated tolerance as the room's: 0.01 % of the pixels over 16 levels,
        // mean 0.01. Measured (lavapipe): 1 pixel at worst (the silhouette,
        // a centre ray, and the rasterised window part on 2 pixels at most),
        // worst mean 0.0014.
        T_ASSERT_LE(d.frac_over, MIRROR_MAX_FRAC_OVER);
        T_ASSERT_LE(d.mean_abs, MIRROR_MAX_MEAN);
        img_free(&ia);
        img_free(&iw);
        img_free(&ir);
        img_free(&iu);
        img_free(&ib);
        img_free(&ibu);
    }
    printf("# mirror panel: worst mean |diff| %.4f levels, worst %.4f %% pixels over 16; %u of %zu poses see the "
           "panel with open hall around it, %u where the unclipped reflection is off in over 1 %% of pixels; "
           "silhouette and rasterised key differ in %u pixels at most\n",
           worst_mean, worst_frac * 100, around, n, clip_shows, worst_key);
    // The poses exercise both: the window's outline (open hall around the
    // panel) and the clip plane (the hall behind it, reflected unclipped,
    // would be seen in it). Measured 7 of the 10 poses each; half asked.
    T_ASSERT(around * 2 >= n);
    T_ASSERT(clip_shows * 2 >= n);
    gpu_ctx_end(&ca);
    gpu_ctx_end(&cw);
    gpu_ctx_end(&cr);
    gpu_ctx_end(&cu);
    core_free(mask);
    ray_world_destroy(rw);
    scn_destroy(a);
    scn_destroy(w);
    scn_destroy(r);
    scn_destroy(u);
    gpu_assert_no_validation_messages();
}

/* The reference tracer sees the same mirror: its unlit image of the mirror
 * room, poses as above, matches the raster's exact reflection within the
 * same stated tolerance. */
T_TEST(reference_tracer_sees_a_planar_mirror_as_the_raster_does)
{
    scn_scene *a = single_mirror_scene(false);
    gpu_ctx ca;
    gpu_ctx_begin(&ca, a, FW, FH, 1);
    ray_world *rays = NULL;
    char err[256];
    T_ASSERT_EQ(ray_world_create(a, 0, &rays, err, sizeof err), CORE_OK);
    ray_thread_init();
    trc_ctx tc = { .scene = a, .rays = rays, .pose = &ca.pose, .lit = false, .max_depth = 1 };
    double worst_mean = 0, worst_frac = 0;
    for (size_t i = 0; i < CORE_COUNTOF(k_poses); i++) {
        scn_view v = local_view(k_poses[i], k_poses[i] + 3, 60);
        img ia = gpu_ctx_render(&ca, &v, k_unlit, NULL);
        img it = { FW, FH, core_malloc((size_t)FW * FH * 4) };
        trc_image_stats ts;
        T_ASSERT_EQ(trc_render(&tc, &v, &(trc_image_desc){ .width = FW, .height = FH, .rgba = it.px }, &ts), CORE_OK);
        T_ASSERT(img_distinct_colours(&it, 8) >= (i == 7 ? 2u : 6u));
        // Stated tolerance: at most 0.2 % of pixels off by more than one level
        // (edges), and a mean under half a level. The test's colours put many
        // values exactly half-way between two levels (Kd 0.3 is 76.5), which
        // the GPU's conversion and the tracer's rounding may resolve apart.
        img_diff d = img_compare(&ia, &it, 1);
        if (d.mean_abs > worst_mean) worst_mean = d.mean_abs;
        if (d.frac_over > worst_frac) worst_frac = d.frac_over;
        T_ASSERT_LE(d.frac_over, 0.002);
        T_ASSERT_LE(d.mean_abs, 0.5);
        img_free(&ia);
        img_free(&it);
    }
    printf("# tracer vs raster mirror: worst mean |diff| %.4f levels, worst %.4f %% pixels over 1\n", worst_mean,
           worst_frac * 100);
    ray_world_destroy(rays);
    gpu_ctx_end(&ca);
    scn_destroy(a);
    gpu_assert_no_validation_messages();
}

/* ---- facing mirrors: the unfolded corridor ------------------------------------ */
#define CL 6.0f  /* corridor length */
#define CW 2.0f  /* half width */

static scn_scene *facing_scene(int explicit_depth)
{
    scn_scene *s = scn_create();
    snprintf(s->path, sizeof s->path, "facing-%d", explicit_depth);
    bld b;
    bld_init(&b, s);
    room_mats m = room_materials(&b);
    uint32_t obj = scn_add_object(s, "room");
    room_contents(&b, &m, obj, CW, CL);
    bld_ring(&b, m.ring, obj, -CW, 0, CW, 3, HEX_N, 0, HEX_CY, 1.0f, 0);
    bld_ring(&b, m.ring, obj, -CW, 0, CW, 3, HEX_N, 0, HEX_CY, 1.0f, CL);
    if (explicit_depth == 0) {
        uint32_t ma = scn_add_object(s, "mirror_a"), mb = scn_add_object(s, "mirror_b");
        bld_polygon(&b, m.mirror, ma, HEX_N, 0, HEX_CY, 1.0f, 0);
        bld_polygon(&b, m.mirror, mb, HEX_N, 0, HEX_CY, 1.0f, CL);
    } else {
        uint32_t copy = scn_add_object(s, "copies");
        for (int j = -explicit_depth; j <= explicit_depth; j++) {
            if (j == 0) continue;
            // Slab j holds the room mirrored (odd j) or shifted (even j).
            b.zs = (j % 2) ? -1.0f : 1.0f;
            b.zo = (j % 2) ? (float)(j + 1) * CL : (float)j * CL;
            room_contents(&b, &m, copy, CW, CL);
            // Its far end: the boundary away from the real room.
            float far_local = j < 0 ? ((j % 2) ? CL : 0) : ((j % 2) ? 0 : CL);
            bld_ring(&b, m.ring, copy, -CW, 0, CW, 3, HEX_N, 0, HEX_CY, 1.0f, far_local);
            if (abs(j) == explicit_depth) bld_polygon(&b, m.black, copy, HEX_N, 0, HEX_CY, 1.0f, far_local);
        }
    }
    char err[256];
    CORE_ASSERT(scn_finalize(s, err, sizeof err) == CORE_OK);
    return s;
}

T_TEST(facing_mirrors_equal_the_unfolded_corridor_at_each_depth)
{
    scn_scene *a = facing_scene(0);
    gpu_ctx ca;
    gpu_ctx_begin(&ca, a, FW, FH, 1);
    const float poses[][6] = {
        { 0.3f, 1.5f, 5.5f, -0.1f, 1.45f, 0 },
        { -0.8f, 1.7f, 3.0f, 0.4f, 1.3f, 0 },
        { 0.5f, 1.2f, 1.5f, -0.5f, 1.8f, CL }, // towards the other mirror
        { 0.8f, 2.2f, 5.0f, -0.4f, 1.3f, 0 },
    };
    for (int depth = 1; depth <= 3; depth++) {
        scn_scene *b = facing_scene(depth);
        gpu_ctx cb;
        gpu_ctx_begin(&cb, b, FW, FH, 1);
        for (size_t i = 0; i < CORE_COUNTOF(poses); i++) {
            scn_view v = view_of(poses[i][0], poses[i][1], poses[i][2], poses[i][3], poses[i][4], poses[i][5], 60);
            rdr_settings set = { .method = RDR_METHOD_VOBJ, .shading = RDR_SHADING_UNLIT, .depth = depth };
            rdr_stats st;
            img ia = gpu_ctx_render(&ca, &v, set, &st);
            img ib = gpu_ctx_render(&cb, &v, (rdr_settings){ .method = RDR_METHOD_FLAT, .shading = RDR_SHADING_UNLIT, .depth = 0 }, NULL);
            T_ASSERT_EQ(st.depth_reached, (uint32_t)depth);
            char name[64];
            snprintf(name, sizeof name, "facing_d%d_%zu_a", depth, i);
            img_dump(&ia, name);
            snprintf(name, sizeof name, "facing_d%d_%zu_b", depth, i);
            img_dump(&ib, name);
            img_diff d = img_compare(&ia, &ib, 16);
            printf("# facing depth %d pose %zu: mean |diff| %.4f, %.4f %% over 16\n", depth, i, d.mean_abs,
                   d.frac_over * 100);
            // Stated tolerance as the room's: 0.01 % of the pixels over 16
            // levels, mean 0.01. Measured (lavapipe), depths 1 to 3 alike:
            // 1 pixel at worst, worst mean 0.0025.
            T_ASSERT_LE(d.frac_over, MIRROR_MAX_FRAC_OVER);
            T_ASSERT_LE(d.mean_abs, MIRROR_MAX_MEAN);
            img_free(&ia);
            img_free(&ib);
        }
        gpu_ctx_end(&cb);
        scn_destroy(b);
    }
    gpu_ctx_end(&ca);
    scn_destroy(a);
    gpu_assert_no_validation_messages();
}

/* ---- blending, the depth limit, exact values ------------------------------------- */
/* A blue box room (inside faces), a mirror of Kd (1, 0, 0) and Ks (0.5, 0.25, 1). */
static scn_scene *blend_scene(void)
{
    scn_scene *s = scn_create();
    snprintf(s->path, sizeof s->path, "blend");
    bld b;
    bld_init(&b, s);
    uint32_t blue = bld_mat(&b, "blue", SCN_MAT_DIFFUSE, 0, 0, 1, 0);
    scn_material mm = { .name = "mirror", .kind = SCN_MAT_MIRROR, .kd = { 1, 0, 0 }, .ks = { 0.5f, 0.25f, 1.0f },
                        .texture = -1 };
    uint32_t mir = scn_add_material(s, &mm);
    uint32_t o = scn_add_object(s, "room");
    bld_box(&b, blue, o, -5, -5, -5, 5, 5, 5);
    uint32_t mo = scn_add_object(s, "mirror");
    bld_quad(&b, mir, mo, (float[3]){ -2, -2, -3 }, (float[3]){ 2, -2, -3 }, (float[3]){ 2, 2, -3 },
             (float[3]){ -2, 2, -3 });
    char err[256];
    CORE_ASSERT(scn_finalize(s, err, sizeof err) == CORE_OK);
    return s;
}

static const uint8_t *centre(const img *i) { return &i->px[((size_t)(i->h / 2) * i->w + i->w / 2) * 4]; }

T_TEST(mirror_blends_its_own_colour_by_one_minus_ks)
{
    scn_scene *s = blend_scene();
    gpu_ctx c;
    gpu_ctx_begin(&c, s, 64, 48, 1);
    scn_view v = view_of(0.1f, 0.2f, 2, 0, 0, -3, 60);
    img i = gpu_ctx_render(&c, &v, (rdr_settings){ .method = RDR_METHOD_VOBJ, .shading = RDR_SHADING_UNLIT, .depth = 1 }, NULL);
    const uint8_t *p = centre(&i);
    // (1 - Ks) * Kd + Ks * reflected, reflected = the blue wall behind the eye.
    T_ASSERT_NEAR(p[0], 127.5, 1.0);
    T_ASSERT_EQ(p[1], 0);
    T_ASSERT_EQ(p[2], 255);
    img_free(&i);
    gpu_ctx_end(&c);
    scn_destroy(s);
    gpu_assert_no_validation_messages();
}

T_TEST(mirror_at_the_depth_limit_shows_only_its_own_share)
{
    scn_scene *s = blend_scene();
    gpu_ctx c;
    gpu_ctx_begin(&c, s, 64, 48, 1);
    scn_view v = view_of(0.1f, 0.2f, 2, 0, 0, -3, 60);
    rdr_stats st;
    img i = gpu_ctx_render(&c, &v, (rdr_settings){ .method = RDR_METHOD_VOBJ, .shading = RDR_SHADING_UNLIT, .depth = 0 }, &st);
    const uint8_t *p = centre(&i);
    T_ASSERT_NEAR(p[0], 127.5, 1.0); // (1 - 0.5) * 1
    T_ASSERT_EQ(p[1], 0);
    T_ASSERT_EQ(p[2], 0);            // Ks = 1 in blue: nothing of its own
    T_ASSERT_EQ(st.portal_nodes, 0);
    img_free(&i);
    // --method flat: the mirror is an ordinary surface: its Kd.
    i = gpu_ctx_render(&c, &v, (rdr_settings){ .method = RDR_METHOD_FLAT, .shading = RDR_SHADING_UNLIT, .depth = 3 }, NULL);
    p = centre(&i);
    T_ASSERT_EQ(p[0], 255);
    T_ASSERT_EQ(p[2], 0);
    img_free(&i);
    gpu_ctx_end(&c);
    scn_destroy(s);
    gpu_assert_no_validation_messages();
}

T_TEST(unlit_kd_of_one_half_reads_128_and_up_is_the_top_row)
{
    scn_scene *s = scn_create();
    snprintf(s->path, sizeof s->path, "unlit");
    bld b;
    bld_init(&b, s);
    uint32_t grey = bld_mat(&b, "grey", SCN_MAT_DIFFUSE, 0.5f, 0.5f, 0.5f, 0);
    uint32_t red = bld_mat(&b, "red", SCN_MAT_DIFFUSE, 1, 0, 0, 0);
    uint32_t o = scn_add_object(s, "wall");
    bld_quad(&b, grey, o, (float[3]){ -10, 0, -5 }, (float[3]){ 10, 0, -5 }, (float[3]){ 10, 10, -5 },
             (float[3]){ -10, 10, -5 });
    bld_quad(&b, red, o, (float[3]){ -10, -10, -5 }, (float[3]){ 10, -10, -5 }, (float[3]){ 10, 0, -5 },
             (float[3]){ -10, 0, -5 });
    char err[256];
    T_ASSERT_EQ(scn_finalize(s, err, sizeof err), CORE_OK);
    gpu_ctx c;
    gpu_ctx_begin(&c, s, 64, 48, 1);
    scn_view v = view_of(0, 0, 0, 0, 0, -1, 60);
    img i = gpu_ctx_render(&c, &v, k_unlit, NULL);
    const uint8_t *top = &i.px[(5 * 64 + 32) * 4], *bottom = &i.px[(42 * 64 + 32) * 4];
    T_ASSERT_EQ(top[0], 128);
    T_ASSERT_EQ(top[1], 128);
    T_ASSERT_EQ(top[2], 128);
    T_ASSERT_EQ(bottom[0], 255);
    T_ASSERT_EQ(bottom[1], 0);
    img_free(&i);
    gpu_ctx_end(&c);
    scn_destroy(s);
    gpu_assert_no_validation_messages();
}

T_TEST(supersampling_averages_samples_in_linear_light)
{
    // A wall, white above the horizon and black below, seen straight on: with
    // 49 rows the edge runs through the middle of row 24.
    scn_scene *s = scn_create();
    snprintf(s->path, sizeof s->path, "aa");
    bld b;
    bld_init(&b, s);
    uint32_t white = bld_mat(&b, "white", SCN_MAT_DIFFUSE, 1, 1, 1, 0);
    uint32_t black = bld_mat(&b, "black", SCN_MAT_DIFFUSE, 0, 0, 0, 0);
    uint32_t o = scn_add_object(s, "wall");
    bld_quad(&b, white, o, (float[3]){ -10, 0, -5 }, (float[3]){ 10, 0, -5 }, (float[3]){ 10, 10, -5 },
             (float[3]){ -10, 10, -5 });
    bld_quad(&b, black, o, (float[3]){ -10, -10, -5 }, (float[3]){ 10, -10, -5 }, (float[3]){ 10, 0, -5 },
             (float[3]){ -10, 0, -5 });
    s->ambient[0] = s->ambient[1] = s->ambient[2] = 1.0f; // no lights: lit = Kd, sRGB-encoded
    char err[256];
    T_ASSERT_EQ(scn_finalize(s, err, sizeof err), CORE_OK);
    gpu_sys();
    gpu_ctx c1, c4;
    gpu_ctx_begin(&c1, s, 64, 49, 1);
    gpu_ctx_begin(&c4, s, 64, 49, 4);
    scn_view v = view_of(0, 0, 0, 0, 0, -1, 60);
    for (int lit = 0; lit < 2; lit++) {
        rdr_settings set = { .method = RDR_METHOD_VOBJ, .shading = lit ? RDR_SHADING_LIT : RDR_SHADING_UNLIT, .depth = 1 };
        img a = gpu_ctx_render(&c1, &v, set, NULL), q = gpu_ctx_render(&c4, &v, set, NULL);
        const uint8_t *mid1 = &a.px[(24 * 64 + 32) * 4], *mid4 = &q.px[(24 * 64 + 32) * 4];
        T_ASSERT(mid1[0] == 0 || mid1[0] == 255); // one sample: all or nothing
        // Half the samples white: 128 raw, or linear 0.5 encoded as sRGB 188.
        T_ASSERT_NEAR(mid4[0], lit ? 187.5 : 127.5, 1.0);
        T_ASSERT_EQ(q.px[(5 * 64 + 32) * 4], 255); // uniform regions as without supersampling
        T_ASSERT_EQ(q.px[(44 * 64 + 32) * 4], 0);
        img_free(&a);
        img_free(&q);
    }
    gpu_ctx_end(&c1);
    gpu_ctx_end(&c4);
    scn_destroy(s);
    gpu_assert_no_validation_messages();
}

T_TEST(lit_output_is_blinn_phong_with_inverse_square_falloff_in_srgb)
{
    scn_scene *s = scn_create();
    snprintf(s->path, sizeof s->path, "lit");
    bld b;
    bld_init(&b, s);
    uint32_t grey = bld_mat(&b, "grey", SCN_MAT_DIFFUSE, 0.5f, 0.5f, 0.5f, 0);
    uint32_t o = scn_add_object(s, "wall");
    bld_quad(&b, grey, o, (float[3]){ -10, -10, -5 }, (float[3]){ 10, -10, -5 }, (float[3]){ 10, 10, -5 },
             (float[3]){ -10, 10, -5 });
    scn_add_light(s, &(scn_light){ .position = { 0, 0, -3 }, .color = { 1, 1, 1 }, .intensity = 0.8f });
    s->ambient[0] = s->ambient[1] = s->ambient[2] = 0.1f;
    char err[256];
    T_ASSERT_EQ(scn_finalize(s, err, sizeof err), CORE_OK);
    gpu_ctx c;
    gpu_ctx_begin(&c, s, 65, 49, 1);
    scn_view v = view_of(0, 0, 0, 0, 0, -1, 60);
    img i = gpu_ctx_render(&c, &v, (rdr_settings){ .method = RDR_METHOD_VOBJ, .shading = RDR_SHADING_LIT, .depth = 1 }, NULL);
    // Centre: distance 2, n.l = 1: 0.5 * 0.8 / 4 + 0.1 * 0.5 = 0.15 linear.
    double lin = 0.15, srgb = 1.055 * pow(lin, 1 / 2.4) - 0.055;
    const uint8_t *p = centre(&i);
    T_ASSERT_NEAR(p[0], srgb * 255, 1.5);
    T_ASSERT_NEAR(p[1], srgb * 255, 1.5);
    img_free(&i);
    gpu_ctx_end(&c);
    scn_destroy(s);
    gpu_assert_no_validation_messages();
}

/* ---- texture filtering ------------------------------------------------------------------- */
/* The gallery's grazing view at 320x180, unlit: its floor and walls are
 * textures minified many times. The raster's one sample per pixel, mipmapped
 * and (where asked) anisotropically filtered, must come closer to each
 * pixel's integral (the tracer at 8 x 8 samples) than the point sample the
 * tracer takes at one per pixel, and anisotropy closer than none. */
static double grazing_psnr(scn_scene *g, const scn_view *v, uint32_t anisotropy, const img *truth)
{
    rdr_system *sys = NULL;
    T_ASSERT_EQ(rdr_system_create(&(rdr_init){ .validation = true, .require_validation = true, .anisotropy = anisotropy },
                                  &sys),
                CORE_OK);
    rdr_world *w = NULL;
    rdr_offscreen *off = NULL;
    T_ASSERT_EQ(rdr_world_create(sys, g, &w), CORE_OK);
    T_ASSERT_EQ(rdr_offscreen_create(sys, 320, 180, 1, &off), CORE_OK);
    scn_pose pose;
    scn_pose_init(&pose, g);
    img got = { 320, 180, core_malloc(320 * 180 * 4) };
    rdr_stats st;
    const rdr_settings set = { .method = RDR_METHOD_VOBJ, .shading = RDR_SHADING_UNLIT, .depth = 0 };
    T_ASSERT_EQ(rdr_offscreen_render(off, w, v, &pose, &set, got.px, &st), CORE_OK);
    T_ASSERT_EQ(st.anisotropy, (float)anisotropy);
    double p = img_psnr(&got, truth);
    uint32_t n = 0;
    T_ASSERT(rdr_system_validation(sys, &n));
    T_ASSERT_EQ(n, 0);
    img_free(&got);
    scn_pose_deinit(&pose);
    rdr_offscreen_destroy(off);
    rdr_world_destroy(w);
    rdr_system_destroy(sys);
    return p;
}

T_TEST(mipmaps_and_anisotropy_bring_a_minified_floor_closer_to_its_integral)
{
    gpu_sys();
    char path[SCN_PATH_MAX], err[1024];
    scn_scene *g = NULL;
    T_ASSERT_EQ(lvl_resolve("gallery", path, sizeof path, err, sizeof err), CORE_OK);
    T_ASSERT_EQ(lvl_load(path, &g, err, sizeof err), CORE_OK);
    scn_view v;
    scn_camera_view(scn_find_camera(g, "grazing"), 0, &v);
    ray_world *rays = NULL;
    T_ASSERT_EQ(ray_world_create(g, 0, &rays, err, sizeof err), CORE_OK);
    ray_thread_init();
    scn_pose pose;
    scn_pose_init(&pose, g);
    trc_ctx tc = { .scene = g, .rays = rays, .pose = &pose, .lit = false, .max_depth = 0 };
    img truth = { 320, 180, core_malloc(320 * 180 * 4) }, point = { 320, 180, core_malloc(320 * 180 * 4) };
    trc_image_stats ts;
    T_ASSERT_EQ(trc_render(&tc, &v, &(trc_image_desc){ .width = 320, .height = 180, .aa = 8, .rgba = truth.px }, &ts),
                CORE_OK);
    T_ASSERT_EQ(trc_render(&tc, &v, &(trc_image_desc){ .width = 320, .height = 180, .aa = 1, .rgba = point.px }, &ts),
                CORE_OK);
    // Depth 0: mirrors show their own share, so only the filtering differs.
    double p_point = img_psnr(&point, &truth), p_mip = grazing_psnr(g, &v, 1, &truth),
           p_aniso = grazing_psnr(g, &v, 16, &truth);
    printf("# grazing, PSNR against 8 x 8 samples: point sample %.2f dB, trilinear %.2f dB, 16x anisotropic %.2f dB\n",
           p_point, p_mip, p_aniso);
    T_ASSERT(p_mip > p_point + 1.0);
    T_ASSERT(p_aniso > p_mip + 0.05); // measured +0.13 dB: the floor at a grazing angle
    img_free(&truth);
    img_free(&point);
    scn_pose_deinit(&pose);
    ray_world_destroy(rays);
    scn_destroy(g);
    gpu_assert_no_validation_messages();
}

/* ---- golden images: the shipped gallery must not drift ------------------------------ */
T_TEST(gallery_cameras_match_their_golden_images)
{
    // Rewriting the images compares nothing: never a pass, and never in CI.
    const char *update = getenv("MIRAGE_UPDATE_GOLDEN");
    bool updating = update && *update && strcmp(update, "0") != 0;
    if (updating && gpu_in_ci()) {
        // On stderr too: meson shows a failed test's stderr, not its TAP lines.
        fprintf(stderr, "MIRAGE_UPDATE_GOLDEN=%s with CI=%s: CI compares with tests/golden, it never rewrites it\n",
                update, getenv("CI"));
        T_FAIL("MIRAGE_UPDATE_GOLDEN=%s with CI=%s: CI compares with tests/golden, it never rewrites it", update,
               getenv("CI"));
    }
    gpu_sys();
    char path[SCN_PATH_MAX], err[1024];
    scn_scene *g = NULL;
    T_ASSERT_EQ(lvl_resolve("gallery", path, sizeof path, err, sizeof err), CORE_OK);
    T_ASSERT_EQ(lvl_load(path, &g, err, sizeof err), CORE_OK);
    gpu_ctx c;
    gpu_ctx_begin(&c, g, 160, 90, 1);
    const char *cams[] = { "corridor", "hall", "grazing", "door", "library" };
    for (size_t i = 0; i < CORE_COUNTOF(cams); i++) {
        const scn_camera *cam = scn_find_camera(g, cams[i]);
        T_ASSERT(cam != NULL);
        scn_view v;
        scn_camera_view(cam, 0, &v);
        for (int lit = 0; lit < 2; lit++) {
            rdr_settings set = { .method = RDR_METHOD_VOBJ, .shading = lit ? RDR_SHADING_LIT : RDR_SHADING_UNLIT, .depth = 3 };
            img got = gpu_ctx_render(&c, &v, set, NULL);
            T_ASSERT(img_distinct_colours(&got, 40) >= 40);
            char gp[1024];
            snprintf(gp, sizeof gp, "%s/tests/golden/gallery_%s_%s.png", MIRAGE_SOURCE_DIR, cams[i],
                     lit ? "lit" : "unlit");
            if (updating) {
                T_ASSERT(stbi_write_png(gp, 160, 90, 4, got.px, 160 * 4));
                printf("# wrote %s\n", gp);
            } else {
                int w, h, n;
                uint8_t *gold = stbi_load(gp, &w, &h, &n, 4);
                if (!gold) T_FAIL("%s: missing golden image (MIRAGE_UPDATE_GOLDEN=1 writes it)", gp);
                T_ASSERT_EQ(w, 160);
                T_ASSERT_EQ(h, 90);
                img ref = { 160, 90, gold };
                double psnr = img_psnr(&got, &ref);
                printf("# %s %s: PSNR %.1f dB\n", cams[i], lit ? "lit" : "unlit", psnr);
                // Stated tolerance: 40 dB (about one level of RMS error), room
                // for driver rounding, none for a wrong reflection.
                T_ASSERT(psnr >= 40.0);
                stbi_image_free(gold);
            }
            img_free(&got);
        }
    }
    gpu_ctx_end(&c);
    scn_destroy(g);
    gpu_assert_no_validation_messages();
    if (updating) T_SKIP("MIRAGE_UPDATE_GOLDEN: wrote the golden images, compared none");
}

int main(int argc, char **argv) { return gpu_finish(t_main(argc, argv)); }
