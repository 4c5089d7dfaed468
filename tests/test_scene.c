/* The scene: portals, chunks, poses, camera paths, the texture array. */
#include <stdlib.h>
#include <string.h>

#include "core.h"
#include "core_math.h"
#include "scn.h"
#include "t.h"

static uint32_t vtx(scn_scene *s, float x, float y, float z, float u, float v)
{
    scn_vertex sv = { .pos = { x, y, z }, .normal = { 0, 0, 1 }, .uv = { u, v } };
    return scn_add_vertex(s, &sv);
}

static void quad(scn_scene *s, uint32_t mat, uint32_t obj, float x0, float y0, float x1, float y1, float z)
{
    uint32_t a = vtx(s, x0, y0, z, 0, 0), b = vtx(s, x1, y0, z, 1, 0), c = vtx(s, x1, y1, z, 1, 1),
             d = vtx(s, x0, y1, z, 0, 1);
    scn_add_triangle(s, a, b, c, mat, obj);
    scn_add_triangle(s, a, c, d, mat, obj);
}

static scn_scene *build(void)
{
    scn_scene *s = scn_create();
    snprintf(s->path, sizeof s->path, "test");
    uint32_t diffuse = scn_add_material(s, &(scn_material){ .name = "grey", .kind = SCN_MAT_DIFFUSE,
                                                            .kd = { 0.5f, 0.5f, 0.5f }, .texture = -1 });
    uint32_t mirror = scn_add_material(s, &(scn_material){ .name = "mirror", .kind = SCN_MAT_MIRROR,
                                                           .ks = { 0.9f, 0.9f, 0.9f }, .texture = -1 });
    uint32_t glass = scn_add_material(s, &(scn_material){ .name = "glass", .kind = SCN_MAT_GLASS,
                                                          .ni = 1.5f, .tf = { 1, 1, 1 }, .texture = -1 });
    uint32_t room = scn_add_object(s, "room");
    for (int i = 0; i < 10; i++) quad(s, diffuse, room, (float)i * 4, 0, (float)i * 4 + 4, 3, -10);
    uint32_t m1 = scn_add_object(s, "mirror_a");
    // One mirror whose two triangles share positions but not vertices (a uv seam).
    uint32_t a = vtx(s, 0, 0, -5, 0, 0), b = vtx(s, 1, 0, -5, 1, 0), c = vtx(s, 1, 1, -5, 1, 1);
    uint32_t a2 = vtx(s, 0, 0, -5, 0.5f, 0), c2 = vtx(s, 1, 1, -5, 0.5f, 1), d = vtx(s, 0, 1, -5, 0, 1);
    scn_add_triangle(s, a, b, c, mirror, m1);
    scn_add_triangle(s, a2, c2, d, mirror, m1);
    uint32_t m2 = scn_add_object(s, "mirror_pair");
    quad(s, mirror, m2, 5, 0, 6, 1, -5);
    quad(s, mirror, m2, 8, 0, 9, 1, -5); // not connected: a second portal
    uint32_t ball = scn_add_object(s, "ball");
    float oct[6][3] = { { 1, 0, 0 }, { -1, 0, 0 }, { 0, 1, 0 }, { 0, -1, 0 }, { 0, 0, 1 }, { 0, 0, -1 } };
    uint32_t ov[6];
    for (int i = 0; i < 6; i++) ov[i] = vtx(s, oct[i][0] + 20, oct[i][1] + 2, oct[i][2] - 3, 0, 0);
    int faces[8][3] = { { 0, 2, 4 }, { 2, 1, 4 }, { 1, 3, 4 }, { 3, 0, 4 },
                        { 2, 0, 5 }, { 1, 2, 5 }, { 3, 1, 5 }, { 0, 3, 5 } };
    for (int f = 0; f < 8; f++) scn_add_triangle(s, ov[faces[f][0]], ov[faces[f][1]], ov[faces[f][2]], glass, ball);
    uint32_t door = scn_add_object(s, "door");
    quad(s, diffuse, door, 30, 0, 31, 2, 0);
    scn_add_mover(s, &(scn_mover){ .object = "door", .kind = SCN_MOVER_ROTATE, .mode = SCN_MODE_PINGPONG,
                                   .pivot = { 30, 0, 0 }, .axis = { 0, 1, 0 }, .degrees_per_second = 30,
                                   .range_deg = { 0, 90 } });
    return s;
}

