//! Unit tests of the tasks (NARMA10, Lorenz-63, metrics, chi-square, capacities), the
//! protocol's schedule and scoring, and the analytic physics checks, through the public API.

mod narma {
    use swrc::tasks::narma::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * (1.0 + b.abs())
    }

    /// Direct transcription of the formula with explicit zero history, as a slow
    /// reference for the incremental implementation.
    fn reference(u: &[f64]) -> Vec<f64> {
        let at = |v: &[f64], i: isize| if i < 0 { 0.0 } else { v[i as usize] };
        let mut y: Vec<f64> = Vec::new();
        for n in -1..(u.len() as isize - 1) {
            let y_n = at(&y, n);
            let s: f64 = (0..10).map(|p| at(&y, n - p)).sum();
            y.push(0.3 * y_n + 0.05 * y_n * s + 1.5 * at(u, n) * at(u, n - 9) + 0.1);
        }
        y
    }

    #[test]
    fn first_steps_by_hand() {
        let u = [0.1, 0.2, 0.3, 0.4];
        let y = narma10(&u);
        assert_eq!(y.len(), 4);
        // y0 = 0.1 (zero history).
        assert!(close(y[0], 0.1, 1e-15));
        // y1 = 0.3*0.1 + 0.05*0.1*0.1 + 1.5*u0*u_{-9}(=0) + 0.1 = 0.03 + 0.0005 + 0.1
        assert!(close(y[1], 0.1305, 1e-15));
        // y2 = 0.3*0.1305 + 0.05*0.1305*(0.1305 + 0.1) + 0.1
        //    = 0.03915 + 0.0015040125 + 0.1
        assert!(close(y[2], 0.1406540125, 1e-15));
        // y3 = 0.3*y2 + 0.05*y2*(y2 + y1 + y0) + 0.1
        //    = 0.04219620375 + 0.05*0.1406540125*0.3711540125 + 0.1
        //    = 0.04219620375 + 0.00261021505568... + 0.1 = 0.14480641880568...
        let y3 = 0.3 * 0.1406540125 + 0.05 * 0.1406540125 * 0.3711540125 + 0.1;
        assert!(close(y3, 0.14480641880568, 1e-13));
        assert!(close(y[3], y3, 1e-15));
        // No dependence on u yet: the cross term needs u[n-9].
        assert_eq!(narma10(&[0.0; 4]), y);
    }

    #[test]
    fn cross_term_enters_at_step_ten() {
        // Only u0 = a and u9 = b nonzero: the first 10 values equal the zero-input
        // series, and y[10] exceeds it by exactly 1.5 a b.
        let (a, b) = (0.4, 0.25);
        let mut u = vec![0.0; 12];
        u[0] = a;
        u[9] = b;
        let y = narma10(&u);
        let y0 = narma10(&[0.0; 12]);
        assert_eq!(&y[..10], &y0[..10]);
        assert!(close(y[10] - y0[10], 1.5 * a * b, 1e-14));
        // y[n+1] depends on u[n]: changing the last input changes nothing.
        let mut u2 = u.clone();
        u2[11] = 0.49;
        assert_eq!(narma10(&u2), y);
    }

    #[test]
    fn matches_slow_reference() {
        let u = uniform_input(5000, 0.0, 0.5, 7);
        let y = narma10(&u);
        let r = reference(&u);
        for (i, (a, b)) in y.iter().zip(&r).enumerate() {
            assert!(close(*a, *b, 1e-12), "step {i}: {a} vs {b}");
        }
    }

    #[test]
    fn bounded_for_standard_input() {
        let u = uniform_input(20_000, 0.0, 0.5, 1);
        let y = narma10(&u);
        assert!(y.iter().all(|v| v.is_finite() && *v > 0.0 && *v < 1.5));
    }

    #[test]
    fn divergence_is_returned_not_hidden() {
        // Constant input 1: 0.5 y^2 - 0.7 y + 1.6 = 0 has no real root, so no
        // fixed point; the series explodes. It must not panic, keep its length,
        // and start finite.
        let u = vec![1.0; 200];
        let y = narma10(&u);
        assert_eq!(y.len(), 200);
        assert!(y[..10].iter().all(|v| v.is_finite()));
        assert!(y.iter().any(|v| !v.is_finite()));
        // The standard input diverges for some seeds too (seed 2 at 11 000 steps).
        let y = narma10(&uniform_input(11_000, 0.0, 0.5, 2));
        assert!(y.iter().any(|v| !v.is_finite()));
        assert!(narma10(&[]).is_empty());
        assert_eq!(narma10(&[0.3]), vec![0.1]);
    }

    #[test]
    fn uniform_input_reproducible_and_in_range() {
        let a = uniform_input(1000, 0.0, 0.5, 123);
        let b = uniform_input(1000, 0.0, 0.5, 123);
        let c = uniform_input(1000, 0.0, 0.5, 124);
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_eq!(&uniform_input(10, 0.0, 0.5, 123)[..], &a[..10]);
        assert!(a.iter().all(|v| (0.0..0.5).contains(v)));
        let mean = a.iter().sum::<f64>() / a.len() as f64;
        assert!((mean - 0.25).abs() < 0.02, "mean {mean}");
        let d = uniform_input(100, -1.0, 1.0, 5);
        assert!(d.iter().all(|v| (-1.0..1.0).contains(v)));
        assert!(d.iter().any(|v| *v < 0.0));
        assert_eq!(uniform_input(3, 2.0, 2.0, 0), vec![2.0; 3]);
    }
}

