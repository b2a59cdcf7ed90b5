//! A small perceptual colormap for per-particle values.

/// `inferno` (matplotlib, perceptually uniform, dark → bright) sampled at 9 equally spaced knots,
/// linearly interpolated in sRGB between them.
const INFERNO: [[u8; 3]; 9] = [
    [0, 0, 4],
    [31, 12, 72],
    [85, 15, 109],
    [136, 34, 106],
    [186, 54, 85],
    [227, 89, 51],
    [249, 140, 10],
    [249, 201, 50],
    [252, 255, 164],
];

/// Opaque sRGBA colour of `t` on the inferno map; `t` is clamped to [0, 1], NaN maps to 0.
pub fn inferno(t: f64) -> [u8; 4] {
    sample(&INFERNO, t)
}

/// `viridis` (matplotlib, perceptually uniform, dark blue → yellow) at 9 equally spaced knots: the
/// map of values other than temperature (contacts per particle), so that it is not read as one.
const VIRIDIS: [[u8; 3]; 9] = [
    [68, 1, 84],
    [71, 44, 122],
    [59, 81, 139],
    [44, 113, 142],
    [33, 144, 141],
    [39, 173, 129],
    [92, 200, 99],
    [170, 220, 50],
    [253, 231, 37],
];

fn sample(map: &[[u8; 3]], t: f64) -> [u8; 4] {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let x = t * (map.len() - 1) as f64;
    let i = (x.floor() as usize).min(map.len() - 2);
    let f = x - i as f64;
    let (a, b) = (map[i], map[i + 1]);
    let mix = |k: usize| (a[k] as f64 + (b[k] as f64 - a[k] as f64) * f).round() as u8;
    [mix(0), mix(1), mix(2), 255]
}

/// Opaque sRGBA colour of `t` on the viridis map; `t` is clamped to [0, 1], NaN maps to 0.
pub fn viridis(t: f64) -> [u8; 4] {
    sample(&VIRIDIS, t)
}

/// Linear value range mapped onto the colormap: `min` is the darkest colour, `max` the brightest.
/// Values outside are clamped. Units are those of the values (K for temperatures).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ColorScale {
    pub min: f64,
    pub max: f64,
}

/// A [`ColorScale`] for temperatures [K].
pub type TemperatureScale = ColorScale;

impl ColorScale {
    pub fn new(min: f64, max: f64) -> Self {
        ColorScale { min, max }
    }

    /// The range of the finite entries of `values` (`[0, 1]` when there are none).
    pub fn from_values(values: &[f64]) -> Self {
        let (lo, hi) = values
            .iter()
            .filter(|v| v.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| (lo.min(v), hi.max(v)));
        if lo <= hi {
            ColorScale { min: lo, max: hi }
        } else {
            ColorScale { min: 0.0, max: 1.0 }
        }
    }

    /// Position of `v` in the range, in [0, 1] (0.5 for a degenerate range).
    pub fn normalize(&self, v: f64) -> f64 {
        let span = self.max - self.min;
        if span.abs() <= f64::MIN_POSITIVE || !span.is_finite() {
            0.5
        } else {
            ((v - self.min) / span).clamp(0.0, 1.0)
        }
    }

    /// Colour of `v` (sRGBA).
    pub fn color(&self, v: f64) -> [u8; 4] {
        inferno(self.normalize(v))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ends_and_clamping() {
        assert_eq!(inferno(0.0), [0, 0, 4, 255]);
        assert_eq!(inferno(1.0), [252, 255, 164, 255]);
        assert_eq!(inferno(-3.0), inferno(0.0));
        assert_eq!(inferno(7.0), inferno(1.0));
        assert_eq!(inferno(f64::NAN), inferno(0.0));
        // Knot 4 of 8 is the middle.
        assert_eq!(inferno(0.5), [186, 54, 85, 255]);
    }

    #[test]
    fn brightness_increases() {
        let luma = |c: [u8; 4]| 0.2126 * c[0] as f64 + 0.7152 * c[1] as f64 + 0.0722 * c[2] as f64;
        let mut prev = -1.0;
        for k in 0..=100 {
            let l = luma(inferno(k as f64 / 100.0));
            assert!(l >= prev, "luma not monotone at {k}");
            prev = l;
        }
    }

    #[test]
    fn viridis_ends() {
        assert_eq!(viridis(0.0), [68, 1, 84, 255]);
        assert_eq!(viridis(1.0), [253, 231, 37, 255]);
        assert_eq!(viridis(0.5), [33, 144, 141, 255]);
    }

    #[test]
    fn scale() {
        let s = ColorScale::from_values(&[300.0, f64::NAN, 400.0, 350.0]);
        assert_eq!(s, ColorScale::new(300.0, 400.0));
        assert_eq!(s.normalize(350.0), 0.5);
        assert_eq!(ColorScale::new(1.0, 1.0).normalize(5.0), 0.5);
        assert_eq!(ColorScale::from_values(&[]), ColorScale::new(0.0, 1.0));
    }
}
