//! Narrowphase: exact geometry of every candidate pair within the recorded range, and of every
//! particle near a wall. Writes [`ContactList`] and [`WallContactList`].
//!
//! Spheres take closed forms. A pair with an ellipsoid goes through three stages:
//! 1. bounding spheres farther apart than the recorded gap: dropped (exact for spheres);
//! 2. exact cheap reject: for any unit vector n the signed support distance
//!    g(n) = n·d − h_i(n) − h_j(n) is a lower bound of the true separation (the separation is the
//!    maximum of g over n), so g(n) ≥ recorded gap along last step's normal (or the centre line)
//!    proves the pair is out of range with two support evaluations and no iteration;
//! 3. the common-normal Newton solve of [`crate::geometry::ellipsoid`], warm-started from last step's
//!    normal if the pair was within the recorded gap then (else from the centre line, so that the
//!    result does not depend on how long the neighbour skin has kept the pair as a candidate), with
//!    its multi-start / Perram–Wertheim fallback (counted in [`NarrowphaseStats`]).
//!
//! Pairs of prolate spheroids with a warm normal take stage 2 and the first two evaluations of
//! stage 3 in batches ([`ProlateBatch`]: the bound, the stopping test at the warm normal, one
//! Newton step and the test there, the curvatures), giving the bits of the scalar path; a pair the
//! batch does not decide (a second Newton step, a shift, a certificate other than the midpoint)
//! is solved by the scalar path. The chunk's slots are taken in two passes for that: the skip, the
//! bounding spheres and the batch's inputs first, then the outcomes and contacts in slot order.
//!
//! **Hertz radius held per contact.** The effective radius R* of a touching pair is taken from the
//! curvatures when the contact forms and held (in [`SlotMemory`], or in the wall contact) while the
//! contact point stays within the contact diameter 2a = 2√(R* δ) of where it was taken, on both
//! surfaces; once the point has moved further (rolling, sliding: the patch now lies on surface it
//! did not cover) R* is taken again from the current curvatures. With R* following the contact point every step, F = (4/3) E* √R*(q) δ^{3/2} is not the
//! gradient of a potential and an undamped off-centre collision of ellipsoids gained 1.5e-3 of its
//! energy; held over the patch, the force depends on δ alone and the collision is elastic, while a
//! contact that rolls to a new part of the surface still gets the curvature there. Spheres (constant
//! R*) are unaffected.
//!
//! **Far-pair skip (exact).** In a bed with non-spherical particles each body carries a motion
//! bound τ, summed step by step since the last reset: |Δx| + 2|Δq_v| a_max (translation, plus the
//! chord 2 sin(θ/2) of the rotation times the largest semi-axis; a_max = 0 for a sphere), padded
//! upwards against round-off. The support distance h(n) = |D Rᵀ n| is a_max-Lipschitz in the
//! rotation and n·d is 1-Lipschitz in the translations, so a bound g(n) = n·d − h_i(n) − h_j(n)
//! that exceeded the recorded gap by a margin m stays above it along the same stored normal n (a
//! pair rejected along the centre line keeps that line as its stored normal, since a bound along
//! the moving centre line would prove nothing for later steps),
//! while τ_i + τ_j has grown by less than m; likewise the bounding-sphere distance. A slot proven
//! out of range that way (stage 1 or 2) stores the threshold τ_i + τ_j + m (less a round-off slack,
//! rounded down to f32) in [`SlotMemory::clear_until`], and later steps skip it outright while
//! τ_i + τ_j stays below: the skipped branch would have changed nothing (no contact, the same
//! stored normal, no held radius), so the results are identical to the non-skipping path, bit for
//! bit (tests/ellipsoid_skip.rs). The margin is capped at half the shortest periodic length less
//! the branch length, so the minimum image cannot change under a proof. All proofs are dropped (τ
//! reset to 0) at a neighbour-list rebuild, on a change of the body count, of a shape or of the
//! recorded gap, and when some τ has grown past a few radii (to keep the f32 thresholds sharp).

use bevy_ecs::prelude::*;
use glam::{DQuat, DVec3};
use rayon::prelude::*;

use crate::bodies::{Bodies, Orientations, Poses, Positions};
use crate::broadphase::{NeighborList, SlotMemory, NEAR_NOT_TOUCHING};
use crate::components::Pose;
use crate::contacts::{Contact, ContactList, WallContact, WallContactList, SLOT_CHUNK};
use crate::geometry::convex::{convex_contact_with, convex_plane_contact, Placed};
use crate::geometry::ellipsoid::{Axial, EllipsoidBatch, LaneForm, LaneStatus, Matrices, PROLATE_BATCH};
pub use crate::geometry::PairGeometry;
use crate::geometry::{
    ellipsoid_pair_lean_seeded, ellipsoid_wall, normalize_near_unit, Ellipsoid, LeanContact, ShapeMatrices, SupportSeed,
};
use crate::shape::Shape;
use crate::walls::{Domain, Wall};

/// Narrowphase settings (resource).
#[derive(Resource, Clone, Copy, Debug, PartialEq)]
pub struct NarrowphaseSettings {
    /// Cap of the curvature-based effective radius, as a multiple of the equivalent-sphere value
    /// R_eq,i R_eq,j / (R_eq,i + R_eq,j) of the pair (R_eq,i for a wall contact). Nearly flat faces
    /// (disc faces, needle sides) otherwise give radii that grow without bound. Spheres never reach
    /// it for caps ≥ 1.
    pub r_eff_cap: f64,
    /// Accuracy of the common normal of an ellipsoid pair [rad]: the warm-started Newton iteration
    /// stops where its next step would turn the normal by at most this much (the gap is then within
    /// about ½ (R_i + R_j) ε² of the separation, R the radii of curvature: round-off for the default),
    /// or where the gradient is at round-off; 0 keeps only the round-off criterion. Default
    /// [`DEFAULT_NORMAL_TOLERANCE`].
    pub normal_tolerance: f64,
}

/// Default of [`NarrowphaseSettings::normal_tolerance`]: 1e-6 rad. On the settled `bench_ellipsoids`
/// bed most warm starts are within it already, so most solves take no Newton step (0.27 steps per
/// solve over 1,000 steps after the import, against 1.04 with the round-off criterion alone, whose
/// floor is one step from the single-precision warm normal).
pub const DEFAULT_NORMAL_TOLERANCE: f64 = 1e-6;

impl Default for NarrowphaseSettings {
    fn default() -> Self {
        NarrowphaseSettings { r_eff_cap: 10.0, normal_tolerance: DEFAULT_NORMAL_TOLERANCE }
    }
}

/// Switch of the exact far-pair skip (resource; on when absent). Results do not depend on it; it
/// exists to test that.
#[derive(Resource, Clone, Copy, Debug, PartialEq)]
pub struct FarPairSkip(pub bool);

