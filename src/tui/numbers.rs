//! Numbers in a column of fixed width, faithful whatever a save holds: a value is written in
//! fixed notation when that fits, else in scientific notation with as many mantissa digits as
//! fit (`1e308`, `-1.2e-300`), else as `#`s (as a spreadsheet marks a number too wide for its
//! cell); non-finite values are written `NaN`, `inf`, `-inf`. Never cut: a table cell cuts
//! what is wider than its column, and `-1.00e308` cut to 8 columns reads `-1.00e30`, a
//! plausible and wrong number.

/// `v` right-aligned in `width` columns, with `decimals` digits after the point in fixed
/// notation (fewer in scientific notation when needed).
pub fn fit(v: f64, width: usize, decimals: usize) -> String {
    if let Some(s) = non_finite(v) {
        return format!("{s:>width$}");
    }
    let fixed = format!("{v:.decimals$}");
    if fixed.len() <= width {
        return format!("{fixed:>width$}");
    }
    fit_sci(v, width, decimals)
}

/// `v` right-aligned in `width` columns in scientific notation with at most `digits` digits
/// after the point (fewer when the exponent needs the room).
pub fn fit_sci(v: f64, width: usize, digits: usize) -> String {
    if let Some(s) = non_finite(v) {
        return format!("{s:>width$}");
    }
    (0..=digits)
        .rev()
        .map(|d| format!("{v:.d$e}"))
        .find(|s| s.len() <= width)
        .map_or_else(|| "#".repeat(width), |s| format!("{s:>width$}"))
}

/// The word for a value that is not a number.
fn non_finite(v: f64) -> Option<&'static str> {
    match v {
        _ if v.is_nan() => Some("NaN"),
        f64::INFINITY => Some("inf"),
        f64::NEG_INFINITY => Some("-inf"),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_fit_their_columns_without_being_cut() {
        assert_eq!(fit(0.123456, 6, 2), "  0.12");
        assert_eq!(fit(-12.5, 6, 2), "-12.50");
        // Too wide in fixed notation: scientific, the mantissa shortened to fit.
        assert_eq!(fit(1e308, 6, 2), " 1e308");
        assert_eq!(fit(-1e308, 6, 2), "-1e308");
        assert_eq!(fit(123456.0, 6, 2), "1.23e5");
        assert_eq!(fit(-1e-300, 7, 4), "-0.0000");
        assert_eq!(fit_sci(-1e308, 8, 2), "-1.0e308");
        assert_eq!(fit_sci(1e-300, 8, 2), "1.0e-300");
        assert_eq!(fit_sci(5.03e-2, 8, 2), " 5.03e-2");
        assert_eq!(fit_sci(-1e-300, 6, 2), "######");
        // Non-finite values are named.
        assert_eq!(fit(f64::NAN, 6, 2), "   NaN");
        assert_eq!(fit(f64::NEG_INFINITY, 6, 2), "  -inf");
        assert_eq!(fit_sci(f64::INFINITY, 8, 2), "     inf");
        // Every result is exactly the width (or the non-finite word when wider).
        for v in [0.0, -0.0, 1.0, -1e-5, 9.999, 1e15, -1e15, f64::MIN_POSITIVE, 5e-324, f64::MAX, f64::MIN] {
            for w in 4..12 {
                assert_eq!(fit(v, w, 2).len(), w, "{v} in {w}");
                assert_eq!(fit_sci(v, w, 2).len(), w, "{v} in {w}");
            }
        }
    }
}
