#version 430
#include "common/does_not_exist.glsl"
layout(local_size_x = 1) in;
void main() {}