/// Counters of the iterative ellipsoid contact solve, cumulative over the run (resource).
#[derive(Resource, Clone, Copy, Debug, Default, PartialEq)]
pub struct NarrowphaseStats {
    /// Pairs rejected by the support-distance bound without iterating.
    pub rejected: u64,
    /// Slots skipped by the far-pair skip (a standing proof that they are out of range).
    pub skipped: u64,
    /// Iterative solves.
    pub solves: u64,
    /// Newton iterations, all solves.
    pub iterations: u64,
    /// Solves whose warm-started Newton did not give a certified answer, so the robust fallback ran.
    pub fallbacks: u64,
    /// Solves that ended without a converged stationary point even after the fallback (their
    /// answer is the best found; touching is then decided by Perram–Wertheim).
    pub unconverged: u64,
    /// Pairs or wall contacts with the effective radius at its cap.
    pub capped: u64,
}

impl NarrowphaseStats {
    fn add(&mut self, o: &NarrowphaseStats) {
        self.rejected += o.rejected;
        self.skipped += o.skipped;
        self.solves += o.solves;
        self.iterations += o.iterations;
        self.fallbacks += o.fallbacks;
        self.unconverged += o.unconverged;
        self.capped += o.capped;
    }
}

/// Sphere–sphere geometry for radii `ri`, `rj` and branch vector `branch` = x_j − x_i.
#[inline]
pub fn sphere_sphere(ri: f64, rj: f64, branch: DVec3) -> PairGeometry {
    let dist = branch.length();
    let normal = if dist > 0.0 { branch / dist } else { DVec3::Z };
    let gap = dist - ri - rj;
    let r_eff = ri * rj / (ri + rj);
    let k = 1.0 / r_eff;
    PairGeometry {
        normal,
        gap,
        lever_i: (ri + 0.5 * gap) * normal,
        r_eff,
        relative_curvature: [k, k],
        surface_curvature: [1.0 / ri, 1.0 / rj],
    }
}

/// Pairs per [`SphereBatch`].
const SPHERE_BATCH: usize = 32;

/// [`sphere_sphere`] for [`SPHERE_BATCH`] candidate pairs at once, one array per quantity: a
/// branch-free lane loop that compiles to packed arithmetic (AVX2 where the processor has it, checked
/// at run time; SSE2 otherwise), with the operations of [`sphere_sphere`] in the same order, so the
/// same bits (no fused multiply-adds; square roots and divisions are correctly rounded).
#[derive(Clone, Debug)]
#[repr(C, align(64))]
struct SphereBatch {
    /// In: branch vector x_j − x_i (minimum image) and the two radii.
    branch: [[f64; SPHERE_BATCH]; 3],
    ri: [f64; SPHERE_BATCH],
    rj: [f64; SPHERE_BATCH],
    /// Out: |branch|² and (r_i + r_j + near)²: the pair is recorded if the first is below.
    d2: [f64; SPHERE_BATCH],
    reach2: [f64; SPHERE_BATCH],
    /// Out: the fields of [`sphere_sphere`]'s [`PairGeometry`] (k = 1/R*).
    normal: [[f64; SPHERE_BATCH]; 3],
    gap: [f64; SPHERE_BATCH],
    lever_i: [[f64; SPHERE_BATCH]; 3],
    r_eff: [f64; SPHERE_BATCH],
    k: [f64; SPHERE_BATCH],
    inv_ri: [f64; SPHERE_BATCH],
    inv_rj: [f64; SPHERE_BATCH],
}

impl Default for SphereBatch {
    fn default() -> Self {
        let z = [0.0; SPHERE_BATCH];
        SphereBatch {
            branch: [z; 3],
            ri: [1.0; SPHERE_BATCH],
            rj: [1.0; SPHERE_BATCH],
            d2: z,
            reach2: z,
            normal: [z; 3],
            gap: z,
            lever_i: [z; 3],
            r_eff: z,
            k: z,
            inv_ri: z,
            inv_rj: z,
        }
    }
}

impl SphereBatch {
    fn run(&mut self, near: f64) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has AVX2 (checked just above).
            unsafe { self.run_avx2(near) };
            return;
        }
        self.lanes(near);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn run_avx2(&mut self, near: f64) {
        self.lanes(near);
    }

    #[inline(always)]
    fn lanes(&mut self, near: f64) {
        for l in 0..SPHERE_BATCH {
            let branch = DVec3::new(self.branch[0][l], self.branch[1][l], self.branch[2][l]);
            let (ri, rj) = (self.ri[l], self.rj[l]);
            let reach = ri + rj + near;
            self.reach2[l] = reach * reach;
            let d2 = branch.length_squared();
            self.d2[l] = d2;
            let dist = d2.sqrt();
            let unit = branch / dist;
            // `if dist > 0.0 { unit } else { DVec3::Z }`, component-wise (a vector select).
            let normal = DVec3::new(
                if dist > 0.0 { unit.x } else { 0.0 },
                if dist > 0.0 { unit.y } else { 0.0 },
                if dist > 0.0 { unit.z } else { 1.0 },
            );
            let gap = dist - ri - rj;
            let r_eff = ri * rj / (ri + rj);
            let lever_i = (ri + 0.5 * gap) * normal;
            for a in 0..3 {
                self.normal[a][l] = normal[a];
                self.lever_i[a][l] = lever_i[a];
            }
            self.gap[l] = gap;
            self.r_eff[l] = r_eff;
            self.k[l] = 1.0 / r_eff;
            self.inv_ri[l] = 1.0 / ri;
            self.inv_rj[l] = 1.0 / rj;
        }
    }
}

/// Sphere–plane geometry for a sphere of radius `r` at `x`.
#[inline]
pub fn sphere_wall(r: f64, x: DVec3, wall: &Wall) -> PairGeometry {
    let dist = wall.distance(x);
    let normal = -wall.normal;
    let gap = dist - r;
    PairGeometry {
        normal,
        gap,
        lever_i: (r + 0.5 * gap) * normal,
        r_eff: r,
        relative_curvature: [1.0 / r, 1.0 / r],
        surface_curvature: [1.0 / r, 0.0],
    }
}

/// The shape as an [`Ellipsoid`] centred at `center` with orientation `q`; `None` for a shape that
/// is not a quadric (it takes the generic [`crate::geometry::convex::ConvexShape`] paths).
#[inline]
pub fn as_ellipsoid(shape: &Shape, center: DVec3, q: DQuat) -> Option<Ellipsoid> {
    match *shape {
        Shape::Sphere { radius } => Some(Ellipsoid::sphere(center, radius)),
        Shape::Ellipsoid { semi_axes } => Some(Ellipsoid::new(center, q, semi_axes)),
        _ => None,
    }
}

