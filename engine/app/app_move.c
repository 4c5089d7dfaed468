/* app_move: collision by probing rays around a cylinder. */
#include "app_move.h"

#include <math.h>
#include <string.h>

#include "core.h"
#include "core_math.h"

#define SUBSTEP 0.05f   /* metres moved per collision step (< APP_RADIUS: no tunnelling) */
#define PROBES 16       /* horizontal probe directions */
#define GRAVITY 9.81f
#define SKIN 0.002f     /* kept between the body and what it touches */

static const float k_heights[] = { APP_STEP + 0.05f, 0.95f, 1.4f, APP_EYE_HEIGHT + 0.1f };

void app_player_look(app_player *p, float dyaw_deg, float dpitch_deg)
{
    p->yaw_deg = fmodf(p->yaw_deg + dyaw_deg, 360.0f);
    p->pitch_deg = CORE_CLAMP(p->pitch_deg + dpitch_deg, -89.0f, 89.0f);
}

void app_player_view(const app_player *p, float fov_deg, scn_view *out)
{
    vec3 dir;
    core_yaw_pitch_dir(p->yaw_deg, p->pitch_deg, dir);
    out->eye[0] = p->feet[0];
    out->eye[1] = p->feet[1] + APP_EYE_HEIGHT;
    out->eye[2] = p->feet[2];
    glm_vec3_add(out->eye, dir, out->at);
    out->up[0] = 0;
    out->up[1] = 1;
    out->up[2] = 0;
    out->fov_deg = fov_deg;
}

/* The floor under (x, z) no higher than feet + APP_STEP; false if none within 50 m. */
static bool floor_below(const ray_world *w, const float feet[3], float *y)
{
    float org[3] = { feet[0], feet[1] + APP_STEP, feet[2] };
    ray_hit h;
    if (!ray_cast(w, org, (float[3]){ 0, -1, 0 }, 0.0f, 50.0f, &h)) return false;
    *y = org[1] - h.t;
    return true;
}

void app_player_spawn(app_player *p, const scn_view *view, const ray_world *w)
{
    memset(p, 0, sizeof *p);
    p->feet[0] = view->eye[0];
    p->feet[1] = view->eye[1] - APP_EYE_HEIGHT;
    p->feet[2] = view->eye[2];
    vec3 d;
    glm_vec3_sub((float *)view->at, (float *)view->eye, d);
    if (glm_vec3_norm(d) > 0) {
        glm_vec3_normalize(d);
        p->yaw_deg = glm_deg(atan2f(-d[0], -d[2]));
        p->pitch_deg = glm_deg(asinf(CORE_CLAMP(d[1], -1.0f, 1.0f)));
    }
    float y;
    if (w && floor_below(w, p->feet, &y) && p->feet[1] - y < 1.0f) {
        p->feet[1] = y;
        p->grounded = true;
    }
}

/* Pushes the body out of whatever it overlaps; a few rounds, deepest first. */
static void depenetrate(const ray_world *w, float feet[3])
{
    for (int round = 0; round < 4; round++) {
        float best = 0, push[2] = { 0, 0 };
        for (size_t hi = 0; hi < CORE_COUNTOF(k_heights); hi++) {
            float org[3] = { feet[0], feet[1] + k_heights[hi], feet[2] };
            for (int k = 0; k < PROBES; k++) {
                float a = (float)k * (2.0f * GLM_PIf / PROBES);
                float dir[3] = { cosf(a), 0, sinf(a) };
                ray_hit h;
                if (!ray_cast(w, org, dir, 0.0f, APP_RADIUS + SKIN, &h)) continue;
                float nx = h.ng[0], nz = h.ng[2];
                float nl = sqrtf(nx * nx + nz * nz);
                if (nl < 0.3f) continue; // a floor or ceiling edge, not a wall
                nx /= nl;
                nz /= nl;
                float dn = dir[0] * nx + dir[2] * nz;
                if (dn > 0) { // make the normal face the body
                    nx = -nx;
                    nz = -nz;
                    dn = -dn;
                }
                float depth = APP_RADIUS + SKIN - h.t * -dn;
                if (depth > best) {
                    best = depth;
                    push[0] = nx * depth;
                    push[1] = nz * depth;
                }
            }
        }
        if (best <= 1e-5f) return;
        feet[0] += push[0];
        feet[2] += push[1];
    }
}

