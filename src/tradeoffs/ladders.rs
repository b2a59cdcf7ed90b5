//! The ladders of settings, one per knob: what each setting changes in the scenario, the text to
//! paste, and which setting is the reference.

use super::*;

/// One setting of a knob: a label, the text to paste, whether it is the reference, and the change.
pub(super) struct Setting {
    pub(super) label: String,
    pub(super) paste: String,
    pub(super) reference: bool,
    pub(super) apply: Box<dyn Fn(&mut Scenario)>,
    /// Estimated cost of a pour with it, relative to the scenario's pour.
    pub(super) cost: f64,
    /// The setting is the scenario's own (a pour knob then reuses the reference pour).
    pub(super) is_scenario: bool,
}

pub(super) fn setting(
    label: impl Into<String>,
    paste: impl Into<String>,
    reference: bool,
    apply: impl Fn(&mut Scenario) + 'static,
) -> Setting {
    Setting {
        label: label.into(),
        paste: paste.into(),
        reference,
        apply: Box::new(apply),
        cost: 1.0,
        is_scenario: false,
    }
}

/// The thermal phase the knobs measure: the scenario's first `Thermal` without its own heat
/// settings.
#[derive(Clone)]
pub(super) struct ThermalSpec {
    pub(super) hot: f64,
    pub(super) cold: f64,
    pub(super) layers: f64,
    pub(super) method: ThermalMethod,
}

pub(super) fn thermal_spec(s: &Scenario) -> Option<ThermalSpec> {
    s.phases.iter().find_map(|p| match p {
        Phase::Thermal { hot, cold, layers, method, heat: None, .. } => {
            Some(ThermalSpec { hot: *hot, cold: *cold, layers: *layers, method: method.clone() })
        }
        _ => None,
    })
}

pub(super) fn has_pack(s: &Scenario) -> bool {
    s.phases.iter().any(|p| matches!(p, Phase::Pack { .. }))
}

pub(super) fn has_ellipsoids(s: &Scenario) -> bool {
    s.particles.iter().any(|p| !matches!(p.shape, ShapeSpec::Sphere { .. }))
}

pub(super) fn heat(s: &mut Scenario) -> &mut HeatSpec {
    s.heat.as_mut().expect("checked: the scenario has heat")
}

/// The scenario text of a gas-gap model.
pub(super) fn gas_gap_paste(m: &GasGapModel) -> String {
    format!("heat.gas_gap: Some({})", ron::to_string(m).unwrap_or_default())
}

/// The label of the `paths` row that leaves out `path`.
pub(super) fn without_label(path: &str) -> String {
    format!("without {}", path.replace('_', " "))
}

