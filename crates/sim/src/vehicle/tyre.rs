//! The lateral pure-slip tyre: the magic formula of Pacejka, linear in the load or
//! load-sensitive (MF 5.2 / PAC2002, MF 6.1 at zero camber and nominal inflation pressure).
//!
//! # `linear-load` (`model` absent)
//!
//! ```text
//! Fy(a) = D sin(C atan(B a - E (B a - atan(B a)))),   D = mu Fz
//! ```
//!
//! Peak force and cornering stiffness `B C mu Fz` are both proportional to the load, so moving
//! load from one wheel of an axle to the other changes nothing of the axle's force.
//!
//! # `magic-formula` (load-sensitive)
//!
//! With `Fz0' = Fz0 lambda_Fz0` and `dfz = (Fz - Fz0') / Fz0'`:
//!
//! ```text
//! mu_y = (pDy1 + pDy2 dfz) lambda_mu,                  Dy = mu_y Fz
//! Ky   = pKy1 Fz0' sin(pKy4 atan(Fz / (pKy2 Fz0'))) lambda_Ky        (pKy4 = 2 in MF 5.2)
//! Cy   = pCy1 lambda_Cy,                               By = Ky / (Cy Dy)
//! SHy  = (pHy1 + pHy2 dfz) lambda_Hy,                  SVy = Fz (pVy1 + pVy2 dfz) lambda_Vy lambda_mu
//! ay   = a + SHy
//! Ey   = (pEy1 + pEy2 dfz) (1 - pEy3 sgn(ay)) lambda_Ey,   Ey <= 1
//! Fy   = Dy sin(Cy atan(By ay - Ey (By ay - atan(By ay)))) + SVy
//! ```
//!
//! Real tyres are degressive: `mu_y` falls and `Ky` grows less than the load, so a lateral load
//! transfer across an axle lowers the axle's peak force and cornering stiffness.
//!
//! # Sign convention
//!
//! `lpt`: a positive slip angle (wheel heading to the left of its velocity) gives a positive
//! (leftward, ISO 8855) force, and the cornering stiffness is positive. Property files in the
//! ADAMS/TYDEX convention measure the slip angle the other way, which makes `pKy1` negative:
//! such coefficients are taken as they are written and turned into `lpt`'s convention by
//! [`MagicFormulaTyre::in_lpt_convention`] (`pKy1 -> -pKy1`, `pHy1, pHy2, pEy3 -> -pHy1,
//! -pHy2, -pEy3`; `SVy` keeps its sign): the same tyre, the same force on the same wheel.
//!
//! A load at or below 0 gives no force (a wheel off the ground).

use lpt_base::settings::Checker;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// A tyre: one of the two models of the module docs.
#[derive(Debug, Clone, PartialEq)]
pub enum TyreConfig {
    /// Today's formula, linear in the load.
    LinearLoad(LinearLoadTyre),
    /// The load-sensitive magic formula.
    MagicFormula(MagicFormulaTyre),
}

/// `Fy = mu Fz sin(C atan(B a - E (B a - atan(B a))))`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LinearLoadTyre {
    /// Stiffness factor B, 1/rad.
    pub b: f64,
    /// Shape factor C.
    pub c: f64,
    /// Curvature factor E.
    pub e: f64,
    /// Friction coefficient mu.
    pub mu: f64,
}

/// The lateral pure-slip coefficients of a magic-formula tyre, named as Pacejka names them
/// (lower case), in `lpt`'s sign convention once [`in_lpt_convention`](Self::in_lpt_convention)
/// is applied (a scenario applies it on reading).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MagicFormulaTyre {
    /// Nominal load Fz0 (`FNOMIN`), N.
    pub fz0: f64,
    pub pcy1: f64,
    pub pdy1: f64,
    pub pdy2: f64,
    pub pey1: f64,
    pub pey2: f64,
    #[serde(default)]
    pub pey3: f64,
    pub pky1: f64,
    pub pky2: f64,
    /// 2 in MF 5.2; a coefficient of MF 6.1.
    #[serde(default = "two")]
    pub pky4: f64,
    #[serde(default)]
    pub phy1: f64,
    #[serde(default)]
    pub phy2: f64,
    #[serde(default)]
    pub pvy1: f64,
    #[serde(default)]
    pub pvy2: f64,
    /// Scaling factors (`LFZO`, `LCY`, `LMUY`, `LEY`, `LKY`, `LHY`, `LVY`), 1 by default.
    #[serde(default = "one")]
    pub lfzo: f64,
    #[serde(default = "one")]
    pub lcy: f64,
    #[serde(default = "one")]
    pub lmuy: f64,
    #[serde(default = "one")]
    pub ley: f64,
    #[serde(default = "one")]
    pub lky: f64,
    #[serde(default = "one")]
    pub lhy: f64,
    #[serde(default = "one")]
    pub lvy: f64,
    /// Where the coefficients came from (a tyre preset or a `.tir` file); informational.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
}

