#version 450
// Opens a freshly marked portal window: the farthest depth (0 with Mirage's
// reversed depth) and the background colour, so that whatever the view
// through the window does not cover shows the sky, never what was behind
// the portal. Declares scene.vert's outputs so the interface matches.
#extension GL_GOOGLE_include_directive : require
#include "shared/mirage_shared.h"

layout(set = 0, binding = 3, std140) uniform Frame { sh_frame frame; };

layout(location = 0) in vec3 v_world;
layout(location = 1) in vec3 v_normal;
layout(location = 2) in vec2 v_uv;
layout(location = 3) flat in uint v_material;
layout(location = 4) flat in uvec2 v_lights;
layout(location = 0) out vec4 out_color;

void main()
{
    gl_FragDepth = 0.0;
    out_color = vec4(frame.background.rgb, 1.0);
}
