#version 450
// A virtual object: drawn at its virtual position with the node's view,
// shaded at the real position and normal it carries.
#extension GL_GOOGLE_include_directive : require
#include "shared/mirage_shared.h"

layout(location = 0) in vec3 in_vpos;
layout(location = 1) in vec3 in_rpos;
layout(location = 2) in vec3 in_normal;
layout(location = 3) in vec2 in_uv;
layout(location = 4) in uint in_material;
layout(location = 5) in vec3 in_to_viewer;
layout(location = 6) in vec3 in_weight;
layout(location = 7) in vec3 in_add;
layout(location = 8) in uvec2 in_lights;

layout(set = 0, binding = 0, std430) readonly buffer Passes { sh_pass passes[]; };

layout(push_constant) uniform Draw { uint pass; uint instance; uint mode; uint pad; } draw;

layout(location = 0) out vec3 v_rpos;
layout(location = 1) out vec3 v_normal;
layout(location = 2) out vec2 v_uv;
layout(location = 3) flat out uint v_material;
layout(location = 4) out vec3 v_to_viewer;
layout(location = 5) out vec3 v_weight;
layout(location = 6) out vec3 v_add;
layout(location = 7) flat out uvec2 v_lights;

void main()
{
    gl_Position = passes[draw.pass].viewproj * vec4(in_vpos, 1.0);
    v_rpos = in_rpos;
    v_normal = in_normal;
    v_uv = in_uv;
    v_material = in_material;
    v_to_viewer = in_to_viewer;
    v_weight = in_weight;
    v_add = in_add;
    v_lights = in_lights;
}
