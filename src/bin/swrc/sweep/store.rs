//! What a sweep keeps on disk under `--out`: one file per finished grid point
//! (`points/NNNNN.json`) and one manifest per shard (`shards/K-of-N.json`) holding the full
//! settings, so that a rerun resumes and `swrc sweep merge` can check what it combines.
//!
//! Real numbers are stored as their shortest round-trip text (`"1e-10"`), not as JSON
//! numbers: Rust's own parser reads them back bit for bit, so a merged sweep's CSV and JSON
//! are byte-identical to an unsharded run's.

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use swrc::config::{KEYS, KeyValue, RunConfig};
use swrc::{Error, Result};

use super::SweepPoint;

/// Sub-folder of `--out` with one file per finished point.
pub const POINTS_DIR: &str = "points";
/// Sub-folder of `--out` with one manifest per shard.
pub const SHARDS_DIR: &str = "shards";

/// A real number stored as text that reads back to the same bits.
#[derive(Debug, Clone, Copy)]
pub struct Exact(pub f64);

impl PartialEq for Exact {
    fn eq(&self, other: &Self) -> bool {
        self.0.to_bits() == other.0.to_bits()
    }
}

impl Serialize for Exact {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(&format!("{:?}", self.0))
    }
}

impl<'de> Deserialize<'de> for Exact {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let text = String::deserialize(d)?;
        text.parse()
            .map(Exact)
            .map_err(|_| serde::de::Error::custom(format!("not a number: {text:?}")))
    }
}

fn exact(v: &[f64]) -> Vec<Exact> {
    v.iter().map(|&v| Exact(v)).collect()
}

/// Everything a grid point's result depends on: the settings fingerprint of a sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Settings {
    /// The version of swrc that computed the points.
    pub swrc: String,
    pub tasks: Vec<String>,
    pub param: String,
    pub values: Vec<Exact>,
    pub param2: Option<String>,
    pub values2: Vec<Exact>,
    /// Every set run-config key of the base config, in key order, as exact text.
    pub config: Vec<(String, String)>,
}

impl Settings {
    /// The settings of a sweep over `base`.
    ///
    /// # Errors
    /// [`Error::Format`] if the config would not read back from its text (a bug, never
    /// user input: it keeps a merge from silently changing a setting).
    pub fn new(
        tasks: &[String],
        param: &str,
        values: &[f64],
        param2: Option<&str>,
        values2: &[f64],
        base: &RunConfig,
    ) -> Result<Self> {
        let config = base
            .entries()
            .into_iter()
            .map(|(k, v)| {
                let text = match v {
                    KeyValue::Number(x) => format!("{x:?}"),
                    KeyValue::Count(n) => n.to_string(),
                    KeyValue::Bool(b) => b.to_string(),
                    KeyValue::Text(t) => t,
                };
                (k.to_string(), text)
            })
            .collect();
        let s = Settings {
            swrc: env!("CARGO_PKG_VERSION").to_string(),
            tasks: tasks.to_vec(),
            param: param.to_string(),
            values: exact(values),
            param2: param2.map(str::to_string),
            values2: exact(values2),
            config,
        };
        if s.base()? != *base {
            return Err(Error::Format {
                what: "sweep settings".into(),
                detail: "the run config does not read back from its keys".into(),
            });
        }
        Ok(s)
    }

    /// The base run config these settings were made from.
    ///
    /// # Errors
    /// A key or value [`RunConfig::set_key`] refuses (a manifest from another version).
    pub fn base(&self) -> Result<RunConfig> {
        let given: BTreeMap<&str, &str> = self
            .config
            .iter()
            .map(|(k, v)| (k.as_str(), v.as_str()))
            .collect();
        let mut c = RunConfig::default();
        for (k, v) in &given {
            c.set_key(k, v)?;
        }
        // Optional keys left out were unset; empty text unsets them.
        for k in KEYS.iter().filter(|k| !given.contains_key(*k)) {
            c.set_key(k, "")?;
        }
        Ok(c)
    }

    /// Values of the first parameter.
    pub fn xs(&self) -> Vec<f64> {
        self.values.iter().map(|v| v.0).collect()
    }

