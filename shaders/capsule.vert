#version 330 core
// A tapered capsule (the convex hull of two spheres) built from its end points and radii.
// The template is a latitude-longitude grid split into two caps; each cap's latitudes are
// spread up to the seam where the hull leaves one sphere for the other, so the surface is
// exact: no stretched hemispheres, and the tangent cone between them comes out on its own.
//
// For analytic coverage's opaque pass the hull is pulled in by `-dilation_px` pixels (never
// past the axis), keeping the exact hull's depth, and the two ends are handed on projected
// to pixels (x, y, radius) for its shader; its edges are drawn by capsule_band.vert.

#include "grown_surface.glsl"
#include "capsule_taper.glsl"

in vec2 template_uv;      // x: fraction around the axis, y: fraction of the cap's latitudes
in float template_cap;    // 0: the start sphere, 1: the end sphere

#include "capsule_instance.glsl"

out vec3 v_normal;
flat out vec3 v_colour;  // one colour a primitive: not interpolated
out vec3 v_position;       // the vertex's point, right-handed frame
flat out vec3 v_start_px;  // x, y, radius, in pixels from the viewport's corner
flat out vec3 v_end_px;
flat out vec4 v_taper;    // capsule_taper of the two
flat out float v_reach;

const float PI = 3.14159265358979;

void main() {
    vec3 a = start_radius.xyz;
    vec3 b = end_radius.xyz;
    vec3 axis = b - a;
    float len = length(axis);
    vec3 w = len > 1e-6 ? axis / len : vec3(0.0, 1.0, 0.0);
    // The hull shows sphere a where dot(n, w) <= (ra - rb) / len, sphere b elsewhere.
    float seam = asin(len > 1e-6 ? clamp((start_radius.w - end_radius.w) / len, -1.0, 1.0) : 0.0);
    float latitude = template_cap < 0.5 ? mix(-0.5 * PI, seam, template_uv.y)
                                        : mix(seam, 0.5 * PI, template_uv.y);
    float around = 2.0 * PI * template_uv.x;
    vec3 t1 = normalize(cross(w, abs(w.y) < 0.9 ? vec3(0.0, 1.0, 0.0) : vec3(1.0, 0.0, 0.0)));
    vec3 t2 = cross(w, t1);
    vec3 n = cos(latitude) * (cos(around) * t1 + sin(around) * t2) + sin(latitude) * w;
    vec3 position = template_cap < 0.5 ? a + start_radius.w * n : b + end_radius.w * n;
    vec4 clip = view_projection * vec4(position, 1.0);
    float radius = template_cap < 0.5 ? start_radius.w : end_radius.w;
    float offset = dilation_offset(clip, radius);
    v_normal = normal_at_pixel(n, position, radius, offset);
    v_colour = colour;
    v_position = position + n * offset;
    v_start_px = disc_pixels(a, start_radius.w);
    v_end_px = disc_pixels(b, end_radius.w);
    capsule_taper(v_start_px, v_end_px, v_taper, v_reach);
    gl_Position = grown_clip(position, clip, n, offset);
}
