#version 330 core
// Fast approximate anti-aliasing of the figure box (after Lottes, "FXAA", NVIDIA 2009):
// where the luma of a pixel's diagonal neighbours shows an edge, blend along the edge's
// direction. Runs only on the tiles of the box that the figure reaches.

uniform sampler2D colour_image;   // the figure box, drawn without multisampling
uniform ivec2 sample_offset;      // from a frame pixel to its texel in the box's target
uniform vec2 texel_size;          // 1 / the target's size

out vec4 f_colour;

const float EDGE_MIN = 1.0 / 32.0;    // contrast below this is no edge (dark areas)
const float EDGE_SHARE = 1.0 / 8.0;   // nor below this share of the brightest luma
const float REDUCE_SHARE = 1.0 / 8.0;
const float REDUCE_MIN = 1.0 / 128.0;
const float SPAN_MAX = 8.0;           // texels the blend reaches along an edge

float luma(vec3 colour) {
    return dot(colour, vec3(0.299, 0.587, 0.114));
}

void main() {
    vec2 uv = (gl_FragCoord.xy + vec2(sample_offset)) * texel_size;
    vec3 centre = texture(colour_image, uv).rgb;
    float nw = luma(textureOffset(colour_image, uv, ivec2(-1, 1)).rgb);
    float ne = luma(textureOffset(colour_image, uv, ivec2(1, 1)).rgb);
    float sw = luma(textureOffset(colour_image, uv, ivec2(-1, -1)).rgb);
    float se = luma(textureOffset(colour_image, uv, ivec2(1, -1)).rgb);
    float m = luma(centre);
    float lowest = min(m, min(min(nw, ne), min(sw, se)));
    float highest = max(m, max(max(nw, ne), max(sw, se)));
    if (highest - lowest < max(EDGE_MIN, highest * EDGE_SHARE)) {
        f_colour = vec4(centre, 1.0);
        return;
    }
    vec2 direction = vec2(-((nw + ne) - (sw + se)), (nw + sw) - (ne + se));
    float reduce = max((nw + ne + sw + se) * 0.25 * REDUCE_SHARE, REDUCE_MIN);
    float scale = 1.0 / (min(abs(direction.x), abs(direction.y)) + reduce);
    direction = clamp(direction * scale, -SPAN_MAX, SPAN_MAX) * texel_size;
    vec3 inner = 0.5 * (texture(colour_image, uv + direction * (1.0 / 3.0 - 0.5)).rgb
                        + texture(colour_image, uv + direction * (2.0 / 3.0 - 0.5)).rgb);
    vec3 outer = 0.5 * inner + 0.25 * (texture(colour_image, uv - direction * 0.5).rgb
                                       + texture(colour_image, uv + direction * 0.5).rgb);
    float outer_luma = luma(outer);
    f_colour = vec4(outer_luma < lowest || outer_luma > highest ? inner : outer, 1.0);
}