T_TEST(portals_are_connected_sets_within_an_object)
{
    scn_scene *s = build();
    char err[256];
    T_ASSERT_EQ(scn_finalize(s, err, sizeof err), CORE_OK);
    T_ASSERT_EQ(s->portal_count, 4);
    uint32_t planar = 0, curved = 0, seam = 0;
    for (uint32_t i = 0; i < s->portal_count; i++) {
        const scn_portal *p = &s->portals[i];
        if (p->planar) planar++;
        else curved++;
        if (!strcmp(s->objects[p->object].name, "mirror_a")) {
            seam++;
            T_ASSERT_EQ(p->index_count, 6); // both triangles despite the seam
            T_ASSERT_NEAR(fabsf(p->plane[2]), 1, 1e-6);
            T_ASSERT_NEAR(p->plane[3] * p->plane[2], 5, 1e-5);
            T_ASSERT_NEAR(p->area, 1, 1e-5);
        }
        if (!strcmp(s->objects[p->object].name, "ball")) T_ASSERT_EQ(p->kind, SCN_MAT_GLASS);
    }
    T_ASSERT_EQ(seam, 1);
    T_ASSERT_EQ(planar, 3);
    T_ASSERT_EQ(curved, 1);
    scn_counts c;
    scn_count(s, &c);
    T_ASSERT_EQ(c.portals_planar, 3);
    T_ASSERT_EQ(c.mirror, 1);
    T_ASSERT_EQ(c.glass, 1);
    scn_destroy(s);
}

T_TEST(a_mirror_bent_by_more_than_the_tolerance_is_curved)
{
    scn_scene *s = scn_create();
    uint32_t mirror = scn_add_material(s, &(scn_material){ .name = "m", .kind = SCN_MAT_MIRROR,
                                                           .ks = { 1, 1, 1 }, .texture = -1 });
    uint32_t o = scn_add_object(s, "m");
    uint32_t a = vtx(s, 0, 0, 0, 0, 0), b = vtx(s, 1, 0, 0, 0, 0), c = vtx(s, 1, 1, 0, 0, 0),
             d = vtx(s, 0, 1, 1e-4f, 0, 0); // best plane still 2.5e-5 off
    scn_add_triangle(s, a, b, c, mirror, o);
    scn_add_triangle(s, a, c, d, mirror, o);
    char err[256];
    T_ASSERT_EQ(scn_finalize(s, err, sizeof err), CORE_OK);
    T_ASSERT_EQ(s->portal_count, 1);
    T_ASSERT(!s->portals[0].planar);
    scn_destroy(s);
}

T_TEST(draw_order_holds_every_triangle_once)
{
    scn_scene *s = build();
    char err[256];
    T_ASSERT_EQ(scn_finalize(s, err, sizeof err), CORE_OK);
    char *seen = core_calloc(s->tri_count, 1);
    for (uint32_t t = 0; t < s->tri_count; t++) {
        uint32_t src = s->draw_tri[t];
        T_ASSERT(src < s->tri_count && !seen[src]);
        seen[src] = 1;
        for (int k = 0; k < 3; k++) T_ASSERT_EQ(s->draw_indices[t * 3 + k], s->indices[src * 3 + k]);
    }
    uint32_t covered = 0;
    for (uint32_t i = 0; i < s->chunk_count; i++) covered += s->chunks[i].index_count;
    for (uint32_t i = 0; i < s->portal_count; i++) covered += s->portals[i].index_count;
    T_ASSERT_EQ(covered, s->tri_count * 3);
    // The room spans 40 m: it is cut into several chunks; the door is its own.
    T_ASSERT(s->chunk_count >= 4);
    bool door_chunk = false;
    for (uint32_t i = 0; i < s->chunk_count; i++)
        if (s->chunks[i].mover == 0) door_chunk = true;
    T_ASSERT(door_chunk);
    core_free(seen);
    scn_destroy(s);
}