/// Per-body data of a non-spherical bed, computed once per step: world-frame shape matrices and the
/// equivalent-sphere radius.
#[derive(Clone, Copy, Debug)]
pub struct BodyShape {
    pub matrices: ShapeMatrices,
    pub r_eq: f64,
}

impl BodyShape {
    /// The body's data; a shape that is not a quadric has no shape matrices (a sphere's stand in,
    /// unused: its pairs take [`crate::geometry::convex::convex_contact`]).
    pub fn of(shape: &Shape, q: DQuat) -> Self {
        let matrices = match as_ellipsoid(shape, DVec3::ZERO, q) {
            Some(e) => ShapeMatrices::of(&e),
            None => ShapeMatrices::of(&Ellipsoid::sphere(DVec3::ZERO, shape.bounding_radius())),
        };
        BodyShape { matrices, r_eq: shape.equivalent_radius() }
    }
}

/// Outcome of one candidate pair.
enum PairOutcome {
    /// Out of range by the support-distance bound along `normal` (the warm normal, else the centre
    /// line), with `margin` = bound − max(near, 0) ≥ 0 to spare; `scale` = |d| + h_i + h_j (for
    /// round-off slacks).
    Rejected { normal: DVec3, margin: f64, scale: f64 },
    /// Out of range by the solve; the solved normal, to seed the next step.
    Far(DVec3),
    /// In range. With `r_eff` given, `geometry.r_eff` is not set: it is `r_eff.value()` (taken
    /// only where needed, as a held Hertz radius makes it unused).
    Near { geometry: PairGeometry, r_eff: Option<LazyReff> },
}

/// The capped effective radius min(1/√(k₁k₂), cap_r) of a pair, cap_r = cap R_eq,i R_eq,j /
/// (R_eq,i + R_eq,j), evaluated when asked (a square root and two divisions).
#[derive(Clone, Copy, Debug)]
struct LazyReff {
    /// k₁k₂ [1/m²].
    product: f64,
    cap: f64,
    ri: f64,
    rj: f64,
}

impl LazyReff {
    #[inline]
    fn cap_r(&self) -> f64 {
        self.cap * self.ri * self.rj / (self.ri + self.rj)
    }
    /// The uncapped radius is clearly below the cap: 1/√(k₁k₂) < cap_r (1 + 1e-6)^(-1/2), far
    /// beyond round-off, so `raw() > cap_r()` is false. No square root or division.
    #[inline]
    fn clearly_uncapped(&self) -> bool {
        let c = self.cap * self.ri * self.rj;
        let s = self.ri + self.rj;
        self.product * (c * c) > (1.0 + 1e-6) * (s * s)
    }
    #[inline]
    fn raw(&self) -> f64 {
        1.0 / self.product.sqrt()
    }
    /// The uncapped radius exceeds the cap (as the two values compare). The comparison of the two
    /// values is out of line and marked cold: inlined, the compiler computes both (a square root and
    /// two divisions) for every pair to save the branch.
    #[inline]
    fn capped(&self) -> bool {
        #[cold]
        #[inline(never)]
        fn compare(l: &LazyReff) -> bool {
            l.raw() > l.cap_r()
        }
        !self.clearly_uncapped() && compare(self)
    }
    #[inline]
    fn value(&self) -> f64 {
        self.raw().min(self.cap_r())
    }
}

/// Geometry of bodies i and j (shapes, orientations, branch vector x_j − x_i) if their surfaces are
/// closer than `near`; `bound_normal` is the pair's stored normal (the direction of the cheap
/// reject), `warm` the start of the Newton solve (last step's normal of a pair that was within
/// `near` then; `None`: the centre line). Spheres take the closed form.
#[allow(clippy::too_many_arguments)]
#[inline]
fn pair_outcome(
    si: &Shape,
    sj: &Shape,
    qi: DQuat,
    qj: DQuat,
    bi: &BodyShape,
    bj: &BodyShape,
    branch: DVec3,
    bound_normal: Option<DVec3>,
    warm: Option<DVec3>,
    near: f64,
    cap: f64,
    normal_tolerance: f64,
    stats: &mut NarrowphaseStats,
) -> PairOutcome {
    if let (Shape::Sphere { radius: ri }, Shape::Sphere { radius: rj }) = (si, sj) {
        return PairOutcome::Near { geometry: sphere_sphere(*ri, *rj, branch), r_eff: None };
    }
    if !si.is_quadric() || !sj.is_quadric() {
        return convex_pair_outcome(
            si,
            sj,
            qi,
            qj,
            bi.r_eq,
            bj.r_eq,
            branch,
            bound_normal,
            warm,
            near,
            cap,
            normal_tolerance,
            stats,
        );
    }
    let dl = branch.length();
    let centre = if dl > 0.0 { branch / dl } else { DVec3::Z };
    let n0 = warm.or(bound_normal).unwrap_or(centre);
    // Exact lower bound of the separation along n0.
    let mut seed = SupportSeed::of(&bi.matrices, &bj.matrices, n0);
    let (hi, hj) = (seed.hi, seed.hj);
    let bound = n0.dot(branch) - hi - hj;
    if bound >= near.max(0.0) {
        stats.rejected += 1;
        return PairOutcome::Rejected { normal: n0, margin: bound - near.max(0.0), scale: dl + hi + hj };
    }
    if warm.is_none() && bound_normal.is_some() {
        // A cold solve starts from the centre line, whatever direction the reject was tried along.
        seed = SupportSeed::of(&bi.matrices, &bj.matrices, centre);
    }
    let ei = as_ellipsoid(si, DVec3::ZERO, qi).expect("a quadric");
    let ej = as_ellipsoid(sj, branch, qj).expect("a quadric");
    // The iteration starts from the support values of the bound.
    let c =
        ellipsoid_pair_lean_seeded(&ei, &bi.matrices, &ej, &bj.matrices, branch, warm, Some(&seed), normal_tolerance);
    lean_outcome(&c, bi.r_eq, bj.r_eq, near, cap, stats)
}