/// The ladder of a thermal knob (empty: it does not apply). `paths`: the scene's heat models that
/// carry heat between particles, as (model name, path name).
pub(super) fn thermal_ladder(knob: &str, s: &Scenario, paths: &[(String, &'static str)]) -> Vec<Setting> {
    let h = s.heat.as_ref().expect("checked");
    let spheres = !has_ellipsoids(s);
    match knob {
        "gas_gap_model" => {
            let Some(base) = h.gas_gap else { return vec![] };
            let mut v = vec![setting(format!("{} (scenario)", base.name()), "", true, |_| {})];
            let mut add = |label: &str, text: &'static str| {
                let m: GasGapModel = ron::from_str(text).expect("valid");
                if m != base {
                    v.push(setting(label, gas_gap_paste(&m), false, move |s| heat(s).gas_gap = Some(m)));
                }
            };
            // `VoronoiCone()` takes the prism tubes on a bed of spheres, the cone on one with ellipsoids.
            add("VoronoiCone", "VoronoiCone()");
            if spheres {
                add("VoronoiCone, cone tubes", "VoronoiCone(tubes: Cone)");
            }
            add("FluidLens", "FluidLens()");
            v
        }
        "ellipsoid_method" => match h.gas_gap {
            Some(m) if !spheres => {
                let with = move |e: EllipsoidGasGap| match m {
                    GasGapModel::VoronoiCone { porosity, cutoff_gap, faces, tubes, .. } => {
                        GasGapModel::VoronoiCone { porosity, cutoff_gap, ellipsoids: e, faces, tubes }
                    }
                    GasGapModel::FluidLens { shell_thickness, min_gap, .. } => {
                        GasGapModel::FluidLens { shell_thickness, min_gap, ellipsoids: e }
                    }
                };
                vec![
                    setting("Surface", gas_gap_paste(&with(EllipsoidGasGap::Surface)), true, move |s| {
                        heat(s).gas_gap = Some(with(EllipsoidGasGap::Surface))
                    }),
                    setting(
                        "EquivalentSpheres",
                        gas_gap_paste(&with(EllipsoidGasGap::EquivalentSpheres)),
                        false,
                        move |s| heat(s).gas_gap = Some(with(EllipsoidGasGap::EquivalentSpheres)),
                    ),
                ]
            }
            _ => vec![],
        },
        "faces" => match h.gas_gap {
            Some(GasGapModel::VoronoiCone { porosity, ellipsoids, tubes, .. }) if spheres => {
                let with = move |faces: VoronoiFaces, cutoff_gap: f64| GasGapModel::VoronoiCone {
                    porosity,
                    cutoff_gap,
                    ellipsoids,
                    faces,
                    tubes,
                };
                let mut v = vec![setting(
                    "Tessellation",
                    gas_gap_paste(&with(VoronoiFaces::Tessellation, 1.0)),
                    true,
                    move |s| heat(s).gas_gap = Some(with(VoronoiFaces::Tessellation, 1.0)),
                )];
                for c in [0.4, 1.0, 2.0] {
                    v.push(setting(
                        format!("Mean, cut-off {c} radii"),
                        gas_gap_paste(&with(VoronoiFaces::Mean, c)),
                        false,
                        move |s| heat(s).gas_gap = Some(with(VoronoiFaces::Mean, c)),
                    ));
                }
                v
            }
            Some(GasGapModel::VoronoiCone { porosity, cutoff_gap: base, ellipsoids, tubes, .. }) => {
                // Beds with ellipsoids: mean faces; the cut-off is the knob. With no tessellation
                // to compare with, the scenario's cut-off is the reference.
                let with = move |cutoff_gap: f64| GasGapModel::VoronoiCone {
                    porosity,
                    cutoff_gap,
                    ellipsoids,
                    faces: VoronoiFaces::Mean,
                    tubes,
                };
                let mut c = vec![base];
                c.extend([0.4, 1.0, 2.0].iter().filter(|&&x| (x - base).abs() > 1e-12));
                c.iter()
                    .enumerate()
                    .map(|(k, &c)| {
                        setting(
                            format!("Mean, cut-off {c} radii{}", if k == 0 { " (scenario)" } else { "" }),
                            gas_gap_paste(&with(c)),
                            k == 0,
                            move |s| heat(s).gas_gap = Some(with(c)),
                        )
                    })
                    .collect()
            }
            _ => vec![],
        },
        // A parameter of the model (the local environment that sets T_local), not a resolution: a
        // wider neighbourhood exchanges across more particles, not more accurately. The scenario's
        // value is the reference; the ladder shows how much the ETC hinges on it.
        "radiation_neighbourhood" => match h.radiation {
            Some(r) => {
                let base = r.neighbourhood;
                let mut n = vec![base];
                n.extend([1.0, 1.5, 2.0].iter().filter(|&&x| (x - base).abs() > 1e-12));
                n.iter()
                    .enumerate()
                    .map(|(k, &n)| {
                        setting(
                            format!("{n} d{}", if k == 0 { " (scenario)" } else { "" }),
                            format!("heat.radiation: Some((neighbourhood: {n:?}))"),
                            k == 0,
                            move |s| {
                                heat(s).radiation =
                                    Some(thermobed_systems::thermal::Radiation { neighbourhood: n, ..r })
                            },
                        )
                    })
                    .collect()
            }
            None => vec![],
        },
        // The steady solve's stopping accuracy (a Transient method has its own, in `method`).
        "solver_tolerance" if matches!(thermal_spec(s).map(|t| t.method), Some(ThermalMethod::Steady)) => {
            let base = h.solver_tolerance;
            let mut v = vec![base];
            v.extend([1e-12, 1e-8, 1e-4].iter().filter(|&&x| (x / base - 1.0).abs() > 1e-9));
            v.sort_by(|a, b| a.total_cmp(b));
            v.iter()
                .map(|&t| {
                    setting(
                        format!("{t:.0e}{}", if t == base { " (scenario)" } else { "" }),
                        format!("heat.solver_tolerance: {t:e}"),
                        t == v[0],
                        move |s| heat(s).solver_tolerance = t,
                    )
                })
                .collect()
        }
        "radiation_solid_resistance" => match h.radiation {
            Some(r) => vec![
                setting("in series", "solid_resistance: true", true, move |s| {
                    heat(s).radiation = Some(thermobed_systems::thermal::Radiation { solid_resistance: true, ..r })
                }),
                setting("isothermal particles", "solid_resistance: false", false, move |s| {
                    heat(s).radiation = Some(thermobed_systems::thermal::Radiation { solid_resistance: false, ..r })
                }),
            ],
            None => vec![],
        },
        "paths" => {
            // Each heat path of the scene off in turn.
            let mut v = vec![setting("all paths", "", true, |_| {})];
            for (model, path) in paths {
                let model = model.clone();
                v.push(setting(without_label(path), HeatSpec::disable_text(&model), false, move |s| {
                    heat(s).disable(&model)
                }));
            }
            if v.len() > 2 {
                v
            } else {
                vec![]
            }
        }
        _ => vec![],
    }
}

/// A thermal phase setting that is not a scenario field of `heat` (method, layers): (label, paste,
/// reference, method, layers).
pub(super) fn phase_ladder(knob: &str, t: &ThermalSpec) -> Vec<(String, String, bool, ThermalMethod, f64)> {
    match knob {
        "method" => {
            let mut v = vec![(
                "Steady".to_string(),
                "Thermal(method: Steady)".to_string(),
                true,
                ThermalMethod::Steady,
                t.layers,
            )];
            for tol in [1e-3, 1e-4] {
                v.push((
                    format!("Transient, tolerance {tol:e}"),
                    format!("Thermal(method: Transient(steps: 2000000, tolerance: {tol:e}))"),
                    false,
                    ThermalMethod::Transient { steps: 2_000_000, fraction: 0.9, tolerance: tol },
                    t.layers,
                ));
            }
            v
        }
        "layers" => [t.layers, 1.0, 3.0]
            .iter()
            .enumerate()
            .filter(|(k, &l)| *k == 0 || (l - t.layers).abs() > 1e-12)
            .map(|(k, &l)| {
                (
                    format!("{l} diameters{}", if k == 0 { " (scenario)" } else { "" }),
                    format!("Thermal(layers: {l:?})"),
                    k == 0,
                    t.method.clone(),
                    l,
                )
            })
            .collect(),
        _ => vec![],
    }
}

/// The ladder of a pour knob (empty: it does not apply).
pub(super) fn pour_ladder(knob: &str, s: &Scenario) -> Vec<Setting> {
    if !has_pack(s) {
        return vec![];
    }
    match knob {
        "skin" => {
            let base = s.neighbor.skin;
            let mut v =
                vec![Setting { is_scenario: true, ..setting(format!("{base} d (scenario)"), "", true, |_| {}) }];
            for f in [0.1, 0.5] {
                if (f - base).abs() > 1e-12 {
                    v.push(setting(format!("{f} d"), format!("neighbor: (skin: {f:?})"), false, move |s| {
                        s.neighbor.skin = f;
                        s.neighbor.min_skin = s.neighbor.min_skin.min(f);
                    }));
                }
            }
            v
        }
        "time_step" => match s.time_step {
            TimeStepSpec::Auto { fraction } => {
                let mut fr: Vec<f64> = vec![0.1, fraction, 0.3];
                fr.sort_by(f64::total_cmp);
                fr.dedup_by(|a, b| (*a - *b).abs() < 1e-12);
                fr.iter()
                    .enumerate()
                    .map(|(k, &f)| {
                        let mut st = setting(
                            format!("fraction {f}"),
                            format!("time_step: Auto(fraction: {f:?})"),
                            k == 0,
                            move |s| {
                                s.time_step = TimeStepSpec::Auto { fraction: f };
                                scale_steps(s, (fraction / f).max(1.0));
                            },
                        );
                        st.cost = fraction / f;
                        st.is_scenario = (f - fraction).abs() < 1e-12;
                        st
                    })
                    .collect()
            }
            TimeStepSpec::Fixed(_) => vec![],
        },
        "settle" => {
            let base = s
                .phases
                .iter()
                .find_map(|p| if let Phase::Pack { settle, .. } = p { Some(settle.kinetic_energy_ratio) } else { None })
                .unwrap_or(1e-6);
            let mut r = vec![base * 0.1, base, base * 10.0];
            r.dedup();
            r.iter()
                .enumerate()
                .map(|(k, &x)| {
                    let mut st = setting(
                        format!("kinetic energy ratio {x:.1e}"),
                        format!("settle: (kinetic_energy_ratio: {x:.1e})"),
                        k == 0,
                        move |s| {
                            for p in &mut s.phases {
                                if let Phase::Pack { settle, .. } = p {
                                    settle.kinetic_energy_ratio = x;
                                }
                            }
                        },
                    );
                    st.cost = if k == 0 { 1.5 } else { 1.0 };
                    st.is_scenario = x == base;
                    st
                })
                .collect()
        }
        "normal_tolerance" if has_ellipsoids(s) => {
            let base = s.contact.normal_tolerance;
            let mut x: Vec<f64> = vec![0.0, base, 1e-4];
            x.dedup();
            x.iter()
                .enumerate()
                .map(|(k, &x)| {
                    let st = setting(
                        format!("{x:e} rad"),
                        format!("contact: (normal_tolerance: {x:e})"),
                        k == 0,
                        move |s| s.contact.normal_tolerance = x,
                    );
                    Setting { is_scenario: x == base, ..st }
                })
                .collect()
        }
        "stiffness" => {
            // Ladder: the scenario's E, ×10, ×100 (not above each material's real E); the contact
            // correction on, as by default. The stiffest run is the reference.
            let e0: Vec<f64> = s.materials.iter().map(|m| m.youngs_modulus).collect();
            let real: Vec<Option<f64>> = s.materials.iter().map(|m| m.real_modulus().map(|x| x.0)).collect();
            let mut v: Vec<Setting> = Vec::new();
            for f in [100.0, 10.0, 1.0] {
                let e: Vec<f64> =
                    e0.iter().zip(&real).map(|(&e, r)| (e * f).min(r.unwrap_or(f64::INFINITY)).max(e)).collect();
                if v.iter().any(|x| x.label == format!("{:.3e} Pa", e[0])) {
                    continue;
                }
                let e2 = e.clone();
                // The Rayleigh time step ∝ E^(−1/2): the pour needs √(E/E₀) times the steps.
                let steps = (e[0] / e0[0]).sqrt();
                let mut st =
                    setting(format!("{:.3e} Pa", e[0]), format!("youngs_modulus: {:e}", e[0]), false, move |s| {
                        for (m, &x) in s.materials.iter_mut().zip(&e2) {
                            m.youngs_modulus = x;
                        }
                        scale_steps(s, steps);
                    });
                st.cost = steps;
                st.is_scenario = e == e0;
                v.push(st);
            }
            if v.len() < 2 {
                return vec![];
            }
            v
        }
        "bed_size" => size_ladder(s, false),
        "lateral_size" => size_ladder(s, true),
        _ => vec![],
    }
}

/// Scale every pour's step limits by `f` (a setting that shortens the time step needs more steps
/// for the same settling).
pub(super) fn scale_steps(s: &mut Scenario, f: f64) {
    for p in &mut s.phases {
        if let Phase::Pack { settle, .. } = p {
            settle.max_steps = (settle.max_steps as f64 * f).ceil() as u64;
            settle.min_steps = (settle.min_steps as f64 * f).ceil() as u64;
        }
    }
}

/// Bed size: the particle count ×2 (reference), ×1, ×½ in a box scaled laterally to keep the bed's
/// height (`lateral`: false), or the box's lateral size ×1.5 (reference), ×1, ×0.75 with the count
/// scaled to keep the height (`lateral`: true; same thing seen as box width).
pub(super) fn size_ladder(s: &Scenario, lateral: bool) -> Vec<Setting> {
    if s.domain.periodic != (true, true) && lateral {
        return vec![];
    }
    let factors: &[f64] = if lateral { &[1.5, 1.0, 0.75] } else { &[2.0, 1.0, 0.5] };
    factors
        .iter()
        .enumerate()
        .map(|(k, &f)| {
            // f: count factor (bed_size) or width factor (lateral_size).
            let (count_f, width_f) = if lateral { (f * f, f) } else { (f, f.sqrt()) };
            let n: usize = s.particles.iter().map(|p| p.count).sum();
            let label = if lateral {
                format!("box ×{f} wide ({} particles)", (n as f64 * count_f).round())
            } else {
                format!("{} particles", (n as f64 * count_f).round())
            };
            let mut st = setting(label, format!("count ×{count_f}, domain x, y ×{width_f:.4}"), k == 0, move |s| {
                for p in &mut s.particles {
                    p.count = ((p.count as f64 * count_f).round() as usize).max(1);
                    p.target_height = None;
                }
                for a in 0..2 {
                    s.domain.size[a] *= width_f;
                }
                for ph in &mut s.phases {
                    if let Phase::Pack { region: Some(r), .. } = ph {
                        for a in 0..2 {
                            r.min[a] *= width_f;
                            r.max[a] *= width_f;
                        }
                    }
                }
            });
            st.cost = count_f;
            st.is_scenario = f == 1.0;
            st
        })
        .collect()
}
