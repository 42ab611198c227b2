//! Smoke test of `swrc physics contacts` at a small size: an 800 nm film of 10 nm cells, one
//! contact driven by narrow-band pulses at k0 = 0.02 and 0.04 nm^-1, two detectors; each
//! packet reaches the nearer detector first, at about the group velocity of the arriving
//! band, and the larger-k packet is faster (v_g grows with k).

use swrc::validation::{Carrier, ContactsSetup, contacts_check};

#[test]
fn wave_packets_arrive_at_the_group_velocity() {
    let setup = ContactsSetup {
        cells: 80,
        cell: 10e-9,
        absorbing: 200e-9,
        distances: [100e-9, 200e-9],
        source_x: -100e-9,
        k0: 0.02e9,
        sigma: 0.25e-9,
        duration: 1.8e-9,
        second: Some(Carrier {
            k0: 0.04e9,
            sigma: 0.25e-9,
            duration: 1.6e-9,
        }),
        relax: 0.2e-9,
        dt: 2e-12,
        sample: 10e-12,
        threads: 1,
    };
    let c = contacts_check(&setup).unwrap();
    eprintln!("{c}");
    assert_eq!(c.packets.len(), 2);
    for p in &c.packets {
        assert!(p.delays_s.iter().all(|d| d.is_finite() && *d > 0.0), "{c}");
        assert!(p.delays_s[1] > p.delays_s[0], "{c}");
        assert!(p.peak_amplitude.iter().all(|a| *a > 1e-6 && *a < 0.5));
        // A broadband front would arrive several times faster than the packet.
        assert!(p.rel_err.abs() < 0.3, "{c}");
    }
    assert!(
        c.packets[1].velocity_m_per_s > c.packets[0].velocity_m_per_s,
        "{c}"
    );
    assert!(c.v0_extrapolated_m_per_s.is_some_and(f64::is_finite));
    // The figures do not depend on the thread count.
    let two = contacts_check(&ContactsSetup {
        threads: 2,
        second: None,
        ..setup
    })
    .unwrap();
    assert_eq!(two.delays_s, c.delays_s);
}
