#version 330 core
// The tiles of a figure box that hold some of the figure, as triangles in NDC.

in vec2 position;

void main() {
    gl_Position = vec4(position, 0.0, 1.0);
}
