//! One input step (Nv = 8 slots on Np = 8 contacts) of each device backend on its own, the part of `swrc bench`'s whole-protocol time that scales with the steps.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use swrc::device::{ContactStates, Device};
use swrc::geometry::ContactRing;
use swrc::micromag::{Integrator, LlgDevice, LlgSpec};
use swrc::physics::reference_current_density;
use swrc::reservoir::encoder::{Encoder, InputScale};
use swrc::reservoir::mask::MaskValues;
use swrc::response::device::{ResponseDevice, ResponseSpec};
use swrc::response::kernels::KernelKind;
use swrc::tasks::narma;

const NP: usize = 8;
const NV: usize = 8;
const THETA: f64 = 0.2e-9;
const RADIUS: f64 = 20e-9;
const SEED: u64 = 1;
/// Distinct input steps cycled through, so that the device never sees a constant drive.
const STEPS: usize = 64;

/// The currents of `STEPS` input steps, `[step][slot][contact]`, as the protocol's encoder
/// makes them: a seeded {0,1} mask times U ~ Uniform(0, 0.5) times 2 jc.
fn drive() -> Vec<Vec<f64>> {
    let encoder = Encoder::seeded(
        NP,
        NV,
        MaskValues::ZeroOne,
        SEED,
        1,
        2.0 * reference_current_density(RADIUS),
    )
    .unwrap();
    narma::uniform_input(STEPS, 0.0, 0.5, SEED)
        .iter()
        .map(|&u| {
            let mut currents = vec![0.0; NP * NV];
            encoder
                .encode(&[u], InputScale::IDENTITY, &mut currents)
                .unwrap();
            currents
        })
        .collect()
}

/// Times one `process` call per iteration, cycling through `drive()` without resets; the
/// device is driven for `prime` steps first so that its history (or the RK45 step size)
/// is in its steady state.
fn bench_device(c: &mut Criterion, name: &str, device: &mut dyn Device, prime: usize) {
    let steps = drive();
    let mut out = ContactStates::new(NP);
    for s in steps.iter().cycle().take(prime) {
        device.process(s, &mut out).unwrap();
    }
    let mut next = steps.iter().cycle();
    let mut group = c.benchmark_group("device_step");
    // One element = one slot, so the rate reads as slots per second.
    group.throughput(Throughput::Elements(NV as u64));
    if name.starts_with("llg") {
        // Hundreds of ms per step: criterion's 100 samples would take minutes.
        group.sample_size(10);
    }
    group.bench_function(name, |b| {
        b.iter(|| {
            device
                .process(black_box(next.next().unwrap()), &mut out)
                .unwrap();
            black_box(out.mx[0])
        })
    });
    group.finish();
}

fn response_step(c: &mut Criterion) {
    // The paper's ring (r0 = 250 nm) and dipole kernel, as `RunConfig::default()` has them.
    let ring = ContactRing::new(NP, 250e-9, RADIUS).unwrap();
    let spec = ResponseSpec::new(ring, THETA, KernelKind::Dipole);
    let mut device = ResponseDevice::new(spec).unwrap();
    // More slots than the kept history (~1000), so every block of the partitioned
    // convolution is in use.
    let prime = 2 * device.history_slots() / NV + 1;
    bench_device(c, "response_np8_nv8", &mut device, prime);
}

/// A 32 x 32 film of 10 nm cells (the unit tests' small film) with the 8 contacts on a
/// ring of 80 nm, clear of the 40 nm absorbing edges.
fn llg_spec(integrator: Integrator) -> LlgSpec {
    let ring = ContactRing::new(NP, 80e-9, RADIUS).unwrap();
    let mut spec = LlgSpec::new(ring, THETA);
    spec.mesh = 32;
    spec.cell = 10e-9;
    spec.absorbing.width = 40e-9;
    spec.relax_time = 0.2e-9;
    spec.slots_per_step = NV;
    spec.integrator = integrator;
    spec
}

fn llg_step(c: &mut Criterion) {
    // RK45 is the config default; RK4 at the default llg_dt = 0.5 ps has a fixed cost.
    for (name, integrator) in [
        ("llg_32x32_rk45", Integrator::rk45()),
        ("llg_32x32_rk4", Integrator::Rk4 { dt: 0.5e-12 }),
    ] {
        let mut device = LlgDevice::new(llg_spec(integrator)).unwrap();
        bench_device(c, name, &mut device, 2);
    }
}

criterion_group!(benches, response_step, llg_step);
criterion_main!(benches);
