//! Depth sensor models: clean, `basic` noise, and the Kinect v1 structured-light simulation.
//!
//! The Kinect model follows Blensor's (Gschwandtner et al., 2011) description of the Kinect v1:
//!
//! 1. **Projector shadows.** The IR projector sits `projector_offset` (0.075 m along camera +x)
//!    beside the IR camera. A pixel is valid only if the projector also sees its surface point.
//!    The shadow falls on the far surface beside an occluding edge, on the side of the occluder
//!    that faces away from the projector (with the projector at +x: left of objects in the image).
//! 2. **Range and obliqueness.** Depth outside `min_range..max_range` gives no reading; a surface
//!    seen at an incidence angle above `oblique_start_deg` drops out with a probability that
//!    rises linearly to 1 at `oblique_end_deg`.
//! 3. **Disparity.** Depth becomes disparity `d = fx * b / z` (pixels, `b` = baseline = length of
//!    `projector_offset`), plus Gaussian noise of `disparity_noise_px` per pixel.
//! 4. **9x9 window over the dot pattern.** The projector's pseudo-random dot pattern (density
//!    `dot_density`, fixed per device by `pattern_seed`) marks the pixels that carry a
//!    measurement. A pixel is valid only if at least `min_valid_fraction` (2/3) of the dots in its
//!    `window` x `window` neighbourhood are valid and agree with its (noise-free) disparity within
//!    `inlier_threshold_px`; this erodes edges and thin parts and leaves holes. Its disparity is
//!    the Gaussian-weighted (`weight_sigma_px`) mean of those inlier dots.
//! 5. **Quantisation.** The disparity is rounded to `quantisation_px` (1/8 pixel) and turned back
//!    into depth, so the depth error grows with the square of the distance (one step is
//!    `z^2 * q / (fx * b)`: 3.2 mm at 1 m and 12.7 mm at 2 m with fx = 525 px) and steps are
//!    visible at range.
//!
//! The `basic` model of the paper's ablation is the clean depth plus Gaussian noise
//! (`basic_sigma`) where edge pixels (a 4-neighbour differs by more than `basic_edge_threshold`
//! or has no reading) are removed with probability `basic_edge_drop` and otherwise get the larger
//! noise `basic_edge_sigma`.
//!
//! Every random draw comes from `rng::stream(seed, row)`, so results depend only on the seed.

use rand::RngExt;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;
use shapegrasp_geometry::math::Vec3;
use shapegrasp_geometry::rng;

use crate::camera::Camera;
use crate::depth::DepthImage;
use crate::error::{Result, SensorError};
use crate::render::{Rendering, Scene};

/// Which sensor model turns a clean rendering into a depth image.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum SensorMode {
    /// The rendered depth as is.
    #[default]
    Clean,
    /// Clean depth plus Gaussian noise and noisy, partly removed edge pixels.
    Basic,
    /// The Kinect v1 structured-light model.
    Kinect,
}

impl std::str::FromStr for SensorMode {
    type Err = SensorError;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "clean" => Ok(Self::Clean),
            "basic" => Ok(Self::Basic),
            "kinect" => Ok(Self::Kinect),
            _ => Err(SensorError::invalid(
                "sensor",
                format!("unknown sensor mode `{s}` (clean, basic, kinect)"),
            )),
        }
    }
}

