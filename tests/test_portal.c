/* The portal tree: which mirrors are seen from where, and what each view is. */
#include <string.h>

#include "rdr_portal.h"
#include "t.h"

#define W 640
#define H 360

/* A 1.2 x 2 m mirror in the plane z = z0 (normal +z), centred on x = cx. */
static float g_tris[8][18];
static rdr_mirror quad_mirror(int slot, float cx, float z0)
{
    float x0 = cx - 0.6f, x1 = cx + 0.6f, y0 = 0.4f, y1 = 2.4f;
    float v[18] = { x0, y0, z0, x1, y0, z0, x1, y1, z0, x0, y0, z0, x1, y1, z0, x0, y1, z0 };
    memcpy(g_tris[slot], v, sizeof v);
    rdr_mirror m = { .portal = (uint32_t)slot, .plane = { 0, 0, 1, -z0 }, .tris = g_tris[slot], .tri_count = 2,
                     .ks = { 1, 1, 1 } };
    return m;
}

static rdr_tree g_tree;

static void build(const float eye[3], const float at[3], uint32_t depth, uint32_t max_nodes,
                  const rdr_mirror *m, uint32_t n)
{
    rdr_tree_desc d = { .eye = { eye[0], eye[1], eye[2] }, .at = { at[0], at[1], at[2] }, .up = { 0, 1, 0 },
                        .fov_deg = 60, .width = W, .height = H, .max_depth = depth, .max_nodes = max_nodes };
    rdr_tree_build(&g_tree, &d, m, n, NULL, 0);
}

T_TEST(facing_mirrors_give_one_chain_as_deep_as_the_limit)
{
    rdr_mirror m[2] = { quad_mirror(0, 0, -8), quad_mirror(1, 0, 0) };
    for (uint32_t depth = 0; depth <= 8; depth++) {
        build((float[3]){ 0.1f, 1.4f, -4 }, (float[3]){ 0.1f, 1.4f, -5 }, depth, 0, m, 2);
        T_ASSERT_EQ(g_tree.count, depth + 1);
        T_ASSERT(!g_tree.truncated || depth == 8);
        for (uint32_t i = 1; i < g_tree.count; i++) {
            const rdr_node *n = &g_tree.nodes[i];
            T_ASSERT_EQ(n->level, i);                       // stencil value = level <= depth
            T_ASSERT_EQ(n->parent, (int32_t)i - 1);
            T_ASSERT_EQ(n->mirror, (int32_t)((i - 1) % 2)); // A, B, A, ...
            T_ASSERT_EQ(n->flipped, i % 2 == 1);
            const rdr_rect *p = &g_tree.nodes[i - 1].rect, *r = &n->rect;
            T_ASSERT(r->x0 >= p->x0 && r->x1 <= p->x1 && r->y0 >= p->y0 && r->y1 <= p->y1);
        }
    }
}

T_TEST(child_eye_is_the_parent_eye_reflected_and_clip_keeps_its_side)
{
    rdr_mirror m[2] = { quad_mirror(0, 0, -8), quad_mirror(1, 0, 0) };
    build((float[3]){ 0.1f, 1.4f, -4 }, (float[3]){ 0.1f, 1.4f, -5 }, 3, 0, m, 2);
    T_ASSERT_EQ(g_tree.count, 4);
    const float expect_z[4] = { -4, -12, 12, -28 };
    for (uint32_t i = 0; i < 4; i++) {
        T_ASSERT_NEAR(g_tree.nodes[i].eye[2], expect_z[i], 1e-4);
        T_ASSERT_NEAR(g_tree.nodes[i].eye[0], 0.1, 1e-5);
    }
    for (uint32_t i = 1; i < 4; i++) {
        const rdr_node *n = &g_tree.nodes[i], *p = &g_tree.nodes[n->parent];
        // The parent's eye is on the kept side of the child's clip plane.
        T_ASSERT(core_plane_dist(n->clip_plane, p->eye) > 0);
    }
    // The child's view puts its own (reflected) eye at the origin.
    vec4 c;
    glm_mat4_mulv(g_tree.nodes[1].view, (vec4){ 0.1f, 1.4f, -12, 1 }, c);
    T_ASSERT_NEAR(c[0], 0, 1e-4);
    T_ASSERT_NEAR(c[1], 0, 1e-4);
    T_ASSERT_NEAR(c[2], 0, 1e-4);
}