/// The outcome of an ellipsoid pair from its solved contact record (and the solve's counts);
/// `r_eq_i`, `r_eq_j`: the equivalent radii (the cap).
#[inline(always)]
fn lean_outcome(
    c: &LeanContact,
    r_eq_i: f64,
    r_eq_j: f64,
    near: f64,
    cap: f64,
    stats: &mut NarrowphaseStats,
) -> PairOutcome {
    stats.solves += 1;
    stats.iterations += c.iterations as u64;
    stats.fallbacks += c.fallback as u64;
    stats.unconverged += (!c.converged) as u64;
    // The sign of the gap follows the certified touching test.
    let gap = if c.touching { c.gap.min(0.0) } else { c.gap.max(0.0) };
    if !c.touching && gap >= near {
        return PairOutcome::Far(c.normal);
    }
    let r_eff = LazyReff { product: c.relative_curvature[0] * c.relative_curvature[1], cap, ri: r_eq_i, rj: r_eq_j };
    if r_eff.capped() {
        stats.capped += 1;
    }
    PairOutcome::Near {
        geometry: PairGeometry {
            normal: c.normal,
            gap,
            lever_i: c.lever_i,
            r_eff: 0.0,
            relative_curvature: c.relative_curvature,
            surface_curvature: c.surface_curvature,
        },
        r_eff: Some(r_eff),
    }
}

/// [`pair_outcome`] for a pair with a shape that is not a quadric, through [`crate::geometry::convex::ConvexShape`] alone:
/// the same support-distance reject along the stored (or warm) normal, then the common-normal
/// solve [`convex_contact_with`] from the warm normal or the centre line, to `normal_tolerance`. `r_eq_i`, `r_eq_j`: the equivalent radii (the cap).
// Out of line and marked cold, so that the quadric path it branches from stays as compiled
// without it.
#[allow(clippy::too_many_arguments)]
#[cold]
#[inline(never)]
fn convex_pair_outcome(
    si: &Shape,
    sj: &Shape,
    qi: DQuat,
    qj: DQuat,
    r_eq_i: f64,
    r_eq_j: f64,
    branch: DVec3,
    bound_normal: Option<DVec3>,
    warm: Option<DVec3>,
    near: f64,
    cap: f64,
    normal_tolerance: f64,
    stats: &mut NarrowphaseStats,
) -> PairOutcome {
    let pi = Placed { shape: si, orientation: qi, center: DVec3::ZERO };
    let pj = Placed { shape: sj, orientation: qj, center: branch };
    let dl = branch.length();
    let centre = if dl > 0.0 { branch / dl } else { DVec3::Z };
    let n0 = warm.or(bound_normal).unwrap_or(centre);
    // Exact lower bound of the separation along n0.
    let (hi, hj) = (n0.dot(pi.support(n0)), -n0.dot(pj.support(-n0)));
    let bound = n0.dot(branch) - hi - hj;
    if bound >= near.max(0.0) {
        stats.rejected += 1;
        return PairOutcome::Rejected { normal: n0, margin: bound - near.max(0.0), scale: dl + hi + hj };
    }
    let c = convex_contact_with(&pi, &pj, warm, normal_tolerance);
    stats.solves += 1;
    stats.iterations += c.iterations as u64;
    stats.unconverged += (!c.converged) as u64;
    if c.gap >= near {
        return PairOutcome::Far(c.normal);
    }
    let k = c.relative_curvature;
    let r_eff = LazyReff { product: k[0] * k[1], cap, ri: r_eq_i, rj: r_eq_j };
    if r_eff.capped() {
        stats.capped += 1;
    }
    PairOutcome::Near {
        geometry: PairGeometry {
            normal: c.normal,
            gap: c.gap,
            lever_i: 0.5 * (c.point_i + c.point_j),
            r_eff: 0.0,
            relative_curvature: k,
            surface_curvature: c.surface_curvature,
        },
        r_eff: Some(r_eff),
    }
}

/// Geometry of bodies i and j (public form of the narrowphase's pair dispatch, for tests and tools,
/// with the default [`NarrowphaseSettings::normal_tolerance`]): `None` if the surfaces are at least
/// `near` apart.
#[allow(clippy::too_many_arguments)]
pub fn pair_geometry(
    si: &Shape,
    sj: &Shape,
    qi: DQuat,
    qj: DQuat,
    branch: DVec3,
    warm: Option<DVec3>,
    near: f64,
    r_eff_cap: f64,
) -> Option<PairGeometry> {
    let mut stats = NarrowphaseStats::default();
    if let (Shape::Sphere { radius: ri }, Shape::Sphere { radius: rj }) = (si, sj) {
        let g = sphere_sphere(*ri, *rj, branch);
        return (g.gap < near).then_some(g);
    }
    let (bi, bj) = (BodyShape::of(si, qi), BodyShape::of(sj, qj));
    match pair_outcome(
        si,
        sj,
        qi,
        qj,
        &bi,
        &bj,
        branch,
        warm,
        warm,
        near,
        r_eff_cap,
        DEFAULT_NORMAL_TOLERANCE,
        &mut stats,
    ) {
        PairOutcome::Near { geometry, r_eff } => {
            Some(PairGeometry { r_eff: r_eff.map_or(geometry.r_eff, |l| l.value()), ..geometry })
        }
        PairOutcome::Far(_) | PairOutcome::Rejected { .. } => None,
    }
}

/// Geometry of a particle and a wall.
#[inline]
pub fn wall_geometry(shape: &Shape, x: DVec3, q: DQuat, wall: &Wall, r_eff_cap: f64) -> (PairGeometry, bool) {
    match *shape {
        Shape::Sphere { radius } => (sphere_wall(radius, x, wall), false),
        Shape::Ellipsoid { .. } => {
            let e = as_ellipsoid(shape, x, q).expect("a quadric");
            let c = ellipsoid_wall(&e, wall);
            let cap = r_eff_cap * shape.equivalent_radius();
            (c.pair_geometry(cap), c.r_eff > cap)
        }
        _ => {
            let c = convex_plane_contact(&Placed { shape, orientation: q, center: x }, wall.point, wall.normal);
            let cap = r_eff_cap * shape.equivalent_radius();
            let g = PairGeometry {
                normal: c.normal,
                gap: c.gap,
                lever_i: 0.5 * (c.point_i + c.point_j),
                r_eff: c.r_eff.min(cap),
                relative_curvature: c.relative_curvature,
                surface_curvature: c.surface_curvature,
            };
            (g, c.r_eff > cap)
        }
    }
}

#[inline]
fn to_f32(n: DVec3) -> [f32; 3] {
    [n.x as f32, n.y as f32, n.z as f32]
}

#[inline]
fn vec_of(w: [f32; 3]) -> DVec3 {
    DVec3::new(w[0] as f64, w[1] as f64, w[2] as f64)
}

#[inline]
fn from_f32(w: [f32; 3]) -> Option<DVec3> {
    let v = vec_of(w);
    (v.length_squared() > 0.25).then(|| normalize_near_unit(v))
}

/// Motion bounds of the bodies for the far-pair skip (see the module documentation).
#[derive(Default)]
pub struct MotionLedger {
    /// Poses at the last advance.
    poses: Vec<Pose>,
    shape: Vec<Shape>,
    /// Upper bound [m] of the motion of each body's surface since the last reset.
    travel: Vec<f64>,
    builds: u64,
    near: f64,
    valid: bool,
}

