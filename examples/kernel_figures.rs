//! Figures of the kernel backend (docs/KERNELS.md).
//!
//! `cargo run --release --example kernel_figures -- kernels FILE OUT.png`: the film's slot
//! kernels G_ii, and G_ij for the nearest, next-nearest and opposite contact, from the LLG
//! calibration FILE and from the analytic dipole kernel of the same material and ring, on
//! the same axes (m_x per unit sigma = J / j0 per slot of 50 ps).
//!
//! `cargo run --release --example kernel_figures -- compare A B`: step responses of two
//! calibrations of the same film on different cells, over their common window: relative RMS
//! of (S_A - S_B) over S_B for m_x and m_y, per source and overall.
//!
//! `cargo run --release --example kernel_figures -- isolation OUT.png`: MC and IPC2 of the
//! kernel backend over theta, connected against isolated (G_ij = 0, Fig. 4a), shipped
//! calibrations at alpha 5e-4, means over seeds 1-5.

use swrc::config::RunConfig;
use swrc::geometry::ContactRing;
use swrc::kernel::file::KernelFile;
use swrc::plot::{Panel, Series, panel_plot};
use swrc::response::device::ResponseSpec;
use swrc::response::kernels::KernelKind;
use swrc::tasks::experiment::{run_ipc, run_mc};

fn main() -> swrc::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args
        .iter()
        .map(String::as_str)
        .collect::<Vec<_>>()
        .as_slice()
    {
        ["kernels", file, out] => kernels(file.as_ref(), out.as_ref()),
        ["isolation", out] => isolation(out.as_ref()),
        ["compare", a, b] => compare(a.as_ref(), b.as_ref()),
        _ => Err(swrc::Error::invalid(
            "arguments",
            args.join(" "),
            "kernels FILE OUT.png | compare A B | isolation OUT.png",
        )),
    }
}

fn kernels(file: &std::path::Path, out: &std::path::Path) -> swrc::Result<()> {
    let f = KernelFile::load(file)?;
    let theta = 50e-12;
    let p = (theta / f.calibration.sample_dt).round() as usize;
    let mut material = swrc::physics::Material::default();
    material.alpha = f.film.alpha;
    let j0 = material.current_unit();
    let ring = ContactRing::new(f.film.np, f.film.r0, f.film.contact_radius)?;
    let mut spec = ResponseSpec::new(ring.clone(), theta, KernelKind::Dipole);
    spec.material = material;
    let analytic = spec.slot_kernels()?;
    let (_, class_of) = ring.distance_classes();
    let slots = (10e-9 / theta) as usize;
    let t: Vec<f64> = (0..slots).map(|l| (l as f64 + 1.0) * theta * 1e9).collect();
    let scale = j0 / f.calibration.jc;
    let np = f.np();
    let panels: Vec<Panel> = [
        (0, "G_ii (same contact)"),
        (1, "G_ij, nearest contact"),
        (2, "G_ij, next-nearest"),
        (np / 2, "G_ij, opposite contact"),
    ]
    .iter()
    .map(|&(d, title)| {
        let llg: Vec<f64> = (0..slots)
            .map(|l| {
                (f.step_at_time_index(0, d, 0, (l + 1) * p) - f.step_at_time_index(0, d, 0, l * p))
                    * scale
            })
            .collect();
        let taps = &analytic.taps[class_of[d]];
        let model: Vec<f64> = (0..slots)
            .map(|l| taps.get(l).map_or(0.0, |c| c.re))
            .collect();
        Panel {
            title: format!("{title}, {:.0} nm", ring.distance_by_offset(d) * 1e9),
            x_label: "t (ns)".into(),
            y_label: "m_x per unit sigma per 50 ps".into(),
            series: vec![
                Series::new("llg film (calibration)", t.clone(), llg),
                Series::new("analytic dipole kernel", t.clone(), model),
            ],
            log_x: false,
        }
    })
    .collect();
    panel_plot(
        out,
        &format!(
            "Slot kernels, alpha {:e}: {} x {} film of {:.0} nm cells vs the analytic dipole kernel",
            f.film.alpha,
            f.film.mesh,
            f.film.mesh,
            f.film.cell * 1e9
        ),
        &panels,
        2,
    )?;
    println!("wrote {}", out.display());
    Ok(())
}

