//! The lateral pure-slip part of a tyre property file (`.tir`, MF 5.2 / PAC2002 and MF 6.1/6.2,
//! as tyre suppliers, ADAMS and MATLAB's Vehicle Dynamics Blockset write them).
//!
//! Read: `FNOMIN` (`[VERTICAL]`); `PCY1 PDY1 PDY2 PEY1 PEY2 PKY1 PKY2` (required) and `PEY3
//! PKY4 PHY1 PHY2 PVY1 PVY2` (optional) of `[LATERAL_COEFFICIENTS]`; the scaling factors `LFZO
//! LCY LMUY LEY LKY LHY LVY` of `[SCALING_COEFFICIENTS]`. `lpt` drives at zero camber and at
//! the nominal inflation pressure, where the camber and pressure terms vanish: they are not
//! read. Refused, with the line: a `FITTYP` other than 6 (MF 5.2 / PAC2002), 61 or 62 (MF
//! 6.1, 6.2); an inflation pressure other than the nominal one with pressure terms (`PPY*`)
//! that are not 0; a speed-dependent friction (`LMUV` not 0); a required coefficient missing
//! or a value that is not a number. The coefficients are taken in the file's (TYDEX) sign
//! convention and turned into `lpt`'s ([`MagicFormulaTyre::in_lpt_convention`]).
//!
//! Syntax: `[SECTION]` headers, `KEY = VALUE` lines, comments from `$` or `!` to the end of
//! the line, strings in single quotes.

use std::collections::HashMap;

use super::tyre::MagicFormulaTyre;

/// One value of the file and its line.
struct Entry {
    value: String,
    line: usize,
}

