/* scn_pose: where the movers are at time t. */
#include <math.h>
#include <string.h>

#include "core.h"
#include "core_math.h"
#include "scn.h"

void scn_pose_init(scn_pose *p, const scn_scene *s)
{
    memset(p, 0, sizeof *p);
    p->mover_count = s->mover_count;
    p->matrix = core_calloc(s->mover_count ? s->mover_count : 1, sizeof *p->matrix);
    for (uint32_t i = 0; i < s->mover_count; i++) glm_mat4_identity((vec4 *)p->matrix[i]);
    p->version = 1;
    scn_pose_at(p, s, 0.0);
}

void scn_pose_deinit(scn_pose *p)
{
    core_free(p->matrix);
    memset(p, 0, sizeof *p);
}

/* Distance along a back-and-forth or wrapping track of length span. */
static double track(double travelled, double span, scn_mover_mode mode)
{
    if (span <= 0) return 0;
    if (mode == SCN_MODE_PINGPONG) {
        double ph = fmod(travelled, 2 * span);
        return ph > span ? 2 * span - ph : ph;
    }
    return fmod(travelled, span);
}

static void mover_matrix(const scn_mover *m, double t, mat4 out)
{
    glm_mat4_identity(out);
    if (m->kind == SCN_MOVER_ROTATE) {
        double angle;
        double span = (double)m->range_deg[1] - m->range_deg[0];
        double travelled = fabs((double)m->degrees_per_second) * t;
        if (span == 0) {
            angle = m->range_deg[0] + (double)m->degrees_per_second * t;
        } else {
            angle = m->range_deg[0] + (span > 0 ? 1 : -1) * track(travelled, fabs(span), m->mode);
        }
        vec3 axis, pivot, neg;
        glm_vec3_normalize_to((float *)m->axis, axis);
        glm_vec3_copy((float *)m->pivot, pivot);
        glm_vec3_negate_to(pivot, neg);
        glm_translate(out, pivot);
        glm_rotate(out, glm_rad((float)angle), axis);
        glm_translate(out, neg);
        return;
    }
    if (m->path_count == 0) return;
    double len = 0;
    for (uint32_t i = 1; i < m->path_count; i++) len += glm_vec3_distance(m->path[i - 1], m->path[i]);
    double s = track(fabs((double)m->metres_per_second) * t, len, m->mode);
    vec3 off;
    glm_vec3_copy(m->path[0], off);
    for (uint32_t i = 1; i < m->path_count; i++) {
        double seg = glm_vec3_distance(m->path[i - 1], m->path[i]);
        if (s <= seg || i == m->path_count - 1) {
            float f = seg > 0 ? (float)CORE_MIN(s / seg, 1.0) : 0.0f;
            glm_vec3_lerp(m->path[i - 1], m->path[i], f, off);
            break;
        }
        s -= seg;
    }
    glm_translate(out, off);
}

void scn_pose_at(scn_pose *p, const scn_scene *s, double t)
{
    CORE_ASSERT(p->mover_count == s->mover_count);
    bool changed = false;
    for (uint32_t i = 0; i < s->mover_count; i++) {
        mat4 m;
        mover_matrix(&s->movers[i], t, m);
        if (memcmp(m, p->matrix[i], sizeof m) != 0) {
            memcpy(p->matrix[i], m, sizeof m);
            changed = true;
        }
    }
    p->time = t;
    if (changed) p->version++;
}

void scn_pose_mover_matrix(const scn_pose *p, int32_t mover, float out[16])
{
    if (mover < 0 || (uint32_t)mover >= p->mover_count) {
        glm_mat4_identity((vec4 *)out);
        return;
    }
    memcpy(out, p->matrix[mover], 16 * sizeof(float));
}

void scn_pose_object_matrix(const scn_pose *p, const scn_scene *s, uint32_t object, float out[16])
{
    CORE_ASSERT(object < s->object_count);
    scn_pose_mover_matrix(p, s->objects[object].mover, out);
}
