//! Branch-free sigmoid, tanh and exp that the compiler vectorises: libm's are a call
//! per value, and an LSTM evaluates them a few thousand times a step.

/// Whether the CPU runs the AVX2 + FMA builds of the model's kernels (the fused LSTM
/// and the inference path): the default x86-64 target has only SSE2, 4 floats a lane
/// where AVX2 has 8. Rust never contracts a * b + c into an FMA on its own, so code
/// that does not ask for `mul_add` gives the same bits in both builds.
#[cfg(target_arch = "x86_64")]
pub fn avx2_fma() -> bool {
    std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
}

/// Whether the CPU runs the AVX-512 builds of the LSTM kernel's gate loops (16 floats
/// a vector, where AVX2 has 8); the same bits, for the reason above.
#[cfg(target_arch = "x86_64")]
pub fn avx512() -> bool {
    avx2_fma() && std::is_x86_feature_detected!("avx512f")
}

/// `fn name(args)` that runs `generic(args)` compiled for AVX-512, else for AVX2 and
/// FMA, where the CPU has them (else as compiled): one copy of the run-time
/// dispatch for every kernel. `generic` must be `#[inline(always)]`, so each build
/// gets its own code; it gives the same bits in each, for the reason at [`avx2_fma`].
macro_rules! simd_dispatch {
    ($(#[$meta:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) = $generic:path) => {
        $(#[$meta])*
        $vis fn $name($($arg: $ty),*) {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512f,avx2,fma")]
                unsafe fn avx512($($arg: $ty),*) {
                    $generic($($arg),*)
                }
                #[target_feature(enable = "avx2,fma")]
                unsafe fn avx2($($arg: $ty),*) {
                    $generic($($arg),*)
                }
                if $crate::model::fastmath::avx512() {
                    // SAFETY: the CPU has the features, checked just above.
                    return unsafe { avx512($($arg),*) };
                }
                if $crate::model::fastmath::avx2_fma() {
                    // SAFETY: the CPU has the features, checked just above.
                    return unsafe { avx2($($arg),*) };
                }
            }
            $generic($($arg),*)
        }
    };
}
pub(crate) use simd_dispatch;

/// 1 / (1 + e^-x).
#[inline(always)]
pub fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + exp(-x))
}

/// tanh x = 1 - 2 / (e^{2x} + 1): exact at both ends (e^{2x} overflows to inf or
/// underflows to 0), and within a few float steps of libm in between.
#[inline(always)]
pub fn tanh(x: f32) -> f32 {
    1.0 - 2.0 / (exp(2.0 * x) + 1.0)
}

/// e^x to within 2 ulp, branch-free so the gate loops vectorise (libm's expf is a
/// call per value). Range reduction x = k ln2 + r, |r| <= ln2 / 2, then a degree-6
/// polynomial for e^r (Cephes' coefficients) and 2^k put into the exponent bits.
#[inline(always)]
pub fn exp(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    // ln 2 in two parts, so k ln2 is subtracted without rounding error.
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    // e^-87.3 is the smallest normal float's neighbour, e^88 the largest's.
    let x = x.clamp(-87.3, 88.0);
    // Round to nearest by adding and subtracting 1.5 * 2^23: plain float adds, which
    // vectorise on any x86-64 (`round_ties_even` is a libm call without SSE4.1, and
    // the training kernels are built for the baseline target).
    const ROUND: f32 = 12_582_912.0;
    let shifted = x * LOG2E + ROUND;
    let k = shifted - ROUND;
    let r = x - k * LN2_HI - k * LN2_LO;
    let p = 1.987_569_1e-4;
    let p = p * r + 1.398_199_9e-3;
    let p = p * r + 8.333_452e-3;
    let p = p * r + 4.166_579_6e-2;
    let p = p * r + 1.666_666_5e-1;
    let p = p * r + 0.5;
    let er = p * r * r + r + 1.0;
    // 2^k for k in -126..=127 as exponent bits; the clamp keeps k in that range.
    // `shifted` is 1.5 * 2^23 + k exactly, so its bits are ROUND's plus k: integer
    // arithmetic on them vectorises, where `k as i32` (a saturating cast) compiles to
    // a scalar compare-and-convert per lane.
    let biased = shifted
        .to_bits()
        .wrapping_sub(ROUND.to_bits())
        .wrapping_add(127);
    let two_k = f32::from_bits(biased << 23);
    er * two_k
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_is_within_a_few_ulp_of_std_over_the_gates_range() {
        let mut worst = 0.0f32;
        for i in -80_000..=80_000 {
            let x = i as f32 * 1e-3;
            let (ours, std) = (exp(x), x.exp());
            worst = worst.max(((ours - std) / std).abs());
        }
        assert!(worst < 4.0 * f32::EPSILON, "relative error {worst}");
    }

    #[test]
    fn exp_gives_the_same_bits_as_with_a_plain_cast_of_k_over_the_whole_range() {
        // `exp` builds 2^k from the rounding constant's bits so that it vectorises;
        // it must give exactly what the obvious `k as i32` form gives, clamp ends
        // included, or trained models would change.
        fn exp_by_cast(x: f32) -> f32 {
            const ROUND: f32 = 12_582_912.0;
            let x = x.clamp(-87.3, 88.0);
            let k = (x * std::f32::consts::LOG2_E + ROUND) - ROUND;
            let r = x - k * 0.693_359_4 - k * -2.121_944_4e-4;
            let p = 1.987_569_1e-4;
            let p = p * r + 1.398_199_9e-3;
            let p = p * r + 8.333_452e-3;
            let p = p * r + 4.166_579_6e-2;
            let p = p * r + 1.666_666_5e-1;
            let p = p * r + 0.5;
            let er = p * r * r + r + 1.0;
            er * f32::from_bits(((k as i32 + 127) as u32) << 23)
        }
        for i in -1_000_000..=1_000_000 {
            let x = i as f32 * 1e-4;
            assert_eq!(exp(x).to_bits(), exp_by_cast(x).to_bits(), "x = {x}");
        }
        for x in [-1e4, -87.3, 88.0, 1e4, f32::MIN, f32::MAX] {
            assert_eq!(exp(x).to_bits(), exp_by_cast(x).to_bits(), "x = {x}");
        }
        assert!(exp(f32::NAN).is_nan());
    }

    #[test]
    fn sigmoid_and_tanh_match_std_and_saturate() {
        for i in -2_000..=2_000 {
            let x = i as f32 * 0.01;
            assert!((tanh(x) - x.tanh()).abs() < 1e-6, "tanh({x})");
            assert!(
                (sigmoid(x) - 1.0 / (1.0 + (-x).exp())).abs() < 1e-6,
                "sigmoid({x})"
            );
        }
        assert_eq!(tanh(1e4), 1.0);
        assert_eq!(tanh(-1e4), -1.0);
        assert!(sigmoid(-1e4) < 1e-30);
        assert_eq!(sigmoid(1e4), 1.0);
    }
}
