//! Benchmarks of the estimator's hot path, each beside a baseline in the same run.
//!
//! - `ewrls_update/fixed3`: one 3-parameter EWRLS update (eq. 4.5) with nalgebra fixed sizes,
//!   against `ewrls_update/dynamic3`, the same arithmetic on heap-allocated `DMatrix`/`DVector`.
//! - `estimator_sample/fixed`: one full estimator sample as the slave runs it — filter bank
//!   (x, ẋ, F), gate, EWRLS update, adaptive λ, e_est — against `estimator_sample/dynamic`, the
//!   same pipeline built on the dynamic-size update.
//!
//! Run: `cargo bench -p teleop-control --bench estimator`. Figures: docs/BENCHMARKS.md.

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{DMatrix, DVector, SVector, Vector3};
use std::hint::black_box;
use teleop_control::estimator::{Estimator, EstimatorConfig, Sample};
use teleop_control::ewrls::Ewrls;
use teleop_control::filter::FilterBank;
use teleop_control::forgetting::{AdaptiveLambda, Forgetting};
use teleop_control::model::{hc_force, Model};

/// 1024 in-contact Hunt-Crossley samples along an eq. 4.11-like path.
fn samples() -> Vec<Sample> {
    (0..1024)
        .map(|i| {
            let t = i as f64 / 200.0;
            let x = 4.5 + 1.2 * (3.77 * t).sin() + 1.0 * (9.42 * t).sin();
            let xd = 4.52 * (3.77 * t).cos() + 9.42 * (9.42 * t).cos();
            Sample {
                x_mm: x,
                xdot_mm_s: xd,
                force_n: hc_force(0.08, 1.5e-4, 1.6, x, xd) + 0.01 * ((i * 37 % 11) as f64 - 5.0),
            }
        })
        .collect()
}

/// The baseline: eq. 4.5 with dynamically sized matrices.
struct DynEwrls {
    theta: DVector<f64>,
    p: DMatrix<f64>,
}

impl DynEwrls {
    fn new(theta0: &[f64]) -> Self {
        DynEwrls {
            theta: DVector::from_column_slice(theta0),
            p: DMatrix::identity(theta0.len(), theta0.len()),
        }
    }

    fn update(&mut self, phi: &DVector<f64>, y: f64, lambda: f64) -> f64 {
        let p_phi = &self.p * phi;
        let phi_t_p = phi.transpose() * &self.p;
        let l = &p_phi / (lambda + phi.dot(&p_phi));
        self.p = (&self.p - &l * phi_t_p) / lambda;
        let innovation = y - phi.dot(&self.theta);
        self.theta += l * innovation;
        innovation
    }
}

/// The baseline full sample: the same pipeline on [`DynEwrls`].
struct DynEstimator {
    filter: FilterBank,
    ewrls: DynEwrls,
    lambda: AdaptiveLambda,
    e_last: f64,
}

impl DynEstimator {
    fn step(&mut self, s: &Sample) -> f64 {
        let s = self.filter.filter(s);
        let lambda = self.lambda.lambda(self.e_last);
        let gated = s.x_mm > 0.0 && s.force_n > 0.1;
        if gated {
            let phi = DVector::from_column_slice(&[1.0, s.xdot_mm_s, s.x_mm.ln()]);
            self.ewrls.update(&phi, s.force_n.ln(), lambda);
        }
        let k = self.ewrls.theta[0].exp();
        let e = s.force_n
            - hc_force(
                k,
                self.ewrls.theta[1] * k,
                self.ewrls.theta[2],
                s.x_mm,
                s.xdot_mm_s,
            );
        if gated {
            self.e_last = e;
        }
        e
    }
}

fn bench_update(c: &mut Criterion) {
    let data = samples();
    let phis: Vec<(SVector<f64, 3>, f64)> = data
        .iter()
        .map(|s| (Vector3::new(1.0, s.xdot_mm_s, s.x_mm.ln()), s.force_n.ln()))
        .collect();
    let dphis: Vec<(DVector<f64>, f64)> = phis
        .iter()
        .map(|(p, y)| (DVector::from_column_slice(p.as_slice()), *y))
        .collect();
    let mut g = c.benchmark_group("ewrls_update");
    g.bench_function("fixed3", |b| {
        let mut e = Ewrls::new(Vector3::new(0.5f64.ln(), 0.02, 2.0), 1.0);
        let mut i = 0;
        b.iter(|| {
            let (phi, y) = &phis[i & 1023];
            i += 1;
            black_box(e.update(black_box(phi), black_box(*y), black_box(0.995)))
        })
    });
    g.bench_function("dynamic3", |b| {
        let mut e = DynEwrls::new(&[0.5f64.ln(), 0.02, 2.0]);
        let mut i = 0;
        b.iter(|| {
            let (phi, y) = &dphis[i & 1023];
            i += 1;
            black_box(e.update(black_box(phi), black_box(*y), black_box(0.995)))
        })
    });
    g.finish();
}

fn bench_sample(c: &mut Criterion) {
    let data = samples();
    let mut g = c.benchmark_group("estimator_sample");
    g.bench_function("fixed", |b| {
        let cfg =
            EstimatorConfig::reference(Model::Hc, Forgetting::Adaptive(AdaptiveLambda::default()));
        let mut est = Estimator::new(cfg).unwrap();
        let mut filter = FilterBank::coherent(10.0, 200.0).unwrap();
        let mut i = 0;
        b.iter(|| {
            let s = &data[i & 1023];
            i += 1;
            black_box(est.step(&filter.filter(black_box(s))))
        })
    });
    g.bench_function("dynamic", |b| {
        let mut est = DynEstimator {
            filter: FilterBank::coherent(10.0, 200.0).unwrap(),
            ewrls: DynEwrls::new(&[0.5f64.ln(), 0.02, 2.0]),
            lambda: AdaptiveLambda::default(),
            e_last: 0.0,
        };
        let mut i = 0;
        b.iter(|| {
            let s = &data[i & 1023];
            i += 1;
            black_box(est.step(black_box(s)))
        })
    });
    g.finish();
}

criterion_group!(benches, bench_update, bench_sample);
criterion_main!(benches);
