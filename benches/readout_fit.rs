//! One readout fit on a training-sized feature matrix (5000 rows x 128 features: Np = Nv = 8 with m_x and m_x^2), batch least squares and both online RLS forms, the training share of what `swrc bench` times end to end.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use nalgebra::DMatrix;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use swrc::linalg::{DEFAULT_RCOND, LstsqBasis};
use swrc::reservoir::rls::{QrRls, Rls};

const ROWS: usize = 5000;
/// Half are states s, half their squares, as the quadratic readout's features.
const FEATURES: usize = 128;
const SEED: u64 = 1;

/// X = [s, s^2] with s uniform in [-1, 1) (s and s^2 are uncorrelated, so every solver
/// sees a well-conditioned problem and the timings are not about rank cut-offs), and
/// y = X w + 0.01 noise for seeded weights w.
fn data() -> (DMatrix<f64>, DMatrix<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(SEED);
    let half = FEATURES / 2;
    let s = DMatrix::from_fn(ROWS, half, |_, _| rng.random_range(-1.0f64..1.0));
    let x = DMatrix::from_fn(ROWS, FEATURES, |i, j| {
        if j < half {
            s[(i, j)]
        } else {
            s[(i, j - half)].powi(2)
        }
    });
    let w = DMatrix::from_fn(FEATURES, 1, |_, _| rng.random_range(-1.0f64..1.0));
    let noise = DMatrix::from_fn(ROWS, 1, |_, _| 0.01 * rng.random_range(-1.0f64..1.0));
    let y = &x * w + noise;
    (x, y)
}

fn readout_fit(c: &mut Criterion) {
    let (x, y) = data();
    // Row-major copies for the online solvers, which take one row slice at a time.
    let rows: Vec<Vec<f64>> = x.row_iter().map(|r| r.iter().copied().collect()).collect();
    let targets: Vec<f64> = y.iter().copied().collect();
    let size = format!("{ROWS}x{FEATURES}");
    let mut group = c.benchmark_group("readout_fit");
    // Each fit is tens to hundreds of ms; 10 samples keep a run to seconds.
    group.sample_size(10);

    // The batch trainer's fit (`protocol::trainer::Lstsq`): standardise, blocked QR, SVD
    // of R, then the weights.
    group.bench_function(BenchmarkId::new("lstsq", &size), |b| {
        b.iter(|| {
            let basis = LstsqBasis::new(black_box(&x), DEFAULT_RCOND).unwrap();
            basis.solve(black_box(&y)).unwrap()
        })
    });

    // Covariance-form RLS: every row a rank-one update of the (N+1)^2 matrix P.
    group.bench_function(BenchmarkId::new("rls", &size), |b| {
        b.iter(|| {
            let mut rls = Rls::new(FEATURES, 1, 1e-6, 1.0).unwrap();
            for (r, t) in rows.iter().zip(&targets) {
                rls.update(black_box(r), std::slice::from_ref(t)).unwrap();
            }
            rls.readout()
        })
    });

    // Square-root RLS, the protocol's online trainer: Givens rotations into R, then the
    // truncated SVD solve, at the readout node's prior delta = 1e-20.
    group.bench_function(BenchmarkId::new("qr_rls", &size), |b| {
        b.iter(|| {
            let mut rls = QrRls::new(FEATURES, 1, 1e-20, 1.0).unwrap();
            for (r, t) in rows.iter().zip(&targets) {
                rls.update(black_box(r), std::slice::from_ref(t)).unwrap();
            }
            rls.readout_truncated(DEFAULT_RCOND).unwrap()
        })
    });
    group.finish();
}

criterion_group!(benches, readout_fit);
criterion_main!(benches);