/// All parameters of the sensor models, with Kinect v1 defaults. Lengths in metres, angles in
/// degrees, disparities in pixels of the depth camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KinectConfig {
    /// Projector position in the camera frame (m). Default (0.075, 0, 0): baseline 7.5 cm along +x.
    pub projector_offset: Vec3,
    /// A surface point counts as lit if the projector's ray reaches within this distance of it (m).
    pub shadow_tolerance: f32,
    /// Nearest valid depth (m). Default 0.5.
    pub min_range: f32,
    /// Farthest valid depth (m). Default 4.0.
    pub max_range: f32,
    /// Incidence angle (between the view ray and the surface normal) where dropouts begin. Default 70.
    pub oblique_start_deg: f32,
    /// Incidence angle from which every pixel drops out. Default 85.
    pub oblique_end_deg: f32,
    /// Standard deviation of the per-pixel disparity noise before window averaging (px). Default
    /// 0.25, which gives about 2 mm depth noise at 1 m and 6 mm at 2 m after averaging and
    /// quantisation, close to measured Kinect v1 axial noise (Nguyen et al. 2012).
    pub disparity_noise_px: f32,
    /// Disparity quantisation step (px). Default 1/8.
    pub quantisation_px: f32,
    /// Side of the correlation window (px, odd). Default 9.
    pub window: usize,
    /// Fraction of pixels that are dots of the projected pattern. Default 0.15.
    pub dot_density: f32,
    /// Seed of the (fixed, per-device) dot pattern.
    pub pattern_seed: u64,
    /// Fraction of the window's dots that must be valid inliers. Default 2/3 (Blensor).
    pub min_valid_fraction: f32,
    /// A window dot is an inlier if its disparity is within this of the centre's (px). Default 1.0.
    pub inlier_threshold_px: f32,
    /// Standard deviation of the Gaussian weights of the window average (px). Default 2.0.
    pub weight_sigma_px: f32,
    /// `basic` mode: depth noise standard deviation (m). Default 0.002.
    pub basic_sigma: f32,
    /// `basic` mode: a 4-neighbour depth jump above this marks an edge pixel (m). Default 0.02.
    pub basic_edge_threshold: f32,
    /// `basic` mode: probability that an edge pixel is removed. Default 0.5.
    pub basic_edge_drop: f32,
    /// `basic` mode: depth noise standard deviation of the edge pixels kept (m). Default 0.01.
    pub basic_edge_sigma: f32,
}

impl Default for KinectConfig {
    fn default() -> Self {
        Self {
            projector_offset: Vec3::new(0.075, 0.0, 0.0),
            shadow_tolerance: 0.002,
            min_range: 0.5,
            max_range: 4.0,
            oblique_start_deg: 70.0,
            oblique_end_deg: 85.0,
            disparity_noise_px: 0.25,
            quantisation_px: 0.125,
            window: 9,
            dot_density: 0.15,
            pattern_seed: 0x4b696e656374,
            min_valid_fraction: 2.0 / 3.0,
            inlier_threshold_px: 1.0,
            weight_sigma_px: 2.0,
            basic_sigma: 0.002,
            basic_edge_threshold: 0.02,
            basic_edge_drop: 0.5,
            basic_edge_sigma: 0.01,
        }
    }
}

impl KinectConfig {
    /// Checks every parameter; the error names the bad one.
    pub fn validate(&self) -> Result<()> {
        let bad = |name: &str, why: &str| {
            Err(SensorError::invalid(format!("KinectConfig::{name}"), why.to_string()))
        };
        if !self.projector_offset.is_finite() || self.projector_offset.length() <= 0.0 {
            return bad("projector_offset", "must be finite and non-zero");
        }
        if !(self.min_range > 0.0 && self.min_range < self.max_range) {
            return bad("min_range", "need 0 < min_range < max_range");
        }
        if !(0.0 <= self.oblique_start_deg
            && self.oblique_start_deg < self.oblique_end_deg
            && self.oblique_end_deg <= 90.0)
        {
            return bad("oblique_start_deg", "need 0 <= start < end <= 90");
        }
        if self.quantisation_px.is_nan() || self.quantisation_px <= 0.0 {
            return bad("quantisation_px", "must be positive");
        }
        if self.window.is_multiple_of(2) || self.window > 31 {
            return bad("window", "must be odd and at most 31");
        }
        if !(self.dot_density > 0.0 && self.dot_density <= 1.0) {
            return bad("dot_density", "must lie in (0, 1]");
        }
        if !(0.0..=1.0).contains(&self.min_valid_fraction) || !(0.0..=1.0).contains(&self.basic_edge_drop) {
            return bad("min_valid_fraction", "fractions and probabilities must lie in [0, 1]");
        }
        let nonneg = [
            ("shadow_tolerance", self.shadow_tolerance),
            ("disparity_noise_px", self.disparity_noise_px),
            ("inlier_threshold_px", self.inlier_threshold_px),
            ("weight_sigma_px", self.weight_sigma_px),
            ("basic_sigma", self.basic_sigma),
            ("basic_edge_threshold", self.basic_edge_threshold),
            ("basic_edge_sigma", self.basic_edge_sigma),
        ];
        for (name, v) in nonneg {
            if !(v >= 0.0 && v.is_finite()) {
                return bad(name, "must be finite and non-negative");
            }
        }
        Ok(())
    }