/// Read the lateral pure-slip tyre of a `.tir` file's text; `file` names it in errors
/// (`file:line: KEY: reason`).
pub fn read_tir(text: &str, file: &str) -> Result<MagicFormulaTyre, String> {
    let mut sections: HashMap<String, HashMap<String, Entry>> = HashMap::new();
    let mut section = String::new();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let body = strip_comment(raw).trim();
        if body.is_empty() {
            continue;
        }
        if let Some(name) = body.strip_prefix('[') {
            let name = name
                .strip_suffix(']')
                .ok_or_else(|| format!("{file}:{line}: `{body}`: a section header ends with ]"))?;
            section = name.trim().to_ascii_uppercase();
            continue;
        }
        let Some((key, value)) = body.split_once('=') else {
            // Tables of values (e.g. `[SHAPE]` rows) carry no `=`: not ours.
            continue;
        };
        let key = key.trim().to_ascii_uppercase();
        let value = value.trim().trim_matches('\'').trim().to_string();
        sections.entry(section.clone()).or_default().insert(key, Entry { value, line });
    }
    let get = |sec: &str, key: &str| sections.get(sec).and_then(|s| s.get(key));
    let number = |sec: &str, key: &str| -> Result<Option<f64>, String> {
        match get(sec, key) {
            None => Ok(None),
            Some(e) => e
                .value
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .map(Some)
                .ok_or_else(|| format!("{file}:{}: {key}: `{}` is not a number", e.line, e.value)),
        }
    };
    let required = |sec: &str, key: &str| -> Result<f64, String> {
        number(sec, key)?.ok_or_else(|| {
            format!("{file}: {key}: missing from [{sec}] (lpt needs it for the lateral force)")
        })
    };
    let optional = |sec: &str, key: &str, default: f64| number(sec, key).map(|v| v.unwrap_or(default));

    if let Some(e) = get("MODEL", "FITTYP") {
        let fit = e.value.parse::<f64>().ok();
        if !matches!(fit, Some(f) if f == 6.0 || f == 61.0 || f == 62.0) {
            return Err(format!(
                "{file}:{}: FITTYP: {}: lpt reads MF 5.2 / PAC2002 (6) and MF 6.1 / 6.2 (61, 62)",
                e.line, e.value
            ));
        }
    }
    let lat = "LATERAL_COEFFICIENTS";
    let inflation = number("OPERATING_CONDITIONS", "INFLPRES")?;
    let nominal = number("OPERATING_CONDITIONS", "NOMPRES")?;
    if let (Some(p), Some(p0)) = (inflation, nominal)
        && p != p0
    {
        for key in ["PPY1", "PPY2", "PPY3", "PPY4", "PPY5"] {
            if number(lat, key)?.is_some_and(|v| v != 0.0) {
                let at = get(lat, key).map_or(0, |e| e.line);
                return Err(format!(
                    "{file}:{at}: {key}: the inflation pressure {p} differs from the nominal {p0} and lpt has no pressure terms"
                ));
            }
        }
    }
    if let Some(v) = number("SCALING_COEFFICIENTS", "LMUV")?
        && v != 0.0
    {
        let at = get("SCALING_COEFFICIENTS", "LMUV").map_or(0, |e| e.line);
        return Err(format!("{file}:{at}: LMUV: {v}: lpt's tyre has no speed-dependent friction"));
    }
    let sc = "SCALING_COEFFICIENTS";
    let tyre = MagicFormulaTyre {
        fz0: required("VERTICAL", "FNOMIN")?,
        pcy1: required(lat, "PCY1")?,
        pdy1: required(lat, "PDY1")?,
        pdy2: required(lat, "PDY2")?,
        pey1: required(lat, "PEY1")?,
        pey2: required(lat, "PEY2")?,
        pey3: optional(lat, "PEY3", 0.0)?,
        pky1: required(lat, "PKY1")?,
        pky2: required(lat, "PKY2")?,
        pky4: optional(lat, "PKY4", 2.0)?,
        phy1: optional(lat, "PHY1", 0.0)?,
        phy2: optional(lat, "PHY2", 0.0)?,
        pvy1: optional(lat, "PVY1", 0.0)?,
        pvy2: optional(lat, "PVY2", 0.0)?,
        lfzo: optional(sc, "LFZO", 1.0)?,
        lcy: optional(sc, "LCY", 1.0)?,
        lmuy: optional(sc, "LMUY", 1.0)?,
        ley: optional(sc, "LEY", 1.0)?,
        lky: optional(sc, "LKY", 1.0)?,
        lhy: optional(sc, "LHY", 1.0)?,
        lvy: optional(sc, "LVY", 1.0)?,
        source: Some(format!("tir {file}")),
    };
    Ok(tyre.in_lpt_convention())
}

