#version 450
// The engine example's tonemap (examples/engine.rs): the library's radiance image (a storage
// image in GENERAL layout) scaled by 2^exposure, clamped to [0, 1] (NaN to 0), sRGB-encoded, into
// an RGBA8 UNORM attachment. Rust twins: render::envmap::srgb_encode and tonemap_u8 (which also
// rounds; here the UNORM conversion does).

layout(set = 0, binding = 0, rgba32f) uniform readonly image2D radiance;

layout(push_constant) uniform Tone {
    float exposure;
} tone;

layout(location = 0) out vec4 color;

// The sRGB transfer function (IEC 61966-2-1) of a linear value in [0, 1].
float srgb_encode(float x) {
    return x <= 0.0031308 ? 12.92 * x : 1.055 * pow(x, 1.0 / 2.4) - 0.055;
}

// One linear value scaled, clamped and encoded (before the 8-bit rounding).
float tonemap_u8(float linear, float exposure) {
    float x = linear * exp2(exposure);
    x = isnan(x) ? 0.0 : clamp(x, 0.0, 1.0);
    return srgb_encode(x);
}

void main() {
    vec3 r = imageLoad(radiance, ivec2(gl_FragCoord.xy)).rgb;
    color = vec4(tonemap_u8(r.r, tone.exposure), tonemap_u8(r.g, tone.exposure),
                 tonemap_u8(r.b, tone.exposure), 1.0);
}
