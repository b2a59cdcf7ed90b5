//! The simulation box: periodic axes and plane walls.

use bevy_ecs::prelude::*;
use glam::DVec3;

/// A plane wall: particles live on the side its normal points to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Wall {
    /// A point on the plane [m].
    pub point: DVec3,
    /// Unit normal pointing into the domain.
    pub normal: DVec3,
}

impl Wall {
    /// Signed distance of `p` from the plane, positive inside [m].
    #[inline]
    pub fn distance(&self, p: DVec3) -> f64 {
        (p - self.point).dot(self.normal)
    }
}

/// The box [0, Lx] × [0, Ly] × [0, Lz], periodic or walled along x and y, with a floor at z = 0 and
/// optionally a lid at z = Lz (resource).
#[derive(Resource, Clone, Debug, PartialEq)]
pub struct Domain {
    /// Box size [m].
    pub size: DVec3,
    /// Periodic along x and along y (minimum image); a non-periodic axis gets two walls.
    pub periodic: [bool; 2],
    pub walls: Vec<Wall>,
    /// Gravity [m/s²].
    pub gravity: DVec3,
}

impl Domain {
    pub fn new(size: DVec3, periodic: [bool; 2], lid: bool, gravity: DVec3) -> Self {
        let mut walls = vec![Wall { point: DVec3::ZERO, normal: DVec3::Z }];
        if lid {
            walls.push(Wall { point: DVec3::new(0.0, 0.0, size.z), normal: -DVec3::Z });
        }
        for (axis, &p) in periodic.iter().enumerate() {
            if !p {
                let e = if axis == 0 { DVec3::X } else { DVec3::Y };
                walls.push(Wall { point: DVec3::ZERO, normal: e });
                walls.push(Wall { point: e * size[axis], normal: -e });
            }
        }
        Domain { size, periodic, walls, gravity }
    }

    /// Minimum-image form of the separation vector `d` along periodic axes, for `d` between two
    /// wrapped positions (|d| < 1.5 L along each periodic axis).
    #[inline]
    pub fn min_image(&self, mut d: DVec3) -> DVec3 {
        if self.periodic[0] {
            d.x = nearest_image(d.x, self.size.x);
        }
        if self.periodic[1] {
            d.y = nearest_image(d.y, self.size.y);
        }
        d
    }

    /// Position wrapped into [0, L) along periodic axes.
    #[inline]
    pub fn wrap(&self, mut p: DVec3) -> DVec3 {
        for a in 0..2 {
            if self.periodic[a] {
                let l = self.size[a];
                let mut x = p[a];
                // Particles move far less than a box length per step: one shift is the usual case.
                if !(0.0..l).contains(&x) {
                    x -= l * (x / l).floor();
                    if x >= l || x < 0.0 {
                        x = 0.0;
                    }
                }
                p[a] = x;
            }
        }
        p
    }

    /// Cross-section area A = Lx·Ly [m²].
    pub fn area(&self) -> f64 {
        self.size.x * self.size.y
    }
}

/// `x − l` if x > l/2, `x + l` if x < −l/2, else `x`: both shifts computed and one selected, so
/// that the compiler can use a select instead of a branch (which pairs across the periodic
/// boundary, scattered through the pair lists, would mispredict).
#[inline(always)]
fn nearest_image(x: f64, l: f64) -> f64 {
    let h = 0.5 * l;
    let (down, up) = (x - l, x + l);
    let y = if x < -h { up } else { x };
    if x > h {
        down
    } else {
        y
    }
}