    /// Values of the second parameter (empty without one).
    pub fn ys(&self) -> Vec<f64> {
        self.values2.iter().map(|v| v.0).collect()
    }

    /// Grid points: every first-parameter value for each second-parameter value.
    pub fn len(&self) -> usize {
        self.values.len() * self.values2.len().max(1)
    }

    /// The parameter values of grid point `index` (first parameter fastest).
    pub fn at(&self, index: usize) -> (f64, Option<f64>) {
        let nx = self.values.len().max(1);
        let y = self.values2.get(index / nx).map(|v| v.0);
        (self.values[index % nx].0, y)
    }

    /// `#5 (theta = 2e-10, alpha = 0.05)`: a grid point as messages name it.
    pub fn describe(&self, index: usize) -> String {
        use swrc::error::Si;
        let (x, y) = self.at(index);
        let second = match (&self.param2, y) {
            (Some(p2), Some(y)) => format!(", {p2} = {}", Si(y)),
            _ => String::new(),
        };
        format!("#{index} ({} = {}{second})", self.param, Si(x))
    }

    /// The SHA-256 of the settings' JSON, in hex: what point files carry.
    pub fn sha256(&self) -> String {
        let text = serde_json::to_string(self).unwrap_or_default();
        Sha256::digest(text.as_bytes())
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect()
    }

    /// What differs from `other`, one entry per setting (`theta: 1e-10 vs 2e-10`).
    pub fn differences(&self, other: &Settings) -> Vec<String> {
        let mut d = Vec::new();
        let list = |v: &[Exact]| {
            v.iter()
                .map(|v| format!("{:?}", v.0))
                .collect::<Vec<_>>()
                .join(",")
        };
        let mut check = |name: &str, a: String, b: String| {
            if a != b {
                d.push(format!("{name}: {a} vs {b}"));
            }
        };
        check("swrc version", self.swrc.clone(), other.swrc.clone());
        check("tasks", self.tasks.join(","), other.tasks.join(","));
        check("param", self.param.clone(), other.param.clone());
        check("values", list(&self.values), list(&other.values));
        let p2 = |p: &Option<String>| p.clone().unwrap_or_else(|| "(none)".into());
        check("param2", p2(&self.param2), p2(&other.param2));
        check("values2", list(&self.values2), list(&other.values2));
        let a: BTreeMap<_, _> = self.config.iter().cloned().collect();
        let b: BTreeMap<_, _> = other.config.iter().cloned().collect();
        let unset = || "(unset)".to_string();
        for k in a.keys().chain(b.keys().filter(|k| !a.contains_key(*k))) {
            check(
                &format!("config {k}"),
                a.get(k).cloned().unwrap_or_else(unset),
                b.get(k).cloned().unwrap_or_else(unset),
            );
        }
        d
    }
}

/// What one shard (or an unsharded run, shard 0 of 1) was asked to compute.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Manifest {
    /// 0-based shard index K.
    pub shard: usize,
    /// Number of shards N.
    pub shards: usize,
    /// Grid indices of the shard's points.
    pub points: Vec<usize>,
    /// Whether the figures fit the ridge (an output choice: no point depends on it).
    pub fit_ridge: bool,
    pub settings_sha256: String,
    pub settings: Settings,
}

impl Manifest {
    /// Its file under `out`.
    pub fn path(out: &Path, shard: usize, shards: usize) -> PathBuf {
        out.join(SHARDS_DIR)
            .join(format!("{shard}-of-{shards}.json"))
    }