/* Longest free move along unit (dx, dz), at most dist. */
static float free_distance(const ray_world *w, const float feet[3], float dx, float dz, float dist)
{
    float best = dist;
    float px = -dz, pz = dx; // perpendicular: probe the body's sides too
    for (size_t hi = 0; hi < CORE_COUNTOF(k_heights); hi++) {
        for (int side = -1; side <= 1; side++) {
            float o = (float)side * APP_RADIUS * 0.9f;
            float org[3] = { feet[0] + px * o, feet[1] + k_heights[hi], feet[2] + pz * o };
            float reach = side == 0 ? APP_RADIUS : APP_RADIUS * 0.44f; // circle's extent there
            ray_hit h;
            if (ray_cast(w, org, (float[3]){ dx, 0, dz }, 0.0f, dist + reach + SKIN, &h))
                best = fminf(best, fmaxf(h.t - reach - SKIN, 0.0f));
        }
    }
    return best;
}

void app_player_move(app_player *p, const ray_world *w, float forward, float right, bool run, float dt)
{
    if (dt <= 0) return;
    dt = fminf(dt, 0.1f); // a long hitch must not fling the walker through the floor
    float yaw = glm_rad(p->yaw_deg);
    float fx = -sinf(yaw), fz = -cosf(yaw); // forward on the ground
    float rx = cosf(yaw), rz = -sinf(yaw);  // right
    float mx = forward * fx + right * rx, mz = forward * fz + right * rz;
    float len = sqrtf(mx * mx + mz * mz);
    float speed = run ? APP_RUN_SPEED : APP_WALK_SPEED;
    if (len > 1) {
        mx /= len;
        mz /= len;
        len = 1;
    }
    float remaining = len * speed * dt;
    if (len > 0) {
        mx /= len;
        mz /= len;
    }
    depenetrate(w, p->feet);
    while (remaining > 1e-6f && len > 0) {
        float step = fminf(remaining, SUBSTEP);
        float free = free_distance(w, p->feet, mx, mz, step);
        p->feet[0] += mx * free;
        p->feet[2] += mz * free;
        if (free < step) {
            // Blocked: slide along the obstacle with what is left of this step.
            float left = step - free;
            float org[3] = { p->feet[0], p->feet[1] + k_heights[1], p->feet[2] };
            ray_hit h;
            float sx = mx, sz = mz;
            if (ray_cast(w, org, (float[3]){ mx, 0, mz }, 0.0f, APP_RADIUS * 2, &h)) {
                float nx = h.ng[0], nz = h.ng[2];
                float nl = sqrtf(nx * nx + nz * nz);
                if (nl > 1e-3f) {
                    nx /= nl;
                    nz /= nl;
                    float dn = mx * nx + mz * nz;
                    sx = mx - dn * nx;
                    sz = mz - dn * nz;
                }
            } else {
                sx = sz = 0; // blocked at the sides: stop
            }
            float sl = sqrtf(sx * sx + sz * sz);
            if (sl > 1e-3f) {
                sx /= sl;
                sz /= sl;
                float f2 = free_distance(w, p->feet, sx, sz, left * sl);
                p->feet[0] += sx * f2;
                p->feet[2] += sz * f2;
            }
        }
        depenetrate(w, p->feet);
        remaining -= step;
    }

    float ground;
    bool has_ground = floor_below(w, p->feet, &ground);
    if (has_ground && p->vy <= 0 && p->feet[1] - ground <= APP_STEP * 0.5f) {
        p->feet[1] = ground; // follow the floor, up or down a step
        p->vy = 0;
        p->grounded = true;
    } else if (has_ground || p->vy != 0) {
        p->vy -= GRAVITY * dt;
        p->feet[1] += p->vy * dt;
        if (has_ground && p->feet[1] <= ground) {
            p->feet[1] = ground;
            p->vy = 0;
            p->grounded = true;
        } else {
            p->grounded = false;
        }
    }
}
