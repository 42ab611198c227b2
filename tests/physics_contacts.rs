//! Smoke test of `swrc physics contacts` at a very small size: a 240 nm film, one contact
//! driven at jc, two detectors; the signal reaches the nearer detector first.

use swrc::validation::{ContactsSetup, contacts_check};

#[test]
fn contact_signal_arrives_at_the_nearer_detector_first() {
    let setup = ContactsSetup {
        cells: 48,
        cell: 5e-9,
        absorbing: 30e-9,
        distances: [50e-9, 90e-9],
        source_x: -60e-9,
        duration: 0.3e-9,
        dt: 0.5e-12,
        sample: 5e-12,
    };
    let c = contacts_check(&setup).unwrap();
    eprintln!(
        "{:?} {:?} {:.0} m/s {:.2} s",
        c.delays_s, c.peak_amplitude, c.speed_m_per_s, c.wall_s
    );
    assert!(c.delays_s.iter().all(|d| d.is_finite() && *d > 0.0));
    assert!(c.delays_s[1] > c.delays_s[0], "{:?}", c.delays_s);
    assert!(c.peak_amplitude.iter().all(|a| *a > 1e-6 && *a < 0.5));
}
