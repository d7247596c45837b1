//! Whether the process may use AMX-BF16 tiles: the CPU has them (CPUID leaf 7: AMX-TILE,
//! AMX-BF16), the kernel saves their state (XCR0 bits 17 and 18), and it grants this process
//! the tile data (`arch_prctl(ARCH_REQ_XCOMP_PERM, XFEATURE_XTILEDATA)`, Linux ≥ 5.16).
//! Decided once per process; `TALUS_AMX=off` in the environment says no, so a test (or a
//! user comparing) can force the float32 fallback on a machine that has AMX.

use std::sync::OnceLock;

/// Whether AMX-BF16 tiles may be used by this process.
pub fn available() -> bool {
    static AVAILABLE: OnceLock<bool> = OnceLock::new();
    *AVAILABLE.get_or_init(|| !forced_off() && cpu_has_amx_bf16() && request_tile_permission())
}

/// `TALUS_AMX=off` (or `0`, `no`, `false`).
fn forced_off() -> bool {
    std::env::var("TALUS_AMX")
        .map(|v| {
            matches!(
                v.to_ascii_lowercase().as_str(),
                "off" | "0" | "no" | "false"
            )
        })
        .unwrap_or(false)
}

#[cfg(target_arch = "x86_64")]
fn cpu_has_amx_bf16() -> bool {
    use std::arch::x86_64::{__cpuid_count, _xgetbv};
    // CPUID is present on every x86_64 CPU; leaf 7 is read only if the CPU has it.
    if __cpuid_count(0, 0).eax < 7 {
        return false;
    }
    let leaf7 = __cpuid_count(7, 0);
    let amx_bf16 = leaf7.edx & (1 << 22) != 0;
    let amx_tile = leaf7.edx & (1 << 24) != 0;
    // XGETBV is read only if OSXSAVE says the OS enabled it.
    let osxsave = __cpuid_count(1, 0).ecx & (1 << 27) != 0;
    if !(amx_bf16 && amx_tile && osxsave) {
        return false;
    }
    // SAFETY: OSXSAVE is set, so XGETBV(0) is available.
    let xcr0 = unsafe { _xgetbv(0) };
    // The packers round with AVX-512 BF16, which every CPU with AMX-BF16 has.
    xcr0 & (0b11 << 17) == 0b11 << 17
        && std::arch::is_x86_feature_detected!("avx512bf16")
        && std::arch::is_x86_feature_detected!("avx512bw")
}

#[cfg(not(target_arch = "x86_64"))]
fn cpu_has_amx_bf16() -> bool {
    false
}

#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
fn request_tile_permission() -> bool {
    const ARCH_REQ_XCOMP_PERM: libc::c_long = 0x1023;
    const XFEATURE_XTILEDATA: libc::c_long = 18;
    // SAFETY: arch_prctl with these arguments only changes this process's permission.
    unsafe {
        libc::syscall(
            libc::SYS_arch_prctl,
            ARCH_REQ_XCOMP_PERM,
            XFEATURE_XTILEDATA,
        ) == 0
    }
}

#[cfg(not(all(target_arch = "x86_64", target_os = "linux")))]
fn request_tile_permission() -> bool {
    false
}
