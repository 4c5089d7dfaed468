#version 450
// Every world triangle, at any portal level: the pass gives the (possibly
// reflected) view-projection and the clip plane; lighting works on the real
// position and normal.
#extension GL_GOOGLE_include_directive : require
#include "shared/mirage_shared.h"

layout(location = 0) in vec3 in_pos;
layout(location = 1) in vec3 in_normal;
layout(location = 2) in vec2 in_uv;
layout(location = 3) in uint in_material;
layout(location = 4) in uvec2 in_lights;

layout(set = 0, binding = 0, std430) readonly buffer Passes { sh_pass passes[]; };
layout(set = 0, binding = 1, std430) readonly buffer Instances { mat4 models[]; };

layout(push_constant) uniform Draw { uint pass; uint instance; uint mode; uint pad; } draw;

layout(location = 0) out vec3 v_world;
layout(location = 1) out vec3 v_normal;
layout(location = 2) out vec2 v_uv;
layout(location = 3) flat out uint v_material;
layout(location = 4) flat out uvec2 v_lights;

out gl_PerVertex {
    vec4 gl_Position;
    float gl_ClipDistance[2];
};

void main()
{
    mat4 model = models[draw.instance];
    vec4 world = model * vec4(in_pos, 1.0);
    gl_Position = passes[draw.pass].viewproj * world;
    gl_ClipDistance[0] = dot(passes[draw.pass].clip_plane, world);
    // Portals are drawn with depth clamp (no near plane): still cut them just
    // in front of the eye, so that a vertex at the eye itself cannot spread a
    // window over the screen.
    gl_ClipDistance[1] = gl_Position.w - 1e-6;
    v_world = world.xyz;
    v_normal = mat3(model) * in_normal;
    v_uv = in_uv;
    v_material = in_material;
    v_lights = in_lights;
}
