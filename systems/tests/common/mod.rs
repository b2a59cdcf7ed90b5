//! Shared helpers of the physics crate's tests.
#![allow(dead_code)]

use thermobed_systems::glam::{DQuat, DVec3};

/// A small deterministic generator (xorshift), so that the random cases are the same on every run.
pub struct Rng(pub u64);

impl Rng {
    /// Uniform in [0, 1).
    pub fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    /// A random unit vector (uniform, by rejection from the cube).
    pub fn unit(&mut self) -> DVec3 {
        loop {
            let v = DVec3::new(2.0 * self.next() - 1.0, 2.0 * self.next() - 1.0, 2.0 * self.next() - 1.0);
            if v.length_squared() > 1e-3 && v.length_squared() <= 1.0 {
                return v.normalize();
            }
        }
    }
    /// A rotation about a random axis by an angle uniform in [0, π).
    pub fn quat(&mut self) -> DQuat {
        DQuat::from_axis_angle(self.unit(), std::f64::consts::PI * self.next())
    }
}
