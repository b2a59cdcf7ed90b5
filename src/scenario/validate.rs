//! Every check a scenario must pass, each failure with the field path of what is wrong.

use super::*;

/// Warnings about physics a scenario leaves to defaults that may not be what it means (printed by
/// `check` and `run`; the run goes on): the contact path of a softened bed without the stiffness
/// correction, or a softened material whose real modulus is unknown.
pub fn physics_warnings(s: &Scenario) -> Vec<String> {
    use thermobed_systems::heat::conduction::StiffnessCorrection;
    let mut out = Vec::new();
    let Some(h) = &s.heat else { return out };
    let Some(cc) = &h.contact_conduction else { return out };
    for (k, m) in s.materials.iter().enumerate() {
        match m.real_modulus() {
            Some((e_real, from))
                if m.youngs_modulus < e_real && cc.stiffness_correction == StiffnessCorrection::None =>
            {
                out.push(format!(
                    "materials[{k}] \"{}\": heat.contact_conduction.stiffness_correction is None, so the contact path follows the softened stiffness (E = {:.3e} Pa, real {:.3e} Pa from {from}): contact radii about {:.2}x too wide; the default `Static` corrects them",
                    m.name,
                    m.youngs_modulus,
                    e_real,
                    (e_real / m.youngs_modulus).powf(1.0 / 3.0)
                ));
            }
            None if m.youngs_modulus < 1e9 && cc.stiffness_correction != StiffnessCorrection::None => {
                out.push(format!(
                    "materials[{k}] \"{}\": E = {:.3e} Pa looks softened, but its real Young's modulus is unknown (not a library solid, no `real_youngs_modulus`): the contact path follows the simulated E",
                    m.name, m.youngs_modulus
                ));
            }
            _ => {}
        }
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Validation.

/// A failed check: the field path and what is wrong.
pub(super) struct Invalid {
    pub(super) field: String,
    pub(super) msg: String,
}

pub(super) type Checked = Result<(), Invalid>;

pub(super) fn check(ok: bool, field: &str, msg: impl std::fmt::Display) -> Checked {
    if ok {
        Ok(())
    } else {
        Err(Invalid { field: field.to_string(), msg: msg.to_string() })
    }
}

pub(super) fn positive(v: f64, field: &str) -> Checked {
    check(v.is_finite() && v > 0.0, field, format_args!("must be a positive number, got {v}"))
}

pub(super) fn non_negative(v: f64, field: &str) -> Checked {
    check(v.is_finite() && v >= 0.0, field, format_args!("must be zero or positive, got {v}"))
}

pub(super) const AXES: [&str; 3] = ["x", "y", "z"];

/// Densest packing of equal spheres, π/√18: no region holds spheres of a larger total volume.
/// Largest ratio of the longest to the shortest semi-axis accepted.
pub const MAX_ASPECT: f64 = 10.0;

pub(super) const DENSEST_PACKING: f64 = 0.740_48;

/// Check values that the RON types cannot: ranges, names, consistency. Errors read
/// `field.path: what is wrong`.
pub fn validate(s: &Scenario) -> Result<(), String> {
    validate_fields(s).map_err(|e| format!("{}: {}", e.field, e.msg))
}

pub(super) fn validate_fields(s: &Scenario) -> Checked {
    validate_setup(s)?;
    validate_particles(s)?;
    validate_phases(s)?;
    if let Some(r) = &s.reference {
        validate_reference(s, r)?;
    }
    check(s.output.observe_every > 0, "output.observe_every", "must be at least 1")?;
    check(s.output.record_every > 0, "output.record_every", "must be at least 1")?;
    if let Some(h) = &s.heat {
        validate_heat(s, h)?;
    }
    Ok(())
}

/// `name` must be one of the scenario's materials (an error at `field` lists them).
fn known_material(s: &Scenario, name: &str, field: &str) -> Checked {
    let names: Vec<&str> = s.materials.iter().map(|m| m.name.as_str()).collect();
    let defined = names.iter().map(|n| format!("{n:?}")).collect::<Vec<_>>().join(", ");
    check(
        names.contains(&name),
        field,
        format_args!(
            "unknown material {name:?}; the materials defined in `materials` are {defined}{}",
            did_you_mean(name, &names)
        ),
    )
}

/// The name, the box, gravity, the materials, the contact model, the time step, the neighbour list.
fn validate_setup(s: &Scenario) -> Checked {
    check(!s.name.trim().is_empty(), "name", "must not be empty (it names the output folder)")?;
    check(
        !s.name.contains(['/', '\\']) && s.name != "." && s.name != "..",
        "name",
        format_args!(
            "{:?} cannot name the output folder: it must not contain path separators or be `.` or `..`",
            s.name
        ),
    )?;
    for (k, v) in s.domain.size.iter().enumerate() {
        positive(*v, &format!("domain.size[{k}]"))?;
    }
    for (k, g) in s.gravity.iter().enumerate() {
        check(g.is_finite(), &format!("gravity[{k}]"), format_args!("must be a finite number, got {g}"))?;
    }
    check(!s.materials.is_empty(), "materials", "at least one material is needed")?;
    for (k, m) in s.materials.iter().enumerate() {
        let f = format!("materials[{k}]");
        check(!m.name.is_empty(), &format!("{f}.name"), "must not be empty")?;
        check(
            !s.materials[..k].iter().any(|o| o.name == m.name),
            &format!("{f}.name"),
            format_args!("material {:?} is defined twice; material names must be unique", m.name),
        )?;
        positive(m.density, &format!("{f}.density"))?;
        positive(m.youngs_modulus, &format!("{f}.youngs_modulus"))?;
        check(
            m.poisson_ratio.is_finite() && (0.0..0.5).contains(&m.poisson_ratio),
            &format!("{f}.poisson_ratio"),
            format_args!("must be in [0, 0.5), got {}", m.poisson_ratio),
        )?;
    }
    if let Some(w) = &s.wall_material {
        known_material(s, w, "wall_material")?;
    }
    match s.contact.damping {
        Damping::Restitution(e) => check(
            e.is_finite() && e > 0.0 && e <= 1.0,
            "contact.damping.Restitution",
            format_args!(
                "the coefficient of restitution must be in (0, 1] (1 is a perfectly elastic contact), got {e}"
            ),
        )?,
        Damping::Coefficient(c) => non_negative(c, "contact.damping.Coefficient")?,
    }
    non_negative(s.contact.tangential_damping_ratio, "contact.tangential_damping_ratio")?;
    non_negative(s.contact.friction, "contact.friction")?;
    non_negative(s.contact.rolling_friction, "contact.rolling_friction")?;
    if let Some(v) = &s.contact.van_der_waals {
        positive(v.hamaker, "contact.van_der_waals.hamaker")?;
        positive(v.min_gap, "contact.van_der_waals.min_gap")?;
        check(
            v.cutoff.is_finite() && v.cutoff > v.min_gap,
            "contact.van_der_waals.cutoff",
            format_args!("must be larger than min_gap ({}), got {}", v.min_gap, v.cutoff),
        )?;
    }
    match s.time_step {
        TimeStepSpec::Auto { fraction } => check(
            fraction.is_finite() && fraction > 0.0 && fraction <= 1.0,
            "time_step.Auto.fraction",
            format_args!("the fraction of the Rayleigh time must be in (0, 1], got {fraction}"),
        )?,
        TimeStepSpec::Fixed(dt) => positive(dt, "time_step.Fixed")?,
    }
    check(
        s.contact.r_eff_cap.is_finite() && s.contact.r_eff_cap >= 1.0,
        "contact.r_eff_cap",
        format_args!("must be at least 1 (a multiple of the equivalent-sphere radius), got {}", s.contact.r_eff_cap),
    )?;
    check(
        (0.0..=1e-4).contains(&s.contact.normal_tolerance),
        "contact.normal_tolerance",
        format_args!("must be in [0, 1e-4] rad, got {}", s.contact.normal_tolerance),
    )?;
    positive(s.neighbor.skin, "neighbor.skin")?;
    positive(s.neighbor.min_skin, "neighbor.min_skin")?;
    non_negative(s.neighbor.record_gap, "neighbor.record_gap")?;
    Ok(())
}

/// Each particle set: its material, shape, count or target, temperature.
fn validate_particles(s: &Scenario) -> Checked {
    for (k, p) in s.particles.iter().enumerate() {
        let f = format!("particles[{k}]");
        known_material(s, &p.material, &format!("{f}.material"))?;
        match p.shape {
            ShapeSpec::Sphere { radius } => positive(radius, &format!("{f}.shape.Sphere.radius"))?,
            ShapeSpec::Ellipsoid { semi_axes } => {
                for (a, v) in semi_axes.iter().enumerate() {
                    positive(*v, &format!("{f}.shape.Ellipsoid.semi_axes[{a}]"))?;
                }
                let (lo, hi) = (
                    semi_axes.iter().copied().fold(f64::INFINITY, f64::min),
                    semi_axes.iter().copied().fold(0.0, f64::max),
                );
                check(
                    hi / lo <= MAX_ASPECT,
                    &format!("{f}.shape.Ellipsoid.semi_axes"),
                    format_args!(
                        "the longest semi-axis is {:.3}× the shortest; at most {MAX_ASPECT} is supported",
                        hi / lo
                    ),
                )?;
            }
            ShapeSpec::Superellipsoid { semi_axes, exponent } => {
                for (a, v) in semi_axes.iter().enumerate() {
                    positive(*v, &format!("{f}.shape.Superellipsoid.semi_axes[{a}]"))?;
                }
                let (lo, hi) = (
                    semi_axes.iter().copied().fold(f64::INFINITY, f64::min),
                    semi_axes.iter().copied().fold(0.0, f64::max),
                );
                check(
                    hi / lo <= MAX_ASPECT,
                    &format!("{f}.shape.Superellipsoid.semi_axes"),
                    format_args!(
                        "the longest semi-axis is {:.3}× the shortest; at most {MAX_ASPECT} is supported",
                        hi / lo
                    ),
                )?;
                let max = thermobed_systems::geometry::superellipsoid::MAX_EXPONENT;
                check(
                    (2.0..=max).contains(&exponent),
                    &format!("{f}.shape.Superellipsoid.exponent"),
                    format_args!(
                        "must be between 2 (an ellipsoid) and {max} (boxier shapes have face contacts that the \
                         contact solve does not yet resolve), got {exponent}"
                    ),
                )?;
            }
            ShapeSpec::Spheroid { diameter, aspect_ratio } => {
                positive(diameter, &format!("{f}.shape.Spheroid.diameter"))?;
                positive(aspect_ratio, &format!("{f}.shape.Spheroid.aspect_ratio"))?;
                check(
                    (1.0 / MAX_ASPECT..=MAX_ASPECT).contains(&aspect_ratio),
                    &format!("{f}.shape.Spheroid.aspect_ratio"),
                    format_args!("must be between {} and {MAX_ASPECT}, got {aspect_ratio}", 1.0 / MAX_ASPECT),
                )?;
            }
        }
        match &p.size {
            SizeDistribution::Mono => {}
            SizeDistribution::Discrete(v) => check(
                !v.is_empty()
                    && v.iter().all(|x| x.0.is_finite() && x.0 > 0.0 && x.1.is_finite() && x.1 >= 0.0)
                    && v.iter().any(|x| x.1 > 0.0),
                &format!("{f}.size.Discrete"),
                "needs (factor, weight) pairs with factors > 0, weights ≥ 0 and at least one weight > 0",
            )?,
            SizeDistribution::Normal { std } => check(
                std.is_finite() && (0.0..=0.3).contains(std),
                &format!("{f}.size.Normal.std"),
                format_args!("the relative standard deviation must be in [0, 0.3], got {std}"),
            )?,
            SizeDistribution::LogNormal { sigma } => check(
                sigma.is_finite() && (0.0..=0.5).contains(sigma),
                &format!("{f}.size.LogNormal.sigma"),
                format_args!("sigma must be in [0, 0.5], got {sigma}"),
            )?,
        }
        if let OrientationSpec::Quaternion(q) = p.orientation {
            let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
            check(
                q.iter().all(|v| v.is_finite()) && (norm - 1.0).abs() < 1e-6,
                &format!("{f}.orientation.Quaternion"),
                format_args!("must be a unit quaternion (w, x, y, z), got one of norm {norm}"),
            )?;
        }
        positive(p.temperature, &format!("{f}.temperature"))?;
    }
    Ok(())
}

/// The phases, in order: each one's fields, and what it needs from the phases before it.
fn validate_phases(s: &Scenario) -> Checked {
    check(!s.phases.is_empty(), "phases", "at least one phase is needed, e.g. `[Pack(settle: (max_steps: 50000))]`")?;
    let mut has_bed = false;
    for (k, ph) in s.phases.iter().enumerate() {
        let f = format!("phases[{k}]");
        match ph {
            Phase::Pack { region, velocity, settle } => {
                check(!has_bed, &f, "Pack: the bed already exists (only one Pack or Import per scenario)")?;
                let total: usize = s.particles.iter().fold(0usize, |a, p| a.saturating_add(p.count));
                check(
                    total > 0,
                    &format!("{f}.Pack"),
                    format_args!(
                        "there are no particles to insert: `particles` is empty or every count is 0; \
                         add a particle set such as `(material: \"{}\", shape: Sphere(radius: 0.001), count: 100)`",
                        s.materials[0].name
                    ),
                )?;
                let whole = Region { min: [0.0; 3], max: s.domain.size };
                if let Some(r) = region {
                    let rf = format!("{f}.Pack.region");
                    for a in 0..3 {
                        check(
                            r.min[a].is_finite() && r.max[a].is_finite() && r.min[a] < r.max[a],
                            &format!("{rf}.min[{a}]"),
                            format_args!("min[{a}] ({}) must be below max[{a}] ({})", r.min[a], r.max[a]),
                        )?;
                    }
                    for a in 0..3 {
                        let above_ok = a == 2 && !s.domain.lid;
                        let inside = |v: f64| v >= 0.0 && (v <= s.domain.size[a] || above_ok);
                        let span = if above_ok {
                            "from 0 up (there is no lid)".to_string()
                        } else {
                            format!("from 0 to {} m (domain.size[{a}])", s.domain.size[a])
                        };
                        for (end, v) in [("min", r.min[a]), ("max", r.max[a])] {
                            check(
                                inside(v),
                                &format!("{rf}.{end}[{a}]"),
                                format_args!(
                                    "{v} m is outside the box, which spans {span} along {}; the region must lie inside the box \
                                     (along z it may reach above the box only when there is no lid)",
                                    AXES[a]
                                ),
                            )?;
                        }
                    }
                }
                match region {
                    Some(r) => check_region_fits(s, r, &format!("{f}.Pack.region"), "region")?,
                    None => check_region_fits(s, &whole, "domain.size", "box")?,
                }
                check_periodic_range(s)?;
                for (a, v) in velocity.iter().enumerate() {
                    check(
                        v.is_finite(),
                        &format!("{f}.Pack.velocity[{a}]"),
                        format_args!("must be a finite number, got {v}"),
                    )?;
                }
                check(settle.max_steps > 0, &format!("{f}.Pack.settle.max_steps"), "must be at least 1")?;
                check(settle.check_every > 0, &format!("{f}.Pack.settle.check_every"), "must be at least 1")?;
                positive(settle.kinetic_energy_ratio, &format!("{f}.Pack.settle.kinetic_energy_ratio"))?;
                has_bed = true;
            }
            Phase::Import { file, material, temperature } => {
                check(!has_bed, &f, "Import: the bed already exists (only one Pack or Import per scenario)")?;
                check(!file.as_os_str().is_empty(), &format!("{f}.Import.file"), "must name a packing file")?;
                known_material(s, material, &format!("{f}.Import.material"))?;
                positive(*temperature, &format!("{f}.Import.temperature"))?;
                has_bed = true;
            }
            Phase::Run { .. } => {
                check(has_bed, &f, "Run needs a bed: put a Pack or Import phase before it")?;
            }
            Phase::Freeze => check(has_bed, &f, "Freeze needs a bed: put a Pack or Import phase before it")?,
            Phase::Coupled { steps } => {
                check(has_bed, &f, "Coupled needs a bed: put a Pack or Import phase before it")?;
                check(
                    s.heat.is_some(),
                    &f,
                    "Coupled needs heat-transfer settings: add `heat: Some((gas: \"air\"))` to the scenario",
                )?;
                check(*steps > 0, &format!("{f}.Coupled.steps"), "must be at least 1")?;
            }
            Phase::Thermal { hot, cold, layers, method, heat, label, .. } => {
                check(has_bed, &f, "Thermal needs a bed: put a Pack or Import phase before it")?;
                if let Some(h) = heat {
                    let name_ok = label
                        .as_deref()
                        .is_some_and(|l| !l.is_empty() && l.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'));
                    check(
                        name_ok,
                        &format!("{f}.Thermal.label"),
                        "a Thermal phase with its own `heat` needs a `label` of letters, digits and _ (its results are `variants.<label>_*`)",
                    )?;
                    let others = s.phases[..k]
                        .iter()
                        .filter(|p| matches!(p, Phase::Thermal { label: l, heat: Some(_), .. } if l == label));
                    check(
                        others.count() == 0,
                        &format!("{f}.Thermal.label"),
                        format_args!(
                            "the label {:?} is used by an earlier Thermal phase",
                            label.as_deref().unwrap_or("")
                        ),
                    )?;
                    let mut v = s.clone();
                    v.heat = Some(h.clone());
                    validate_heat(&v, h).map_err(|e| Invalid {
                        // A field of the variant's heat settings is located in the phase; any
                        // other (a material the variant's paths need) where it is.
                        field: match e.field.strip_prefix("heat") {
                            Some(rest) if rest.is_empty() || rest.starts_with('.') => format!("{f}.Thermal.heat{rest}"),
                            _ => e.field,
                        },
                        msg: e.msg,
                    })?;
                } else {
                    check(
                        label.is_none(),
                        &format!("{f}.Thermal.label"),
                        "a label names a variant: give `heat` with it",
                    )?;
                }
                check(
                    s.heat.is_some(),
                    &f,
                    "Thermal needs heat-transfer settings: add `heat: Some((gas: \"air\"))` to the scenario",
                )?;
                positive(*hot, &format!("{f}.Thermal.hot"))?;
                positive(*cold, &format!("{f}.Thermal.cold"))?;
                check(
                    hot > cold,
                    &format!("{f}.Thermal.hot"),
                    format_args!("the hot layer ({hot} K) must be hotter than the cold one ({cold} K)"),
                )?;
                check(
                    layers.is_finite() && *layers > 0.0 && *layers <= 20.0,
                    &format!("{f}.Thermal.layers"),
                    format_args!("layer thickness in equivalent diameters must be in (0, 20], got {layers}"),
                )?;
                if let ThermalMethod::Transient { steps, fraction, tolerance } = method {
                    check(*steps > 0, &format!("{f}.Thermal.method.Transient.steps"), "must be at least 1")?;
                    check(
                        fraction.is_finite() && *fraction > 0.0 && *fraction <= 1.0,
                        &format!("{f}.Thermal.method.Transient.fraction"),
                        format_args!("the fraction of the stability bound must be in (0, 1], got {fraction}"),
                    )?;
                    check(
                        tolerance.is_finite() && *tolerance >= 0.0,
                        &format!("{f}.Thermal.method.Transient.tolerance"),
                        format_args!("must be ≥ 0, got {tolerance}"),
                    )?;
                }
            }
            Phase::Export { file } => {
                check(has_bed, &f, "Export needs a bed: put a Pack or Import phase before it")?;
                check(
                    file.file_name().is_some() && !file.as_os_str().to_string_lossy().ends_with(['/', '\\']),
                    &format!("{f}.Export.file"),
                    format_args!("must name a file, got {:?}", file.display().to_string()),
                )?;
                // A relative name is written into the output folder, beside the run's own files.
                let name = file.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
                let own =
                    RUN_OUTPUTS.contains(&name.as_str()) || (name.starts_with("profile_") && name.ends_with(".csv"));
                check(
                    file.is_absolute() || file.components().count() > 1 || !own,
                    &format!("{f}.Export.file"),
                    format_args!(
                        "`{name}` is one of the run's own outputs ({}, profile_<label>.csv); give the packing another name, e.g. \"packing.txt\"",
                        RUN_OUTPUTS.join(", ")
                    ),
                )?;
            }
        }
    }
    Ok(())
}

/// The files a run writes into its output folder.
pub const RUN_OUTPUTS: [&str; 6] =
    ["results.json", "results.json.tmp", "bed.rrd", "bed.rrd.partial", "profile.csv", "sweep.csv"];

pub(super) fn validate_reference(s: &Scenario, r: &ReferenceSpec) -> Checked {
    use thermobed_systems::heat::library;
    check(s.heat.is_some(), "reference", "reference data need `heat` settings")?;
    check(
        s.phases.iter().any(|p| matches!(p, Phase::Pack { .. } | Phase::Import { .. })),
        "reference",
        "reference data need a bed: a Pack or Import phase",
    )?;
    check(!r.rows.is_empty(), "reference.rows", "give at least one row")?;
    for (k, row) in r.rows.iter().enumerate() {
        let f = format!("reference.rows[{k}]");
        match row.measured {
            Measured::Conductivity(v) | Measured::RatioToGas(v) => positive(v, &format!("{f}.measured"))?,
            Measured::Zbs => check(
                row.kind == ReferenceKind::Model,
                &format!("{f}.kind"),
                "a row whose reference is the ZBS correlation is of kind `Model`",
            )?,
        }
        positive(row.temperature, &format!("{f}.temperature"))?;
        check(
            row.porosity > 0.0 && row.porosity < 1.0,
            &format!("{f}.porosity"),
            format_args!("must be in (0, 1), got {}", row.porosity),
        )?;
        if let Some(g) = &row.gas {
            check(
                library::gas(g).is_some(),
                &format!("{f}.gas"),
                format_args!("unknown gas \"{g}\"; the library has {}", alternatives(library::gas_names())),
            )?;
        }
        if let Some(p) = row.gas_pressure {
            positive(p, &format!("{f}.gas_pressure"))?;
        }
        if let Some(c) = row.conductivity {
            positive(c, &format!("{f}.conductivity"))?;
        }
    }
    Ok(())
}

/// A conductivity law [W/(m K)] against T [K]: positive values, a table by increasing T.
pub(super) fn check_conductivity_law(k: &thermobed_systems::heat::library::Conductivity, field: &str) -> Checked {
    use thermobed_systems::heat::library::Conductivity as C;
    match k {
        C::Constant(v) => positive(*v, &format!("{field}.Constant")),
        C::PowerLaw { k0, t0, exponent } => {
            positive(*k0, &format!("{field}.PowerLaw.k0"))?;
            positive(*t0, &format!("{field}.PowerLaw.t0"))?;
            check(
                exponent.is_finite(),
                &format!("{field}.PowerLaw.exponent"),
                format_args!("must be finite, got {exponent}"),
            )
        }
        C::Table(t) => {
            check(!t.is_empty(), &format!("{field}.Table"), "needs at least one (T [K], k [W/(m K)]) row")?;
            for (r, (a, b)) in t.iter().enumerate() {
                check(
                    a.is_finite() && *a > 0.0 && b.is_finite() && *b > 0.0,
                    &format!("{field}.Table[{r}]"),
                    format_args!("temperature and conductivity must be positive, got ({a}, {b})"),
                )?;
            }
            for (r, w) in t.windows(2).enumerate() {
                check(
                    w[0].0 < w[1].0,
                    &format!("{field}.Table[{}]", r + 1),
                    format_args!("the table must be increasing in temperature: {} K follows {} K", w[1].0, w[0].0),
                )?;
            }
            Ok(())
        }
    }
}

pub(super) fn validate_heat(s: &Scenario, h: &HeatSpec) -> Checked {
    use thermobed_systems::heat::library;
    use thermobed_systems::thermal::GasGapModel;
    let gases = library::gas_names();
    check(
        h.gas_conductivity.is_some() || library::gas(&h.gas).is_some(),
        "heat.gas",
        format_args!(
            "unknown gas \"{}\"{}; the library has {} (or give `gas_conductivity`)",
            h.gas,
            did_you_mean(&h.gas, gases),
            alternatives(gases)
        ),
    )?;
    if let Some(k) = &h.gas_conductivity {
        check_conductivity_law(k, "heat.gas_conductivity")?;
    }
    check(
        h.solver_tolerance.is_finite() && h.solver_tolerance > 0.0 && h.solver_tolerance <= 0.1,
        "heat.solver_tolerance",
        format_args!("the steady solve's relative tolerance must be in (0, 0.1], got {}", h.solver_tolerance),
    )?;
    check(
        h.gas_pressure.is_finite() && h.gas_pressure > 0.0,
        "heat.gas_pressure",
        format_args!("the gas pressure [Pa] must be positive (1e-3 Pa is a good vacuum), got {}", h.gas_pressure),
    )?;
    if let Some(a) = h.accommodation {
        check(
            a.is_finite() && a > 0.0 && a <= 1.0,
            "heat.accommodation",
            format_args!("the accommodation coefficient must be in (0, 1], got {a}"),
        )?;
    }
    if let Some(m) = &h.gas_molecule {
        positive(m.kinetic_diameter, "heat.gas_molecule.kinetic_diameter")?;
        check(
            m.kinetic_diameter < 1e-8,
            "heat.gas_molecule.kinetic_diameter",
            format_args!("a molecular diameter is of order 1e-10 m, got {} m", m.kinetic_diameter),
        )?;
        check(
            m.heat_capacity_ratio.is_finite()
                && m.heat_capacity_ratio > 1.0
                && m.heat_capacity_ratio <= 5.0 / 3.0 + 1e-9,
            "heat.gas_molecule.heat_capacity_ratio",
            format_args!("γ = c_p/c_v must be in (1, 5/3], got {}", m.heat_capacity_ratio),
        )?;
        positive(m.prandtl, "heat.gas_molecule.prandtl")?;
        check(
            m.accommodation.is_finite() && m.accommodation > 0.0 && m.accommodation <= 1.0,
            "heat.gas_molecule.accommodation",
            format_args!("the accommodation coefficient must be in (0, 1], got {}", m.accommodation),
        )?;
    }
    match &h.gas_gap {
        Some(GasGapModel::VoronoiCone { porosity, cutoff_gap, faces, tubes, .. }) => {
            if let thermobed_systems::thermal::Tubes::Prism { spreading, .. } = tubes {
                let ellipsoids = s.particles.iter().any(|p| !matches!(p.shape, ShapeSpec::Sphere { .. }));
                check(
                    !ellipsoids,
                    "heat.gas_gap.VoronoiCone.tubes",
                    "`Prism` is the sphere-pair form; this bed has ellipsoids: use `Cone`",
                )?;
                if let Some(c) = *spreading {
                    check(
                        c.is_finite() && c > 0.0,
                        "heat.gas_gap.VoronoiCone.tubes.Prism.spreading",
                        format_args!("the spreading constant must be positive (or None for plain tubes), got {c}"),
                    )?;
                }
            }
            if *faces == thermobed_systems::thermal::VoronoiFaces::Tessellation {
                let ellipsoids = s.particles.iter().any(|p| !matches!(p.shape, ShapeSpec::Sphere { .. }));
                check(
                    !ellipsoids,
                    "heat.gas_gap.VoronoiCone.faces",
                    "`Tessellation` takes the radical tessellation of spheres; this bed has ellipsoids: use `Mean`",
                )?;
            }
            if let Some(e) = *porosity {
                check(
                    e > 0.0 && e < 1.0,
                    "heat.gas_gap.VoronoiCone.porosity",
                    format_args!("must be in (0, 1), got {e}"),
                )?;
            }
            check(
                cutoff_gap.is_finite() && *cutoff_gap >= 0.0 && *cutoff_gap <= 2.0,
                "heat.gas_gap.VoronoiCone.cutoff_gap",
                format_args!("the cut-off gap in mean radii must be in [0, 2], got {cutoff_gap}"),
            )?;
        }
        Some(GasGapModel::FluidLens { shell_thickness, min_gap, .. }) => {
            check(
                shell_thickness.is_finite() && *shell_thickness > 0.0 && *shell_thickness <= 2.0,
                "heat.gas_gap.FluidLens.shell_thickness",
                format_args!("the shell thickness in radii must be in (0, 2], got {shell_thickness}"),
            )?;
            positive(*min_gap, "heat.gas_gap.FluidLens.min_gap")?;
        }
        None => {}
    }
    if let Some(r) = &h.radiation {
        check(
            r.neighbourhood.is_finite() && r.neighbourhood >= 1.0 && r.neighbourhood <= 5.0,
            "heat.radiation.neighbourhood",
            format_args!("the neighbourhood radius in diameters must be in [1, 5], got {}", r.neighbourhood),
        )?;
    }
    for (k, m) in s.materials.iter().enumerate() {
        let f = format!("materials[{k}]");
        let lib = m.library_solid();
        if let Some(l) = &m.library {
            check(
                lib.is_some(),
                &format!("{f}.library"),
                format_args!(
                    "unknown library solid \"{l}\"{}; the library has {}",
                    did_you_mean(l, library::solid_names()),
                    alternatives(library::solid_names())
                ),
            )?;
        }
        let need = |v: Option<f64>, field: &str, what: &str| -> Checked {
            check(
                v.is_some() || lib.is_some(),
                &format!("{f}.{field}"),
                format_args!(
                    "heat transfer needs the {what} of material \"{}\": give `{field}` or name a library solid with `library` ({})",
                    m.name,
                    alternatives(library::solid_names())
                ),
            )
        };
        check(
            !(m.conductivity.is_some() && m.conductivity_law.is_some()),
            &format!("{f}.conductivity_law"),
            "give either `conductivity` (constant) or `conductivity_law`, not both",
        )?;
        if let Some(law) = &m.conductivity_law {
            check_conductivity_law(law, &format!("{f}.conductivity_law"))?;
        }
        need(m.conductivity.or(m.conductivity_law.as_ref().map(|_| 1.0)), "conductivity", "conductivity [W/(m K)]")?;
        need(m.heat_capacity, "heat_capacity", "heat capacity [J/(kg K)]")?;
        if h.radiation.is_some() {
            need(m.emissivity, "emissivity", "emissivity")?;
        }
        for (v, field) in [
            (m.conductivity, "conductivity"),
            (m.heat_capacity, "heat_capacity"),
            (m.real_youngs_modulus, "real_youngs_modulus"),
        ] {
            if let Some(v) = v {
                positive(v, &format!("{f}.{field}"))?;
            }
        }
        if let Some(e) = m.emissivity {
            check(e > 0.0 && e <= 1.0, &format!("{f}.emissivity"), format_args!("must be in (0, 1], got {e}"))?;
        }
    }
    Ok(())
}

/// The Pack region must hold every particle (`packing::insert_random` insets the region by the
/// radius except along a periodic axis the region spans completely) and cannot hold more solid
/// volume than the densest packing.
pub(super) fn check_region_fits(s: &Scenario, r: &Region, field: &str, noun: &str) -> Checked {
    let full = |a: usize| {
        let periodic = [s.domain.periodic.0, s.domain.periodic.1];
        a < 2 && periodic[a] && r.max[a] - r.min[a] >= s.domain.size[a] * (1.0 - 1e-12)
    };
    let mut solid = 0.0;
    for (k, p) in s.particles.iter().enumerate().filter(|(_, p)| p.count > 0) {
        let radius = p.shape.bounding_radius() * p.size.max_factor();
        for a in 0..3 {
            let inset = if full(a) { 0.0 } else { radius };
            check(
                !(r.min[a] + inset > r.max[a] - inset),
                field,
                format_args!(
                    "the particles of particles[{k}] (diameter {} m) do not fit: the {noun} is {} m long along {}",
                    num(2.0 * radius),
                    num(r.max[a] - r.min[a]),
                    AXES[a]
                ),
            )?;
        }
        solid += p.count as f64 * p.shape.volume() * p.size.mean_volume_factor();
    }
    let volume = (r.max[0] - r.min[0]) * (r.max[1] - r.min[1]) * (r.max[2] - r.min[2]);
    // Mixtures of sizes can pack denser than equal spheres; for them only the volume itself bounds.
    let mut radii = s.particles.iter().filter(|p| p.count > 0).map(|p| (p.shape.semi_axes(), p.size.clone()));
    let first = radii.next();
    let equal =
        first.as_ref().is_some_and(|f| f.1 == SizeDistribution::Mono) && radii.all(|r| Some(&r) == first.as_ref());
    let spheres = s.particles.iter().all(|p| matches!(p.shape, ShapeSpec::Sphere { .. }));
    let quadrics = s.particles.iter().all(|p| !matches!(p.shape, ShapeSpec::Superellipsoid { .. }));
    let (bound, limit) = if equal && spheres {
        (DENSEST_PACKING, "no packing of equal spheres fills more than 74%")
    } else if equal && quadrics {
        (0.7707, "no packing of equal ellipsoids is known to fill more than 77% (Donev et al. 2004)")
    } else {
        (1.0, "that is more than all of it")
    };
    check(
        solid <= bound * volume,
        field,
        format_args!(
            "the particles cannot fit: their total volume {} m³ is {:.0}% of the {noun}'s {} m³, \
             and {limit} (random insertion stops near 35%); enlarge the {noun} or reduce the counts",
            num(solid),
            100.0 * solid / volume,
            num(volume)
        ),
    )
}

/// Along a periodic axis the box must be at least twice the pair range (minimum image); the same
/// bound `Simulation::set_time_step` applies once the particles exist.
pub(super) fn check_periodic_range(s: &Scenario) -> Checked {
    let sets = || {
        s.particles.iter().filter(|p| p.count > 0).map(|p| {
            (p.shape.bounding_radius() * p.size.max_factor(), p.shape.equivalent_diameter() * p.size.min_factor())
        })
    };
    let rmax = sets().map(|r| r.0).fold(0.0, f64::max);
    let dmin = sets().map(|r| r.1).fold(f64::INFINITY, f64::min);
    if !dmin.is_finite() {
        return Ok(());
    }
    let near_gap = s.neighbor.record_gap.max(s.contact.van_der_waals.map(|v| v.cutoff).unwrap_or(0.0));
    let skin = s.neighbor.skin * dmin;
    let range = 2.0 * rmax + near_gap + skin;
    for (a, periodic) in [s.domain.periodic.0, s.domain.periodic.1].into_iter().enumerate() {
        check(
            !(periodic && s.domain.size[a] < 2.0 * range),
            &format!("domain.size[{a}]"),
            format_args!(
                "the box is periodic along {x}, so its length must be at least twice the pair range: \
                 2 × ({} m largest diameter + {} m near gap + {} m neighbour skin) = {} m, \
                 got {} m; enlarge the box or make {x} non-periodic (`periodic` in `domain`)",
                num(2.0 * rmax),
                num(near_gap),
                num(skin),
                num(2.0 * range),
                s.domain.size[a],
                x = AXES[a],
            ),
        )?;
    }
    Ok(())
}

/// A computed number for a message: 4 significant digits, plain between 1e-3 and 1e6.
pub(super) fn num(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let r: f64 = format!("{v:.3e}").parse().unwrap_or(v);
    if (1e-3..1e6).contains(&r.abs()) {
        format!("{r}")
    } else {
        format!("{r:e}")
    }
}

/// ` (did you mean "x"?)` for the closest of `options` to `word`, if close.
pub(super) fn did_you_mean(word: &str, options: &[&str]) -> String {
    if options.len() < 2 {
        return String::new();
    }
    let best = options.iter().map(|o| (edit_distance(word, o), *o)).min();
    match best {
        Some((d, o)) if d > 0 && d <= (word.chars().count() / 3).max(1) => format!(" (did you mean {o:?}?)"),
        _ => String::new(),
    }
}

pub(crate) fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for j in 0..b.len() {
            let cur = row[j + 1];
            row[j + 1] = (prev + (ca != b[j]) as usize).min(row[j] + 1).min(cur + 1);
            prev = cur;
        }
    }
    row[b.len()]
}
