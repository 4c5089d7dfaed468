/* The Embree room: casts against static and moving geometry, and the walker
 * built on them. */
#include <string.h>

#include "app_move.h"
#include "core.h"
#include "core_math.h"
#include "ray.h"
#include "t.h"

static uint32_t vtx(scn_scene *s, float x, float y, float z)
{
    scn_vertex v = { .pos = { x, y, z }, .normal = { 0, 1, 0 } };
    return scn_add_vertex(s, &v);
}

static void quad(scn_scene *s, uint32_t o, const float a[3], const float b[3], const float c[3], const float d[3])
{
    uint32_t i0 = vtx(s, a[0], a[1], a[2]), i1 = vtx(s, b[0], b[1], b[2]), i2 = vtx(s, c[0], c[1], c[2]),
             i3 = vtx(s, d[0], d[1], d[2]);
    scn_add_triangle(s, i0, i1, i2, 0, o);
    scn_add_triangle(s, i0, i2, i3, 0, o);
}

/* An axis-aligned box as six quads. */
static void box(scn_scene *s, uint32_t o, float x0, float y0, float z0, float x1, float y1, float z1)
{
    float p[8][3] = { { x0, y0, z0 }, { x1, y0, z0 }, { x1, y1, z0 }, { x0, y1, z0 },
                      { x0, y0, z1 }, { x1, y0, z1 }, { x1, y1, z1 }, { x0, y1, z1 } };
    quad(s, o, p[0], p[1], p[2], p[3]);
    quad(s, o, p[5], p[4], p[7], p[6]);
    quad(s, o, p[4], p[0], p[3], p[7]);
    quad(s, o, p[1], p[5], p[6], p[2]);
    quad(s, o, p[3], p[2], p[6], p[7]);
    quad(s, o, p[4], p[5], p[1], p[0]);
}

/* A 10 x 10 m room (walls at x, z = +-5), a 0.3 m step, a 0.6 m block, a door. */
static scn_scene *room(void)
{
    scn_scene *s = scn_create();
    scn_add_material(s, &(scn_material){ .name = "g", .kd = { 0.5f, 0.5f, 0.5f }, .texture = -1 });
    uint32_t o = scn_add_object(s, "room");
    box(s, o, -5, -0.1f, -5, 5, 0, 5);         // floor slab
    box(s, o, -5.2f, 0, -5.2f, 5.2f, 3, -5);   // north wall
    box(s, o, -5.2f, 0, 5, 5.2f, 3, 5.2f);     // south wall
    box(s, o, -5.2f, 0, -5, -5, 3, 5);         // west wall
    box(s, o, 5, 0, -5, 5.2f, 3, 5);           // east wall
    uint32_t st = scn_add_object(s, "step");
    box(s, st, 2, 0, -3, 4, 0.3f, 3);
    uint32_t bl = scn_add_object(s, "block");
    box(s, bl, -4, 0, -1, -2, 0.6f, 1);
    uint32_t d = scn_add_object(s, "door");
    box(s, d, 0, 0, 4, 1, 2, 4.05f);
    scn_add_mover(s, &(scn_mover){ .object = "door", .kind = SCN_MOVER_TRANSLATE, .mode = SCN_MODE_LOOP,
                                   .path = (float[2][3]){ { 0, 0, 0 }, { 0, 0, -2 } }, .path_count = 2,
                                   .metres_per_second = 1 });
    char err[256];
    CORE_ASSERT(scn_finalize(s, err, sizeof err) == CORE_OK);
    return s;
}

T_TEST(one_triangle_hit_at_t_one_and_a_miss)
{
    scn_scene *s = scn_create();
    scn_add_material(s, &(scn_material){ .name = "g", .texture = -1 });
    uint32_t o = scn_add_object(s, "t");
    uint32_t a = vtx(s, -1, -1, -1), b = vtx(s, 1, -1, -1), c = vtx(s, 0, 1, -1);
    scn_add_triangle(s, a, b, c, 0, o);
    char err[256];
    T_ASSERT_EQ(scn_finalize(s, err, sizeof err), CORE_OK);
    ray_world *w;
    T_ASSERT_EQ(ray_world_create(s, 1, &w, err, sizeof err), CORE_OK);
    ray_thread_init();
    ray_hit h;
    T_ASSERT(ray_cast(w, (float[3]){ 0, 0, 0 }, (float[3]){ 0, 0, -1 }, 0, 100, &h));
    T_ASSERT_NEAR(h.t, 1, 1e-6);
    T_ASSERT_EQ(h.tri, 0);
    T_ASSERT_NEAR(fabsf(h.ng[2]), 1, 1e-6);
    T_ASSERT(!ray_cast(w, (float[3]){ 0, 0, 0 }, (float[3]){ 0, 0, 1 }, 0, 100, &h));
    T_ASSERT(ray_occluded(w, (float[3]){ 0, 0, 0 }, (float[3]){ 0, 0, -1 }, 0, 2));
    T_ASSERT(!ray_occluded(w, (float[3]){ 0, 0, 0 }, (float[3]){ 0, 0, -1 }, 0, 0.5f));
    ray_world_destroy(w);
    scn_destroy(s);
}

