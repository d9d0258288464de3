#version 330 core
// Composite a single-sample figure box into the frame, texel for pixel.

uniform sampler2D colour_image;
uniform ivec2 sample_offset;  // from a frame pixel to its texel in the box's target

out vec4 f_colour;

void main() {
    f_colour = vec4(texelFetch(colour_image, ivec2(gl_FragCoord.xy) + sample_offset, 0).rgb, 1.0);
}
