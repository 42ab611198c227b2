//! A reservoir in a few lines, without ROS: build the response-function device, drive it
//! with a masked input series, fit a linear readout to the NARMA10 target and score it.
//!
//! `cargo run --example reservoir_basics` prints the test NRMSE.

use swrc::config::RunConfig;
use swrc::protocol::trainer::{Fit, Lstsq};
use swrc::reservoir::{Reservoir, encoder::Encoder, features::FeatureKind, mask::MaskValues};
use swrc::response::device::ResponseDevice;
use swrc::tasks::{metrics, narma};

fn main() -> swrc::Result<()> {
    // The paper's film, contacts and masks, with fewer steps so that it is quick.
    let cfg = RunConfig {
        burn_in: 200,
        train: 2000,
        test: 1000,
        ..Default::default()
    };
    let (b, tr, te) = (cfg.burn_in, cfg.train, cfg.test);
    let device = ResponseDevice::new(cfg.response_spec()?)?;

    // One seeded {0,1} mask per input: input U_n drives contact i with 2 jc B_i[k] U_n in
    // slot k of step n. The features are m_x and m_x^2 at the end of every slot.
    let mask = Encoder::seeded(
        cfg.np,
        cfg.nv,
        MaskValues::ZeroOne,
        cfg.seed,
        1,
        cfg.current_per_input(),
    )?;
    let mut reservoir = Reservoir::new(Box::new(device), mask, FeatureKind::Quadratic)?;

    // NARMA10: input U ~ Uniform(0, 0.5); the readout after U_n predicts Y_{n+1}.
    let u = narma::uniform_input(b + tr + te + 1, 0.0, 0.5, 7);
    let y = narma::narma10(&u);
    let x = reservoir.run_scalar(&u[..b + tr + te])?; // one feature row per step

    // Least squares on the training block (after the burn-in), scored on the test block.
    let target = nalgebra::DMatrix::from_column_slice(tr, 1, &y[b + 1..b + tr + 1]);
    let fitted = Lstsq { rcond: cfg.rcond }.fit(&x.rows(b, tr).into_owned(), &target)?;
    let pred = fitted.readout.predict(&x.rows(b + tr, te).into_owned())?;
    let nrmse = metrics::nrmse(pred.as_slice(), &y[b + tr + 1..])?;
    println!(
        "NARMA10 test NRMSE: {nrmse:.4} ({} features)",
        reservoir.n_features()
    );
    Ok(())
}