fn compare(a: &std::path::Path, b: &std::path::Path) -> swrc::Result<()> {
    let (fa, fb) = (KernelFile::load(a)?, KernelFile::load(b)?);
    let dt = fa.calibration.sample_dt;
    if (dt - fb.calibration.sample_dt).abs() > 1e-6 * dt || fa.np() != fb.np() {
        return Err(swrc::Error::invalid(
            "compare",
            "the two files",
            "the same sampling interval and Np",
        ));
    }
    let n = fa.n_samples().min(fb.n_samples());
    let np = fa.np();
    let (mut num_all, mut den_all) = (0.0, 0.0);
    println!(
        "{} ({} x {:.0} nm) vs {} ({} x {:.0} nm), first {:.2} ns:",
        a.display(),
        fa.film.mesh,
        fa.film.cell * 1e9,
        b.display(),
        fb.film.mesh,
        fb.film.cell * 1e9,
        n as f64 * dt * 1e9
    );
    for j in 0..np {
        let (mut num, mut den) = (0.0, 0.0);
        for c in 0..2 {
            for i in 0..np {
                for k in 0..n {
                    let (x, y) = (fa.step_at(c, i, j, k), fb.step_at(c, i, j, k));
                    num += (x - y) * (x - y);
                    den += y * y;
                }
            }
        }
        num_all += num;
        den_all += den;
        println!("  source {j}: relative RMS {:.4}", (num / den).sqrt());
    }
    println!(
        "  all sources: relative RMS {:.4}",
        (num_all / den_all).sqrt()
    );
    Ok(())
}

fn isolation(out: &std::path::Path) -> swrc::Result<()> {
    let thetas = [5e-11, 1e-10, 2e-10, 4e-10, 8e-10];
    let seeds = 1..=5u64;
    let mut panels = Vec::new();
    let mut rows = Vec::new();
    for task in ["mc", "ipc"] {
        let mut series = Vec::new();
        for isolated in [false, true] {
            let y: Vec<f64> = thetas
                .iter()
                .map(|&theta| {
                    let vals: Vec<f64> = seeds
                        .clone()
                        .map(|seed| {
                            let mut cfg = RunConfig {
                                backend: swrc::config::Backend::Kernel,
                                isolated,
                                theta,
                                seed,
                                ..RunConfig::default()
                            };
                            cfg.apply_kernel_film_default(false, false);
                            cfg.validated()
                                .and_then(|cfg| match task {
                                    "mc" => run_mc(&cfg).map(|r| r.mc),
                                    _ => run_ipc(&cfg).map(|r| r.ipc),
                                })
                                .unwrap_or(f64::NAN)
                        })
                        .collect();
                    let mean = vals.iter().sum::<f64>() / vals.len() as f64;
                    rows.push(format!(
                        "| {task} | {} | {:.0} ps | {mean:.2} |",
                        if isolated { "isolated" } else { "connected" },
                        theta * 1e12
                    ));
                    mean
                })
                .collect();
            let x: Vec<f64> = thetas.iter().map(|t| t * 1e9).collect();
            let label = if isolated {
                "isolated (G_ij = 0)"
            } else {
                "connected"
            };
            series.push(Series::new(label, x, y));
        }
        panels.push(Panel {
            title: format!(
                "{}, kernel backend, alpha 5e-4",
                if task == "mc" { "MC" } else { "IPC2" }
            ),
            x_label: "theta (ns)".into(),
            y_label: if task == "mc" { "MC" } else { "IPC2" }.into(),
            series,
            log_x: true,
        });
    }
    panel_plot(
        out,
        "Connected vs isolated contacts (Fig. 4a), means over seeds 1-5",
        &panels,
        2,
    )?;
    println!("| task | contacts | theta | mean over seeds 1-5 |\n|---|---|---|---|");
    for r in rows {
        println!("{r}");
    }
    println!("wrote {}", out.display());
    Ok(())
}