impl MotionLedger {
    /// Advance the motion bounds to the bodies' current poses; true if the bounds were reset (every
    /// standing proof is then void).
    fn advance(&mut self, bodies: &Bodies, poses: &[Pose], domain: &Domain, builds: u64, near: f64) -> bool {
        let n = bodies.len();
        let mut reset = !self.valid
            || self.travel.len() != n
            || self.builds != builds
            || self.near.to_bits() != near.to_bits()
            || self.shape != bodies.shape;
        if !reset {
            // Periodic wrap lengths enter the min-image displacement: pad by their round-off too.
            let wrap = (0..2).filter(|&a| domain.periodic[a]).map(|a| domain.size[a]).fold(0.0, f64::max);
            let cap = 4.0 * bodies.max_radius();
            // Per body in parallel; the maximum is exact in any order (and ignores NaN either way).
            let max_t = self
                .travel
                .par_iter_mut()
                .zip(poses.par_iter())
                .zip(self.poses.par_iter())
                .zip(bodies.shape.par_iter())
                .with_min_len(1024)
                .map(|(((travel, pose), before), shape)| {
                    let (p, p0, q0) = (pose.position, before.position, before.orientation);
                    let dx = domain.min_image(p - p0).length();
                    // (The bounding radius: an ellipsoid's largest semi-axis.)
                    let a = if shape.is_sphere() { 0.0 } else { shape.bounding_radius() };
                    let rel = q0.conjugate() * pose.orientation;
                    let chord = 2.0 * DVec3::new(rel.x, rel.y, rel.z).length();
                    let pad = 8.0 * f64::EPSILON * (p.abs().max_element() + p0.abs().max_element() + wrap);
                    let inc = (dx + a * chord) * (1.0 + 1e-12) + pad;
                    let t = (*travel + inc).next_up();
                    *travel = t;
                    t
                })
                .reduce(|| 0.0, f64::max);
            // (A NaN motion never passes a skip test: comparisons with NaN are false.)
            reset = max_t > cap;
        }
        if reset {
            self.travel.clear();
            self.travel.resize(n, 0.0);
            self.shape.clone_from(&bodies.shape);
        }
        self.poses.clear();
        self.poses.extend_from_slice(poses);
        self.builds = builds;
        self.near = near;
        self.valid = true;
        reset
    }
}

/// The largest f32 not above `x` (x ≥ 0, finite).
#[inline]
fn f32_below(x: f64) -> f32 {
    let f = x as f32;
    if f as f64 > x {
        f.next_down()
    } else {
        f
    }
}

/// A candidate pair left for the exact geometry by the narrowphase's first pass.
struct Pending {
    /// The slot and its bodies.
    k: u32,
    i: u32,
    j: u32,
    /// Its lane in the chunk's batched results (of the general batch with [`GENERAL_LANE`] added),
    /// or [`NO_LANE`].
    lane: u32,
    branch: DVec3,
    w: Option<DVec3>,
    was_near: bool,
}

const NO_LANE: u32 = u32::MAX;
const GENERAL_LANE: u32 = 1 << 31;

/// What the batch reads of an ellipsoid, per body and step, in its form: for a prolate spheroid
/// 96 bytes, against the 240 of [`BodyShape`] (whose general matrices a spheroid does not use) and
/// the [`Shape`], for the random reads of the pair loop.
#[derive(Clone, Copy, Debug)]
pub struct LaneBody<F> {
    pub form: F,
    /// The largest and the smallest semi-axis [m].
    pub a_max: f64,
    pub a_min: f64,
    /// The equivalent radius [m].
    pub r_eq: f64,
}

/// The lane records of the bodies of one form (`None` for a body of another form); empty if the bed
/// has no body of that form.
pub type LaneBodies<F> = Vec<Option<LaneBody<F>>>;

/// Fill `out` with the lane records of the bodies whose form `form` gives, in parallel. `sized`: the
/// bodies' shapes are those of the last call, so `out` is empty if and only if no body has that
/// form; otherwise that is found out first.
fn lane_bodies<F: LaneForm + Send + Sync>(
    out: &mut LaneBodies<F>,
    sized: bool,
    cache: &[BodyShape],
    shape: &[Shape],
    form: impl Fn(&ShapeMatrices) -> Option<F> + Sync,
) {
    if !sized {
        out.clear();
        if cache.par_iter().with_min_len(1024).any(|b| form(&b.matrices).is_some()) {
            out.resize(cache.len(), None);
        }
    }
    if out.is_empty() {
        return;
    }
    out.par_iter_mut().zip(cache.par_iter()).zip(shape.par_iter()).with_min_len(256).for_each(|((o, b), s)| {
        *o = match (form(&b.matrices), s) {
            (Some(form), Shape::Ellipsoid { semi_axes }) => {
                Some(LaneBody { form, a_max: semi_axes.max_element(), a_min: semi_axes.min_element(), r_eq: b.r_eq })
            }
            _ => None,
        };
    });
}

/// The lane records of bodies i and j if both have the form of `v`.
#[inline(always)]
fn both<F>(v: &[Option<LaneBody<F>>], i: usize, j: usize) -> Option<(&LaneBody<F>, &LaneBody<F>)> {
    match (v.get(i), v.get(j)) {
        (Some(Some(a)), Some(Some(b))) => Some((a, b)),
        _ => None,
    }
}

/// One form's batch of a chunk: the batch being filled and the results of the lanes run so far,
/// in the order the pairs were added.
struct Batcher<F: LaneForm> {
    batch: Box<EllipsoidBatch<F>>,
    filled: usize,
    results: Vec<LaneResult>,
}

impl<F: LaneForm> Default for Batcher<F> {
    fn default() -> Self {
        Batcher { batch: Box::default(), filled: 0, results: Vec::new() }
    }
}

impl<F: LaneForm> Batcher<F> {
    fn clear(&mut self) {
        self.filled = 0;
        self.results.clear();
    }
    /// Add a pair (see [`EllipsoidBatch::set`]); its index in `results` once run.
    #[inline]
    fn push(
        &mut self,
        n: DVec3,
        branch: DVec3,
        (bi, qi): (&LaneBody<F>, DQuat),
        (bj, qj): (&LaneBody<F>, DQuat),
        near: f64,
        tol: f64,
    ) -> u32 {
        let min_axis = bi.a_min.min(bj.a_min);
        self.batch.set(self.filled, n, branch, (&bi.form, qi), (&bj.form, qj), bi.a_max, bj.a_max, min_axis);
        self.filled += 1;
        let index = (self.results.len() + self.filled - 1) as u32;
        if self.filled == PROLATE_BATCH {
            self.flush(near, tol);
        }
        index
    }
    /// Run the lanes filled so far.
    fn flush(&mut self, near: f64, tol: f64) {
        if self.filled > 0 {
            self.batch.run(near, tol);
            let b = &*self.batch;
            self.results.extend((0..self.filled).map(|l| LaneResult::of(b, l)));
            self.filled = 0;
        }
    }
}

