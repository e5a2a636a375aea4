#version 450
// Parity kernel for the scalar special functions of asg.glsl against their Rust twins
// (tests/gpu_eval.rs): out[i] = f(in[i]) with f chosen by specialization constant 1:
//   0: one_minus_exp_over   1: bessel_i0e
// Bindings (set 0, std430): 0: float inputs[]   1: float outputs[].
// Specialization constant 0: workgroup size x. Push constants: Range (see layout.glsl).

#include "layout.glsl"

layout(local_size_x_id = 0, local_size_y = 1, local_size_z = 1) in;
layout(constant_id = 1) const uint FUNCTION = 0;

layout(std430, set = 0, binding = 0) readonly buffer Inputs { float inputs[]; };
layout(std430, set = 0, binding = 1) writeonly buffer Outputs { float outputs[]; };

ASG_PUSH_RANGE

void main() {
    uint k = gl_GlobalInvocationID.x;
    if (k >= range.count) {
        return;
    }
    uint i = range.base + k;
    float x = inputs[i];
    float y;
    if (FUNCTION == 0u) {
        y = asg_one_minus_exp_over(x);
    } else {
        y = asg_bessel_i0e(x);
    }
    outputs[i] = y;
}
