//! Exact slot integration of the response kernels against reference values computed by an
//! independent implementation (tests/data/response_kernels, copied from the shared reference).

use num_complex::Complex64 as C64;
use swrc::physics::Material;
use swrc::response::kernels::{KernelKind, PairKernel};

fn load(name: &str) -> serde_json::Value {
    let path = format!(
        "{}/tests/data/response_kernels/{name}",
        env!("CARGO_MANIFEST_DIR")
    );
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn check(kind: KernelKind, file: &str, tol: f64) {
    let r = load(file);
    let m = Material::default();
    let l0 = m.exchange_length();
    let theta = 0.2e-9 / m.tau0();
    let classes = r["K_first64"].as_object().unwrap();
    let dists = r["distances_nm"].as_array().unwrap();
    let mut worst = 0.0_f64;
    for (c, d) in dists.iter().enumerate() {
        let d_nm = d.as_f64().unwrap();
        let key = format!("class{c}_R{d_nm:.3}nm");
        let want = classes[&key].as_array().unwrap();
        let k = PairKernel::new(
            kind,
            m.reduced_field(),
            m.alpha,
            20e-9 / l0,
            d_nm * 1e-9 / l0,
            m.thickness / l0,
            0.0,
            1.0,
        );
        let scale = want
            .iter()
            .map(|v| C64::new(v[0].as_f64().unwrap(), v[1].as_f64().unwrap()).norm())
            .fold(0.0, f64::max);
        for (l, v) in want.iter().enumerate() {
            let w = C64::new(v[0].as_f64().unwrap(), v[1].as_f64().unwrap());
            let got = k
                .integral(l as f64 * theta, (l + 1) as f64 * theta)
                .unwrap();
            let err = (got - w).norm() / scale;
            worst = worst.max(err);
            assert!(
                err < tol,
                "{key} slot {l}: got {got}, want {w} (rel err {err:e})"
            );
        }
    }
    eprintln!("{file}: worst error relative to the class maximum {worst:e}");
}

#[test]
fn dipole_slot_integrals_match_reference() {
    check(KernelKind::Dipole, "kernel_dipole_default.json", 1e-10);
}

#[test]
fn exchange_slot_integrals_match_reference() {
    check(KernelKind::Exchange, "kernel_exchange_default.json", 1e-10);
}

/// Point sampling (the midpoint rule) gets the near-singular dipole fronts badly wrong:
/// the exact integration is what makes the reference agree.
#[test]
fn point_sampling_fails_at_the_dipole_front() {
    let r = load("kernel_dipole_default.json");
    let m = Material::default();
    let l0 = m.exchange_length();
    let theta = 0.2e-9 / m.tau0();
    let k = PairKernel::new(
        KernelKind::Dipole,
        m.reduced_field(),
        m.alpha,
        20e-9 / l0,
        353.553_390_593_273_6e-9 / l0,
        m.thickness / l0,
        0.0,
        1.0,
    );
    let v = &r["K_first64"]["class2_R353.553nm"][7];
    let want = C64::new(v[0].as_f64().unwrap(), v[1].as_f64().unwrap());
    let midpoint = k.eval(7.5 * theta) * theta;
    assert!(
        (midpoint - want).norm() > 0.5 * want.norm(),
        "midpoint {midpoint} vs {want}"
    );
}
