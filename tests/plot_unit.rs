//! PNG figures through the public plotting API: each writes a valid PNG of its size with
//! more drawn on it than a blank image, and bad inputs are errors, not panics.
#![cfg(feature = "plot")]

use plotters::prelude::{BitMapBackend, DrawingBackend};
use std::path::{Path, PathBuf};
use swrc::plot::{
    ATTRACTOR_PLOT_SIZE, HEAT_MAP_SIZE, LINE_PLOT_SIZE, Series, attractor_plot, heat_map, line_plot,
};
use swrc::tasks::lorenz_system::{DT, LorenzParams, integrate};
use swrc::{Error, Result};

/// A fresh temporary directory, removed when dropped.
struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("swrc-plot-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("create temp dir");
        TempDir(dir)
    }
    fn file(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Checks the PNG signature and IHDR size, returns the file length.
fn check_png(path: &Path, (w, h): (u32, u32)) -> usize {
    let bytes = std::fs::read(path).expect("read PNG back");
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "PNG signature");
    assert_eq!(&bytes[12..16], b"IHDR");
    let be = |i: usize| u32::from_be_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
    assert_eq!((be(16), be(20)), (w, h), "IHDR width, height");
    bytes.len()
}

/// Size of an all-white PNG of the same dimensions, the "blank" baseline, written as the
/// figures are: a white buffer blitted into plotters' bitmap backend.
fn blank_size(dir: &TempDir, size: (u32, u32)) -> usize {
    let p = dir.file("blank.png");
    let white = vec![255u8; 3 * size.0 as usize * size.1 as usize];
    let mut file = BitMapBackend::new(&p, size);
    file.blit_bitmap((0, 0), size, &white).expect("blank blit");
    file.present().expect("blank write");
    drop(file);
    check_png(&p, size)
}

/// When SWRC_PLOT_KEEP names a directory, a copy of each test figure goes
/// there for inspection.
fn keep(path: &Path) {
    if let Some(dir) = std::env::var_os("SWRC_PLOT_KEEP")
        && let Some(name) = path.file_name()
    {
        let _ = std::fs::copy(path, Path::new(&dir).join(name));
    }
}

fn mc_like(n: usize, scale: f64) -> Vec<f64> {
    (0..n)
        .map(|k| 1.0 / (1.0 + ((k as f64 - scale) / 4.0).exp()))
        .collect()
}

#[test]
fn line_plot_writes_png() {
    let dir = TempDir::new("line");
    let p = dir.file("line.png");
    let k: Vec<f64> = (1..=60).map(|k| k as f64).collect();
    let mut noisy = mc_like(60, 30.0);
    noisy[10] = f64::NAN; // skipped, line breaks there
    let series = [
        Series::new("micromagnetics", k.clone(), noisy),
        Series::new("response function", k.clone(), mc_like(60, 22.0)),
        Series::new("isolated (G_ij = 0)", k, mc_like(60, 12.0)),
    ];
    line_plot(
        &p,
        "Memory function MC_k",
        "delay k",
        "MC_k",
        &series,
        false,
    )
    .unwrap();
    let len = check_png(&p, LINE_PLOT_SIZE);
    assert!(len > 3 * blank_size(&dir, LINE_PLOT_SIZE), "{len} bytes");
    keep(&p);

    let p_log = dir.file("line_log.png");
    let theta: Vec<f64> = (0..15).map(|i| 0.01 * 1.5f64.powi(i)).collect();
    let mc: Vec<f64> = theta.iter().map(|t| 60.0 * (-t).exp()).collect();
    let s = Series::new("MC", theta, mc);
    line_plot(&p_log, "MC vs theta", "theta (ns)", "MC", &[s], true).unwrap();
    check_png(&p_log, LINE_PLOT_SIZE);
    keep(&p_log);
}

#[test]
fn heat_map_writes_png() {
    let dir = TempDir::new("heat");
    let p = dir.file("heat.png");
    // Non-uniform, log-spaced grid with a ridge.
    let x = vec![0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 1.0, 2.0];
    let y = vec![5e-7, 1e-6, 2e-6, 5e-6, 1e-5, 2e-5];
    let z: Vec<Vec<f64>> = y
        .iter()
        .map(|&l| {
            x.iter()
                .map(|&t| 60.0 * (-((l / 1e-6f64).log10() - (t / 0.1f64).log10()).powi(2)).exp())
                .collect()
        })
        .collect();
    let mut z = z;
    z[0][7] = f64::NAN;
    let ridge = Series::new("L = v tau0", vec![0.05, 1.0], vec![5e-7, 1e-5]);
    heat_map(
        &p,
        "MC over (theta, L)",
        "theta (ns)",
        "contact distance L (m)",
        &x,
        &y,
        &z,
        true,
        true,
        Some(&ridge),
    )
    .unwrap();
    let len = check_png(&p, HEAT_MAP_SIZE);
    assert!(len > 3 * blank_size(&dir, HEAT_MAP_SIZE), "{len} bytes");
    keep(&p);

    // A larger linear grid: no cell text, nice ticks.
    let p2 = dir.file("heat_big.png");
    let xs: Vec<f64> = (0..30).map(|i| i as f64 * 0.1).collect();
    let ys: Vec<f64> = (0..20).map(|i| i as f64).collect();
    let z2: Vec<Vec<f64>> = ys
        .iter()
        .map(|&b| {
            xs.iter()
                .map(|&a| (a * 2.0).sin() * (b * 0.3).cos())
                .collect()
        })
        .collect();
    heat_map(
        &p2,
        "linear grid",
        "a",
        "b",
        &xs,
        &ys,
        &z2,
        false,
        false,
        None,
    )
    .unwrap();
    check_png(&p2, HEAT_MAP_SIZE);
    keep(&p2);
}