T_TEST(moving_instance_is_hit_where_the_pose_puts_it)
{
    scn_scene *s = room();
    char err[256];
    ray_world *w;
    T_ASSERT_EQ(ray_world_create(s, 1, &w, err, sizeof err), CORE_OK);
    scn_pose p;
    scn_pose_init(&p, s);
    ray_hit h;
    float org[3] = { 0.5f, 1, 0 }, dir[3] = { 0, 0, 1 };
    T_ASSERT(ray_cast(w, org, dir, 0, 100, &h));
    T_ASSERT_NEAR(h.t, 4, 1e-4);
    T_ASSERT_EQ(h.object, 3);
    scn_pose_at(&p, s, 1.5);
    ray_world_set_pose(w, &p);
    T_ASSERT(ray_cast(w, org, dir, 0, 100, &h));
    T_ASSERT_NEAR(h.t, 2.5, 1e-4);
    scn_pose_deinit(&p);
    ray_world_destroy(w);
    scn_destroy(s);
}

static void walk(app_player *pl, const ray_world *w, float yaw, float seconds)
{
    pl->yaw_deg = yaw;
    for (int i = 0; i < (int)(seconds * 60); i++) app_player_move(pl, w, 1, 0, false, 1.0f / 60);
}

static app_player at(const ray_world *w, float x, float z)
{
    app_player pl;
    scn_view v = { .eye = { x, 1.7f, z }, .at = { x, 1.7f, z - 1 }, .up = { 0, 1, 0 }, .fov_deg = 60 };
    app_player_spawn(&pl, &v, w);
    return pl;
}

T_TEST(walker_stops_at_a_wall_by_its_radius)
{
    scn_scene *s = room();
    char err[256];
    ray_world *w;
    T_ASSERT_EQ(ray_world_create(s, 1, &w, err, sizeof err), CORE_OK);
    app_player pl = at(w, 0, 0);
    T_ASSERT_NEAR(pl.feet[1], 0, 1e-5);
    walk(&pl, w, 0, 6); // 9.6 m towards the north wall at z = -5
    T_ASSERT(pl.feet[2] > -5 + APP_RADIUS - 0.01f);
    T_ASSERT(pl.feet[2] < -5 + APP_RADIUS + 0.02f);
    ray_world_destroy(w);
    scn_destroy(s);
}

T_TEST(walker_slides_along_a_wall_it_meets_at_an_angle)
{
    scn_scene *s = room();
    char err[256];
    ray_world *w;
    T_ASSERT_EQ(ray_world_create(s, 1, &w, err, sizeof err), CORE_OK);
    app_player pl = at(w, 0, -4);
    walk(&pl, w, 30, 2); // towards -z and -x: meets the north wall, slides west
    T_ASSERT(pl.feet[2] > -5 + APP_RADIUS - 0.01f);
    T_ASSERT(pl.feet[0] < -1.0f);
    ray_world_destroy(w);
    scn_destroy(s);
}

T_TEST(walker_climbs_a_step_but_not_a_block)
{
    scn_scene *s = room();
    char err[256];
    ray_world *w;
    T_ASSERT_EQ(ray_world_create(s, 1, &w, err, sizeof err), CORE_OK);
    app_player pl = at(w, 0, 0);
    walk(&pl, w, -90, 1.5f); // east, onto the 0.3 m step at x = 2..4
    T_ASSERT_NEAR(pl.feet[1], 0.3f, 1e-3);
    T_ASSERT(pl.feet[0] > 2.0f);
    walk(&pl, w, -90, 3); // off its far side: down again, stopped by the east wall
    T_ASSERT_NEAR(pl.feet[1], 0.0f, 1e-3);
    T_ASSERT(pl.feet[0] < 5 - APP_RADIUS + 0.02f);
    app_player p2 = at(w, 0, 0);
    walk(&p2, w, 90, 3); // west into the 0.6 m block at x = -4..-2
    T_ASSERT_NEAR(p2.feet[1], 0.0f, 1e-3);
    T_ASSERT(p2.feet[0] > -2 + APP_RADIUS - 0.01f);
    ray_world_destroy(w);
    scn_destroy(s);
}

int main(int argc, char **argv) { return t_main(argc, argv); }
