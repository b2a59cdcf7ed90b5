//! Built-in material library: gases (thermal conductivity as a function of temperature) and
//! solids (density, conductivity, heat capacity, elastic constants, emissivity), all SI at about
//! 300 K unless stated. Names are lowercase: gases "air", "nitrogen", "helium"; solids "glass",
//! "alumina", "steel", "aluminium".
//!
//! Sources: F. P. Incropera, D. P. DeWitt et al., *Fundamentals of Heat and Mass Transfer*, 6th ed.
//! (Wiley 2007), Tables A.1 (metals), A.3 (non-metals), A.4 (gases at 1 atm), A.11 (emissivities);
//! VDI Heat Atlas, 2nd ed. (Springer 2010), D6.3 (packed beds, glass beads) and D2.2 (gases);
//! elastic constants from the ASM / manufacturers' handbook values quoted there.

use serde::{Deserialize, Serialize};

/// Thermal conductivity of a gas as a function of temperature.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum GasConductivity {
    /// Constant k [W/(m K)].
    Constant(f64),
    /// k = k0 (T/t0)^exponent: `k0` [W/(m K)] at `t0` [K], `exponent` dimensionless.
    PowerLaw { k0: f64, t0: f64, exponent: f64 },
    /// (T [K], k [W/(m K)]) pairs, T ascending; linear interpolation, held constant beyond the ends.
    Table(Vec<(f64, f64)>),
}

impl GasConductivity {
    /// Conductivity [W/(m K)] at temperature `t` [K].
    pub fn at(&self, t: f64) -> f64 {
        match self {
            GasConductivity::Constant(k) => *k,
            GasConductivity::PowerLaw { k0, t0, exponent } => k0 * (t / t0).powf(*exponent),
            GasConductivity::Table(tab) => {
                let Some(first) = tab.first() else { return 0.0 };
                if t <= first.0 {
                    return first.1;
                }
                for w in tab.windows(2) {
                    let ((t0, k0), (t1, k1)) = (w[0], w[1]);
                    if t <= t1 {
                        return k0 + (k1 - k0) * (t - t0) / (t1 - t0);
                    }
                }
                tab[tab.len() - 1].1
            }
        }
    }
}

/// A gas of the library.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Gas {
    /// Library name (lowercase).
    pub name: String,
    /// Thermal conductivity law.
    pub conductivity: GasConductivity,
}

/// A solid of the library.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Solid {
    /// Library name (lowercase).
    pub name: String,
    /// Density [kg/m³].
    pub density: f64,
    /// Thermal conductivity [W/(m K)].
    pub conductivity: f64,
    /// Specific heat capacity c_p [J/(kg K)].
    pub heat_capacity: f64,
    /// Young's modulus [Pa].
    pub youngs_modulus: f64,
    /// Poisson ratio (dimensionless).
    pub poisson_ratio: f64,
    /// Total hemispherical emissivity (dimensionless).
    pub emissivity: f64,
}

/// Air at 1 atm, Incropera Table A.4 (which follows the correlations of Kadoya, Matsunaga &
/// Nagashima, J. Phys. Chem. Ref. Data 14 (1985) 947), 250–1500 K [K, W/(m K)].
/// Note: the ZBS reference values of PHYSICS.md §5 were computed with the power law
/// 0.0261 (T/300)^0.8 instead (see `correlations` tests); at 700 K the two differ by 1.5 %.
const AIR: [(f64, f64); 18] = [
    (250.0, 0.0223),
    (300.0, 0.0263),
    (350.0, 0.0300),
    (400.0, 0.0338),
    (450.0, 0.0373),
    (500.0, 0.0407),
    (550.0, 0.0439),
    (600.0, 0.0469),
    (650.0, 0.0497),
    (700.0, 0.0524),
    (750.0, 0.0549),
    (800.0, 0.0573),
    (850.0, 0.0596),
    (900.0, 0.0620),
    (950.0, 0.0643),
    (1000.0, 0.0667),
    (1100.0, 0.0715),
    (1200.0, 0.0763),
];

/// Library gas names.
pub fn gas_names() -> &'static [&'static str] {
    &["air", "nitrogen", "helium"]
}

/// Library solid names.
pub fn solid_names() -> &'static [&'static str] {
    &["glass", "alumina", "steel", "aluminium"]
}

/// The library gas `name` (lowercase), or None.
pub fn gas(name: &str) -> Option<Gas> {
    let conductivity = match name {
        // Table above (Incropera A.4 / Kadoya et al. 1985).
        "air" => GasConductivity::Table(AIR.to_vec()),
        // Nitrogen: Incropera A.4, 25.9 mW/(m K) at 300 K; exponent 0.78 fitted to the table
        // (300–1000 K within 2 %).
        "nitrogen" => GasConductivity::PowerLaw { k0: 0.0259, t0: 300.0, exponent: 0.78 },
        // Helium: Incropera A.4, 152 mW/(m K) at 300 K; exponent 0.70 fitted to 300–1000 K
        // (within 2 %).
        "helium" => GasConductivity::PowerLaw { k0: 0.152, t0: 300.0, exponent: 0.70 },
        _ => return None,
    };
    Some(Gas { name: name.to_string(), conductivity })
}

/// The library solid `name` (lowercase), or None.
pub fn solid(name: &str) -> Option<Solid> {
    let s = |density, conductivity, heat_capacity, youngs_modulus, poisson_ratio, emissivity| Solid {
        name: name.to_string(),
        density,
        conductivity,
        heat_capacity,
        youngs_modulus,
        poisson_ratio,
        emissivity,
    };
    Some(match name {
        // Soda-lime glass (beads): ρ, c_p Incropera A.3 (plate glass, soda lime: 2500 kg/m³,
        // 750 J/(kg K)); k = 1.0 W/(m K), the bead value used by VDI Heat Atlas D6.3 and PHYSICS.md
        // §5 (Incropera's plate glass: 1.4); E = 70 GPa, ν = 0.22 (soda-lime glass, handbook);
        // ε = 0.9 (Incropera A.11, glass 0.90–0.95).
        "glass" => s(2500.0, 1.0, 750.0, 70e9, 0.22, 0.9),
        // Polycrystalline aluminium oxide: Incropera A.3 (3970 kg/m³, 36.0 W/(m K), 765 J/(kg K));
        // E = 370 GPa, ν = 0.22 (dense alumina, handbook); ε = 0.69 (Incropera A.11 at 600 K,
        // falling to ~0.4 at 1400 K).
        "alumina" => s(3970.0, 36.0, 765.0, 370e9, 0.22, 0.69),
        // AISI 304 stainless steel: Incropera A.1 (7900 kg/m³, 14.9 W/(m K), 477 J/(kg K));
        // E = 193 GPa, ν = 0.29 (ASM); ε = 0.3 (Incropera A.11, cleaned 304, 0.2–0.4).
        "steel" => s(7900.0, 14.9, 477.0, 193e9, 0.29, 0.3),
        // Pure aluminium: Incropera A.1 (2702 kg/m³, 237 W/(m K), 903 J/(kg K)); E = 70 GPa,
        // ν = 0.33 (ASM); ε = 0.1 (Incropera A.11: polished 0.04–0.06, oxidised surfaces ~0.1–0.2).
        "aluminium" => s(2702.0, 237.0, 903.0, 70e9, 0.33, 0.1),
        _ => return None,
    })
}