/// The line without its comment (`$` or `!` outside a quoted string).
fn strip_comment(line: &str) -> &str {
    let mut quoted = false;
    for (i, ch) in line.char_indices() {
        match ch {
            '\'' => quoted = !quoted,
            '$' | '!' if !quoted => return &line[..i],
            _ => {}
        }
    }
    line
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::tyre::pac2002_sample;

    /// The relevant part of the ADAMS PAC2002 sample file, as such files are laid out.
    pub(crate) const SAMPLE: &str = "\
[MDI_HEADER]
FILE_TYPE                ='tir'
FILE_VERSION             =3.0
$----------------------------------------------------------------model
[MODEL]
PROPERTY_FILE_FORMAT     ='PAC2002'
FITTYP                   = 6                $Magic Formula Version number
TYRESIDE                 = 'LEFT'
$-----------------------------------------------------------operating conditions
[OPERATING_CONDITIONS]
INFLPRES                 = 220000           $Tyre inflation pressure
NOMPRES                  = 220000           $Nominal tyre inflation pressure
$------------------------------------------------------------vertical
[VERTICAL]
FNOMIN                   = 4850             $Nominal wheel load
VERTICAL_STIFFNESS       = 200000           $Tyre vertical stiffness
$---------------------------------------------------------------scaling
[SCALING_COEFFICIENTS]
LFZO                     = 1                $Scale factor of nominal (rated) load
LCX                      = 1
LMUX                     = 1
LCY                      = 1                $Scale factor of Fy shape factor
LMUY                     = 1                $Scale factor of Fy peak friction coefficient
LEY                      = 1                $Scale factor of Fy curvature factor
LKY                      = 1                $Scale factor of Fy cornering stiffness
LHY                      = 1                $Scale factor of Fy horizontal shift
LVY                      = 1                $Scale factor of Fy vertical shift
$-----------------------------------------------------------lateral
[LATERAL_COEFFICIENTS]
PCY1                     = 1.3507           $Shape factor Cfy for lateral forces
PDY1                     = 1.0489           $Lateral friction Muy
PDY2                     = -0.18033         $Variation of friction Muy with load
PDY3                     = -2.8821          $Variation of friction Muy with squared camber
PEY1                     = -0.0074722       $Lateral curvature Efy at Fznom
PEY2                     = -0.0063208       $Variation of curvature Efy with load
PEY3                     = 0                $Zero order camber dependency of curvature Efy
PEY4                     = 0                $Variation of curvature Efy with camber
PKY1                     = -21.92           $Maximum value of stiffness Kfy/Fznom
PKY2                     = 2.0012           $Load at which Kfy reaches maximum value
PKY3                     = -0.024778        $Variation of Kfy/Fznom with camber
PHY1                     = 0                $Horizontal shift Shy at Fznom
PHY2                     = 0                $Variation of shift Shy with load
PHY3                     = 0                $Variation of shift Shy with camber
PVY1                     = 0                $Vertical shift in Svy/Fz at Fznom
PVY2                     = 0                $Variation of shift Svy/Fz with load
";

    #[test]
    fn the_pac2002_sample_file_gives_the_preset() {
        let t = read_tir(SAMPLE, "sample.tir").unwrap();
        let mut want = pac2002_sample().in_lpt_convention();
        want.source = Some("tir sample.tir".into());
        assert_eq!(t, want);
    }

    #[test]
    fn what_lpt_cannot_represent_is_refused_with_its_line() {
        for (from, to, says) in [
            ("FITTYP                   = 6 ", "FITTYP = 5 ", "sample.tir:7: FITTYP: 5"),
            ("PDY2                     = -0.18033", "PDY2 = x", "sample.tir:32: PDY2: `x` is not a number"),
            ("PKY2                     = 2.0012 ", "", "PKY2: missing from [LATERAL_COEFFICIENTS]"),
            ("LVY                      = 1 ", "LVY = 1\nLMUV = 0.1\n", "sample.tir:28: LMUV: 0.1"),
            ("FNOMIN                   = 4850 ", "", "FNOMIN: missing from [VERTICAL]"),
        ] {
            assert!(SAMPLE.contains(from), "{from}");
            let err = read_tir(&SAMPLE.replace(from, to), "sample.tir").unwrap_err();
            assert!(err.contains(says), "{from}: {err}");
        }
        // Pressure terms at another pressure than the nominal one.
        let pressure = SAMPLE.replace("INFLPRES                 = 220000", "INFLPRES = 250000");
        assert!(read_tir(&pressure, "s.tir").is_ok(), "without pressure terms the pressure does not matter");
        let pressure = pressure.replace("PVY2  ", "PPY1 = 0.1\nPVY2  ");
        let err = read_tir(&pressure, "s.tir").unwrap_err();
        assert!(err.contains("s.tir:45: PPY1") && err.contains("250000"), "{err}");
        // MF 6.1 with its PKY4 is read.
        let six = SAMPLE
            .replace("FITTYP                   = 6 ", "FITTYP = 61 ")
            .replace("PKY3 ", "PKY4 = 2.1\nPKY3 ");
        assert_eq!(read_tir(&six, "s.tir").unwrap().pky4, 2.1);
    }
}