    /// Reads a manifest and checks that its fingerprint matches its settings.
    ///
    /// # Errors
    /// I/O, JSON, and a fingerprint that does not match (an edited file), naming the file.
    pub fn read(path: &Path) -> Result<Self> {
        let text = swrc::input_file::read_text(
            path,
            "shard manifest",
            swrc::input_file::MAX_TEXT_FILE_BYTES,
        )?;
        let m: Manifest = serde_json::from_str(&text).map_err(|e| bad(path, e))?;
        if m.settings.sha256() != m.settings_sha256 {
            return Err(bad(path, "settings_sha256 does not match its settings"));
        }
        // The grid shape a run would have refused (an edited file).
        let s = &m.settings;
        let shape = s.values.is_empty()
            || s.param2.is_some() == s.values2.is_empty()
            || s.values.len().saturating_mul(s.values2.len().max(1)) > super::MAX_POINTS;
        if shape {
            return Err(bad(
                path,
                format!(
                    "a grid of {} x {} values with param2 {:?}: expected 1 to {} points, \
                     values2 exactly with param2",
                    s.values.len(),
                    s.values2.len(),
                    s.param2,
                    super::MAX_POINTS
                ),
            ));
        }
        Ok(m)
    }
}

/// One finished grid point as stored in `points/`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PointFile {
    /// [`Settings::sha256`] of the sweep that computed it.
    pub settings_sha256: String,
    pub index: usize,
    pub x: Exact,
    pub y: Option<Exact>,
    pub mc: Option<Exact>,
    pub mc_rank: Option<usize>,
    pub ipc: Option<Exact>,
    pub ipc_rank: Option<usize>,
    pub nrmse: Option<Exact>,
    pub nrmse_paper: Option<Exact>,
    pub narma10_rank: Option<usize>,
    pub error: Option<String>,
}

impl PointFile {
    pub fn new(settings_sha256: &str, index: usize, p: &SweepPoint) -> Self {
        PointFile {
            settings_sha256: settings_sha256.to_string(),
            index,
            x: Exact(p.x),
            y: p.y.map(Exact),
            mc: p.mc.map(Exact),
            mc_rank: p.mc_rank,
            ipc: p.ipc.map(Exact),
            ipc_rank: p.ipc_rank,
            nrmse: p.nrmse.map(Exact),
            nrmse_paper: p.nrmse_paper.map(Exact),
            narma10_rank: p.narma10_rank,
            error: p.error.clone(),
        }
    }

    pub fn point(&self) -> SweepPoint {
        let v = |e: Option<Exact>| e.map(|e| e.0);
        SweepPoint {
            x: self.x.0,
            y: v(self.y),
            mc: v(self.mc),
            mc_rank: self.mc_rank,
            ipc: v(self.ipc),
            ipc_rank: self.ipc_rank,
            nrmse: v(self.nrmse),
            nrmse_paper: v(self.nrmse_paper),
            narma10_rank: self.narma10_rank,
            error: self.error.clone(),
        }
    }

    /// Its file under `out`.
    pub fn path(out: &Path, index: usize) -> PathBuf {
        out.join(POINTS_DIR).join(format!("{index:05}.json"))
    }

    /// The grid index a point file's name gives (`00012.json`), `None` for other files
    /// (such as the temporary files of a killed run).
    pub fn index_of(name: &str) -> Option<usize> {
        let stem = name.strip_suffix(".json")?;
        (!stem.is_empty() && stem.bytes().all(|b| b.is_ascii_digit()))
            .then(|| stem.parse().ok())
            .flatten()
    }

    /// Reads the point file `path` of the sweep `settings` and checks that it belongs to
    /// it: the same fingerprint, the index of its name, the grid point's values.
    ///
    /// # Errors
    /// I/O, JSON, or a file of other settings or another point, naming the file.
    pub fn read_checked(path: &Path, index: usize, settings: &Settings, sha: &str) -> Result<Self> {
        let text = swrc::input_file::read_text(
            path,
            "sweep point",
            swrc::input_file::MAX_TEXT_FILE_BYTES,
        )?;
        let p: PointFile = serde_json::from_str(&text).map_err(|e| bad(path, e))?;
        if p.settings_sha256 != sha {
            return Err(bad(
                path,
                format!(
                    "computed with other settings (settings_sha256 {}, this sweep's {sha}); \
                     remove it to recompute it, or use another --out",
                    p.settings_sha256
                ),
            ));
        }
        let (x, y) = settings.at(index);
        if p.index != index || p.x != Exact(x) || p.y != y.map(Exact) {
            return Err(bad(
                path,
                format!(
                    "holds point #{} instead of {}",
                    p.index,
                    settings.describe(index)
                ),
            ));
        }
        Ok(p)
    }
}

