#version 330 core
// A tapered capsule's fully covered pixels (analytic coverage's opaque pass), shaded like
// its edges from its outline on screen: a sphere or cylinder of the outline's radius, so
// the shading is the exact surface's wherever the mesh's facets fall, and the two passes
// meet without a seam.

#include "coverage.glsl"

flat in vec3 v_start_px;
flat in vec3 v_end_px;
flat in vec4 v_taper;
flat in float v_reach;

void main() {
    Outline outline = tapered_outline(pixel_in_viewport(), v_start_px, v_end_px, v_taper, v_reach);
    shade(DEEP_INSIDE_PX, outline_normal(outline, -outline.distance));
}
