#version 330 core
// An RGBA image with straight alpha, blended over the frame.

uniform sampler2D image;

in vec2 v_uv;
out vec4 f_colour;

void main() {
    f_colour = texture(image, v_uv);
}