fn one() -> f64 {
    1.0
}

fn two() -> f64 {
    2.0
}

/// The ADAMS PAC2002 sample tyre's lateral pure-slip coefficients (`FNOMIN` 4850 N), in the
/// TYDEX convention of its property file.
pub fn pac2002_sample() -> MagicFormulaTyre {
    MagicFormulaTyre {
        fz0: 4850.0,
        pcy1: 1.3507,
        pdy1: 1.0489,
        pdy2: -0.18033,
        pey1: -0.0074722,
        pey2: -0.0063208,
        pey3: 0.0,
        pky1: -21.92,
        pky2: 2.0012,
        pky4: 2.0,
        phy1: 0.0,
        phy2: 0.0,
        pvy1: 0.0,
        pvy2: 0.0,
        lfzo: 1.0,
        lcy: 1.0,
        lmuy: 1.0,
        ley: 1.0,
        lky: 1.0,
        lhy: 1.0,
        lvy: 1.0,
        source: Some("preset pac2002-sample".into()),
    }
}

impl LinearLoadTyre {
    /// The load-sensitive tyre equal to this one at the load `fz0` (the same `B`, `C`, `E`
    /// and `mu` there) with the PAC2002 sample's load sensitivity: `mu_y` falls by the same
    /// fraction per unit of `dfz` (`pDy2 = mu pDy2' / pDy1'`), `Ky` follows the same curve in
    /// `Fz / Fz0` (`pKy2 = pKy2'`, `pKy1 = B C mu / sin(2 atan(1 / pKy2))`), and `E` shifts
    /// with the load as much (`pEy2 = pEy2'`); no shifts, scaling factors 1.
    pub fn load_sensitive_at(&self, fz0: f64) -> MagicFormulaTyre {
        let pac = pac2002_sample();
        MagicFormulaTyre {
            fz0,
            pcy1: self.c,
            pdy1: self.mu,
            pdy2: self.mu * pac.pdy2 / pac.pdy1,
            pey1: self.e,
            pey2: pac.pey2,
            pky1: self.b * self.c * self.mu / (2.0 * (1.0 / pac.pky2).atan()).sin(),
            pky2: pac.pky2,
            source: Some(format!(
                "the linear tyre b = {}, c = {}, e = {}, mu = {} at Fz0 = {fz0} N with the PAC2002 sample's load sensitivity",
                self.b, self.c, self.e, self.mu
            )),
            ..pac.in_lpt_convention()
        }
    }
}

/// The tyre presets (`preset = "name"` in a tyre table), with one line each.
pub const TYRE_PRESETS: [(&str, &str); 1] =
    [("pac2002-sample", "the ADAMS PAC2002 sample tyre's lateral pure slip (Fz0 = 4850 N)")];

/// The tyre preset called `name`.
pub fn tyre_preset(name: &str) -> Option<MagicFormulaTyre> {
    (name == "pac2002-sample").then(pac2002_sample)
}

impl MagicFormulaTyre {
    /// The same tyre in `lpt`'s sign convention (module docs): coefficients written with a
    /// negative `pky1` (ADAMS/TYDEX) are turned over; positive ones are returned unchanged.
    pub fn in_lpt_convention(mut self) -> Self {
        if self.pky1 < 0.0 {
            self.pky1 = -self.pky1;
            self.phy1 = -self.phy1;
            self.phy2 = -self.phy2;
            self.pey3 = -self.pey3;
        }
        self
    }

    /// `(Fz0', dfz)` at load `fz`.
    #[inline]
    fn dfz(&self, fz: f64) -> (f64, f64) {
        let fz0 = self.fz0 * self.lfzo;
        (fz0, (fz - fz0) / fz0)
    }

    /// Friction coefficient `mu_y` at load `fz`.
    #[inline]
    pub fn mu_y(&self, fz: f64) -> f64 {
        (self.pdy1 + self.pdy2 * self.dfz(fz).1) * self.lmuy
    }