mod lorenz_system {
    use swrc::tasks::lorenz_system::*;

    fn norm(v: [f64; 3]) -> f64 {
        (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
    }

    #[test]
    fn one_rk4_step_by_hand() {
        // From (1, 1, 1) with dt = 1/40, exact rational arithmetic gives
        //   k1 = (0, 26, -5/3)
        //   k2 = f(1, 1.325, 0.97916..)   = (3.25, 25.6958333.., -1.2861111..)
        //   k3 = f(1.0406.., 1.3212.., 0.98392..) = (2.8057291.., 26.7924065.., -1.2489247..)
        //   k4 = f(1.0701.., 1.6698.., 0.96877..) = (5.9966693.., 27.2574702.., -0.7964689..)
        //   x1 = x0 + dt/6 (k1 + 2 k2 + 2 k3 + k4)
        let p = LorenzParams::default();
        let v = rk4_step(&p, [1.0, 1.0, 1.0], DT);
        let expected = [1.075450532023112, 1.6593081252041169, 0.9686116362706064];
        for i in 0..3 {
            assert!((v[i] - expected[i]).abs() < 1e-14, "{i}: {}", v[i]);
        }
        let traj = integrate(&p, [1.0, 1.0, 1.0], DT, 1);
        assert_eq!(traj, vec![[1.0, 1.0, 1.0], v]);
    }

    #[test]
    fn fourth_order_convergence() {
        // Halving dt shrinks the error at t = 0.5 by about 2^4 (later times mix in
        // error cancellations that blur the observed order).
        let p = LorenzParams::default();
        let x0 = [1.0, 1.0, 1.0];
        let end = |dt: f64| {
            let n = (0.5 / dt).round() as usize;
            *integrate(&p, x0, dt, n).last().unwrap_or(&x0)
        };
        let fine = end(1.0 / 3200.0);
        let e1 = norm(std::array::from_fn(|i| end(0.01)[i] - fine[i]));
        let e2 = norm(std::array::from_fn(|i| end(0.005)[i] - fine[i]));
        let order = (e1 / e2).log2();
        assert!((order - 4.0).abs() < 0.3, "observed order {order}");
    }

    #[test]
    fn origin_attracts_for_rho_below_one() {
        // For rho < 1 the origin is the only fixed point and globally stable.
        let p = LorenzParams {
            rho: 0.5,
            ..LorenzParams::default()
        };
        let traj = integrate(&p, [5.0, -3.0, 10.0], DT, 2000);
        assert!(norm(traj[2000]) < 1e-6, "{:?}", traj[2000]);
        // Lyapunov function V = x^2/sigma + y^2 + z^2 decreases monotonically.
        let v = |s: [f64; 3]| s[0] * s[0] / p.sigma + s[1] * s[1] + s[2] * s[2];
        assert!(traj.windows(2).all(|w| v(w[1]) <= v(w[0])));
    }

    #[test]
    fn fixed_points_are_stationary() {
        let p = LorenzParams::default();
        let c = (p.beta * (p.rho - 1.0)).sqrt();
        for fp in [[c, c, p.rho - 1.0], [-c, -c, p.rho - 1.0], [0.0; 3]] {
            assert!(norm(p.derivative(fp)) < 1e-12);
            let end = integrate(&p, fp, DT, 10)[10];
            assert!(norm(std::array::from_fn(|i| end[i] - fp[i])) < 1e-10);
        }
    }

    #[test]
    fn initial_condition_on_attractor_and_seeded() {
        let a = random_initial_condition(11);
        assert_eq!(a, random_initial_condition(11));
        assert_ne!(a, random_initial_condition(12));
        // Bounding box of the classic attractor.
        let traj = integrate(&LorenzParams::default(), a, DT, 4000);
        for s in &traj {
            assert!(s[0].abs() < 25.0 && s[1].abs() < 30.0, "{s:?}");
            assert!(s[2] > 0.0 && s[2] < 55.0, "{s:?}");
        }
        // Points drift far from their start: chaos, not a fixed point or cycle.
        assert!(norm(a) > 1.0);
    }

    #[test]
    fn largest_lyapunov_exponent() {
        // Benettin: a reference and a companion trajectory d0 apart; after every
        // step, accumulate ln(d / d0) and rescale the companion back to d0.
        let p = LorenzParams::default();
        let d0 = 1e-8;
        let mut a = random_initial_condition(1);
        let mut b = [a[0] + d0, a[1], a[2]];
        let total_time = 2000.0;
        let n = (total_time / DT).round() as usize;
        let mut sum_log = 0.0;
        for _ in 0..n {
            a = rk4_step(&p, a, DT);
            b = rk4_step(&p, b, DT);
            let diff: [f64; 3] = std::array::from_fn(|i| b[i] - a[i]);
            let d = norm(diff);
            sum_log += (d / d0).ln();
            b = std::array::from_fn(|i| a[i] + diff[i] * d0 / d);
        }
        let lambda = sum_log / (n as f64 * DT);
        assert!(
            (lambda - LYAPUNOV_MAX).abs() < 0.05,
            "lambda_max = {lambda}"
        );
    }
}

mod metrics {
    use swrc::Error;
    use swrc::Result;
    use swrc::tasks::metrics::*;

