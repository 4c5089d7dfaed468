/* The conventions every module shares: reflection, projection, planes. */
#include "core_math.h"
#include "t.h"

static void mulp(mat4 m, vec3 p, vec3 out) { glm_mat4_mulv3(m, p, 1.0f, out); }

T_TEST(reflection_fixes_the_plane_and_mirrors_the_rest)
{
    vec3 n = { 0.3f, -0.2f, 0.9f };
    glm_vec3_normalize(n);
    vec4 plane = { n[0], n[1], n[2], -1.5f };
    mat4 r;
    core_reflection(plane, r);
    // A point on the plane stays; a point at distance d goes to -d.
    vec3 on;
    glm_vec3_scale(n, 1.5f, on);
    vec3 q;
    mulp(r, on, q);
    T_ASSERT_NEAR(glm_vec3_distance(on, q), 0, 1e-5);
    vec3 p = { 2, 1, -3 };
    float d = core_plane_dist(plane, p);
    mulp(r, p, q);
    T_ASSERT_NEAR(core_plane_dist(plane, q), -d, 1e-4);
    // Midpoint on the plane, segment along the normal.
    vec3 mid, diff;
    glm_vec3_add(p, q, mid);
    glm_vec3_scale(mid, 0.5f, mid);
    T_ASSERT_NEAR(core_plane_dist(plane, mid), 0, 1e-4);
    glm_vec3_sub(q, p, diff);
    glm_vec3_normalize(diff);
    T_ASSERT_NEAR(fabsf(glm_vec3_dot(diff, n)), 1, 1e-5);
}

T_TEST(reflection_is_an_involution_with_determinant_minus_one)
{
    vec4 plane = { 0, 0.6f, 0.8f, 0.25f };
    mat4 r, rr;
    core_reflection(plane, r);
    glm_mat4_mul(r, r, rr);
    for (int c = 0; c < 4; c++)
        for (int k = 0; k < 4; k++) T_ASSERT_NEAR(rr[c][k], c == k ? 1 : 0, 1e-5);
    T_ASSERT_NEAR(glm_mat4_det(r), -1, 1e-5);
}

T_TEST(projection_maps_near_to_one_and_far_towards_zero)
{
    mat4 p;
    core_perspective(60, 16.0f / 9.0f, CORE_NEAR, CORE_FAR, p);
    vec4 near = { 0, 0, -CORE_NEAR, 1 }, far = { 0, 0, -CORE_FAR, 1 }, mid = { 0, 0, -5, 1 }, c;
    glm_mat4_mulv(p, near, c);
    T_ASSERT_NEAR(c[2] / c[3], 1, 1e-5);
    glm_mat4_mulv(p, far, c);
    T_ASSERT_NEAR(c[2] / c[3], 0, 1e-5);
    glm_mat4_mulv(p, mid, c);
    T_ASSERT(c[2] / c[3] > 0 && c[2] / c[3] < 1);
}

T_TEST(projection_puts_up_at_the_top_row_and_matches_the_fov)
{
    mat4 p, v, vp;
    core_perspective(90, 1.0f, CORE_NEAR, CORE_FAR, p);
    core_look_at((vec3){ 0, 0, 0 }, (vec3){ 0, 0, -1 }, (vec3){ 0, 1, 0 }, v);
    glm_mat4_mul(p, v, vp);
    // Half the vertical fov up (45 degrees) is the top edge: y_ndc = -1 (row 0).
    vec4 top = { 0, 1, -1, 1 }, right = { 1, 0, -1, 1 }, c;
    glm_mat4_mulv(vp, top, c);
    T_ASSERT_NEAR(c[1] / c[3], -1, 1e-5);
    glm_mat4_mulv(vp, right, c);
    T_ASSERT_NEAR(c[0] / c[3], 1, 1e-5);
}

T_TEST(clip_plane_transforms_with_the_points)
{
    vec4 plane = { 1, 0, 0, -2 }; // x = 2
    mat4 m;
    glm_mat4_identity(m);
    glm_rotate(m, glm_rad(90), (vec3){ 0, 1, 0 });
    glm_translate(m, (vec3){ 1, 0, 0 });
    vec4 moved;
    core_plane_transform(plane, m, moved);
    vec3 p = { 2, 5, 7 }, q; // on the plane
    mulp(m, p, q);
    T_ASSERT_NEAR(core_plane_dist(moved, q), 0, 1e-5);
    vec3 a = { 3, 0, 0 }, aq; // one metre in front
    mulp(m, a, aq);
    T_ASSERT_NEAR(core_plane_dist(moved, aq), 1, 1e-5);
}

T_TEST(yaw_zero_looks_down_minus_z_and_positive_yaw_turns_to_minus_x)
{
    vec3 d;
    core_yaw_pitch_dir(0, 0, d);
    T_ASSERT_NEAR(d[2], -1, 1e-6);
    core_yaw_pitch_dir(90, 0, d);
    T_ASSERT_NEAR(d[0], -1, 1e-6);
    core_yaw_pitch_dir(0, 30, d);
    T_ASSERT_NEAR(d[1], 0.5, 1e-6);
}

int main(int argc, char **argv) { return t_main(argc, argv); }