#[test]
fn attractor_plot_writes_png() {
    let dir = TempDir::new("attractor");
    let p = dir.file("attractor.png");
    let params = LorenzParams::default();
    let truth: Vec<(f64, f64)> = integrate(&params, [1.0, 1.0, 20.0], DT, 3000)
        .iter()
        .skip(400)
        .map(|v| (v[0], v[2]))
        .collect();
    let free: Vec<(f64, f64)> = integrate(&params, [1.0, 1.0, 20.001], DT, 3000)
        .iter()
        .skip(400)
        .map(|v| (0.9 * v[0], v[2]))
        .collect();
    attractor_plot(
        &p,
        "Lorenz attractor, A1-A3 plane",
        &truth,
        &free,
        "A1",
        "A3",
    )
    .unwrap();
    let len = check_png(&p, ATTRACTOR_PLOT_SIZE);
    assert!(
        len > 3 * blank_size(&dir, ATTRACTOR_PLOT_SIZE),
        "{len} bytes"
    );
    keep(&p);

    // A diverging free run is clipped, not an error.
    let mut diverged = free.clone();
    diverged.push((1e6, -1e6));
    diverged.push((f64::INFINITY, 0.0));
    let p2 = dir.file("attractor_diverged.png");
    attractor_plot(&p2, "diverged", &truth, &diverged, "A1", "A3").unwrap();
    check_png(&p2, ATTRACTOR_PLOT_SIZE);
}

#[test]
fn bad_inputs_are_errors_not_panics() {
    let dir = TempDir::new("bad");
    let p = dir.file("x.png");
    let ok = Series::new("a", vec![1.0, 2.0], vec![1.0, 2.0]);
    let short = Series::new("b", vec![1.0, 2.0], vec![1.0]);
    let empty = Series::new("c", vec![], vec![]);
    let nan = Series::new("d", vec![f64::NAN], vec![1.0]);
    let neg = Series::new("e", vec![-1.0, 0.0], vec![1.0, 2.0]);
    let plot = |s: &[Series], log| line_plot(&p, "t", "x", "y", s, log);
    let shape = |r: Result<()>| matches!(r, Err(Error::Shape { .. }));
    let invalid = |r: Result<()>| matches!(r, Err(Error::InvalidParameter { .. }));
    assert!(invalid(plot(&[], false)));
    assert!(shape(plot(&[ok.clone(), short], false)));
    assert!(shape(plot(&[empty], false)));
    assert!(invalid(plot(&[nan], false)));
    assert!(invalid(plot(std::slice::from_ref(&neg), true)));
    assert!(plot(&[neg], false).is_ok());
    let plot_ok = |path: &Path| line_plot(path, "t", "x", "y", std::slice::from_ref(&ok), false);
    assert!(invalid(plot_ok(&dir.file("x.jpg"))));
    // Unwritable path: the image encoder's error surfaces as Error::Plot.
    let missing = dir.file("no/such/dir/x.png");
    match plot_ok(&missing) {
        Err(Error::Plot { path, detail }) => {
            assert!(path.contains("no/such/dir"));
            assert!(!detail.is_empty());
        }
        other => panic!("expected Error::Plot, got {other:?}"),
    }
    assert!(!missing.exists());

    let x = [1.0, 2.0];
    let y = [1.0, 2.0, 3.0];
    let z = vec![vec![0.0; 2]; 3];
    let hm = |x: &[f64], y: &[f64], z: &[Vec<f64>], lx, ly| {
        heat_map(&p, "t", "x", "y", x, y, z, lx, ly, None)
    };
    assert!(hm(&x, &y, &z, false, false).is_ok());
    assert!(shape(hm(&x, &y, &z[..2], false, false)));
    let ragged = vec![vec![0.0; 2], vec![0.0; 1], vec![0.0; 2]];
    assert!(shape(hm(&x, &y, &ragged, false, false)));
    assert!(invalid(hm(&[2.0, 1.0], &y, &z, false, false)));
    assert!(invalid(hm(&[0.0, 1.0], &y, &z, true, false)));
    assert!(shape(hm(&[], &y, &[vec![], vec![], vec![]], false, false)));
    let all_nan = vec![vec![f64::NAN; 2]; 3];
    assert!(invalid(hm(&x, &y, &all_nan, false, false)));
    // Single cell, constant value: fine.
    assert!(hm(&[3.0], &[1e-6], &[vec![7.0]], true, true).is_ok());

    let attractor =
        |truth: &[(f64, f64)], free: &[(f64, f64)]| attractor_plot(&p, "t", truth, free, "x", "y");
    assert!(shape(attractor(&[], &[(0.0, 0.0)])));
    assert!(invalid(attractor(&[(0.0, 0.0)], &[(f64::NAN, 0.0)])));
}
