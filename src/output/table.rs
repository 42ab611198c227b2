//! The run as a table in mumax3's `table.txt` style: tab-separated, one row per slot, a
//! header line `# t (s)<TAB>mx ()<TAB>...` naming each column with its unit.
//!
//! Columns: `t (s)`, the run's simulated time at the slot's end; for a device with a film
//! (`llg`) the film's mean `mx my mz ()` and the energy of each field term, under mumax3's
//! names (`E_Zeeman`, `E_exch`, `E_demag`, `E_total`, in J); then, per contact i, `mx_ci`,
//! `my_ci`, `mz_ci ()` (m averaged over the contact: the device's output) and `J_ci (A/m2)`
//! (the current density driven through it). Values are written in the shortest scientific
//! form that reads back to the same float64 (`{:e}`), so the table equals the run's data.

use super::io_error;
use super::observe::{Slot, SlotObserver};
use crate::device::Device;
use crate::{Error, Result};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// mumax3's name of the energy of the field term `term`.
fn energy_column(term: &str) -> String {
    match term {
        "zeeman" => "E_Zeeman".into(),
        "exchange" => "E_exch".into(),
        other => format!("E_{other}"),
    }
}

/// The table observer.
pub struct Table {
    path: PathBuf,
    out: BufWriter<File>,
    /// Contacts and the film's energy terms, fixed by the header.
    layout: Option<(usize, Option<usize>)>,
    rows: u64,
}

impl std::fmt::Debug for Table {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Table")
            .field("path", &self.path)
            .field("rows", &self.rows)
            .finish_non_exhaustive()
    }
}

impl Table {
    /// A table written to `path` (created, or truncated); the header follows with the
    /// run's first device.
    ///
    /// # Errors
    /// [`Error::Io`] naming `path`.
    pub fn create(path: &Path) -> Result<Table> {
        let file = File::create(path).map_err(io_error(path))?;
        Ok(Table {
            path: path.to_path_buf(),
            out: BufWriter::new(file),
            layout: None,
            rows: 0,
        })
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Rows written so far (one per slot).
    pub fn rows(&self) -> u64 {
        self.rows
    }

    fn write(&mut self, text: &str) -> Result<()> {
        self.out
            .write_all(text.as_bytes())
            .map_err(io_error(&self.path))
    }
}

impl SlotObserver for Table {
    fn begin(&mut self, _index: usize, device: &dyn Device, _time: f64) -> Result<()> {
        let np = device.n_contacts();
        let energies = device.film().and_then(|f| f.energies());
        let film = device.film().map(|_| energies.as_ref().map_or(0, Vec::len));
        match self.layout {
            Some(layout) if layout == (np, film) => return Ok(()),
            Some(_) => {
                return Err(Error::invalid(
                    "--table",
                    self.path.display(),
                    "devices of one layout in one run (the same contacts and film)",
                ));
            }
            None => {}
        }
        let mut header = String::from("# t (s)");
        if device.film().is_some() {
            header.push_str("\tmx ()\tmy ()\tmz ()");
            for (term, _) in energies.iter().flatten() {
                header.push_str(&format!("\t{} (J)", energy_column(term)));
            }
            if energies.is_some() {
                header.push_str("\tE_total (J)");
            }
        }
        for c in 0..np {
            header.push_str(&format!(
                "\tmx_c{c} ()\tmy_c{c} ()\tmz_c{c} ()\tJ_c{c} (A/m2)"
            ));
        }
        header.push('\n');
        self.layout = Some((np, film));
        self.write(&header)
    }

    fn slot(&mut self, slot: &Slot<'_>) -> Result<()> {
        let mut row = format!("{:e}", slot.time);
        let mut put = |v: f64| row.push_str(&format!("\t{v:e}"));
        if let (Some(film), Some((_, Some(terms)))) = (&slot.film, self.layout) {
            film.mean().into_iter().for_each(&mut put);
            if terms > 0 {
                // The view's terms are those of the header: one film per run.
                let e: Vec<f64> = film.energies().map_or(vec![f64::NAN; terms], |e| {
                    e.into_iter().map(|(_, v)| v).collect()
                });
                e.iter().copied().for_each(&mut put);
                put(e.iter().sum());
            }
        }
        for c in 0..slot.currents.len() {
            for v in [slot.mx[c], slot.my[c], slot.mz[c], slot.currents[c]] {
                put(v);
            }
        }
        row.push('\n');
        self.rows += 1;
        self.write(&row)
    }

    fn flush(&mut self) -> Result<()> {
        self.out.flush().map_err(io_error(&self.path))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::RunConfig;
    use crate::device::ContactStates;
    use crate::output::observe::observing;
    use crate::response::device::ResponseDevice;
    use std::sync::{Arc, Mutex};

    #[test]
    fn header_names_the_columns_with_units_and_rows_read_back_exactly() {
        let dir = std::env::temp_dir().join(format!("swrc-table-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("table.txt");
        let cfg = RunConfig {
            np: 2,
            ..Default::default()
        };
        let table = Arc::new(Mutex::new(Table::create(&path).unwrap()));
        let wrap = observing(vec![table.clone()]);
        let device = ResponseDevice::new(cfg.response_spec().unwrap()).unwrap();
        let mut d = wrap(0, Box::new(device)).unwrap();
        let currents = [1e10, 0.0, 2e10, -1e10, 0.0, 3e10];
        let mut out = ContactStates::new(2);
        d.process(&currents, &mut out).unwrap();
        assert_eq!(table.lock().unwrap().rows(), 3);
        let text = std::fs::read_to_string(&path).unwrap();
        let mut lines = text.lines();
        assert_eq!(
            lines.next().unwrap(),
            "# t (s)\tmx_c0 ()\tmy_c0 ()\tmz_c0 ()\tJ_c0 (A/m2)\tmx_c1 ()\tmy_c1 ()\tmz_c1 ()\tJ_c1 (A/m2)"
        );
        for (s, line) in lines.enumerate() {
            let v: Vec<f64> = line.split('\t').map(|f| f.parse().unwrap()).collect();
            assert_eq!(v[0], (s + 1) as f64 * cfg.theta);
            for c in 0..2 {
                let k = s * 2 + c;
                assert_eq!(
                    v[1 + 4 * c..5 + 4 * c],
                    [out.mx[k], out.my[k], out.mz[k], currents[k]]
                );
            }
        }
        std::fs::remove_dir_all(&dir).ok();
    }
}