fn bad(path: &Path, detail: impl std::fmt::Display) -> Error {
    Error::Format {
        what: path.display().to_string(),
        detail: detail.to_string(),
    }
}

/// Writes `value` as pretty JSON to `path` through a temporary file and a rename, so that
/// a process killed mid-write leaves either the old file or the new one, never half of it
/// (the temporary's name carries the process id: shards may share one folder).
///
/// # Errors
/// I/O, naming the file.
pub fn write_atomic(path: &Path, value: &impl Serialize) -> Result<()> {
    use std::io::Write;
    let text = serde_json::to_string_pretty(value)?;
    let name = path
        .file_name()
        .map_or_else(Default::default, |n| n.to_owned());
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(&name);
    tmp_name.push(format!(".tmp.{}", std::process::id()));
    let tmp = path.with_file_name(tmp_name);
    let io = |p: &Path| {
        let p = p.to_path_buf();
        move |source| Error::Io { path: p, source }
    };
    let mut f = std::fs::File::create(&tmp).map_err(io(&tmp))?;
    f.write_all(text.as_bytes()).map_err(io(&tmp))?;
    // On the shared file systems of clusters, the data must be down before the name.
    f.sync_all().map_err(io(&tmp))?;
    drop(f);
    std::fs::rename(&tmp, path).map_err(io(path))
}

/// Creates `dir` and its parents.
///
/// # Errors
/// I/O, naming the folder.
pub fn create_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|source| Error::Io {
        path: dir.to_path_buf(),
        source,
    })
}

/// The files of `dir` whose names `keep` accepts, sorted by name; none if `dir` is absent.
///
/// # Errors
/// I/O other than a missing folder, naming it.
pub fn list<T: Ord>(dir: &Path, keep: impl Fn(&str) -> Option<T>) -> Result<Vec<(T, PathBuf)>> {
    let io = |source| Error::Io {
        path: dir.to_path_buf(),
        source,
    };
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(io(e)),
    };
    let mut out = Vec::new();
    for e in entries {
        let e = e.map_err(io)?;
        if let Some(k) = e.file_name().to_str().and_then(&keep) {
            out.push((k, e.path()));
        }
    }
    out.sort_by(|a, b| a.0.cmp(&b.0));
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_read_back_bit_for_bit() {
        for v in [1e-10, 0.1 + 0.2, 12.345678901234567, 5e-324, f64::NAN, -0.0] {
            let text = serde_json::to_string(&Exact(v)).unwrap();
            let back: Exact = serde_json::from_str(&text).unwrap();
            assert_eq!(back.0.to_bits(), v.to_bits(), "{v} as {text}");
        }
    }

    #[test]
    fn settings_read_back_and_name_differences() {
        let mut base = RunConfig::default();
        base.set_key("theta", "1.2345678901234567e-10").unwrap();
        let t = vec!["mc".to_string()];
        let s = Settings::new(&t, "alpha", &[5e-4, 5e-2], None, &[], &base).unwrap();
        assert_eq!(s.base().unwrap(), base);
        let text = serde_json::to_string(&s).unwrap();
        let back: Settings = serde_json::from_str(&text).unwrap();
        assert_eq!(back, s);
        assert_eq!(back.sha256(), s.sha256());
        base.set_key("seed", "7").unwrap();
        let other = Settings::new(&t, "alpha", &[5e-4, 5e-2], None, &[], &base).unwrap();
        assert_ne!(other.sha256(), s.sha256());
        let d = s.differences(&other);
        assert_eq!(d.len(), 1, "{d:?}");
        assert!(d[0].starts_with("config seed: "), "{d:?}");
    }

    #[test]
    fn point_file_names() {
        assert_eq!(PointFile::index_of("00012.json"), Some(12));
        assert_eq!(PointFile::index_of(".00012.json.tmp.77"), None);
        assert_eq!(PointFile::index_of(".json"), None);
        assert_eq!(PointFile::index_of("a1.json"), None);
    }
}
