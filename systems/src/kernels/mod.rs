//! Pure kernels: a formula in, a number out. The physics tests call these directly; the systems
//! feed them from the ECS.

pub mod hertz_mindlin;
pub mod hertz_mindlin_batch;
pub mod restitution;
pub mod rotation;
