//! The rendered surface: where the master's virtual environment begins.
//!
//! The model and the surface reach the master a round trip after the slave touched — by then
//! the stylus is already inside, and rendering the estimate at once would make a compressed
//! spring appear under the hand (docs/ARCHITECTURE.md#algorithms-beyond-the-thesis). So on first arrival the virtual surface is put
//! at the stylus (or at the estimate, if the stylus is still outside), and then migrated to the
//! estimate at a bounded speed.

/// The rendered surface's state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RenderedSurface {
    rendered_mm: Option<f64>,
}

impl RenderedSurface {
    /// Updates towards the estimated surface `estimate_mm` with the stylus at `x_mm`, moving at
    /// most `max_deeper_mm` in the direction that deepens the penetration (the surface moving
    /// towards smaller x: this compresses the virtual tissue and must be paid for) and at most
    /// `max_shallower_mm` the other way; returns the rendered surface and how far it moved.
    pub fn step(
        &mut self,
        estimate_mm: f64,
        x_mm: f64,
        max_deeper_mm: f64,
        max_shallower_mm: f64,
    ) -> (f64, f64) {
        let r = self.rendered_mm.get_or_insert(if x_mm > estimate_mm {
            x_mm
        } else {
            estimate_mm
        });
        let ds = (estimate_mm - *r).clamp(-max_deeper_mm.max(0.0), max_shallower_mm.max(0.0));
        *r += ds;
        (*r, ds)
    }

    /// Forgets the surface (a new session or a model reset).
    pub fn reset(&mut self) {
        self.rendered_mm = None;
    }

    /// The rendered surface, once there is one.
    pub fn get(&self) -> Option<f64> {
        self.rendered_mm
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn starts_at_the_stylus_and_migrates_at_the_rate() {
        let mut s = RenderedSurface::default();
        // Stylus 3 mm inside an estimated surface at 0: start at 3, move 2 µm per step.
        assert_eq!(s.step(0.0, 3.0, 0.002, 0.002), (2.998, -0.002));
        for _ in 0..1499 {
            s.step(0.0, 3.0, 0.002, 0.002);
        }
        assert!((s.get().unwrap() - 0.0).abs() < 1e-9);
        // No budget to deepen: it stays; moving shallower is free.
        let mut u = RenderedSurface::default();
        u.step(0.0, 3.0, 0.0, 0.002);
        assert_eq!(u.step(0.0, 3.0, 0.0, 0.002), (3.0, 0.0));
        assert_eq!(u.step(3.5, 3.0, 0.0, 0.002), (3.002, 0.002));
        // Stylus outside: the estimate is used at once.
        let mut t = RenderedSurface::default();
        assert_eq!(t.step(1.0, -2.0, 0.002, 0.002).0, 1.0);
    }
}
