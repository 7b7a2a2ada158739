//! Values as users write them: a number in SI or with a unit (`3.1mm`, `140mA`, `2.5MPa`),
//! for every surface that takes a parameter's value as text (`--set`, `--param`, `--tol`).

use crate::error::ParamError;
use crate::params::paths::ParamPath;

/// Scale of a unit to the SI unit of a parameter as a power of ten (`mm` → −3); `None` if it
/// does not fit. A power of ten, so the value can be rounded once from its decimal text.
pub(crate) fn unit_scale(unit: &str, si: &str) -> Option<i32> {
    let u = unit.trim();
    if u.is_empty() || u == si {
        return Some(0);
    }
    let table: &[(&str, &[(&str, i32)])] = &[
        ("m", &[("mm", -3), ("um", -6), ("µm", -6), ("cm", -2)]),
        ("Pa", &[("kPa", 3), ("MPa", 6), ("bar", 5)]),
        ("A", &[("mA", -3)]),
        ("N/m", &[("N/mm", 3)]),
        ("kg", &[("g", -3)]),
        ("s", &[("ms", -3), ("us", -6), ("µs", -6)]),
        ("m²", &[("m2", 0), ("mm²", -6), ("mm2", -6), ("cm²", -4), ("cm2", -4)]),
        (
            "m³",
            &[
                ("m3", 0),
                ("cm³", -6),
                ("cm3", -6),
                ("ml", -6),
                ("mm³", -9),
                ("mm3", -9),
            ],
        ),
        ("N/A", &[("N/mA", 3)]),
    ];
    table
        .iter()
        .find(|(s, _)| *s == si)
        .and_then(|(_, units)| units.iter().find(|(n, _)| *n == u).map(|(_, f)| *f))
}

/// The units a parameter whose SI unit is `si` may be written in, for messages.
pub fn units_of(si: &str) -> String {
    match si {
        "m" => "m, cm, mm, um",
        "Pa" => "Pa, kPa, MPa, bar",
        "A" => "A, mA",
        "N/m" => "N/m, N/mm",
        "kg" => "kg, g",
        "s" => "s, ms, us",
        "m²" => "m², mm², cm²",
        "m³" => "m³, cm³, mm³, ml",
        "N/A" => "N/A, N/mA",
        other => other,
    }
    .to_string()
}

/// A value of `param` as written, in SI or with a unit (`3.1mm`, `140mA`, `2.5MPa`); errors
/// are reported against `field`.
pub fn parse_value(text: &str, param: &ParamPath, field: &str) -> Result<f64, ParamError> {
    let text = text.trim();
    let bad = |why: String| ParamError::invalid(field, text, why);
    // The number ends where the unit starts (an `e` followed by a digit or sign is an exponent).
    let bytes = text.as_bytes();
    let mut split = bytes.len();
    for (k, &c) in bytes.iter().enumerate() {
        let exponent = (c == b'e' || c == b'E')
            && k > 0
            && bytes
                .get(k + 1)
                .is_some_and(|n| n.is_ascii_digit() || *n == b'-' || *n == b'+');
        if !(c.is_ascii_digit() || c == b'.' || c == b'-' || c == b'+' || exponent) {
            let after_exp = k > 0 && (bytes[k - 1] == b'e' || bytes[k - 1] == b'E') && (c == b'-' || c == b'+');
            if !after_exp {
                split = k;
                break;
            }
        }
    }
    let (num, unit) = text.split_at(split);
    let lower = text.to_ascii_lowercase();
    if ["nan", "inf", "+inf", "-inf", "infinity", "+infinity", "-infinity"].contains(&lower.as_str()) {
        return Err(bad("must be a finite number".into()));
    }
    if num.is_empty() {
        return Err(bad("must start with a number (then an optional unit)".into()));
    }
    let v: f64 = num.parse().map_err(|_| bad(format!("`{num}` is not a number")))?;
    if !v.is_finite() {
        return Err(bad("must be finite".into()));
    }
    let power = unit_scale(unit, param.unit).ok_or_else(|| {
        bad(format!(
            "unit `{}` does not fit {} [{}]; use {}",
            unit.trim(),
            param.path,
            param.unit,
            units_of(param.unit)
        ))
    })?;
    if power == 0 {
        return Ok(v);
    }
    // `3.05mm` is the decimal 3.05e-3, rounded once: `3.05 * 1e-3` would round twice and miss
    // the nearest double by an ulp (a `--set x0=3.05mm` run then differed from `x0 = 3.05e-3`).
    let (mantissa, exponent) = match num.find(['e', 'E']) {
        Some(k) => (&num[..k], num[k + 1..].parse::<i32>().unwrap_or(0)),
        None => (num, 0),
    };
    let si: f64 = format!("{mantissa}e{}", exponent + power)
        .parse()
        .map_err(|_| bad(format!("`{num}` is not a number")))?;
    if !si.is_finite() {
        return Err(bad("must be finite".into()));
    }
    Ok(si)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::paths::resolve;

    /// A value with a unit is the decimal it names, rounded once: `3.05mm` is the double
    /// nearest 3.05·10⁻³, as the literal `3.05e-3` is (`3.05 * 1e-3` is one ulp off).
    #[test]
    fn a_value_with_a_unit_is_rounded_once() {
        let x0 = resolve("valve.x0").unwrap();
        assert_ne!(3.05 * 1e-3, 3.05e-3, "the double rounding this test guards against");
        assert_eq!(parse_value("3.05mm", x0, "f").unwrap(), 3.05e-3);
        assert_eq!(parse_value("3.05e-1mm", x0, "f").unwrap(), 3.05e-4);
        assert_eq!(parse_value("0.05mm", x0, "f").unwrap(), 5e-5);
        assert_eq!(parse_value("-2e-3m", x0, "f").unwrap(), -2e-3);
        let pm = resolve("inputs.pm_pa.to").unwrap();
        assert_eq!(parse_value("3.5MPa", pm, "f").unwrap(), 3.5e6);
        assert_eq!(parse_value("35bar", pm, "f").unwrap(), 3.5e6);
        let i = resolve("inputs.current_a.value").unwrap();
        assert_eq!(parse_value("140mA", i, "f").unwrap(), 0.14);
        assert!(parse_value("1e400mm", x0, "f").is_err());
    }
}