    #[test]
    fn median_and_spread() {
        assert_eq!(median(vec![3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(vec![4.0, 1.0, 2.0, 3.0]), 2.5);
        assert!(median(Vec::new()).is_nan());
        assert_eq!(population_std(&[1.0, 3.0]), 1.0);
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn nrmse_by_hand() {
        // truth mean 2.5, sum (t - m)^2 = 2.25 + 0.25 + 0.25 + 2.25 = 5.
        // errors (0.1, -0.1, 0.2, -0.2): sum e^2 = 0.01 + 0.01 + 0.04 + 0.04 = 0.1.
        let truth = [1.0, 2.0, 3.0, 4.0];
        let pred = [1.1, 1.9, 3.2, 3.8];
        assert!(close(nrmse(&pred, &truth).unwrap(), (0.1f64 / 5.0).sqrt()));
        // Paper form: sum t^2 = 1 + 4 + 9 + 16 = 30.
        assert!(close(
            nrmse_paper(&pred, &truth).unwrap(),
            (0.1f64 / 30.0).sqrt()
        ));
        assert_eq!(nrmse(&truth, &truth).unwrap(), 0.0);
        // Predicting the mean gives exactly 1.
        assert!(close(nrmse(&[2.5; 4], &truth).unwrap(), 1.0));
    }

    #[test]
    fn nrmse_rejects_bad_input() {
        let shape = |r: Result<f64>| matches!(r, Err(Error::Shape { .. }));
        let non_finite = |r: Result<f64>| matches!(r, Err(Error::NonFinite { .. }));
        let numerical = |r: Result<f64>| matches!(r, Err(Error::Numerical { .. }));
        assert!(shape(nrmse(&[1.0], &[1.0, 2.0])));
        assert!(shape(nrmse(&[], &[])));
        assert!(non_finite(nrmse(&[1.0, f64::NAN], &[1.0, 2.0])));
        assert!(non_finite(nrmse_paper(&[1.0, 2.0], &[1.0, f64::INFINITY])));
        assert!(numerical(nrmse(&[1.0, 2.0], &[3.0, 3.0])));
        assert!(numerical(nrmse_paper(&[1.0, 2.0], &[0.0, 0.0])));
        // Constant nonzero truth is fine for the paper's form: sqrt(2 / 18).
        assert!(close(
            nrmse_paper(&[2.0, 4.0], &[3.0, 3.0]).unwrap(),
            (2.0f64 / 18.0).sqrt()
        ));
    }

    #[test]
    fn squared_correlation_by_hand() {
        let a = [1.0, 2.0, 3.0, 4.0];
        for (b, want) in [
            // Exact affine relation, either sign: r^2 = 1.
            ([3.0, 5.0, 7.0, 9.0], 1.0),
            ([-1.0, -2.0, -3.0, -4.0], 1.0),
            // b = (1, 3, 2, 4): da = (-1.5, -.5, .5, 1.5), db = (-1.5, .5, -.5, 1.5),
            // cov = 2.25 - .25 - .25 + 2.25 = 4, var = 5 each: r^2 = 16/25.
            ([1.0, 3.0, 2.0, 4.0], 0.64),
            // Uncorrelated: b = (1, -1, -1, 1) is orthogonal to da.
            ([1.0, -1.0, -1.0, 1.0], 0.0),
        ] {
            assert!(close(squared_correlation(&a, &b).unwrap(), want), "{b:?}");
        }
        // Zero variance gives 0, not NaN.
        assert_eq!(squared_correlation(&a, &[2.0; 4]).unwrap(), 0.0);
        assert_eq!(squared_correlation(&[7.0], &[1.0]).unwrap(), 0.0);
        assert!(matches!(
            squared_correlation(&a, &[1.0]),
            Err(Error::Shape { .. })
        ));
        assert!(matches!(
            squared_correlation(&[f64::NAN, 1.0], &[1.0, 2.0]),
            Err(Error::NonFinite { .. })
        ));
    }

    #[test]
    fn legendre_by_hand() {
        for &x in &[-1.0, -0.3, 0.0, 0.5, 1.0, 2.0] {
            assert_eq!(legendre(0, x), 1.0);
            assert_eq!(legendre(1, x), x);
            assert!(close(legendre(2, x), (3.0 * x * x - 1.0) / 2.0));
            assert!(close(legendre(3, x), (5.0 * x * x * x - 3.0 * x) / 2.0));
            let p4 = (35.0 * x.powi(4) - 30.0 * x * x + 3.0) / 8.0;
            assert!(close(legendre(4, x), p4));
        }
        // P_2(0.5) = (0.75 - 1)/2 = -0.125; P_3(0.5) = (0.625 - 1.5)/2 = -0.4375.
        assert!(close(legendre(2, 0.5), -0.125));
        assert!(close(legendre(3, 0.5), -0.4375));
        // P_n(1) = 1 and P_n(-1) = (-1)^n for every n.
        for n in 0..12 {
            assert!(close(legendre(n, 1.0), 1.0));
            assert!(close(
                legendre(n, -1.0),
                if n % 2 == 0 { 1.0 } else { -1.0 }
            ));
        }
        // Orthogonality on [-1, 1] (midpoint rule): int P_2 P_3 = 0, int P_2^2 = 2/5.
        let m = 20_000;
        let h = 2.0 / m as f64;
        let xs = (0..m).map(|i| -1.0 + (i as f64 + 0.5) * h);
        let (mut i23, mut i22) = (0.0, 0.0);
        for x in xs {
            i23 += legendre(2, x) * legendre(3, x) * h;
            i22 += legendre(2, x) * legendre(2, x) * h;
        }
        assert!(i23.abs() < 1e-9);
        assert!((i22 - 0.4).abs() < 1e-6);
    }
}

// Reference values are quoted with all the digits mpmath printed.
#[allow(clippy::excessive_precision)]
mod stats {
    use swrc::tasks::stats::*;

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    #[test]
    fn textbook_quantiles() {
        // Reference values: scipy.stats.chi2.ppf / mpmath at 40 digits.
        // Exact quantiles for the given f64 arguments (mpmath, 40 digits); the first three
        // are also scipy's 3.841458820694124, 18.307038053275146 and 2 ln 2.
        let cases = [
            (0.95, 1.0, 3.8414588206941245),
            (0.95, 10.0, 18.307038053275144),
            (0.5, 2.0, 1.3862943611198906),
            (0.5, 1.0, 0.45493642311957275),
            (1e-10, 1.0, 1.5707963267948967e-20),
            (0.001, 0.5, 1.3499395786230751e-12),
            (0.999999, 3.0, 30.664849706154268),
            (0.3, 5000.0, 4947.0805448577414),
            (0.9999, 20000.0, 20752.37130594103),
            (0.01, 0.1, 1.1689264114573064e-40),
            (1.0 - 1e-4, 64.0, 114.83372168773387),
            (1.0 - 1e-4, 400.0, 513.8357636010787),
            (0.99, 128.0, 168.1332030666649),
        ];
        for (p, k, want) in cases {
            let got = chi2_ppf(p, k).unwrap();
            assert!(
                rel(got, want) < 1e-12,
                "chi2_ppf({p}, {k}) = {got}, want {want}"
            );
            let back = chi2_cdf(got, k).unwrap();
            assert!(rel(back, p) < 1e-12, "cdf(ppf) = {back} for p = {p}");
        }
        assert!((chi2_ppf(0.5, 2.0).unwrap() - 2.0 * std::f64::consts::LN_2).abs() < 4e-15);
        assert!(rel(chi2_ppf(0.95, 1.0).unwrap(), 3.841458820694124) < 1e-14);
        assert!(rel(chi2_ppf(0.95, 10.0).unwrap(), 18.307038053275146) < 1e-14);
    }

    #[test]
    fn whole_dof_upper_tail_is_exact_to_a_few_ulps() {
        // mpmath gammainc(k/2, x/2, inf, regularized=True) at 40 digits, rounded to f64.
        let cases = [
            (108.16339913268521, 59.0, 9.999999999998876e-05),
            (30.0, 10.0, 0.0008566412107753004),
            (3.0, 1.0, 0.0832645166635504),
            (200.0, 64.0, 6.515867561572111e-16),
            (1.5, 2.0, 0.4723665527410147),
            (400.0, 301.0, 0.00011284440060793548),
        ];
        for (x, k, want) in cases {
            let got = chi2_sf(x, k).unwrap();
            assert!(
                rel(got, want) < 8.0 * f64::EPSILON,
                "sf({x}, {k}) = {got}, want {want}"
            );
        }
        // The quantile behind the default IPC run's threshold (rank 59, T = 5000) is the
        // correctly rounded one (mpmath: 108.163399132685204593).
        assert_eq!(chi2_ppf(1.0 - 1e-4, 59.0).unwrap(), 108.1633991326852);
    }

    #[test]
    fn ipc_threshold_table() {
        // reference/ipc.md §6: theta = chi2.ppf(1 - p, r) / 5000.
        let rs = [64.0, 65.0, 128.0, 256.0, 400.0];
        let p4 = [0.0230, 0.0232, 0.0392, 0.0698, 0.1028];
        let p2 = [0.0186, 0.0189, 0.0336, 0.0623, 0.0937];
        for (i, &r) in rs.iter().enumerate() {
            let t4 = chi2_ppf(1.0 - 1e-4, r).unwrap() / 5000.0;
            let t2 = chi2_ppf(1.0 - 1e-2, r).unwrap() / 5000.0;
            assert!((t4 - p4[i]).abs() <= 5e-5, "p = 1e-4, r = {r}: {t4}");
            assert!((t2 - p2[i]).abs() <= 5e-5, "p = 1e-2, r = {r}: {t2}");
        }
    }

    #[test]
    fn bad_arguments_are_errors() {
        assert_eq!(chi2_ppf(0.0, 3.0).unwrap(), 0.0);
        for (p, k) in [
            (1.0, 3.0),
            (-0.1, 3.0),
            (f64::NAN, 3.0),
            (0.5, 0.0),
            (0.5, -2.0),
            (0.5, f64::INFINITY),
        ] {
            assert!(chi2_ppf(p, k).is_err(), "chi2_ppf({p}, {k}) should fail");
        }
        assert!(chi2_cdf(-1.0, 2.0).is_err());
    }

    #[test]
    fn quantile_is_monotone_and_inverts_cdf() {
        for &k in &[0.3, 1.0, 2.0, 7.5, 65.0, 1000.0] {
            let mut prev = 0.0;
            for i in 1..100 {
                let p = i as f64 / 100.0;
                let x = chi2_ppf(p, k).unwrap();
                assert!(x > prev, "ppf not increasing at p = {p}, k = {k}");
                prev = x;
                let back = chi2_cdf(x, k).unwrap();
                // statrs' regularised gamma carries ~1e-13 of its own error at k = 1000, so
                // no x brings its CDF closer to p than that.
                assert!((back - p).abs() < 5e-13, "k = {k}, p = {p}: cdf = {back}");
            }
        }
    }
}

mod capacity {
    use nalgebra::DMatrix;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use swrc::Error;
    use swrc::tasks::capacity::*;
    use swrc::tasks::stats::chi2_ppf;

    fn uniform_input(seed: u64, len: usize) -> Vec<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..len).map(|_| 0.5 * rng.random::<f64>()).collect()
    }

    /// Rows n = first..first + t, columns U_{n - d} for d in `delays`.
    fn delay_line(u: &[f64], first: usize, t: usize, delays: &[usize]) -> DMatrix<f64> {
        DMatrix::from_fn(t, delays.len(), |i, j| u[first + i - delays[j]])
    }

    /// reservoirpy NVAR(delay = 10, order = 2): 10 delayed inputs and the 55 products
    /// U_{n-a} U_{n-b}, 0 <= a <= b <= 9.
    fn nvar(u: &[f64], first: usize, t: usize) -> DMatrix<f64> {
        let mut x = DMatrix::<f64>::zeros(t, 65);
        for i in 0..t {
            let n = first + i;
            let mut c = 0;
            for a in 0..10 {
                x[(i, c)] = u[n - a];
                c += 1;
            }
            for a in 0..10 {
                for b in a..10 {
                    x[(i, c)] = u[n - a] * u[n - b];
                    c += 1;
                }
            }
        }
        x
    }

    #[test]
    fn ideal_delay_line_memory() {
        let u = uniform_input(42, 11_000);
        let t_test = 5000;
        // Trained on rows 1000..6000, scored on rows 6000..11000.
        let delay_line_mc = |delays: &[usize]| {
            let xtr = delay_line(&u, 1000, 5000, delays);
            let xte = delay_line(&u, 6000, t_test, delays);
            let (train, test) = (StepBlock::new(&xtr, 1000), StepBlock::new(&xte, 6000));
            memory_capacity(&u, train, test, &MemoryCapacityOptions::default()).unwrap()
        };

        // Features U_n .. U_{n-9}: MC_0 = 1 and MC_1..9 = 1, so MC = 9.
        let d0: Vec<usize> = (0..10).collect();
        let mc = delay_line_mc(&d0);
        println!(
            "delay line U_(n..n-9): MC {:.4}, thresholded {:.4}, MC_0 {:.6}",
            mc.mc, mc.mc_thresholded, mc.mc0
        );
        assert_eq!(mc.rank, 10);
        assert_eq!(mc.curve.len(), 101);
        assert!((mc.mc0 - 1.0).abs() < 1e-10, "MC_0 = {}", mc.mc0);
        for k in 1..=9 {
            assert!(
                (mc.curve[k] - 1.0).abs() < 1e-10,
                "MC_{k} = {}",
                mc.curve[k]
            );
        }
        assert!(mc.curve[10] < 0.01, "MC_10 = {}", mc.curve[10]);
        assert!(
            (mc.mc_thresholded - 9.0).abs() < 0.01,
            "MC thr = {}",
            mc.mc_thresholded
        );
        // Raw MC adds the chance level ~1/T_test for each of the 91 delays 10..100.
        assert!(mc.mc >= 9.0 && mc.mc < 9.05, "MC = {}", mc.mc);

        // Features U_{n-1} .. U_{n-10}: MC = 10, MC_0 at chance.
        let d1: Vec<usize> = (1..=10).collect();
        let mc = delay_line_mc(&d1);
        println!(
            "delay line U_(n-1..n-10): MC {:.4}, thresholded {:.4}, MC_0 {:.5}",
            mc.mc, mc.mc_thresholded, mc.mc0
        );
        assert!(mc.mc0 < 0.01, "MC_0 = {}", mc.mc0);
        assert!(
            (mc.mc_thresholded - 10.0).abs() < 0.01,
            "MC thr = {}",
            mc.mc_thresholded
        );
        assert!((mc.mc - 10.0).abs() < 0.05, "MC = {}", mc.mc);
        let chance = mc.mc - 10.0;
        assert!(
            chance > 0.0 && chance < 5.0 * 90.0 / t_test as f64,
            "chance part {chance}"
        );
    }

    #[test]
    fn ipc_self_test_nvar() {
        // reference/ipc.md §7.
        let t = 5000;
        let first = 200;
        let u = uniform_input(7, first + t);
        let x = nvar(&u, first, t);
        let r = ipc2(&u, StepBlock::new(&x, first), &IpcOptions::default()).unwrap();
        println!(
            "NVAR self-test: rank {}, theta {:.5}, IPC1 {:.4} (raw {:.3}), IPC2 {:.4} (raw {:.3}), \
             IPC2 delays < 20: {:.4} (raw {:.3})",
            r.rank,
            r.threshold,
            r.ipc1,
            r.ipc1_raw,
            r.ipc2,
            r.ipc2_raw,
            r.ipc2_short,
            r.ipc2_short_raw
        );
        assert_eq!(r.rank, 65);
        assert_eq!(r.n_targets_degree1, 101);
        assert_eq!(r.n_targets_degree2, 465);
        let theta = chi2_ppf(1.0 - 1e-4, 65.0).unwrap() / 5000.0;
        assert!((r.threshold - theta).abs() < 1e-15 && (theta - 0.0232).abs() < 5e-5);
        assert!((r.ipc1 - 10.0).abs() < 0.1, "IPC1 = {}", r.ipc1);
        for k in 0..10 {
            assert!((r.ipc1_curve[k] - 1.0).abs() < 1e-9);
        }
        assert!((r.ipc2 - 55.0).abs() < 0.1, "IPC2 = {}", r.ipc2);
        // Raw: 55 + 410 * 65 / 5000 = 60.33.
        assert!((r.ipc2_raw - 60.3).abs() < 1.0, "IPC2 raw = {}", r.ipc2_raw);
        // Every target of delays 0..9 is fully captured, by the thresholded sums as well.
        for term in &r.ipc2_terms {
            if term.k2 < 10 {
                assert!((term.capacity - 1.0).abs() < 1e-9, "{term:?}");
            }
        }
        assert!((r.ipc2_short - 55.0).abs() < 0.1);
        assert!(r.ipc2_short_raw < r.ipc2_raw);
    }

    #[test]
    fn surrogate_targets_sit_at_the_chance_level() {
        // Features independent of the input: raw capacities ~ r/T each, all thresholded away.
        let t = 3000;
        let first = 100;
        let u = uniform_input(1, first + t);
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let x = DMatrix::from_fn(t, 40, |_, _| rng.random::<f64>());
        let r = ipc2(&u, StepBlock::new(&x, first), &IpcOptions::default()).unwrap();
        let per_target = r.ipc2_raw / r.n_targets_degree2 as f64;
        let expected = 40.0 / t as f64;
        assert!(
            (per_target / expected - 1.0).abs() < 0.15,
            "{per_target} vs {expected}"
        );
        assert!(r.ipc2 < 0.1 && r.ipc1 < 0.1, "{} {}", r.ipc1, r.ipc2);
    }

    #[test]
    fn bad_options_and_inputs_are_errors() {
        let u = uniform_input(3, 400);
        let x = delay_line(&u, 150, 200, &[0, 1, 2]);
        let block = StepBlock::new(&x, 150);
        let with = |change: fn(&mut IpcOptions)| {
            let mut o = IpcOptions::default();
            change(&mut o);
            o
        };
        for (field, opts) in [
            ("k2_window", with(|o| o.k2_window = 1)),
            ("p", with(|o| o.p = 0.0)),
            ("input_range", with(|o| o.input_range = (0.5, 0.0))),
            ("short_window", with(|o| o.short_window = 31)),
            ("block.first_step", with(|o| o.k1_max = 151)),
        ] {
            match ipc2(&u, block, &opts) {
                Err(Error::InvalidParameter { field: f, .. }) => assert_eq!(f, field),
                other => panic!("{field}: expected InvalidParameter, got {other:?}"),
            }
        }
        assert!(matches!(
            ipc2(&u[..300], block, &IpcOptions::default()),
            Err(Error::Shape { .. })
        ));
        let mut un = u.clone();
        un[200] = f64::NAN;
        assert!(matches!(
            ipc2(&un, block, &IpcOptions::default()),
            Err(Error::NonFinite { .. })
        ));

        let opts = MemoryCapacityOptions::default();
        let xte = delay_line(&u, 150, 100, &[0, 1]);
        assert!(matches!(
            memory_capacity(&u, block, StepBlock::new(&xte, 250), &opts),
            Err(Error::Shape { .. })
        ));
        let xte = delay_line(&u, 250, 100, &[0, 1, 2]);
        assert!(matches!(
            memory_capacity(&u, StepBlock::new(&x, 50), StepBlock::new(&xte, 250), &opts),
            Err(Error::InvalidParameter { .. })
        ));
        let ok = memory_capacity(
            &u,
            block,
            StepBlock::new(&xte, 250),
            &MemoryCapacityOptions {
                k_max: 20,
                ..opts.clone()
            },
        )
        .unwrap();
        assert!((ok.mc0 - 1.0).abs() < 1e-9 && (ok.curve[2] - 1.0).abs() < 1e-9);
        let constant = vec![0.25; 400];
        assert!(memory_capacity(&constant, block, StepBlock::new(&xte, 250), &opts).is_err());
    }

    /// Collects the notices of this process (other tests may add theirs).
    struct Notices(std::sync::Arc<std::sync::Mutex<Vec<String>>>);

    impl swrc::progress::Observer for Notices {
        fn start(&self, _: &swrc::progress::TaskSpec) -> Box<dyn swrc::progress::Task> {
            struct Quiet;
            impl swrc::progress::Task for Quiet {}
            Box::new(Quiet)
        }
        fn notice(&self, line: &str) {
            self.0.lock().unwrap().push(line.to_string());
        }
    }

    #[test]
    fn fits_on_fewer_rows_than_features_are_warned_about_once() {
        let seen = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        swrc::progress::set_observer(Some(std::sync::Arc::new(Notices(seen.clone()))));
        // 37 rows of 41 delayed inputs: every delay fitted by one underdetermined basis.
        let u = uniform_input(5, 400);
        let delays: Vec<usize> = (0..41).collect();
        let (xtr, xte) = (
            delay_line(&u, 100, 37, &delays),
            delay_line(&u, 200, 50, &delays),
        );
        let opts = MemoryCapacityOptions {
            k_max: 20,
            ..Default::default()
        };
        memory_capacity(
            &u,
            StepBlock::new(&xtr, 100),
            StepBlock::new(&xte, 200),
            &opts,
        )
        .unwrap();
        let ipc = IpcOptions {
            k1_max: 20,
            k2_window: 5,
            short_window: 5,
            ..Default::default()
        };
        ipc2(&u, StepBlock::new(&xtr, 100), &ipc).unwrap();
        // Enough rows: no warning.
        let long = delay_line(&u, 100, 200, &delays);
        ipc2(&u, StepBlock::new(&long, 100), &ipc).unwrap();
        swrc::progress::set_observer(None);
        let seen = seen.lock().unwrap();
        let ours: Vec<&String> = seen
            .iter()
            .filter(|l| l.contains("training rows for 41 features"))
            .collect();
        assert_eq!(ours.len(), 2, "one for MC, one for IPC: {seen:?}");
        assert!(
            ours[0].starts_with("warning: the readout is fitted on 37 training rows")
                && ours[0].contains("use at least 41 `train` steps or fewer features"),
            "{}",
            ours[0]
        );
    }
}

mod schedule {
    use swrc::protocol::schedule::*;