T_TEST(mirror_behind_the_camera_gives_no_view)
{
    rdr_mirror m[1] = { quad_mirror(0, 0, 0) };
    build((float[3]){ 0, 1.4f, -4 }, (float[3]){ 0, 1.4f, -5 }, 3, 0, m, 1);
    T_ASSERT_EQ(g_tree.count, 1);
    T_ASSERT(!g_tree.truncated);
}

T_TEST(eye_on_the_mirror_plane_sees_it_edge_on)
{
    rdr_mirror m[1] = { quad_mirror(0, 0, -8) };
    build((float[3]){ 2, 1.4f, -8 }, (float[3]){ 1, 1.4f, -8 }, 3, 0, m, 1);
    T_ASSERT_EQ(g_tree.count, 1);
}

T_TEST(eye_a_millimetre_from_the_mirror_sees_it_fill_the_view)
{
    rdr_mirror m[1] = { quad_mirror(0, 0, -8) };
    build((float[3]){ 0, 1.4f, -7.999f }, (float[3]){ 0, 1.4f, -9 }, 1, 0, m, 1);
    T_ASSERT_EQ(g_tree.count, 2);
    const rdr_rect *r = &g_tree.nodes[1].rect;
    T_ASSERT_EQ(r->x0, 0);
    T_ASSERT_EQ(r->y0, 0);
    T_ASSERT_EQ(r->x1, W);
    T_ASSERT_EQ(r->y1, H);
}

T_TEST(budget_cuts_the_deepest_views_first)
{
    // Two mirrors ahead, side by side and angled, plus one behind: branching.
    rdr_mirror m[3] = { quad_mirror(0, -0.8f, -8), quad_mirror(1, 0.8f, -8), quad_mirror(2, 0, 0) };
    build((float[3]){ 0, 1.4f, -4 }, (float[3]){ 0, 1.4f, -5 }, 8, 3, m, 3);
    T_ASSERT_EQ(g_tree.count, 3);
    T_ASSERT(g_tree.truncated);
    T_ASSERT_EQ(g_tree.nodes[1].level, 1);
    T_ASSERT_EQ(g_tree.nodes[2].level, 1); // breadth first: both level-1 windows kept
    T_ASSERT_EQ(g_tree.nodes[0].child_count, 2);
}

T_TEST(box_culling_respects_frustum_and_clip_plane)
{
    rdr_mirror m[1] = { quad_mirror(0, 0, -8) };
    build((float[3]){ 0, 1.4f, -4 }, (float[3]){ 0, 1.4f, -5 }, 1, 0, m, 1);
    vec4 planes[6];
    uint32_t n = rdr_node_planes(&g_tree.nodes[0], W, H, planes);
    T_ASSERT_EQ(n, 5);
    T_ASSERT(rdr_box_visible(planes, n, (float[3]){ -1, 0, -7 }, (float[3]){ 1, 2, -6 }));
    T_ASSERT(!rdr_box_visible(planes, n, (float[3]){ -1, 0, -2 }, (float[3]){ 1, 2, -1 })); // behind
    T_ASSERT(!rdr_box_visible(planes, n, (float[3]){ 20, 0, -7 }, (float[3]){ 21, 2, -6 })); // aside
    // Through the mirror: what lies behind the mirror plane is culled, what
    // lies between the eye and the mirror (seen reflected) is kept.
    n = rdr_node_planes(&g_tree.nodes[1], W, H, planes);
    T_ASSERT_EQ(n, 6);
    T_ASSERT(!rdr_box_visible(planes, n, (float[3]){ -0.5f, 1, -10 }, (float[3]){ 0.5f, 2, -9 }));
    T_ASSERT(rdr_box_visible(planes, n, (float[3]){ -0.5f, 1, -3 }, (float[3]){ 0.5f, 2, -2 }));
}

int main(int argc, char **argv) { return t_main(argc, argv); }
