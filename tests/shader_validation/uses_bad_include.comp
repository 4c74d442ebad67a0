#version 430
layout(local_size_x = 1) in;
#include "common/bad.glsl"
void main() { helper(); }