    /// Cornering stiffness `Ky` at load `fz`, N/rad. With `pky4 = 2` (MF 5.2) the sine is
    /// taken in closed form, `sin(2 atan x) = 2 x / (1 + x^2)`, which saves an `atan` and a
    /// `sin` per wheel and step.
    #[inline]
    pub fn ky(&self, fz: f64) -> f64 {
        let fz0 = self.fz0 * self.lfzo;
        let x = fz / (self.pky2 * fz0);
        let shape = if self.pky4 == 2.0 { 2.0 * x / (1.0 + x * x) } else { (self.pky4 * x.atan()).sin() };
        self.pky1 * fz0 * shape * self.lky
    }

    /// `Fy` at slip angle `alpha` and load `fz > 0` (module docs).
    #[inline]
    fn force(&self, alpha: f64, fz: f64) -> f64 {
        let (_, dfz) = self.dfz(fz);
        let mu = (self.pdy1 + self.pdy2 * dfz) * self.lmuy;
        let d = mu * fz;
        let cy = self.pcy1 * self.lcy;
        let by = self.ky(fz) / (cy * d);
        let shy = (self.phy1 + self.phy2 * dfz) * self.lhy;
        let svy = fz * (self.pvy1 + self.pvy2 * dfz) * self.lvy * self.lmuy;
        let ay = alpha + shy;
        let ey = ((self.pey1 + self.pey2 * dfz) * (1.0 - self.pey3 * ay.signum()) * self.ley).min(1.0);
        let bay = by * ay;
        d * (cy * (bay - ey * (bay - bay.atan())).atan()).sin() + svy
    }

    fn check(&self, c: &mut Checker, p: &str) {
        c.range(self.fz0, 10.0, 1e6, &format!("{p}.fz0"));
        c.range(self.pcy1, 0.1, 3.0, &format!("{p}.pcy1"));
        c.range(self.pdy1, 0.05, 5.0, &format!("{p}.pdy1"));
        c.range(self.pdy2, -5.0, 5.0, &format!("{p}.pdy2"));
        c.range(self.pey1, -20.0, 1.0, &format!("{p}.pey1"));
        c.range(self.pey2, -20.0, 20.0, &format!("{p}.pey2"));
        c.range(self.pey3, -20.0, 20.0, &format!("{p}.pey3"));
        c.range(self.pky1.abs(), 0.1, 1000.0, &format!("{p}.pky1"));
        c.range(self.pky2, 0.05, 100.0, &format!("{p}.pky2"));
        c.range(self.pky4, 0.1, 10.0, &format!("{p}.pky4"));
        for (v, name) in [(self.phy1, "phy1"), (self.phy2, "phy2"), (self.pvy1, "pvy1"), (self.pvy2, "pvy2")]
        {
            c.range(v, -1.0, 1.0, &format!("{p}.{name}"));
        }
        // The nominal load, friction and shape factors divide (Fz0', By): above 0.
        for (v, name, low) in [
            (self.lfzo, "lfzo", 1e-3),
            (self.lcy, "lcy", 1e-3),
            (self.lmuy, "lmuy", 1e-3),
            (self.ley, "ley", 0.0),
            (self.lky, "lky", 0.0),
            (self.lhy, "lhy", 0.0),
            (self.lvy, "lvy", 0.0),
        ] {
            c.range(v, low, 100.0, &format!("{p}.{name}"));
        }
    }
}

impl TyreConfig {
    /// Lateral force, N, at slip angle `alpha` (rad) and normal load `fz` (N); a load at or
    /// below 0 (or NaN) gives 0.
    #[inline]
    pub fn lateral_force(&self, alpha: f64, fz: f64) -> f64 {
        match self {
            TyreConfig::LinearLoad(t) => {
                let d = t.mu * fz.max(0.0);
                let ba = t.b * alpha;
                let phi = ba - t.e * (ba - ba.atan());
                d * (t.c * phi.atan()).sin()
            }
            TyreConfig::MagicFormula(t) => {
                if fz > 0.0 {
                    t.force(alpha, fz)
                } else {
                    0.0
                }
            }
        }
    }

    /// Cornering stiffness dFy/da at a = 0 (without shifts) at load `fz`, N/rad: `B C mu Fz`
    /// or `Ky(Fz)`.
    pub fn cornering_stiffness(&self, fz: f64) -> f64 {
        match self {
            TyreConfig::LinearLoad(t) => t.b * t.c * t.mu * fz,
            TyreConfig::MagicFormula(t) => t.ky(fz),
        }
    }

