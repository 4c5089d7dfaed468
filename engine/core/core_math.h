/* core_math: the few geometric conventions every module must agree on, on top
 * of cglm. Right-handed world, y up; matrices column-major (cglm mat4).
 *
 * The projection is gluPerspective's frustum (DESIGN §1) with Vulkan's clip
 * space and reversed depth: z_ndc = 1 at the near plane, 0 at infinity-ish
 * far plane, y flipped so that row 0 of the image is the top. Depth tests
 * are therefore GREATER, and the depth buffer clears to 0.
 */
#ifndef MIRAGE_CORE_MATH_H
#define MIRAGE_CORE_MATH_H

#include <cglm/cglm.h>
#include <math.h>
#include <stdbool.h>
#include <stddef.h>

#define CORE_NEAR 0.01f
#define CORE_FAR 10000.0f

/* Vulkan projection (reverse-Z, y down) for a vertical fov in degrees. */
static inline void core_perspective(float fov_deg, float aspect, float near_z, float far_z,
                                    mat4 out)
{
    float f = 1.0f / tanf(glm_rad(fov_deg) * 0.5f);
    glm_mat4_zero(out);
    out[0][0] = f / aspect;
    out[1][1] = -f;
    // Reverse-Z: z_ndc = near (far - z_eye... ) mapped so near -> 1, far -> 0.
    out[2][2] = near_z / (far_z - near_z);
    out[2][3] = -1.0f;
    out[3][2] = far_z * near_z / (far_z - near_z);
}

/* gluLookAt(eye, at, up). */
static inline void core_look_at(const vec3 eye, const vec3 at, const vec3 up, mat4 out)
{
    glm_lookat_rh((float *)eye, (float *)at, (float *)up, out);
}

/* Whether a and b are parallel within a sine of 1e-6, a zero vector counting
 * as parallel to everything: a view direction and an up vector that are
 * leave core_look_at without a sideways axis. */
static inline bool core_vec3_nearly_parallel(const vec3 a, const vec3 b)
{
    vec3 cr;
    glm_vec3_cross((float *)a, (float *)b, cr);
    return glm_vec3_norm(cr) <= 1e-6f * glm_vec3_norm((float *)a) * glm_vec3_norm((float *)b);
}

/* Reflection about the plane n.p + d = 0 (|n| = 1): p' = p - 2 (n.p + d) n. */
static inline void core_reflection(const vec4 plane, mat4 out)
{
    float a = plane[0], b = plane[1], c = plane[2], d = plane[3];
    glm_mat4_identity(out);
    out[0][0] = 1 - 2 * a * a; out[1][0] = -2 * a * b;    out[2][0] = -2 * a * c;
    out[0][1] = -2 * a * b;    out[1][1] = 1 - 2 * b * b; out[2][1] = -2 * b * c;
    out[0][2] = -2 * a * c;    out[1][2] = -2 * b * c;    out[2][2] = 1 - 2 * c * c;
    out[3][0] = -2 * a * d;    out[3][1] = -2 * b * d;    out[3][2] = -2 * c * d;
}

/* Signed distance of p from plane (n.p + d). */
static inline float core_plane_dist(const vec4 plane, const vec3 p)
{
    return plane[0] * p[0] + plane[1] * p[1] + plane[2] * p[2] + plane[3];
}

/* The plane transformed by an affine matrix m (points p -> m p). */
static inline void core_plane_transform(const vec4 plane, const mat4 m, vec4 out)
{
    mat4 inv;
    glm_mat4_inv((vec4 *)m, inv);
    // Planes transform by the inverse transpose: out^T = plane^T inv.
    vec4 r;
    for (int j = 0; j < 4; j++)
        r[j] = plane[0] * inv[j][0] + plane[1] * inv[j][1] + plane[2] * inv[j][2] +
               plane[3] * inv[j][3];
    float len = sqrtf(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
    if (len > 0) glm_vec4_scale(r, 1.0f / len, r);
    glm_vec4_copy(r, out);
}

/* The spawn convention: yaw 0 looks along -z, positive yaw turns towards -x,
 * positive pitch looks up. */
static inline void core_yaw_pitch_dir(float yaw_deg, float pitch_deg, vec3 out)
{
    float y = glm_rad(yaw_deg), p = glm_rad(pitch_deg);
    out[0] = -sinf(y) * cosf(p);
    out[1] = sinf(p);
    out[2] = -cosf(y) * cosf(p);
}

static inline bool core_vec3_finite(const vec3 v)
{
    return isfinite(v[0]) && isfinite(v[1]) && isfinite(v[2]);
}

/* Whether all n floats from v are finite. */
static inline bool core_finite_n(const float *v, size_t n)
{
    for (size_t i = 0; i < n; i++)
        if (!isfinite(v[i])) return false;
    return true;
}

#endif