    /// Baseline between camera and projector (m).
    pub fn baseline(&self) -> f32 {
        self.projector_offset.length()
    }

    /// The depth quantisation step at depth `z` for focal length `fx`: `z^2 q / (fx b)` (m).
    pub fn depth_step(&self, z: f32, fx: f32) -> f32 {
        z * z * self.quantisation_px / (fx * self.baseline())
    }
}

/// Applies a sensor model to a clean rendering of `scene` by `camera` (the scene is needed for
/// the projector shadows of the Kinect model).
pub fn simulate(
    mode: SensorMode,
    rendering: &Rendering,
    scene: &Scene,
    camera: &Camera,
    config: &KinectConfig,
    seed: u64,
) -> Result<DepthImage> {
    rendering.depth.check_fits(camera, "rendering")?;
    config.validate()?;
    Ok(match mode {
        SensorMode::Clean => rendering.depth.clone(),
        SensorMode::Basic => basic(&rendering.depth, config, seed),
        SensorMode::Kinect => kinect(rendering, scene, camera, config, seed),
    })
}

/// The pixels the projector lights: `true` where the ray from the projector to the rendered
/// surface point arrives unblocked. Pixels without depth are `false`.
pub fn projector_visibility(
    rendering: &Rendering,
    scene: &Scene,
    camera: &Camera,
    config: &KinectConfig,
) -> Vec<bool> {
    let w = camera.width as usize;
    let projector = (camera.world_from_camera * config.projector_offset.extend(1.0)).truncate();
    let mut lit = vec![false; rendering.depth.data.len()];
    lit.par_chunks_mut(w).enumerate().for_each(|(v, row)| {
        for (u, out) in row.iter_mut().enumerate() {
            let z = rendering.depth.data[v * w + u];
            if z > 0.0 {
                let p = camera.world_from_camera * camera.backproject(u as f32, v as f32, z).extend(1.0);
                *out = !scene.occluded(projector, p.truncate(), config.shadow_tolerance);
            }
        }
    });
    lit
}

/// The dot pattern: `true` for pixels that carry a projected dot.
pub fn dot_pattern(width: u32, height: u32, config: &KinectConfig) -> Vec<bool> {
    let w = width as usize;
    let mut dots = vec![false; w * height as usize];
    dots.par_chunks_mut(w).enumerate().for_each(|(v, row)| {
        let mut r = rng::stream(config.pattern_seed, v as u64);
        for d in row {
            *d = r.random::<f32>() < config.dot_density;
        }
    });
    dots
}

