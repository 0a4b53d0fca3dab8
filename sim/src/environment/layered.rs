//! Layered tissue: a stack of Hunt-Crossley layers by depth, each with its own K, B, n.
//!
//! Layer i starts at depth `d_i` below the surface (`d_0 = 0`) and ends where the next starts.
//! Inside layer i the force follows that layer's law, offset so that the force is continuous
//! across the boundary (ours; the thesis's tissue model TSC-10 has epidermis, dermis and
//! subcutaneous layers, §6.2.1):
//!
//! `S(p) = S_i + k_i (pⁿⁱ − d_iⁿⁱ)`,  `D(p) = D_i + b_i (pⁿⁱ − d_iⁿⁱ)`,  `F = max(0, S + D ṗ)`
//!
//! where `S_i`, `D_i` are the static force and the damping coefficient reached at `d_i` by the
//! layers above. Layer 0 is plain Hunt-Crossley (eq. 4.2); the local stiffness dS/dp is always
//! `k_i n_i pⁿⁱ⁻¹`, the law of the layer at the current depth. `d_iⁿⁱ` is computed once; `pⁿⁱ`
//! comes from a [`Power`] cache ([`super::transcendental`]).

use super::transcendental::Power;

/// One layer. Units: K in N/mm^n, B in N·s/mm^(n+1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Layer {
    /// Depth below the surface where this layer starts, in mm.
    pub depth_mm: f64,
    /// Stiffness K in N/mm^n.
    pub k: f64,
    /// Damping B in N·s/mm^(n+1).
    pub b: f64,
    /// Exponent n.
    pub n: f64,
}

/// A stack of layers (validated: non-empty, first at depth 0, depths strictly increasing).
#[derive(Debug, Clone, PartialEq)]
pub struct Layered {
    layers: Vec<Layer>,
    /// Static force and damping coefficient at the top of each layer, and d_iⁿⁱ.
    offsets: Vec<(f64, f64, f64)>,
    /// Surface position along the tool axis in mm.
    pub surface_mm: f64,
    /// pⁿ of the layer at the last depth.
    pow: Power,
}

impl Layered {
    /// Build from validated layers (see `environment::config` for the checks).
    pub(crate) fn new(layers: Vec<Layer>, surface_mm: f64) -> Self {
        let mut offsets = Vec::with_capacity(layers.len());
        let (mut s, mut d) = (0.0, 0.0);
        for (i, l) in layers.iter().enumerate() {
            if i > 0 {
                let prev = &layers[i - 1];
                let dn = l.depth_mm.powf(prev.n) - prev.depth_mm.powf(prev.n);
                s += prev.k * dn;
                d += prev.b * dn;
            }
            offsets.push((s, d, l.depth_mm.powf(l.n)));
        }
        Layered {
            layers,
            offsets,
            surface_mm,
            pow: Power::default(),
        }
    }

    /// Exact `powf` at every call when `on` (the baseline), the cache otherwise.
    pub fn set_reference_physics(&mut self, on: bool) {
        self.pow.set_reference(on);
    }

    /// The layers, top first.
    pub fn layers(&self) -> &[Layer] {
        &self.layers
    }

    /// Index of the layer at penetration `p_mm` (0 above the surface).
    pub fn layer_index(&self, p_mm: f64) -> usize {
        self.layers
            .iter()
            .rposition(|l| p_mm >= l.depth_mm)
            .unwrap_or(0)
    }

    /// Contact force in N (≥ 0).
    pub fn force_n(&mut self, x_tool_mm: f64, xdot_mm_s: f64) -> f64 {
        let p = x_tool_mm - self.surface_mm;
        if p.is_nan() || p <= 0.0 {
            return 0.0;
        }
        let i = self.layer_index(p);
        let l = &self.layers[i];
        let (s0, d0, top_n) = self.offsets[i];
        let dn = self.pow.pow(p, l.n) - top_n;
        let f = (s0 + l.k * dn) + (d0 + l.b * dn) * xdot_mm_s;
        if f.is_finite() {
            f.max(0.0)
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn three() -> Layered {
        Layered::new(
            vec![
                Layer {
                    depth_mm: 0.0,
                    k: 0.3,
                    b: 3e-4,
                    n: 1.2,
                },
                Layer {
                    depth_mm: 2.0,
                    k: 0.1,
                    b: 1e-4,
                    n: 1.5,
                },
                Layer {
                    depth_mm: 6.0,
                    k: 0.05,
                    b: 2e-4,
                    n: 1.9,
                },
            ],
            1.0,
        )
    }

    #[test]
    fn force_is_continuous_across_boundaries() {
        let mut env = three();
        for d in [2.0, 6.0] {
            for v in [0.0, 10.0, -3.0] {
                let x = env.surface_mm + d;
                let below = env.force_n(x - 1e-9, v);
                let above = env.force_n(x + 1e-9, v);
                assert!(
                    (below - above).abs() < 1e-6,
                    "at {d} mm, v {v}: {below} vs {above}"
                );
            }
        }
    }

    #[test]
    fn each_layer_has_its_own_law() {
        let mut env = three();
        for (p, i) in [(1.0, 0), (3.0, 1), (8.0, 2)] {
            assert_eq!(env.layer_index(p), i);
            let l = env.layers()[i];
            let x = env.surface_mm + p;
            let h = 1e-5;
            let slope = (env.force_n(x + h, 0.0) - env.force_n(x - h, 0.0)) / (2.0 * h);
            let expect = l.k * l.n * p.powf(l.n - 1.0);
            assert!(
                (slope - expect).abs() < 1e-5 * expect.max(1.0),
                "{p}: {slope} {expect}"
            );
            // Damping coefficient slope is that layer's b too.
            let dslope = ((env.force_n(x + h, 1.0) - env.force_n(x + h, 0.0))
                - (env.force_n(x - h, 1.0) - env.force_n(x - h, 0.0)))
                / (2.0 * h);
            let dexpect = l.b * l.n * p.powf(l.n - 1.0);
            assert!((dslope - dexpect).abs() < 1e-6, "{p}: {dslope} {dexpect}");
        }
        // Layer 0 is plain Hunt-Crossley from the surface.
        let f = env.force_n(env.surface_mm + 1.5, 4.0);
        let hc = 0.3 * 1.5f64.powf(1.2) + 3e-4 * 1.5f64.powf(1.2) * 4.0;
        assert!((f - hc).abs() < 1e-12);
    }

    #[test]
    fn force_is_never_negative() {
        let mut env = three();
        for i in 0..200 {
            let x = -2.0 + i as f64 * 0.07;
            for v in [-1e4, -50.0, 0.0, 50.0] {
                assert!(env.force_n(x, v) >= 0.0);
            }
        }
        assert_eq!(env.force_n(0.5, 10.0), 0.0);
    }
}
