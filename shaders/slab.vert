#version 330 core
// A rounded box: the template is a cube-sphere whose vertices carry a unit normal and the
// sign of the core-box corner they belong to; faces between duplicated rows come out flat.
//
// For analytic coverage's opaque pass the surface is pulled in by `-dilation_px` pixels
// (never past the core box, the box the corner radius is swept around), keeping the exact
// surface's depth; its edges are drawn by slab_band.vert.

#include "grown_surface.glsl"

in vec3 template_normal;
in vec3 template_sign;

#include "slab_instance.glsl"

out vec3 v_normal;
flat out vec3 v_colour;  // one colour a primitive: not interpolated

void main() {
    vec3 core = half_extent - corner_radius;
    vec3 local = template_sign * core + corner_radius * template_normal;
    mat3 axes = mat3(axis0, axis1, axis2);
    vec3 normal = axes * template_normal;
    vec3 position = centre + axes * local;
    vec4 clip = view_projection * vec4(position, 1.0);
    float offset = dilation_offset(clip, corner_radius);
    // flat faces keep their normal; the rounded edges and corners (a normal off every
    // axis) turn like a cylinder or sphere of the corner radius
    bool rounded = dot(step(1e-4, abs(template_normal)), vec3(1.0)) >= 2.0;
    v_normal = rounded ? normal_at_pixel(normal, position, corner_radius, offset) : normal;
    v_colour = colour;
    gl_Position = grown_clip(position, clip, normal, offset);
}
