//! Which bfloat16 product this process runs, decided once: AMX-BF16 tiles where the CPU has
//! them, the kernel saves their state (XCR0 bits 17 and 18) and grants this process the tile
//! data (`arch_prctl(ARCH_REQ_XCOMP_PERM, XFEATURE_XTILEDATA)`, Linux ≥ 5.16); else the
//! AVX-512 BF16 dot products (`vdpbf16ps`: Zen 4, and Xeons before AMX); else none, and the
//! callers run their float32 products. `TALUS_BF16=amx|avx512|off` in the environment
//! forces a tier no higher than it names (a test, or a user comparing, can so run each path a
//! machine has); `TALUS_AMX=off`, the older switch, still means off.

use std::sync::OnceLock;

/// A bfloat16 product path, best first.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Tier {
    /// None: products stay float32.
    Off,
    /// AVX-512 BF16 dot products on zmm registers.
    Avx512,
    /// AMX-BF16 tiles.
    Amx,
}

impl Tier {
    /// Its name in `TALUS_BF16`, `summary.json` and `talus bench`.
    pub fn name(self) -> &'static str {
        match self {
            Tier::Off => "off",
            Tier::Avx512 => "avx512",
            Tier::Amx => "amx",
        }
    }

    /// How a bf16 product runs on it, in words.
    pub fn describe(self) -> &'static str {
        match self {
            Tier::Off => "no bfloat16 products on this CPU",
            Tier::Avx512 => "AVX-512 BF16 dot products",
            Tier::Amx => "AMX tiles",
        }
    }
}

/// The path this process's bfloat16 products take.
pub fn tier() -> Tier {
    static TIER: OnceLock<Tier> = OnceLock::new();
    *TIER.get_or_init(|| {
        let cap = forced_cap();
        let best = if cap >= Tier::Amx && cpu_has_amx_bf16() && request_tile_permission() {
            Tier::Amx
        } else if cpu_has_avx512_bf16() {
            Tier::Avx512
        } else {
            Tier::Off
        };
        best.min(cap)
    })
}

/// Whether any bfloat16 product runs here ([`tier`] is not off).
pub fn available() -> bool {
    tier() != Tier::Off
}

/// The highest tier the environment allows: `TALUS_BF16` (`amx`, `avx512`, `off`), or `off`
/// for `TALUS_AMX=off`; an unknown value is ignored (the best tier runs).
fn forced_cap() -> Tier {
    let var = |name| std::env::var(name).map(|v| v.to_ascii_lowercase());
    if let Ok(v) = var("TALUS_BF16") {
        match v.as_str() {
            "amx" => return Tier::Amx,
            "avx512" => return Tier::Avx512,
            "off" | "0" | "no" | "false" => return Tier::Off,
            _ => {}
        }
    }
    match var("TALUS_AMX").as_deref() {
        Ok("off" | "0" | "no" | "false") => Tier::Off,
        _ => Tier::Amx,
    }
}

/// AVX-512 F, BW and BF16: the dot-product kernel and the packers' rounding.
pub(super) fn cpu_has_avx512_bf16() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx512bf16")
            && std::arch::is_x86_feature_detected!("avx512bw")
            && std::arch::is_x86_feature_detected!("avx512f")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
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
