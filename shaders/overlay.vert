#version 330 core
// A pixel-aligned rectangle of the frame (x0, y0, x1, y1 in NDC) showing an image.

uniform vec4 rect;

out vec2 v_uv;

void main() {
    vec2 corner = vec2(float(gl_VertexID & 1), float((gl_VertexID >> 1) & 1));
    v_uv = vec2(corner.x, 1.0 - corner.y);  // image rows run top to bottom
    gl_Position = vec4(mix(rect.xy, rect.zw, corner), 0.0, 1.0);
}