fn kinect(
    rendering: &Rendering,
    scene: &Scene,
    camera: &Camera,
    cfg: &KinectConfig,
    seed: u64,
) -> DepthImage {
    let (w, h) = (camera.width as usize, camera.height as usize);
    let fb = camera.fx * cfg.baseline();
    let lit = projector_visibility(rendering, scene, camera, cfg);
    let dots = dot_pattern(camera.width, camera.height, cfg);
    let (c0, c1) = (cfg.oblique_start_deg.to_radians().cos(), cfg.oblique_end_deg.to_radians().cos());
    // Noisy disparity of every measurable pixel, NaN where there is none.
    let mut disp = vec![f32::NAN; w * h];
    disp.par_chunks_mut(w).enumerate().for_each(|(v, row)| {
        let mut r = rng::stream(seed, v as u64);
        for (u, out) in row.iter_mut().enumerate() {
            let i = v * w + u;
            // Draw for every pixel so each pixel's noise depends only on seed and position.
            let noise: f32 = StandardNormal.sample(&mut r);
            let drop: f32 = r.random();
            let z = rendering.depth.data[i];
            if z < cfg.min_range || z > cfg.max_range || !lit[i] {
                continue;
            }
            let ray = camera.pixel_ray(u as f32, v as f32).normalize();
            let cos = rendering.normals[i].dot(-ray).abs();
            // Dropout probability rises linearly in angle from the start to the end angle.
            if cos <= c1 {
                continue;
            }
            if cos < c0 {
                let (a, a0, a1) = (cos.acos(), c0.acos(), c1.acos());
                if drop < (a - a0) / (a1 - a0) {
                    continue;
                }
            }
            *out = fb / z + cfg.disparity_noise_px * noise;
        }
    });
    // The inlier test compares noise-free disparities (which surface a dot lies on is geometry;
    // comparing noisy values punched speckle holes into plain tables).
    let clean: Vec<f32> = disp
        .par_iter()
        .zip(&rendering.depth.data)
        .map(|(&d, &z)| if d.is_nan() { f32::NAN } else { fb / z })
        .collect();
    let out = window_filter(&disp, &clean, &dots, w, h, cfg, fb);
    DepthImage { width: camera.width, height: camera.height, data: out }
}

/// The Gaussian weights of the `window` x `window` correlation window, row-major (dy, then dx).
fn window_weights(cfg: &KinectConfig) -> Vec<f32> {
    let half = (cfg.window / 2) as isize;
    let two_s2 = 2.0 * cfg.weight_sigma_px.max(1e-3).powi(2);
    (-half..=half)
        .flat_map(|dy| (-half..=half).map(move |dx| (dx, dy)))
        .map(|(dx, dy)| (-((dx * dx + dy * dy) as f32) / two_s2).exp())
        .collect()
}