T_TEST(chunks_far_beyond_the_grid_share_its_outermost_cell)
{
    // 10 000 and 20 000 km out, and near FLT_MAX (the centroid overflows to
    // infinity): cells past the sort key's 20 bits, all the outermost one.
    scn_scene *s = scn_create();
    snprintf(s->path, sizeof s->path, "test");
    uint32_t grey = scn_add_material(s, &(scn_material){ .name = "grey", .kind = SCN_MAT_DIFFUSE, .texture = -1 });
    uint32_t obj = scn_add_object(s, "far");
    const float far[3] = { 1e7f, 2e7f, 1e38f };
    for (int i = 0; i < 3; i++) {
        float x = far[i];
        scn_add_triangle(s, vtx(s, x, 0, x, 0, 0), vtx(s, 2 * x, 0, x, 0, 0), vtx(s, x, 1, 2 * x, 0, 0), grey, obj);
    }
    char err[256];
    T_ASSERT_EQ(scn_finalize(s, err, sizeof err), CORE_OK);
    T_ASSERT_EQ(s->chunk_count, 1);
    T_ASSERT_EQ(s->chunks[0].index_count, 9);
    scn_destroy(s);
}

T_TEST(mover_naming_no_object_is_an_error)
{
    scn_scene *s = build();
    scn_add_mover(s, &(scn_mover){ .object = "cart", .kind = SCN_MOVER_TRANSLATE });
    char err[256];
    T_ASSERT_EQ(scn_finalize(s, err, sizeof err), CORE_EINVAL);
    T_ASSERT_STR_CONTAINS(err, "\"cart\"");
    scn_destroy(s);
}

static float door_angle(const scn_pose *p)
{
    // The door's far edge starts at (31, 0, 0); its angle about y through (30, 0, 0).
    mat4 m;
    scn_pose_mover_matrix(p, 0, (float *)m);
    vec3 q;
    glm_mat4_mulv3(m, (vec3){ 31, 0, 0 }, 1, q);
    return glm_deg(atan2f(-(q[2] - 0), q[0] - 30));
}

T_TEST(rotate_mover_pingpongs_within_its_range)
{
    scn_scene *s = build();
    char err[256];
    T_ASSERT_EQ(scn_finalize(s, err, sizeof err), CORE_OK);
    scn_pose p;
    scn_pose_init(&p, s);
    uint64_t v0 = p.version;
    scn_pose_at(&p, s, 1.0);
    T_ASSERT_NEAR(door_angle(&p), 30, 1e-3);
    T_ASSERT(p.version != v0);
    scn_pose_at(&p, s, 3.0);
    T_ASSERT_NEAR(door_angle(&p), 90, 1e-3);
    scn_pose_at(&p, s, 4.0);
    T_ASSERT_NEAR(door_angle(&p), 60, 1e-3);
    scn_pose_at(&p, s, 6.0);
    T_ASSERT_NEAR(door_angle(&p), 0, 1e-3);
    uint64_t v1 = p.version;
    scn_pose_at(&p, s, 6.0);
    T_ASSERT_EQ(p.version, v1); // nothing moved: same version
    s->movers[0].mode = SCN_MODE_LOOP;
    scn_pose_at(&p, s, 4.0);
    T_ASSERT_NEAR(door_angle(&p), 30, 1e-3);
    scn_pose_deinit(&p);
    scn_destroy(s);
}

T_TEST(translate_mover_follows_its_path)
{
    scn_scene *s = scn_create();
    uint32_t m = scn_add_material(s, &(scn_material){ .name = "g", .kd = { 1, 1, 1 }, .texture = -1 });
    uint32_t o = scn_add_object(s, "cart");
    quad(s, m, o, 0, 0, 1, 1, 0);
    float path[3][3] = { { 0, 0, 0 }, { 2, 0, 0 }, { 2, 0, 2 } };
    scn_add_mover(s, &(scn_mover){ .object = "cart", .kind = SCN_MOVER_TRANSLATE, .mode = SCN_MODE_PINGPONG,
                                   .path = path, .path_count = 3, .metres_per_second = 1 });
    char err[256];
    T_ASSERT_EQ(scn_finalize(s, err, sizeof err), CORE_OK);
    scn_pose p;
    scn_pose_init(&p, s);
    float mm[16];
    scn_pose_at(&p, s, 3.0);
    scn_pose_mover_matrix(&p, 0, mm);
    T_ASSERT_NEAR(mm[12], 2, 1e-5);
    T_ASSERT_NEAR(mm[14], 1, 1e-5);
    scn_pose_at(&p, s, 5.0); // 4 m there, then 1 m back
    scn_pose_mover_matrix(&p, 0, mm);
    T_ASSERT_NEAR(mm[12], 2, 1e-5);
    T_ASSERT_NEAR(mm[14], 1, 1e-5);
    scn_pose_at(&p, s, 7.0);
    scn_pose_mover_matrix(&p, 0, mm);
    T_ASSERT_NEAR(mm[12], 1, 1e-5);
    T_ASSERT_NEAR(mm[14], 0, 1e-5);
    scn_pose_deinit(&p);
    scn_destroy(s);
}

