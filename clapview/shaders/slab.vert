#version 330 core
// A rounded box: the template is a cube-sphere whose vertices carry a unit normal and the
// sign of the core-box corner they belong to; faces between duplicated rows come out flat.

uniform mat4 view_projection;

in vec3 template_normal;
in vec3 template_sign;

in vec3 centre;           // per instance, right-handed frame
in vec3 axis0;            // the box's own axes (a right-handed triple)
in vec3 axis1;
in vec3 axis2;
in vec3 half_extent;      // to the surface, corner radius included
in float corner_radius;
in vec3 colour;

out vec3 v_normal;
out vec3 v_colour;

void main() {
    vec3 local = template_sign * (half_extent - corner_radius) + corner_radius * template_normal;
    mat3 axes = mat3(axis0, axis1, axis2);
    v_normal = axes * template_normal;
    v_colour = colour;
    gl_Position = view_projection * vec4(centre + axes * local, 1.0);
}