    /// Friction coefficient at load `fz`: the peak force `D` over the load (`mu` or `mu_y(Fz)`).
    #[inline]
    pub fn mu(&self, fz: f64) -> f64 {
        match self {
            TyreConfig::LinearLoad(t) => t.mu,
            TyreConfig::MagicFormula(t) => t.mu_y(fz),
        }
    }

    /// The model's name as a scenario writes it.
    pub fn model(&self) -> &'static str {
        match self {
            TyreConfig::LinearLoad(_) => "linear-load",
            TyreConfig::MagicFormula(_) => "magic-formula",
        }
    }

    /// Range checks; `p` is the tyre's field path.
    pub fn check(&self, c: &mut Checker, p: &str) {
        match self {
            TyreConfig::LinearLoad(t) => {
                c.range(t.b, 0.1, 100.0, &format!("{p}.b"));
                c.range(t.c, 0.1, 3.0, &format!("{p}.c"));
                c.range(t.e, -10.0, 1.0, &format!("{p}.e"));
                c.range(t.mu, 0.05, 2.0, &format!("{p}.mu"));
            }
            TyreConfig::MagicFormula(t) => t.check(c, p),
        }
    }
}

/// The tyre table as written: a model's fields, `model` (absent: `linear-load`), or a tyre
/// `preset` whose coefficients the other fields override.
#[derive(Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct TyreTable {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    model: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    preset: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    b: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    c: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    e: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    mu: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    fz0: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pcy1: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pdy1: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pdy2: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pey1: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pey2: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pey3: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pky1: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pky2: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pky4: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    phy1: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    phy2: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pvy1: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pvy2: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    lfzo: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    lcy: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    lmuy: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    ley: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    lky: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    lhy: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    lvy: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    source: Option<String>,
}

