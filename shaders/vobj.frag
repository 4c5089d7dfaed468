#version 450
// A virtual object's fragment: add + weight x (the real surface's shading
// towards the last path segment). The material one past the level's last is
// the background (a ray that left the level).
#extension GL_GOOGLE_include_directive : require
#include "shared/mirage_shared.h"

#include "shared/shade.glsl"

layout(location = 0) in vec3 v_rpos;
layout(location = 1) in vec3 v_normal;
layout(location = 2) in vec2 v_uv;
layout(location = 3) flat in uint v_material;
layout(location = 4) in vec3 v_to_viewer;
layout(location = 5) in vec3 v_weight;
layout(location = 6) in vec3 v_add;
layout(location = 7) flat in uvec2 v_lights;

layout(location = 0) out vec4 out_color;

void main()
{
    sh_material m = materials[v_material];
    vec3 color;
    if (uint(m.ke.w) == SH_KIND_BACKGROUND) {
        color = m.kd.rgb;
    } else {
        color = mirage_shade(m, mirage_albedo(m, v_uv), v_rpos, v_normal, normalize(v_to_viewer), v_lights);
    }
    out_color = vec4(v_add + v_weight * color, 1.0);
}