/// Step 4 and 5 of the model: the window test over the dots and the weighted, quantised mean.
/// `disp` holds the noisy and `clean` the noise-free disparity of each pixel (NaN = none), `dots`
/// the dot pattern; returns the depth (m, 0 = none).
///
/// Speed: the dots are gathered once into per-row lists (column, clean and noisy disparity,
/// contiguous), and each dot is scattered to the pixels of an output row whose window holds it,
/// so a pixel costs its ~`density x window^2` dots and nothing else (the former per-pixel gather
/// with a binary search per window row dominated the whole simulation). Every pixel receives
/// its dots in the order of a plain scan of its window (rows top to bottom, columns left to
/// right), so the sums and the result are bit for bit those of the direct definition (tested
/// against it).
fn window_filter(
    disp: &[f32],
    clean: &[f32],
    dots: &[bool],
    w: usize,
    h: usize,
    cfg: &KinectConfig,
    fb: f32,
) -> Vec<f32> {
    let half = cfg.window / 2;
    let weights = window_weights(cfg);
    let q = cfg.quantisation_px;
    // Dots of each row as one compressed-row list: row y holds entries start[y]..start[y + 1].
    let n_dots = dots.iter().filter(|&&d| d).count();
    let mut start = Vec::with_capacity(h + 1);
    let (mut col, mut dclean, mut ddisp) =
        (Vec::with_capacity(n_dots), Vec::with_capacity(n_dots), Vec::with_capacity(n_dots));
    for y in 0..h {
        start.push(col.len());
        for x in 0..w {
            let j = y * w + x;
            if dots[j] {
                col.push(x as u32);
                dclean.push(clean[j]);
                ddisp.push(disp[j]);
            }
        }
    }
    start.push(col.len());
    let mut out = vec![0f32; w * h];
    // Per output row, dot by dot (rows of the window top to bottom, dots left to right), each dot
    // adds to the accumulators of the <= `window` pixels whose window holds it: branch-free over
    // contiguous pixels, and every pixel still receives its dots in scan order.
    out.par_chunks_mut(w).enumerate().for_each_init(
        || (vec![0u32; w], vec![0u32; w], vec![0f32; w], vec![0f32; w]),
        |(total, inliers, sw, swd), (v, row)| {
            total.fill(0);
            inliers.fill(0);
            sw.fill(0.0);
            swd.fill(0.0);
            let centre = &clean[v * w..(v + 1) * w];
            for y in v.saturating_sub(half)..=(v + half).min(h - 1) {
                let wrow = &weights[(y + half - v) * cfg.window..][..cfg.window];
                for e in start[y]..start[y + 1] {
                    let x = col[e] as usize;
                    let (c, d) = (dclean[e], ddisp[e]);
                    let (u0, u1) = (x.saturating_sub(half), (x + half).min(w - 1));
                    for u in u0..=u1 {
                        let wk = wrow[x + half - u];
                        let inlier = (c - centre[u]).abs() <= cfg.inlier_threshold_px;
                        total[u] += 1;
                        inliers[u] += inlier as u32;
                        sw[u] += if inlier { wk } else { 0.0 };
                        swd[u] += if inlier { wk * d } else { 0.0 };
                    }
                }
            }
            for (u, o) in row.iter_mut().enumerate() {
                let (n, k, sw) = (total[u], inliers[u], sw[u]);
                if centre[u].is_nan() || n == 0 || (k as f32) < cfg.min_valid_fraction * n as f32 || sw <= 0.0
                {
                    continue;
                }
                let dq = (swd[u] / sw / q).round() * q;
                if dq > 0.0 {
                    *o = fb / dq;
                }
            }
        },
    );
    out
}

