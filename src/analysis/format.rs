//! Numbers as people read them in tables and logs: four significant digits, one style, so
//! outputs diff cleanly.

/// `v` with 4 significant digits: fixed notation for 0.001 ≤ |v| < 10,000 (0.001234, 1.235,
/// 1235), `1.235e4` style outside it, "0.000" for zero (either sign), "NaN", "inf", "-inf".
pub fn sig4(v: f64) -> String {
    if v.is_nan() {
        return "NaN".to_string();
    }
    if v.is_infinite() {
        return if v > 0.0 { "inf" } else { "-inf" }.to_string();
    }
    if v == 0.0 {
        return "0.000".to_string();
    }
    let mut e = v.abs().log10().floor() as i32;
    // Rounding to 4 digits can carry into the next decade (9.9996 → 10.00), and log10 can
    // land a hair below an exact power of ten: settle the exponent on the rounded value.
    let scale = 10f64.powi(3 - e);
    if (v.abs() * scale).round() / scale >= 10f64.powi(e + 1) {
        e += 1;
    }
    if (-3..=3).contains(&e) {
        format!("{:.*}", (3 - e) as usize, v)
    } else {
        format!("{v:.3e}")
    }
}