/// The magic-formula fields of a table, named.
fn mf_fields(t: &TyreTable) -> [(&'static str, Option<f64>); 21] {
    [
        ("fz0", t.fz0),
        ("pcy1", t.pcy1),
        ("pdy1", t.pdy1),
        ("pdy2", t.pdy2),
        ("pey1", t.pey1),
        ("pey2", t.pey2),
        ("pey3", t.pey3),
        ("pky1", t.pky1),
        ("pky2", t.pky2),
        ("pky4", t.pky4),
        ("phy1", t.phy1),
        ("phy2", t.phy2),
        ("pvy1", t.pvy1),
        ("pvy2", t.pvy2),
        ("lfzo", t.lfzo),
        ("lcy", t.lcy),
        ("lmuy", t.lmuy),
        ("ley", t.ley),
        ("lky", t.lky),
        ("lhy", t.lhy),
        ("lvy", t.lvy),
    ]
}

impl TyreTable {
    fn into_config(self) -> Result<TyreConfig, String> {
        let linear = [("b", self.b), ("c", self.c), ("e", self.e), ("mu", self.mu)];
        let model = match (&self.model, &self.preset) {
            (Some(m), _) => m.as_str(),
            (None, Some(_)) => "magic-formula",
            (None, None) => "linear-load",
        };
        match model {
            "linear-load" => {
                if let Some((name, _)) = mf_fields(&self).iter().find(|(_, v)| v.is_some()) {
                    return Err(format!(
                        "`{name}` is a field of model = \"magic-formula\", not of \"linear-load\""
                    ));
                }
                if self.preset.is_some() {
                    return Err(
                        "a tyre preset is a magic-formula tyre: model = \"linear-load\" takes b, c, e, mu"
                            .into(),
                    );
                }
                let get = |(name, v): (&str, Option<f64>)| v.ok_or_else(|| format!("missing field `{name}`"));
                let [b, c, e, mu] = linear;
                Ok(TyreConfig::LinearLoad(LinearLoadTyre {
                    b: get(b)?,
                    c: get(c)?,
                    e: get(e)?,
                    mu: get(mu)?,
                }))
            }
            "magic-formula" => {
                if let Some((name, _)) = linear.iter().find(|(_, v)| v.is_some()) {
                    return Err(format!(
                        "`{name}` is a field of model = \"linear-load\"; a magic-formula tyre's friction is pdy1 (scaled by lmuy)"
                    ));
                }
                let base = match &self.preset {
                    Some(name) => Some(tyre_preset(name).ok_or_else(|| {
                        let known: Vec<&str> = TYRE_PRESETS.iter().map(|p| p.0).collect();
                        format!("unknown tyre preset `{name}` (known: {})", known.join(", "))
                    })?),
                    None => None,
                };
                let pick = |name: &str, v: Option<f64>, from: Option<f64>, default: Option<f64>| {
                    v.or(from)
                        .or(default)
                        .ok_or_else(|| format!("missing field `{name}` (model = \"magic-formula\")"))
                };
                let b = base.as_ref();
                let t = MagicFormulaTyre {
                    fz0: pick("fz0", self.fz0, b.map(|b| b.fz0), None)?,
                    pcy1: pick("pcy1", self.pcy1, b.map(|b| b.pcy1), None)?,
                    pdy1: pick("pdy1", self.pdy1, b.map(|b| b.pdy1), None)?,
                    pdy2: pick("pdy2", self.pdy2, b.map(|b| b.pdy2), None)?,
                    pey1: pick("pey1", self.pey1, b.map(|b| b.pey1), None)?,
                    pey2: pick("pey2", self.pey2, b.map(|b| b.pey2), None)?,
                    pey3: pick("pey3", self.pey3, b.map(|b| b.pey3), Some(0.0))?,
                    pky1: pick("pky1", self.pky1, b.map(|b| b.pky1), None)?,
                    pky2: pick("pky2", self.pky2, b.map(|b| b.pky2), None)?,
                    pky4: pick("pky4", self.pky4, b.map(|b| b.pky4), Some(2.0))?,
                    phy1: pick("phy1", self.phy1, b.map(|b| b.phy1), Some(0.0))?,
                    phy2: pick("phy2", self.phy2, b.map(|b| b.phy2), Some(0.0))?,
                    pvy1: pick("pvy1", self.pvy1, b.map(|b| b.pvy1), Some(0.0))?,
                    pvy2: pick("pvy2", self.pvy2, b.map(|b| b.pvy2), Some(0.0))?,
                    lfzo: pick("lfzo", self.lfzo, b.map(|b| b.lfzo), Some(1.0))?,
                    lcy: pick("lcy", self.lcy, b.map(|b| b.lcy), Some(1.0))?,
                    lmuy: pick("lmuy", self.lmuy, b.map(|b| b.lmuy), Some(1.0))?,
                    ley: pick("ley", self.ley, b.map(|b| b.ley), Some(1.0))?,
                    lky: pick("lky", self.lky, b.map(|b| b.lky), Some(1.0))?,
                    lhy: pick("lhy", self.lhy, b.map(|b| b.lhy), Some(1.0))?,
                    lvy: pick("lvy", self.lvy, b.map(|b| b.lvy), Some(1.0))?,
                    source: self.source.or(b.and_then(|b| b.source.clone())),
                };
                Ok(TyreConfig::MagicFormula(t.in_lpt_convention()))
            }
            other => Err(format!("unknown tyre model `{other}` (known: linear-load, magic-formula)")),
        }
    }

    fn of(config: &TyreConfig) -> Self {
        match config {
            TyreConfig::LinearLoad(t) => {
                TyreTable { b: Some(t.b), c: Some(t.c), e: Some(t.e), mu: Some(t.mu), ..TyreTable::default() }
            }
            TyreConfig::MagicFormula(t) => TyreTable {
                model: Some("magic-formula".into()),
                fz0: Some(t.fz0),
                pcy1: Some(t.pcy1),
                pdy1: Some(t.pdy1),
                pdy2: Some(t.pdy2),
                pey1: Some(t.pey1),
                pey2: Some(t.pey2),
                pey3: Some(t.pey3),
                pky1: Some(t.pky1),
                pky2: Some(t.pky2),
                pky4: Some(t.pky4),
                phy1: Some(t.phy1),
                phy2: Some(t.phy2),
                pvy1: Some(t.pvy1),
                pvy2: Some(t.pvy2),
                lfzo: Some(t.lfzo),
                lcy: Some(t.lcy),
                lmuy: Some(t.lmuy),
                ley: Some(t.ley),
                lky: Some(t.lky),
                lhy: Some(t.lhy),
                lvy: Some(t.lvy),
                source: t.source.clone(),
                ..TyreTable::default()
            },
        }
    }
}

impl Serialize for TyreConfig {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        TyreTable::of(self).serialize(s)
    }
}

impl<'de> Deserialize<'de> for TyreConfig {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        TyreTable::deserialize(d)?.into_config().map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper car's front tyre, linear in the load.
    fn tyre() -> TyreConfig {
        crate::vehicle::presets::paper().tyre_front
    }

