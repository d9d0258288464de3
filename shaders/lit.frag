#version 330 core
// One directional light plus ambient, Lambertian: the same model the POV-Ray scene uses.

#include "frame.glsl"

in vec3 v_normal;
flat in vec3 v_colour;

out vec4 f_colour;

void main() {
    float lambert = max(dot(normalize(v_normal), -light_direction), 0.0);
    f_colour = vec4(v_colour * (ambient + diffuse * lambert), 1.0);
}