    #[test]
    fn phases_follow_the_protocol() {
        let b = Schedule::Blocks {
            burn_in: 2,
            train: 3,
            test: 1,
        };
        let p: Vec<Phase> = (0..7).map(|n| b.phase(n)).collect();
        use Phase::*;
        assert_eq!(p, [Relax, Relax, Train, Train, Train, Test, Done]);
        assert_eq!((b.train_range(), b.test_range()), (2..5, 5..6));
        assert!(!b.feeds_back(4) && b.can_skip(5) && !b.resets_at(0));

        let e = Schedule::Episodes { trajectories: 2 };
        let t = TEACHER_STEPS as u64;
        let ep = EPISODE_STEPS as u64;
        assert_eq!(e.total_steps(), 2 * ep);
        assert_eq!(e.phase(ep + 5), Relax);
        assert_eq!(e.phase(t - 1), Train);
        assert_eq!(e.phase(t), FreeRun(1));
        assert_eq!(e.phase(ep - 1), FreeRun(PREDICT_STEPS));
        assert!(!e.feeds_back(t) && e.feeds_back(t + 1));
        assert!(e.resets_at(ep) && e.can_skip(t - 1) && !e.can_skip(t));
    }
}

mod scoring {
    use swrc::protocol::scoring::*;

    #[test]
    fn the_vpt_is_the_first_step_over_the_threshold() {
        let mut run = FreeRun::new([1.0; 3], 0.4);
        assert_eq!(run.score(1, [0.1; 3], [0.0; 3]), FreeRunStep::Scored);
        run.score(2, [0.5; 3], [0.0; 3]);
        run.score(3, [0.0; 3], [0.0; 3]);
        let t = run.finish([0.0; 3]);
        assert_eq!(t.vpt_lyapunov, lyapunov_times(2));
        assert_eq!(t.free_run.len(), 3);
        let mut run = FreeRun::new([1.0; 3], 0.4);
        assert_eq!(run.score(1, [f64::NAN; 3], [0.0; 3]), FreeRunStep::Diverged);
        assert_eq!(run.finish([0.0; 3]).vpt_lyapunov, lyapunov_times(1));
        assert_eq!(feedback(&[-5e3, 2.0, f64::INFINITY]), [-1e3, 2.0, 1e3]);
    }
}

mod validation {
    use swrc::validation::*;