    fn pac() -> MagicFormulaTyre {
        pac2002_sample().in_lpt_convention()
    }

    #[test]
    fn zero_force_at_zero_slip() {
        let t = tyre();
        assert_eq!(t.lateral_force(0.0, 5000.0), 0.0);
        assert_eq!(TyreConfig::MagicFormula(pac()).lateral_force(0.0, 5000.0), 0.0);
    }

    #[test]
    fn odd_symmetry_and_sign() {
        for t in [tyre(), TyreConfig::MagicFormula(pac())] {
            for &a in &[1e-4, 0.01, 0.05, 0.1, 0.2, 0.5, 1.0] {
                let fp = t.lateral_force(a, 5000.0);
                let fm = t.lateral_force(-a, 5000.0);
                assert!(fp > 0.0, "positive slip must give positive force at a = {a}");
                assert_eq!(fp, -fm, "odd symmetry at a = {a}");
            }
        }
    }

    #[test]
    fn slope_at_zero_is_the_cornering_stiffness() {
        let fz = 4500.0;
        let h = 1e-6;
        for t in [crate::vehicle::presets::paper().tyre_rear, TyreConfig::MagicFormula(pac())] {
            let fd = (t.lateral_force(h, fz) - t.lateral_force(-h, fz)) / (2.0 * h);
            let exact = t.cornering_stiffness(fz);
            let rel = (fd - exact).abs() / exact;
            assert!(rel < 1e-6, "{}: slope {fd} vs {exact} (rel {rel:e})", t.model());
        }
        let TyreConfig::LinearLoad(l) = crate::vehicle::presets::paper().tyre_rear else { panic!() };
        assert_eq!(TyreConfig::LinearLoad(l).cornering_stiffness(fz), l.b * l.c * l.mu * fz);
    }

    #[test]
    fn peak_is_near_mu_fz() {
        for t in [tyre(), TyreConfig::MagicFormula(pac())] {
            let fz = 5000.0;
            let (mut peak, mut at) = (0.0_f64, 0.0);
            for i in 1..=2000 {
                let a = i as f64 * 0.0005; // up to 1 rad
                let f = t.lateral_force(a, fz);
                if f > peak {
                    peak = f;
                    at = a;
                }
            }
            let d = t.mu(fz) * fz;
            assert!(peak <= d * (1.0 + 1e-12), "peak {peak} exceeds mu Fz {d}");
            assert!(peak > 0.999 * d, "peak {peak} not near mu Fz {d}");
            // A dry-road tyre peaks at a few degrees to about 12 degrees of slip.
            assert!(at > 0.05 && at < 0.25, "{}: peak at slip {at} rad", t.model());
        }
    }

    #[test]
    fn negative_load_gives_no_force() {
        assert_eq!(tyre().lateral_force(0.1, -100.0), 0.0);
        assert_eq!(TyreConfig::MagicFormula(pac()).lateral_force(0.1, -100.0), 0.0);
        assert_eq!(TyreConfig::MagicFormula(pac()).lateral_force(0.1, 0.0), 0.0);
    }

    /// The PAC2002 sample's friction and cornering stiffness at 0.5, 1 and 1.5 Fz0, computed
    /// by hand from the formulas: mu_y = 1.0489 - 0.18033 dfz; Ky = 21.92 Fz0 sin(2 atan(Fz /
    /// (2.0012 Fz0))) = 21.92 Fz0 2x / (1 + x^2), x = Fz / (2.0012 Fz0).
    #[test]
    fn the_pac2002_sample_at_three_loads() {
        let t = pac();
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs();
        for (k, mu, ky) in [
            (
                0.5,
                1.0489 + 0.5 * 0.18033,
                21.92 * 4850.0 * 2.0 * (0.5 / 2.0012) / (1.0 + (0.5f64 / 2.0012).powi(2)),
            ),
            (1.0, 1.0489, 21.92 * 4850.0 * 2.0 * (1.0 / 2.0012) / (1.0 + (1.0f64 / 2.0012).powi(2))),
            (
                1.5,
                1.0489 - 0.5 * 0.18033,
                21.92 * 4850.0 * 2.0 * (1.5 / 2.0012) / (1.0 + (1.5f64 / 2.0012).powi(2)),
            ),
        ] {
            let fz = k * 4850.0;
            assert!(close(t.mu_y(fz), mu), "mu_y at {k} Fz0: {} vs {mu}", t.mu_y(fz));
            assert!(close(t.ky(fz), ky), "Ky at {k} Fz0: {} vs {ky}", t.ky(fz));
        }
        // The figures quoted for this tyre (rounded): mu 1.139 / 1.049 / 0.959, Ky 50.0 / 85.0 / 102.0 kN/rad.
        for (k, mu, ky) in [(0.5, 1.139, 50.0e3), (1.0, 1.049, 85.0e3), (1.5, 0.959, 102.0e3)] {
            let fz = k * 4850.0;
            assert!((t.mu_y(fz) - mu).abs() < 6e-4 && (t.ky(fz) - ky).abs() < 100.0, "{k}");
        }
    }

