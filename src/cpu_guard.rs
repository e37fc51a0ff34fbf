//! The start-up CPU check of an x86-64-v3 build (`.cargo/config.toml`; README, "Build
//! profile and CI"): before `main`, as an `.init_array` constructor that the dynamic
//! loader runs, CPUID and XGETBV are read and, if the CPU or the OS lacks any of AVX,
//! AVX2, FMA, BMI1, BMI2, F16C, LZCNT or MOVBE, prox-mc writes [`MESSAGE`] to
//! stderr and exits with code 4, instead of dying of SIGILL at its first AVX instruction.
//!
//! It is one `asm!` block because Rust cannot compile a single function for the baseline
//! target: anything written in Rust here (an iterator, a `Vec`, a format) may already
//! use AVX or BMI. The block uses only baseline instructions and Linux's `write` and
//! `exit_group` system calls. It checks x86-64-v3, and in a build for AVX-512
//! (`target_feature = "avx512f"`: `-C target-cpu=x86-64-v4`, README "Build profile and
//! CI") also AVX-512 F, DQ, CD, BW and VL and that the OS saves their registers; other
//! features of a build for a newer CPU (say `-C target-cpu=native`) are not covered.
//! Tested under `qemu-x86_64 -cpu Nehalem`, `SandyBridge`, `Opteron_G5` and `Haswell`
//! (tests/it/cli.rs).
//!
//! This file belongs to the binary (`mod cpu_guard` in main.rs), not to the library: the
//! constructor must be linked into every `prox-mc` executable.

/// What an older CPU is told.
#[cfg(not(target_feature = "avx512f"))]
pub static MESSAGE: &[u8] = b"error: this prox-mc was built for x86-64-v3 (the repository's .cargo/config.toml), and this CPU or its OS lacks one or more of AVX, AVX2, FMA, BMI1, BMI2, F16C, LZCNT, MOVBE; rebuild it with RUSTFLAGS=\"-C target-cpu=x86-64\" (README, \"Build profile and CI\")\n";
/// What a CPU without AVX-512 is told by a build for it.
#[cfg(target_feature = "avx512f")]
pub static MESSAGE: &[u8] = b"error: this prox-mc was built for AVX-512 (RUSTFLAGS=\"-C target-cpu=x86-64-v4\"), and this CPU or its OS lacks one or more of AVX-512 F, DQ, CD, BW, VL or of AVX, AVX2, FMA, BMI1, BMI2, F16C, LZCNT, MOVBE; build it without those RUSTFLAGS (README, \"Build profile and CI\")\n";

/// CPUID leaf 1 ECX: FMA (12), MOVBE (22), OSXSAVE (27), AVX (28), F16C (29).
const LEAF1_ECX: u32 = 1 << 12 | 1 << 22 | 1 << 27 | 1 << 28 | 1 << 29;
/// CPUID leaf 7 sub-leaf 0 EBX: BMI1 (3), AVX2 (5), BMI2 (8), and in a build for AVX-512
/// its F (16), DQ (17), CD (28), BW (30) and VL (31).
const LEAF7_EBX: u32 = 1 << 3
    | 1 << 5
    | 1 << 8
    | if cfg!(target_feature = "avx512f") { 1 << 16 | 1 << 17 | 1 << 28 | 1 << 30 | 1 << 31 } else { 0 };
/// XCR0: the OS saves the SSE (1) and AVX (2) registers, and in a build for AVX-512 the
/// opmask (5) and the upper and extra ZMM registers (6, 7).
const XCR0: u32 = 1 << 1 | 1 << 2 | if cfg!(target_feature = "avx512f") { 1 << 5 | 1 << 6 | 1 << 7 } else { 0 };
/// CPUID leaf 0x8000_0001 ECX: LZCNT (5).
const EXT1_ECX: u32 = 1 << 5;

extern "C" fn require_x86_64_v3() {
    // SAFETY: CPUID exists on every x86-64 CPU; XGETBV runs only once CPUID has
    // reported OSXSAVE; RBX, which the compiler reserves, is saved in R10 and restored
    // on the path that returns; every other register written is declared clobbered;
    // the failing path writes MESSAGE (a static) and ends the process.
    unsafe {
        std::arch::asm!(
            "mov r10, rbx",
            "xor eax, eax",
            "xor ecx, ecx",
            "cpuid",
            "cmp eax, 7",
            "jb 3f",
            "mov eax, 0x80000000",
            "xor ecx, ecx",
            "cpuid",
            "cmp eax, 0x80000001",
            "jb 3f",
            "mov eax, 1",
            "xor ecx, ecx",
            "cpuid",
            "and ecx, {leaf1}",
            "cmp ecx, {leaf1}",
            "jne 3f",
            "xor ecx, ecx",
            "xgetbv",
            "and eax, {xcr0}",
            "cmp eax, {xcr0}",
            "jne 3f",
            "mov eax, 7",
            "xor ecx, ecx",
            "cpuid",
            "and ebx, {leaf7}",
            "cmp ebx, {leaf7}",
            "jne 3f",
            "mov eax, 0x80000001",
            "xor ecx, ecx",
            "cpuid",
            "and ecx, {ext1}",
            "cmp ecx, {ext1}",
            "jne 3f",
            "mov rbx, r10",
            "jmp 4f",
            "3:",
            "mov eax, 1",
            "mov edi, 2",
            "mov rsi, r8",
            "mov rdx, r9",
            "syscall",
            "mov eax, 231",
            "mov edi, {code}",
            "syscall",
            "4:",
            leaf1 = const LEAF1_ECX,
            leaf7 = const LEAF7_EBX,
            ext1 = const EXT1_ECX,
            xcr0 = const XCR0,
            code = const prox_mc::exit::INTERNAL as u32,
            in("r8") MESSAGE.as_ptr(),
            in("r9") MESSAGE.len(),
            out("rax") _,
            out("rcx") _,
            out("rdx") _,
            out("rsi") _,
            out("rdi") _,
            out("r10") _,
            out("r11") _,
            options(nostack),
        );
    }
}

#[used]
#[unsafe(link_section = ".init_array")]
static REQUIRE: extern "C" fn() = require_x86_64_v3;
