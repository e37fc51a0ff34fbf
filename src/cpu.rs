//! The CPU features this build was compiled to use, checked before anything runs.
//!
//! The repository's `.cargo/config.toml` builds for `x86-64-v3` (AVX, AVX2, FMA, BMI1/2,
//! F16C, LZCNT, MOVBE: every x86-64 server and desktop CPU since about 2015), so that a
//! four-lane operation of the lane loop is one AVX instruction instead of two SSE2 ones
//! (README, "Build profile and CI"). On an older CPU such a binary would stop at its
//! first AVX instruction with SIGILL; [`missing_features`] lets `main` say why instead.
//! The results do not depend on the build: both give the same bits.

/// The x86-64-v3 features missing from a CPU, from its CPUID words and XCR0:
/// `leaf1_ecx` (leaf 1, ECX), `leaf7_ebx` (leaf 7 sub-leaf 0, EBX), `ext1_ecx` (leaf
/// 0x8000_0001, ECX) and `xcr0` (0 where the OS has not enabled XSAVE, `OSXSAVE` clear).
pub fn missing_v3_features(leaf1_ecx: u32, leaf7_ebx: u32, ext1_ecx: u32, xcr0: u64) -> Vec<&'static str> {
    let bit = |word: u32, k: u32| word >> k & 1 == 1;
    let wanted = [
        ("FMA", bit(leaf1_ecx, 12)),
        ("MOVBE", bit(leaf1_ecx, 22)),
        ("OSXSAVE", bit(leaf1_ecx, 27)),
        ("AVX", bit(leaf1_ecx, 28)),
        ("F16C", bit(leaf1_ecx, 29)),
        ("AVX state enabled by the OS (XCR0 bits 1-2)", xcr0 & 0b110 == 0b110),
        ("BMI1", bit(leaf7_ebx, 3)),
        ("AVX2", bit(leaf7_ebx, 5)),
        ("BMI2", bit(leaf7_ebx, 8)),
        ("LZCNT", bit(ext1_ecx, 5)),
    ];
    wanted.into_iter().filter(|(_, present)| !present).map(|(name, _)| name).collect()
}

/// The features this binary was compiled to use that this CPU lacks (empty for a
/// baseline build, or a non-x86-64 one).
pub fn missing_features() -> Vec<&'static str> {
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
    {
        use std::arch::x86_64::{__cpuid, __cpuid_count, _xgetbv};
        let leaf1 = __cpuid(1);
        let leaf7 = __cpuid_count(7, 0);
        let ext1 = __cpuid(0x8000_0001);
        // SAFETY: XGETBV is executed only where CPUID says the OS enabled XSAVE.
        let xcr0 = if leaf1.ecx >> 27 & 1 == 1 { unsafe { _xgetbv(0) } } else { 0 };
        missing_v3_features(leaf1.ecx, leaf7.ebx, ext1.ecx, xcr0)
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "avx2")))]
    Vec::new()
}

#[cfg(test)]
mod tests {
    use super::*;

    const LEAF1: u32 = 1 << 12 | 1 << 22 | 1 << 27 | 1 << 28 | 1 << 29;
    const LEAF7: u32 = 1 << 3 | 1 << 5 | 1 << 8;
    const EXT1: u32 = 1 << 5;

    #[test]
    fn a_v3_cpu_lacks_nothing_and_each_missing_bit_is_named() {
        assert!(missing_v3_features(LEAF1, LEAF7, EXT1, 0b111).is_empty());
        assert_eq!(missing_v3_features(LEAF1, LEAF7 & !(1 << 5), EXT1, 0b111), ["AVX2"]);
        assert_eq!(missing_v3_features(LEAF1 & !(1 << 12), LEAF7, EXT1, 0b111), ["FMA"]);
        assert_eq!(missing_v3_features(LEAF1, LEAF7, 0, 0b111), ["LZCNT"]);
        assert_eq!(missing_v3_features(LEAF1, LEAF7, EXT1, 0b011), ["AVX state enabled by the OS (XCR0 bits 1-2)"]);
        // A pre-AVX CPU (SSE4.2 era): everything but the bits it has.
        let old = missing_v3_features(1 << 22, 0, EXT1, 0);
        assert_eq!(
            old,
            ["FMA", "OSXSAVE", "AVX", "F16C", "AVX state enabled by the OS (XCR0 bits 1-2)", "BMI1", "AVX2", "BMI2"]
        );
    }

    /// The machine running the tests runs this build, so it lacks nothing it needs.
    #[test]
    fn this_cpu_runs_this_build() {
        assert!(missing_features().is_empty(), "{:?}", missing_features());
    }
}
