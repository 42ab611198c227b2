//! One evaluation of the micromagnetic effective field (each term, their sum, and the LLG right-hand side) on a small and a medium film: the inner cost of every `llg` solver stage, below what `swrc bench llg` times on the paper's 200 x 200 film.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use swrc::micromag::{
    DemagSpec, EffectiveField, ExchangeSpec, FieldTerm, Llg, Mesh, ParamsSpec, SpinTorqueSpec,
    VectorField, ZeemanSpec,
};
use swrc::physics::{Material, reference_current_density};

const SEED: u64 = 1;

/// (cells per side, cell size): the unit tests' small film and a 640 nm film at the
/// paper's 5 nm cells.
const MESHES: [(usize, f64); 2] = [(32, 10e-9), (128, 5e-9)];

/// Unit vectors tilted from +z by up to ~0.2 rad in random directions, like a driven
/// film (the cost does not depend on m, but the fields stay physical).
fn tilted(n: usize) -> VectorField {
    let mut rng = ChaCha8Rng::seed_from_u64(SEED);
    VectorField::from_fn(n, |_| {
        let (x, y) = (
            0.3 * (rng.random::<f64>() - 0.5),
            0.3 * (rng.random::<f64>() - 0.5),
        );
        let z = (1.0 - x * x - y * y).sqrt();
        [x, y, z]
    })
}

fn field(c: &mut Criterion) {
    let mat = Material::default();
    let mut group = c.benchmark_group("field");
    for (n, cell) in MESHES {
        let mesh = Mesh::new(n, n, 1, cell, cell, mat.thickness).unwrap();
        let label = format!("{n}x{n}");
        let m = tilted(mesh.len());
        let mut h = VectorField::for_mesh(&mesh);
        // One element = one cell, so the rate reads as cells per second.
        group.throughput(Throughput::Elements(mesh.len() as u64));

        let terms: [(&str, Box<dyn FieldTerm>); 3] = [
            (
                "zeeman",
                Box::new(
                    ZeemanSpec {
                        mu0_h: [0.0, 0.0, mat.mu0_h0],
                    }
                    .build(&mesh)
                    .unwrap(),
                ),
            ),
            (
                "exchange",
                Box::new(ExchangeSpec { aex: mat.aex }.build(&mesh).unwrap()),
            ),
            ("demag", Box::new(DemagSpec {}.build(&mesh).unwrap())),
        ];
        for (name, mut term) in terms {
            group.bench_function(BenchmarkId::new(name, &label), |b| {
                b.iter(|| term.set_field(black_box(&m), mat.ms, &mut h))
            });
        }

        let mut total =
            EffectiveField::zeeman_exchange_demag(&mesh, [0.0, 0.0, mat.mu0_h0], mat.aex).unwrap();
        group.bench_function(BenchmarkId::new("total", &label), |b| {
            b.iter(|| total.set_field(black_box(&m), mat.ms, &mut h))
        });

        // The full right-hand side as the `llg` device builds it: the field, per-cell
        // damping and the spin torque, driven at jc under one central contact.
        let mut llg = rhs(&mesh, &mat);
        let mut dmdt = VectorField::for_mesh(&mesh);
        group.bench_function(BenchmarkId::new("llg_torque", &label), |b| {
            b.iter(|| llg.torque(black_box(&m), &mut dmdt))
        });
    }
    group.finish();
}

fn rhs(mesh: &Mesh, mat: &Material) -> Llg {
    let field =
        EffectiveField::zeeman_exchange_demag(mesh, [0.0, 0.0, mat.mu0_h0], mat.aex).unwrap();
    let params = ParamsSpec {
        ms: mat.ms,
        alpha: mat.alpha,
        gamma: mat.gamma,
        absorbing_edges: None,
    }
    .build(mesh)
    .unwrap();
    let stt = SpinTorqueSpec {
        polarization: mat.polarization,
        free_layer_thickness: Some(mat.thickness),
        ..SpinTorqueSpec::default()
    }
    .build(mesh)
    .unwrap();
    let mut llg = Llg::new(field, params, Some(stt)).unwrap();
    let radius = 20e-9;
    let jc = reference_current_density(radius);
    let j = llg.current_density_mut().unwrap();
    for (i, ji) in j.iter_mut().enumerate() {
        let [x, y, _] = mesh.cell_centre(i);
        if x.hypot(y) <= radius {
            *ji = jc;
        }
    }
    llg
}

criterion_group!(benches, field);
criterion_main!(benches);