T_TEST(camera_path_passes_through_its_points)
{
    scn_path_point pts[3] = { { { 0, 1, 0 }, { 0, 1, -1 } }, { { 2, 1, 0 }, { 2, 1, -1 } },
                              { { 2, 1, 4 }, { 3, 1, 4 } } };
    scn_camera c = { .name = "tour", .path = pts, .path_count = 3, .seconds_per_point = 2, .up = { 0, 1, 0 } };
    scn_view v;
    scn_camera_view(&c, 0, &v);
    T_ASSERT_NEAR(v.eye[0], 0, 1e-6);
    scn_camera_view(&c, 1, &v); // half way along the first segment
    T_ASSERT_NEAR(v.eye[0], 1, 1e-6);
    scn_camera_view(&c, 2, &v);
    T_ASSERT_NEAR(v.eye[0], 2, 1e-6);
    T_ASSERT_NEAR(v.eye[2], 0, 1e-6);
    scn_camera_view(&c, 100, &v); // clamped at the end
    T_ASSERT_NEAR(v.eye[2], 4, 1e-6);
    T_ASSERT_NEAR(v.at[0], 3, 1e-6);
    T_ASSERT_NEAR(v.fov_deg, 60, 1e-6);
    T_ASSERT_NEAR(scn_camera_duration(&c), 4, 1e-9);
}

T_TEST(texture_array_is_square_and_holds_each_texture)
{
    scn_scene *s = build();
    for (int i = 0; i < 2; i++) {
        scn_texture t = { .width = i ? 4u : 2u, .height = i ? 1u : 2u };
        t.rgba = core_malloc(t.width * t.height * 4);
        memset(t.rgba, i ? 200 : 10, t.width * t.height * 4);
        scn_add_texture(s, &t);
    }
    char err[256];
    T_ASSERT_EQ(scn_finalize(s, err, sizeof err), CORE_OK);
    T_ASSERT_EQ(s->texarray.size, 4);
    T_ASSERT_EQ(s->texarray.layers, 2);
    // A constant texture stays constant when resampled.
    T_ASSERT_EQ(s->texarray.texels[0], 10);
    T_ASSERT_EQ(s->texarray.texels[4 * 4 * 4 + 5], 200);
    scn_destroy(s);
}

T_TEST(texture_array_holds_a_box_filtered_mip_chain_of_both_copies)
{
    scn_scene *s = build();
    // A 4 x 4 texture of 2 x 2 blocks: level 1 is each block's mean, level 2 the whole mean.
    scn_texture t = { .width = 4, .height = 4 };
    t.rgba = core_malloc(4 * 4 * 4);
    for (int y = 0; y < 4; y++)
        for (int x = 0; x < 4; x++)
            for (int k = 0; k < 4; k++) t.rgba[(y * 4 + x) * 4 + k] = (uint8_t)(k == 3 ? 255 : (x + y) % 2 ? 200 : 0);
    scn_add_texture(s, &t);
    char err[256];
    T_ASSERT_EQ(scn_finalize(s, err, sizeof err), CORE_OK);
    const scn_texture_array *ta = &s->texarray;
    T_ASSERT_EQ(ta->size, 4);
    T_ASSERT_EQ(ta->levels, 3);
    T_ASSERT_EQ(scn_texture_level_offset(ta, 1), 4 * 4 * 4);
    T_ASSERT_EQ(scn_texture_level_offset(ta, 2), 4 * 4 * 4 + 2 * 2 * 4);
    T_ASSERT_EQ(scn_texture_values(ta), 4 * 4 * 4 + 2 * 2 * 4 + 4);
    // Stored values average as stored; decoded ones average in linear light.
    uint16_t lin200 = (uint16_t)lrintf(scn_srgb_decode(200) * 65535.0f);
    for (uint32_t l = 1; l < 3; l++) {
        size_t o = scn_texture_level_offset(ta, l);
        T_ASSERT_EQ(ta->stored[o], (200 * 257 * 2 + 2) / 4);
        T_ASSERT_EQ(ta->linear[o], (lin200 * 2 + 2) / 4);
        T_ASSERT_EQ(ta->stored[o + 3], 65535); // alpha
    }
    scn_destroy(s);
}

int main(int argc, char **argv) { return t_main(argc, argv); }