    /// Hand-computed force at one point: dfz = 0.2, alpha = 0.05 rad, no shifts.
    #[test]
    fn the_closed_form_sine_is_the_sine() {
        let mut t = pac();
        for fz in [100.0, 2000.0, 4850.0, 9000.0, 20000.0] {
            let closed = t.ky(fz);
            t.pky4 = f64::from_bits(2.0f64.to_bits() + 1); // the next number above 2: the general path
            let general = t.ky(fz);
            t.pky4 = 2.0;
            assert!((closed - general).abs() <= 1e-13 * general, "{fz}: {closed} vs {general}");
        }
    }

    #[test]
    fn the_force_at_a_point() {
        let t = pac();
        let fz = 1.2 * 4850.0;
        let dfz = 0.2;
        let mu = 1.0489 - 0.18033 * dfz;
        let d = mu * fz;
        let x: f64 = fz / (2.0012 * 4850.0);
        let ky = 21.92 * 4850.0 * (2.0 * x.atan()).sin();
        let by = ky / (1.3507 * d);
        let ey = -0.0074722 - 0.0063208 * dfz;
        let ba = by * 0.05;
        let want = d * (1.3507 * (ba - ey * (ba - ba.atan())).atan()).sin();
        let got = TyreConfig::MagicFormula(t).lateral_force(0.05, fz);
        assert!((got - want).abs() <= 1e-9 * want, "{got} vs {want}");
    }

    /// Degressive: an axle with a transfer of dFz carries less than two wheels at the mean load;
    /// the linear tyre carries the same.
    #[test]
    fn load_transfer_costs_an_axle_force_only_with_the_load_sensitive_tyre() {
        let mf = TyreConfig::MagicFormula(pac());
        let lin = tyre();
        for &a in &[0.01, 0.05, 0.1, 0.2] {
            for &dfz in &[500.0, 1000.0, 2000.0] {
                let (lo, hi, mean) = (4850.0 - dfz, 4850.0 + dfz, 4850.0);
                let axle = mf.lateral_force(a, lo) + mf.lateral_force(a, hi);
                assert!(axle < 2.0 * mf.lateral_force(a, mean), "a {a} dfz {dfz}");
                let axle = lin.lateral_force(a, lo) + lin.lateral_force(a, hi);
                let two = 2.0 * lin.lateral_force(a, mean);
                assert!((axle - two).abs() <= 1e-12 * two, "linear: a {a} dfz {dfz}");
            }
        }
        // A 2000 N transfer at Fz0 costs about 7 % of the axle's cornering stiffness.
        let ky = |fz| mf.cornering_stiffness(fz);
        let loss = 1.0 - (ky(4850.0 - 2000.0) + ky(4850.0 + 2000.0)) / (2.0 * ky(4850.0));
        assert!(loss > 0.05 && loss < 0.09, "{loss}");
    }