/// The `basic` sensor model on a clean depth image: Gaussian depth noise and noisy, partly
/// removed edge pixels (needs no scene, unlike the Kinect model).
pub fn basic(depth: &DepthImage, cfg: &KinectConfig, seed: u64) -> DepthImage {
    let (w, h) = (depth.width as usize, depth.height as usize);
    let d = &depth.data;
    let mut out = vec![0f32; w * h];
    out.par_chunks_mut(w).enumerate().for_each(|(v, row)| {
        let mut r = rng::stream(seed, v as u64);
        for (u, o) in row.iter_mut().enumerate() {
            let noise: f32 = StandardNormal.sample(&mut r);
            let drop: f32 = r.random();
            let z = d[v * w + u];
            if z <= 0.0 {
                continue;
            }
            let neighbours = [
                (u > 0).then(|| d[v * w + u - 1]),
                (u + 1 < w).then(|| d[v * w + u + 1]),
                (v > 0).then(|| d[(v - 1) * w + u]),
                (v + 1 < h).then(|| d[(v + 1) * w + u]),
            ];
            let edge =
                neighbours.iter().flatten().any(|&n| n <= 0.0 || (n - z).abs() > cfg.basic_edge_threshold);
            let sigma = if edge {
                if drop < cfg.basic_edge_drop {
                    continue;
                }
                cfg.basic_edge_sigma
            } else {
                cfg.basic_sigma
            };
            *o = (z + sigma * noise).max(0.0);
        }
    });
    DepthImage { width: depth.width, height: depth.height, data: out }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::look_at;
    use crate::render::{RenderOptions, render};
    use shapegrasp_geometry::math::Mat4;
    use shapegrasp_geometry::primitives;

    /// The direct definition of the window step: every pixel of the window in order.
    fn window_filter_direct(
        disp: &[f32],
        clean: &[f32],
        dots: &[bool],
        w: usize,
        h: usize,
        cfg: &KinectConfig,
        fb: f32,
    ) -> Vec<f32> {
        let half = (cfg.window / 2) as isize;
        let weights = window_weights(cfg);
        let mut out = vec![0f32; w * h];
        for v in 0..h as isize {
            for u in 0..w as isize {
                let dc = clean[(v * w as isize + u) as usize];
                if dc.is_nan() {
                    continue;
                }
                let (mut total, mut inliers, mut sw, mut swd) = (0u32, 0u32, 0f32, 0f32);
                for dy in -half..=half {
                    for dx in -half..=half {
                        let (x, y) = (u + dx, v + dy);
                        if x < 0 || y < 0 || x >= w as isize || y >= h as isize {
                            continue;
                        }
                        let j = (y * w as isize + x) as usize;
                        if !dots[j] {
                            continue;
                        }
                        total += 1;
                        if (clean[j] - dc).abs() <= cfg.inlier_threshold_px {
                            let wk = weights[((dy + half) * cfg.window as isize + dx + half) as usize];
                            inliers += 1;
                            sw += wk;
                            swd += wk * disp[j];
                        }
                    }
                }
                if total == 0 || (inliers as f32) < cfg.min_valid_fraction * total as f32 || sw <= 0.0 {
                    continue;
                }
                let dq = (swd / sw / cfg.quantisation_px).round() * cfg.quantisation_px;
                if dq > 0.0 {
                    out[(v * w as isize + u) as usize] = fb / dq;
                }
            }
        }
        out
    }

    #[test]
    fn window_filter_equals_its_direct_definition() {
        // A box on a table seen obliquely at 160x120 (edges, shadows, dropouts, image borders),
        // with a noisy disparity field and holes; window sizes 9 and 5, two densities.
        let mesh = primitives::cuboid(Vec3::new(0.08, 0.05, 0.12));
        let mut scene = crate::render::Scene::new().with_table(0.0);
        scene.add_mesh(&mesh, &Mat4::from_translation(Vec3::new(0.0, 0.0, 0.06))).unwrap();
        let mut cam = Camera::kinect_v1(
            look_at(Vec3::new(0.35, -0.45, 0.5), Vec3::new(0.0, 0.0, 0.05), Vec3::Z).unwrap(),
        );
        (cam.width, cam.height, cam.fx, cam.fy, cam.cx, cam.cy) =
            (160, 120, cam.fx / 4.0, cam.fy / 4.0, 79.5, 59.5);
        let r = render(&scene, &cam, &RenderOptions::default());
        let (w, h) = (160, 120);
        for (window, density) in [(9, 0.15), (5, 0.4)] {
            let cfg = KinectConfig { window, dot_density: density, ..KinectConfig::default() };
            let fb = cam.fx * cfg.baseline();
            let dots = dot_pattern(cam.width, cam.height, &cfg);
            let mut rng = rng::seeded(5);
            let clean: Vec<f32> = r
                .depth
                .data
                .iter()
                .map(|&z| if z > 0.0 && rng.random::<f32>() > 0.05 { fb / z } else { f32::NAN })
                .collect();
            let disp: Vec<f32> = clean
                .iter()
                .map(|&d| {
                    let n: f32 = StandardNormal.sample(&mut rng);
                    d + 0.25 * n
                })
                .collect::<Vec<f32>>();
            let fast = window_filter(&disp, &clean, &dots, w, h, &cfg, fb);
            let direct = window_filter_direct(&disp, &clean, &dots, w, h, &cfg, fb);
            let valid = direct.iter().filter(|&&z| z > 0.0).count();
            assert!(valid > w * h / 2 && valid < w * h, "window {window}: {valid} valid pixels");
            let same = fast.iter().zip(&direct).all(|(a, b)| a.to_bits() == b.to_bits());
            assert!(same, "window {window}: fast and direct filters differ");
        }
    }
}
