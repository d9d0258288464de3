#version 330 core
// Resolve the multisampled figure box and composite it into the frame in one pass, so
// anti-aliasing costs only the pixels the figure's box covers.

uniform sampler2DMS colour_samples;
uniform int samples;
uniform ivec2 sample_offset;  // from a frame pixel to its texel in the box's target

out vec4 f_colour;

void main() {
    ivec2 texel = ivec2(gl_FragCoord.xy) + sample_offset;
    vec4 sum = vec4(0.0);
    for (int i = 0; i < samples; ++i) {
        sum += texelFetch(colour_samples, texel, i);
    }
    f_colour = sum / float(samples);
}