/// Buffers of the narrowphase's two passes over a chunk of slots.
#[derive(Default)]
struct Scratch {
    pending: Vec<Pending>,
    prolate: Batcher<Axial>,
    general: Batcher<Matrices>,
}

thread_local! {
    static SCRATCH: std::cell::Cell<Option<Scratch>> = const { std::cell::Cell::new(None) };
}

/// One lane's results of an [`EllipsoidBatch`].
struct LaneResult {
    status: LaneStatus,
    bound: f64,
    scale: f64,
    normal: DVec3,
    lever: DVec3,
    anchor_i: DVec3,
    anchor_j: DVec3,
    rel: [f64; 2],
    surf: [f64; 2],
}

impl LaneResult {
    #[inline]
    fn of<F: LaneForm>(b: &EllipsoidBatch<F>, l: usize) -> Self {
        LaneResult {
            status: b.status(l),
            bound: b.bound[l],
            scale: b.scale[l],
            normal: DVec3::new(b.solved_normal[0][l], b.solved_normal[1][l], b.solved_normal[2][l]),
            lever: DVec3::new(b.lever[0][l], b.lever[1][l], b.lever[2][l]),
            anchor_i: DVec3::new(b.anchor_i[0][l], b.anchor_i[1][l], b.anchor_i[2][l]),
            anchor_j: DVec3::new(b.anchor_j[0][l], b.anchor_j[1][l], b.anchor_j[2][l]),
            rel: [b.rel[0][l], b.rel[1][l]],
            surf: [b.surf[0][l], b.surf[1][l]],
        }
    }
}

