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

    /// Minimum-image form of the separation vector `d` along periodic axes.
    #[inline]
    pub fn min_image(&self, mut d: DVec3) -> DVec3 {
        if self.periodic[0] {
            d.x -= self.size.x * (d.x / self.size.x).round();
        }
        if self.periodic[1] {
            d.y -= self.size.y * (d.y / self.size.y).round();
        }
        d
    }

    /// Position wrapped into [0, L) along periodic axes.
    #[inline]
    pub fn wrap(&self, mut p: DVec3) -> DVec3 {
        if self.periodic[0] {
            p.x = p.x.rem_euclid(self.size.x);
            if p.x >= self.size.x {
                p.x = 0.0;
            }
        }
        if self.periodic[1] {
            p.y = p.y.rem_euclid(self.size.y);
            if p.y >= self.size.y {
                p.y = 0.0;
            }
        }
        p
    }

    /// Cross-section area A = Lx·Ly [m²].
    pub fn area(&self) -> f64 {
        self.size.x * self.size.y
    }
}
