#version 450
// HUD text quads in pixels (top-left origin).
layout(location = 0) in vec2 in_pos;
layout(location = 1) in vec4 in_color;
layout(push_constant) uniform Screen { vec2 size; } screen;
layout(location = 0) out vec4 v_color;
void main()
{
    gl_Position = vec4(in_pos / screen.size * 2.0 - 1.0, 0.0, 1.0);
    v_color = in_color;
}