    #[test]
    fn analytic_dispersion_reproduces_the_reference_table() {
        for (k, f5, f10) in [
            (0.0, 6.8150, 6.8150),
            (0.01, 7.2855, 7.2855),
            (0.02, 7.9971, 7.9958),
            (0.05, 11.6198, 11.5684),
            (0.10, 22.5870, 21.7904),
        ] {
            assert!((fvmsw_frequency(k * 1e9, Some(5e-9)) * 1e-9 - f5).abs() < 1e-3);
            assert!((fvmsw_frequency(k * 1e9, Some(10e-9)) * 1e-9 - f10).abs() < 1e-3);
        }
        assert!((fvmsw_vg0() - 221.1).abs() < 0.5);
        assert!((fvmsw_group_velocity(0.05e9, None) - 1003.0).abs() < 5.0);
    }

    #[test]
    fn sp4_reference_is_embedded() {
        let r = sp4_reference().unwrap();
        assert_eq!(r.len(), 1000);
        assert!((first_mx_crossing(&r) - 0.1385e-9).abs() < 1e-12);
    }

    #[test]
    fn demag_check_at_small_size() {
        let c = demag_check(64).unwrap();
        for n in [c.cube_nxx, c.cube_nyy, c.cube_nzz] {
            assert!((n - 1.0 / 3.0).abs() < 1e-6);
        }
        // A 320 nm film is already close to the thin-film limit at its centre.
        assert!(c.film_center_hz_over_ms < -0.97 && c.film_center_hz_over_ms > -1.0);
        assert!(c.fft_vs_brute_rel < 1e-10);
    }
}