/// Compute the contact list from the neighbour list.
#[allow(clippy::too_many_arguments)]
pub fn narrowphase(
    bodies: Res<Bodies>,
    poses: Poses,
    domain: Res<Domain>,
    settings: Res<NarrowphaseSettings>,
    mut stats: ResMut<NarrowphaseStats>,
    mut list: ResMut<NeighborList>,
    mut contacts: ResMut<ContactList>,
    mut wall_contacts: ResMut<WallContactList>,
    mut cache: Local<Vec<BodyShape>>,
    mut lanes_of: Local<(LaneBodies<Axial>, LaneBodies<Matrices>)>,
    skip: Option<Res<FarPairSkip>>,
    mut ledger: Local<MotionLedger>,
) {
    let contacts = contacts.bypass_change_detection();
    let list = list.bypass_change_detection();
    let stats = stats.bypass_change_detection();
    let near = list.near_gap;
    let cap = settings.r_eff_cap;
    let normal_tolerance = settings.normal_tolerance;
    let poses = poses.get();
    let pos = Positions(poses);
    let orient = Orientations(poses);
    let shape = &bodies.shape;
    let radius = &bodies.radius;
    let slots = &list.slots;
    if list.track_normals && list.warm.len() != slots.len() {
        list.warm.resize(slots.len(), SlotMemory::default());
    }
    // Shape matrices of every body, once per step (only in beds with non-spherical particles).
    let sphere_stub = BodyShape {
        matrices: ShapeMatrices { q: Default::default(), m: Default::default(), sphere: Some(0.0), axial: None },
        r_eq: 0.0,
    };
    if list.track_normals {
        // The equivalent radii (a cube root each) carry over from last step's cache while the shapes
        // are unchanged.
        let keep = cache.len() == bodies.len() && ledger.valid && ledger.shape == *shape;
        if !keep {
            cache.clear();
            cache.extend(
                shape.iter().map(|s| BodyShape { matrices: sphere_stub.matrices, r_eq: s.equivalent_radius() }),
            );
        }
        cache.par_iter_mut().enumerate().with_min_len(256).for_each(|(i, b)| {
            match shape[i] {
                Shape::Sphere { radius } => {
                    b.matrices = ShapeMatrices { sphere: Some(radius), ..sphere_stub.matrices };
                }
                // Same shape as last step: only the orientation is new (a spheroid keeps its axial
                // constants; the values are those of `ShapeMatrices::of`).
                s => match as_ellipsoid(&s, DVec3::ZERO, orient[i]) {
                    Some(e) if keep => b.matrices.reorient(&e),
                    Some(e) => b.matrices = ShapeMatrices::of(&e),
                    // Not a quadric: its pairs take `convex_contact` (no shape matrices).
                    None => b.matrices = sphere_stub.matrices,
                },
            }
        });
        let (prolate, general) = &mut *lanes_of;
        lane_bodies(prolate, keep, &cache, shape, |m| m.axial);
        lane_bodies(general, keep, &cache, shape, |m| {
            (m.sphere.is_none() && m.axial.is_none()).then_some(Matrices { q: m.q, m: m.m })
        });
    } else {
        cache.clear();
        lanes_of.0.clear();
        lanes_of.1.clear();
    }
    let (prolate, general) = (&lanes_of.0, &lanes_of.1);
    let cache = &*cache;
    let body = |i: usize| cache.get(i).unwrap_or(&sphere_stub);
    // Far-pair skip: advance the motion bounds; a reset voids every standing proof.
    let skip_on = list.track_normals && skip.is_none_or(|s| s.0);
    if skip_on {
        if ledger.advance(&bodies, poses, &domain, list.builds, near) {
            list.warm.iter_mut().for_each(|m| m.clear_until = 0.0);
        }
    } else {
        ledger.valid = false;
    }
    let travel: &[f64] = if skip_on { &ledger.travel } else { &[] };
    // Half the shortest periodic length: a proof's margin plus the branch length stays below it.
    let half_l = (0..2).filter(|&a| domain.periodic[a]).map(|a| 0.5 * domain.size[a]).fold(f64::INFINITY, f64::min);
    // Threshold of a proof with `margin` to spare for the pair (i, j) at branch length `dl`.
    let proof = |i: usize, j: usize, margin: f64, dl: f64, scale: f64| -> f32 {
        let m = margin.min(half_l - dl) - 1e-9 * scale;
        if m > 0.0 {
            f32_below((travel[i] + travel[j] + m) * (1.0 - 1e-12))
        } else {
            0.0
        }
    };
    // Walls first (sequential, O(N)), so the parallel pair loop below follows straight on into the
    // parallel force loop. History is kept by merging with last step's sorted list.
    let wall_contacts = wall_contacts.bypass_change_detection();
    let old = std::mem::take(&mut wall_contacts.contacts);
    let mut new: Vec<WallContact> = Vec::with_capacity(old.len() + 16);
    for i in 0..bodies.len() {
        let x = pos[i];
        let r = radius[i];
        for (w, wall) in domain.walls.iter().enumerate() {
            // Bounding-sphere reject.
            if wall.distance(x) - r >= near.max(0.0) {
                continue;
            }
            let (g, capped) = wall_geometry(&shape[i], x, orient[i], wall, cap);
            stats.capped += capped as u64;
            if g.gap >= near && g.gap >= 0.0 {
                continue;
            }
            new.push(WallContact {
                particle: i as u32,
                wall: w as u16,
                normal: g.normal,
                gap: g.gap,
                lever: g.lever_i,
                r_eff: g.r_eff,
                anchor: to_f32(orient[i].inverse() * g.lever_i),
                ..Default::default()
            });
        }
    }
    crate::contacts::carry_over(
        &mut new,
        &old,
        |c| (c.particle, c.wall),
        |c, o| {
            c.history = o.history;
            if c.gap < 0.0 && o.gap < 0.0 {
                let a2 = 4.0 * o.r_eff * -c.gap;
                if (vec_of(c.anchor) - vec_of(o.anchor)).length_squared() <= a2 {
                    c.r_eff = o.r_eff;
                    c.anchor = o.anchor;
                }
            }
        },
    );
    wall_contacts.contacts = new;

    // Fixed chunks of slots, filled in parallel, each into its own vector (no copies, slot order).
    let nchunks = slots.len().div_ceil(SLOT_CHUNK);
    contacts.chunks.resize_with(nchunks, Vec::new);
    let chunk = |c: usize, out: &mut Vec<Contact>, mut warm: Option<&mut [SlotMemory]>| -> NarrowphaseStats {
        let mut st = NarrowphaseStats::default();
        out.clear();
        // First pass: the skip, the bounding spheres and the slot memory of each candidate; the
        // pairs left for the exact geometry in `pending`, in slot order. Ellipsoid pairs with a
        // warm normal whose two bodies have one form (prolate, or general matrices) go through
        // that form's batch (their results in its `Batcher`). (Scratch kept per thread across
        // steps: fresh buffers of this size would be mapped and faulted in anew every step.)
        let mut scratch = SCRATCH.with(|s| s.take()).unwrap_or_default();
        let Scratch { pending, prolate: batch_p, general: batch_g } = &mut scratch;
        pending.clear();
        batch_p.clear();
        batch_g.clear();
        for k in c * SLOT_CHUNK..((c + 1) * SLOT_CHUNK).min(slots.len()) {
            let s = &slots[k];
            let (i, j) = (s.i as usize, s.j as usize);
            // A standing proof that this slot takes an out-of-range branch that changes nothing.
            if skip_on {
                let m = &warm.as_deref().expect("skip needs slot memory")[k - c * SLOT_CHUNK];
                if travel[i] + travel[j] < m.clear_until as f64 {
                    st.skipped += 1;
                    continue;
                }
            }
            let branch = domain.min_image(pos[j] - pos[i]);
            // Bounding spheres closer than the recorded gap (exact for spheres).
            let reach = radius[i] + radius[j] + near;
            let d2 = branch.length_squared();
            if d2 >= reach * reach {
                if let Some(wv) = warm.as_deref_mut() {
                    let m = &mut wv[k - c * SLOT_CHUNK];
                    m.hertz_radius = 0.0;
                    if skip_on {
                        let dl = d2.sqrt();
                        m.clear_until = proof(i, j, dl - reach, dl, dl + reach);
                    }
                }
                continue;
            }
            // The stored normal bounds the pair; it seeds the Newton solve only if the pair was
            // within the recorded gap at the last step (whose memory is then the same for every
            // neighbour skin: see `SlotMemory::hertz_radius`).
            let (w, was_near) = warm.as_deref().map_or((None, false), |w| {
                let m = &w[k - c * SLOT_CHUNK];
                (from_f32(m.normal), m.hertz_radius != 0.0)
            });
            let mut lane = NO_LANE;
            if let (Some(n), true) = (w, was_near) {
                // Both bodies of one form: prolate spheroids, or general matrices.
                if let Some((bi, bj)) = both(prolate, i, j) {
                    lane = batch_p.push(n, branch, (bi, orient[i]), (bj, orient[j]), near, normal_tolerance);
                } else if let Some((bi, bj)) = both(general, i, j) {
                    let k = batch_g.push(n, branch, (bi, orient[i]), (bj, orient[j]), near, normal_tolerance);
                    lane = GENERAL_LANE + k;
                }
            }
            pending.push(Pending { k: k as u32, i: s.i, j: s.j, lane, branch, w, was_near });
        }
        batch_p.flush(near, normal_tolerance);
        batch_g.flush(near, normal_tolerance);
        // Second pass, in slot order: the outcome of each pending pair, its contact and memory.
        for p in pending.iter() {
            let k = p.k as usize;
            let (i, j) = (p.i as usize, p.j as usize);
            let (branch, w, was_near) = (p.branch, p.w, p.was_near);
            let scalar = |st: &mut NarrowphaseStats| {
                pair_outcome(
                    &shape[i],
                    &shape[j],
                    orient[i],
                    orient[j],
                    body(i),
                    body(j),
                    branch,
                    w,
                    w.filter(|_| was_near),
                    near,
                    cap,
                    normal_tolerance,
                    st,
                )
            };
            // The outcome: the batch's where it decided the pair; sphere pairs in closed form,
            // inline (the general dispatch is a call); else the scalar solve. `lazy` (below): the
            // effective radius of a non-spherical pair, taken only where used. `anchors`: the
            // contact point in the two body frames, where the batch has it.
            let mut anchors = None;
            let outcome = if p.lane != NO_LANE {
                let (r, r_eq) = if p.lane >= GENERAL_LANE {
                    let r_eq = |k: usize| general[k].map_or(0.0, |b| b.r_eq);
                    (&batch_g.results[(p.lane - GENERAL_LANE) as usize], (r_eq(i), r_eq(j)))
                } else {
                    let r_eq = |k: usize| prolate[k].map_or(0.0, |b| b.r_eq);
                    (&batch_p.results[p.lane as usize], (r_eq(i), r_eq(j)))
                };
                let n = w.expect("a batched pair has a warm normal");
                match r.status {
                    LaneStatus::Rejected => {
                        st.rejected += 1;
                        PairOutcome::Rejected { normal: n, margin: r.bound - near.max(0.0), scale: r.scale }
                    }
                    LaneStatus::Solved | LaneStatus::Stepped => {
                        anchors = Some((r.anchor_i, r.anchor_j));
                        let c = LeanContact {
                            touching: r.bound <= 0.0,
                            gap: r.bound,
                            normal: r.normal,
                            lever_i: r.lever,
                            relative_curvature: r.rel,
                            surface_curvature: r.surf,
                            iterations: (r.status == LaneStatus::Stepped) as u32,
                            fallback: false,
                            converged: true,
                        };
                        lean_outcome(&c, r_eq.0, r_eq.1, near, cap, &mut st)
                    }
                    LaneStatus::Scalar => scalar(&mut st),
                }
            } else if let (Shape::Sphere { radius: ri }, Shape::Sphere { radius: rj }) = (&shape[i], &shape[j]) {
                PairOutcome::Near { geometry: sphere_sphere(*ri, *rj, branch), r_eff: None }
            } else {
                scalar(&mut st)
            };
            let (g, lazy) = match outcome {
                PairOutcome::Near { geometry, r_eff } => (geometry, r_eff),
                PairOutcome::Rejected { normal, margin, scale } => {
                    if let Some(wv) = warm.as_deref_mut() {
                        let m = &mut wv[k - c * SLOT_CHUNK];
                        m.hertz_radius = 0.0;
                        if w.is_some() {
                            if skip_on {
                                m.clear_until = proof(i, j, margin, branch.length(), scale);
                            }
                        } else {
                            // The centre line proved it: keep it as the pair's normal, so that
                            // later bounds are along a fixed direction (and can stand as proofs;
                            // one that moves with the bodies proves nothing for later steps).
                            m.normal = to_f32(normal);
                        }
                    }
                    continue;
                }
                PairOutcome::Far(n) => {
                    if let Some(wv) = warm.as_deref_mut() {
                        let m = &mut wv[k - c * SLOT_CHUNK];
                        m.hertz_radius = 0.0;
                        m.normal = to_f32(n);
                    }
                    continue;
                }
            };
            let fresh = || lazy.map_or(g.r_eff, |l| l.value());
            let r_eff;
            if let Some(wv) = warm.as_deref_mut() {
                let m = &mut wv[k - c * SLOT_CHUNK];
                m.normal = to_f32(g.normal);
                if g.gap < 0.0 {
                    // Contact point in each body frame; hold R* while it stays within the contact
                    // diameter of where R* was taken (see the module documentation).
                    let (ai, aj) = anchors.unwrap_or_else(|| {
                        (orient[i].inverse() * g.lever_i, orient[j].inverse() * (g.lever_i - branch))
                    });
                    let a2 = 4.0 * m.hertz_radius * -g.gap;
                    if m.hertz_radius > 0.0
                        && (ai - vec_of(m.anchor_i)).length_squared() <= a2
                        && (aj - vec_of(m.anchor_j)).length_squared() <= a2
                    {
                        r_eff = m.hertz_radius;
                    } else {
                        r_eff = fresh();
                        m.hertz_radius = r_eff;
                        m.anchor_i = to_f32(ai);
                        m.anchor_j = to_f32(aj);
                    }
                } else {
                    r_eff = fresh();
                    m.hertz_radius = NEAR_NOT_TOUCHING;
                }
            } else {
                r_eff = fresh();
            }
            out.push(Contact {
                i: p.i,
                j: p.j,
                slot: k as u32, // < u32::MAX: the broadphase refuses larger lists
                normal: g.normal,
                gap: g.gap,
                lever_i: g.lever_i,
                r_eff,
                relative_curvature: g.relative_curvature.map(|k| k as f32),
                surface_curvature: g.surface_curvature.map(|k| k as f32),
                normal_force: 0.0,
            });
        }
        SCRATCH.with(|s| s.set(Some(scratch)));
        st
    };
    // A bed of spheres only: the candidate pairs in batches (the same results as `chunk`).
    let sphere_chunk = |c: usize, out: &mut Vec<Contact>| {
        out.clear();
        let mut g = Box::<SphereBatch>::default();
        let hi = ((c + 1) * SLOT_CHUNK).min(slots.len());
        for start in (c * SLOT_CHUNK..hi).step_by(SPHERE_BATCH) {
            let stretch = &slots[start..(start + SPHERE_BATCH).min(hi)];
            for (l, s) in stretch.iter().enumerate() {
                let (i, j) = (s.i as usize, s.j as usize);
                let branch = domain.min_image(pos[j] - pos[i]);
                g.branch[0][l] = branch.x;
                g.branch[1][l] = branch.y;
                g.branch[2][l] = branch.z;
                g.ri[l] = radius[i];
                g.rj[l] = radius[j];
            }
            g.run(near);
            // Every lane is written at the end of the list and kept (the length advanced) if in
            // range: no branch on the outcome, which is as good as random.
            out.reserve(SPHERE_BATCH);
            let spare = out.spare_capacity_mut();
            let mut kept = 0;
            for (l, s) in stretch.iter().enumerate() {
                let v = |a: &[[f64; SPHERE_BATCH]; 3]| DVec3::new(a[0][l], a[1][l], a[2][l]);
                let k = g.k[l] as f32;
                spare[kept].write(Contact {
                    i: s.i,
                    j: s.j,
                    slot: (start + l) as u32, // < u32::MAX: the broadphase refuses larger lists
                    normal: v(&g.normal),
                    gap: g.gap[l],
                    lever_i: v(&g.lever_i),
                    r_eff: g.r_eff[l],
                    relative_curvature: [k, k],
                    surface_curvature: [g.inv_ri[l] as f32, g.inv_rj[l] as f32],
                    normal_force: 0.0,
                });
                kept += !(g.d2[l] >= g.reach2[l]) as usize;
            }
            // SAFETY: the first `kept` spare elements were written just above (`kept` ≤ the stretch
            // length ≤ the reserved SPHERE_BATCH).
            unsafe { out.set_len(out.len() + kept) };
        }
    };
    // (The bounding radius of a sphere is its radius: `radius` serves for both.)
    let spheres_only = !list.track_normals && shape.iter().all(Shape::is_sphere);
    let total = if spheres_only {
        contacts.chunks.par_iter_mut().enumerate().for_each(|(c, out)| sphere_chunk(c, out));
        NarrowphaseStats::default()
    } else if list.track_normals {
        contacts
            .chunks
            .par_iter_mut()
            .zip(list.warm.par_chunks_mut(SLOT_CHUNK))
            .enumerate()
            .map(|(c, (out, w))| chunk(c, out, Some(w)))
            .reduce(NarrowphaseStats::default, |mut a, b| {
                a.add(&b);
                a
            })
    } else {
        contacts.chunks.par_iter_mut().enumerate().for_each(|(c, out)| {
            chunk(c, out, None);
        });
        NarrowphaseStats::default()
    };
    stats.add(&total);
}
