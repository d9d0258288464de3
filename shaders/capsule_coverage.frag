#version 330 core
// A tapered capsule's fragment with analytic edge coverage: its outline on screen is the
// outline of the two projected end discs and their tangents.

#include "coverage.glsl"

flat in vec3 v_start_px;
flat in vec3 v_end_px;
flat in vec4 v_taper;
flat in float v_reach;

void main() {
    Outline outline = tapered_outline(pixel_in_viewport(), v_start_px, v_end_px, v_taper, v_reach);
    shade(-outline.distance, outline_normal(outline, -outline.distance));
}