    /// The TYDEX convention turned over: the same force on the same wheel as a tyre written in
    /// lpt's convention, shifts included.
    #[test]
    fn tydex_coefficients_give_lpt_forces() {
        let mut tydex = pac2002_sample();
        (tydex.phy1, tydex.phy2, tydex.pvy1, tydex.pvy2, tydex.pey3) = (0.003, -0.001, 0.04, -0.01, 0.2);
        let lpt = tydex.clone().in_lpt_convention();
        assert_eq!((lpt.pky1, lpt.phy1, lpt.phy2, lpt.pey3, lpt.pvy1), (21.92, -0.003, 0.001, -0.2, 0.04));
        assert_eq!(lpt.clone().in_lpt_convention(), lpt, "lpt's convention is kept");
        // The TYDEX formula at -alpha (its slip angle) gives what lpt's gives at alpha.
        let tydex_force = |alpha_tydex: f64, fz: f64| {
            let t = &tydex;
            let dfz = (fz - t.fz0) / t.fz0;
            let d = (t.pdy1 + t.pdy2 * dfz) * fz;
            let ky = t.pky1 * t.fz0 * (2.0 * (fz / (t.pky2 * t.fz0)).atan()).sin();
            let by = ky / (t.pcy1 * d);
            let ay = alpha_tydex + t.phy1 + t.phy2 * dfz;
            let ey = (t.pey1 + t.pey2 * dfz) * (1.0 - t.pey3 * ay.signum());
            let ba = by * ay;
            d * (t.pcy1 * (ba - ey * (ba - ba.atan())).atan()).sin() + fz * (t.pvy1 + t.pvy2 * dfz)
        };
        let ours = TyreConfig::MagicFormula(lpt);
        for &a in &[-0.2, -0.05, 0.001, 0.03, 0.1] {
            for &fz in &[3000.0, 4850.0, 6500.0] {
                let (want, got) = (tydex_force(-a, fz), ours.lateral_force(a, fz));
                assert!((got - want).abs() <= 1e-9 * want.abs().max(1.0), "a {a} fz {fz}: {got} vs {want}");
            }
        }
    }

    /// The load-sensitive twin of a linear tyre: the same force and slope at its load (to
    /// 1e-12; the arithmetic differs), less above it, more below it relative to the load.
    #[test]
    fn the_load_sensitive_twin_equals_the_linear_tyre_at_its_load() {
        let lin = LinearLoadTyre { b: 10.0, c: 1.9, e: 0.97, mu: 1.0 };
        let fz0 = 2000.0 * 9.81 * 1.6 / 6.0;
        let twin = TyreConfig::MagicFormula(lin.load_sensitive_at(fz0));
        let lin = TyreConfig::LinearLoad(lin);
        for &a in &[-0.3, -0.05, 0.001, 0.02, 0.1, 0.2, 0.6] {
            let (l, t) = (lin.lateral_force(a, fz0), twin.lateral_force(a, fz0));
            assert!((l - t).abs() <= 1e-12 * l.abs(), "a {a}: {l} vs {t}");
        }
        let (kl, kt) = (lin.cornering_stiffness(fz0), twin.cornering_stiffness(fz0));
        assert!((kl - kt).abs() <= 1e-12 * kl, "{kl} vs {kt}");
        assert!((twin.mu(fz0) - 1.0).abs() <= 1e-15);
        assert!(twin.mu(1.5 * fz0) < 1.0 && twin.mu(0.5 * fz0) > 1.0);
        assert!(twin.cornering_stiffness(1.5 * fz0) < lin.cornering_stiffness(1.5 * fz0));
    }

    #[test]
    fn tables_read_and_refuse_by_model() {
        let read = |text: &str| toml::from_str::<TyreConfig>(text).map_err(|e| e.to_string());
        assert_eq!(read("b = 10.0\nc = 1.9\ne = 0.97\nmu = 1.0").unwrap(), tyre());
        let mf = read("preset = \"pac2002-sample\"\nlmuy = 0.8").unwrap();
        let TyreConfig::MagicFormula(t) = &mf else { panic!("{mf:?}") };
        assert_eq!((t.pky1, t.lmuy, t.fz0), (21.92, 0.8, 4850.0));
        // Written and read back: the same tyre.
        assert_eq!(read(&toml::to_string(&mf).unwrap()).unwrap(), mf);
        assert_eq!(read(&toml::to_string(&tyre()).unwrap()).unwrap(), tyre());
        assert!(!toml::to_string(&tyre()).unwrap().contains("model"), "the linear tyre writes today's table");
        for (text, says) in [
            ("b = 10.0\nc = 1.9\ne = 0.97", "missing field `mu`"),
            (
                "b = 10.0\nc = 1.9\ne = 0.97\nmu = 1.0\npdy1 = 1.0",
                "`pdy1` is a field of model = \"magic-formula\"",
            ),
            ("model = \"magic-formula\"\nfz0 = 4000.0", "missing field `pcy1`"),
            ("preset = \"pac2002-sample\"\nmu = 0.8", "`mu` is a field of model = \"linear-load\""),
            ("preset = \"nope\"", "unknown tyre preset `nope`"),
            ("model = \"brush\"", "unknown tyre model `brush`"),
            ("b = 10.0\nc = 1.9\ne = 0.97\nmu = 1.0\nbogus = 1", "bogus"),
        ] {
            let err = read(text).unwrap_err();
            assert!(err.contains(says), "{text}: {err}");
        }
    }
}
