//! The `spinwave_msgs` interface package against its Rust mirrors (`swrc::wire::msgs`).
//!
//! 1. `msg_files_parse_and_match_the_rust_mirrors`: rosidl's parser and catkin_pkg accept
//!    msgs/ (tests/interop/validate_msgs.py), and each mirror serialises exactly the .msg's
//!    fields, in order, with the same types.
//! 2. `cdr_bytes_equal_the_reference_encoder`: `to_cdr` gives the bytes that mcap_ros2's
//!    dynamic encoder produces from `ros2msg_schema` alone, for all five types.
//!
//! Needs Debian's python3-rosidl + python3-catkin-pkg (test 1: the interpreter in
//! `SWRC_PYTHON`, else /usr/bin/python3, where Debian installs them) and `pip install mcap
//! mcap-ros2-support` for the interpreter in `SWRC_PYTHON` (default `python3`) (test 2).
//! Each is reported as ignored, with the reason, when its Python modules are missing.

mod common;

use common::{MCAP_READER, trial};
use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, Stdio};

use serde::Serialize;
use serde::ser::{self, Impossible};
use swrc::wire::msgs::{
    ContactReadout, CurrentWaveform, DeviceStatus, Header, ReadoutStatus, RecorderStatus, Signal,
    SpinwaveMessage, Time, ros2msg_schema, to_cdr,
};

/// What validate_msgs.py imports.
const ROSIDL_MODULES: &[&str] = &["rosidl_adapter.parser", "catkin_pkg.package"];

/// A Python with Debian's rosidl and catkin_pkg: `SWRC_PYTHON` (scripts/test.sh's virtual
/// environment sees the system's packages), else /usr/bin/python3.
fn rosidl_python() -> Result<String, String> {
    common::python_with(ROSIDL_MODULES)
        .or_else(|why| common::python_at("/usr/bin/python3", ROSIDL_MODULES).map_err(|_| why))
}

fn interop_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests")
        .join("interop")
}

/// Runs `python script args` with `stdin`, returning stdout; panics with the fix on failure.
fn run_python(python: &str, script: &str, args: &[&str], stdin: &str, install: &str) -> String {
    let path = interop_dir().join(script);
    let mut child = Command::new(python)
        .arg(&path)
        .args(args)
        .env("PYTHONDONTWRITEBYTECODE", "1")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| {
            panic!(
                "cannot run `{python} {}`: {e}; install: {install}",
                path.display()
            )
        });
    child
        .stdin
        .take()
        .unwrap()
        .write_all(stdin.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    match out.status.code() {
        Some(0) => String::from_utf8(out.stdout).unwrap(),
        Some(2) => panic!("{script} cannot run: missing dependency; install: {install}\n{stderr}"),
        _ => panic!("{script} failed ({}):\n{stderr}", out.status),
    }
}

// ---------------------------------------------------------------------------------------
// Field shapes as serde sees them: a serializer that records names and rosidl types.

#[derive(Debug, Clone, PartialEq)]
enum Shape {
    Prim(&'static str),
    Seq(Option<Box<Shape>>),
    Struct(&'static str, Vec<(&'static str, Shape)>),
}

impl Shape {
    /// The rosidl spelling of this field type (`uint64`, `float64[]`, `std_msgs/Header`).
    fn rosidl(&self) -> String {
        match self {
            Shape::Prim(t) => (*t).to_string(),
            Shape::Seq(Some(e)) => format!("{}[]", e.rosidl()),
            Shape::Seq(None) => "<empty sequence: element type unknown>[]".into(),
            Shape::Struct("Header", _) => "std_msgs/Header".into(),
            Shape::Struct("Time", _) => "builtin_interfaces/Time".into(),
            Shape::Struct(n, _) => format!("spinwave_msgs/{n}"),
        }
    }

    fn fields(&self) -> Vec<(String, String)> {
        match self {
            Shape::Struct(_, f) => f.iter().map(|(n, s)| (n.to_string(), s.rosidl())).collect(),
            other => panic!("not a struct: {other:?}"),
        }
    }
}

#[derive(Debug)]
struct ShapeError(String);
impl std::fmt::Display for ShapeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for ShapeError {}
impl ser::Error for ShapeError {
    fn custom<T: std::fmt::Display>(msg: T) -> Self {
        ShapeError(msg.to_string())
    }
}

struct ShapeOf;

fn unsupported<T>(what: &str) -> Result<T, ShapeError> {
    Err(ShapeError(format!(
        "{what} has no ROS 2 .msg counterpart used here"
    )))
}

macro_rules! prim {
    ($f:ident, $t:ty, $name:literal) => {
        fn $f(self, _: $t) -> Result<Shape, ShapeError> {
            Ok(Shape::Prim($name))
        }
    };
}

impl ser::Serializer for ShapeOf {
    type Ok = Shape;
    type Error = ShapeError;
    type SerializeSeq = SeqShape;
    type SerializeTuple = Impossible<Shape, ShapeError>;
    type SerializeTupleStruct = Impossible<Shape, ShapeError>;
    type SerializeTupleVariant = Impossible<Shape, ShapeError>;
    type SerializeMap = Impossible<Shape, ShapeError>;
    type SerializeStruct = StructShape;
    type SerializeStructVariant = Impossible<Shape, ShapeError>;

    prim!(serialize_bool, bool, "bool");
    prim!(serialize_i8, i8, "int8");
    prim!(serialize_i16, i16, "int16");
    prim!(serialize_i32, i32, "int32");
    prim!(serialize_i64, i64, "int64");
    prim!(serialize_u8, u8, "uint8");
    prim!(serialize_u16, u16, "uint16");
    prim!(serialize_u32, u32, "uint32");
    prim!(serialize_u64, u64, "uint64");
    prim!(serialize_f32, f32, "float32");
    prim!(serialize_f64, f64, "float64");
    prim!(serialize_str, &str, "string");
    fn serialize_char(self, _: char) -> Result<Shape, ShapeError> {
        unsupported("char")
    }
    fn serialize_bytes(self, _: &[u8]) -> Result<Shape, ShapeError> {
        unsupported("bytes")
    }
    fn serialize_none(self) -> Result<Shape, ShapeError> {
        unsupported("Option")
    }
    fn serialize_some<T: ?Sized + Serialize>(self, _: &T) -> Result<Shape, ShapeError> {
        unsupported("Option")
    }
    fn serialize_unit(self) -> Result<Shape, ShapeError> {
        unsupported("()")
    }
    fn serialize_unit_struct(self, n: &'static str) -> Result<Shape, ShapeError> {
        unsupported(n)
    }
    fn serialize_unit_variant(
        self,
        n: &'static str,
        _: u32,
        _: &'static str,
    ) -> Result<Shape, ShapeError> {
        unsupported(n)
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(
        self,
        n: &'static str,
        _: &T,
    ) -> Result<Shape, ShapeError> {
        unsupported(n)
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        n: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Result<Shape, ShapeError> {
        unsupported(n)
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<SeqShape, ShapeError> {
        Ok(SeqShape(None))
    }
    fn serialize_tuple(self, _: usize) -> Result<Self::SerializeTuple, ShapeError> {
        unsupported("tuple")
    }
    fn serialize_tuple_struct(
        self,
        n: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleStruct, ShapeError> {
        unsupported(n)
    }
    fn serialize_tuple_variant(
        self,
        n: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleVariant, ShapeError> {
        unsupported(n)
    }
    fn serialize_map(self, _: Option<usize>) -> Result<Self::SerializeMap, ShapeError> {
        unsupported("map")
    }
    fn serialize_struct(self, n: &'static str, _: usize) -> Result<StructShape, ShapeError> {
        Ok(StructShape(n, Vec::new()))
    }
    fn serialize_struct_variant(
        self,
        n: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStructVariant, ShapeError> {
        unsupported(n)
    }
}

struct SeqShape(Option<Shape>);
impl ser::SerializeSeq for SeqShape {
    type Ok = Shape;
    type Error = ShapeError;
    fn serialize_element<T: ?Sized + Serialize>(&mut self, v: &T) -> Result<(), ShapeError> {
        let s = v.serialize(ShapeOf)?;
        match &self.0 {
            Some(prev) if *prev != s => {
                Err(ShapeError(format!("mixed sequence: {prev:?} / {s:?}")))
            }
            _ => {
                self.0 = Some(s);
                Ok(())
            }
        }
    }
    fn end(self) -> Result<Shape, ShapeError> {
        Ok(Shape::Seq(self.0.map(Box::new)))
    }
}

struct StructShape(&'static str, Vec<(&'static str, Shape)>);
impl ser::SerializeStruct for StructShape {
    type Ok = Shape;
    type Error = ShapeError;
    fn serialize_field<T: ?Sized + Serialize>(
        &mut self,
        k: &'static str,
        v: &T,
    ) -> Result<(), ShapeError> {
        self.1.push((k, v.serialize(ShapeOf)?));
        Ok(())
    }
    fn skip_field(&mut self, k: &'static str) -> Result<(), ShapeError> {
        Err(ShapeError(format!(
            "field {k} is skipped by serde: it would be missing on the wire"
        )))
    }
    fn end(self) -> Result<Shape, ShapeError> {
        Ok(Shape::Struct(self.0, self.1))
    }
}

fn shape_of<T: Serialize>(v: &T) -> Shape {
    v.serialize(ShapeOf).unwrap()
}

// ---------------------------------------------------------------------------------------
// Samples: odd-length and empty strings, empty and non-empty arrays, both bools, values
// beyond 2^53 and of every sign, so that any alignment or padding slip shows.

fn header(frame: &str, sec: i32, nanosec: u32) -> Header {
    Header {
        stamp: Time { sec, nanosec },
        frame_id: frame.into(),
    }
}

fn current_waveform() -> CurrentWaveform {
    CurrentWaveform {
        header: header("dev", 1_700_000_123, 999_999_999),
        step: 12_345_678_901_234_567,
        reset: true,
        slot_duration: 2e-10,
        contacts: 3,
        current_density: vec![1.5e11, -2.25e10, 0.0, 7.0e-300, -0.0, 3.0e11],
    }
}

fn contact_readout() -> ContactReadout {
    ContactReadout {
        header: header("", -5, 1),
        step: 0,
        sim_time: 1.25e-8,
        contacts: 1,
        m_x: vec![0.125],
        m_y: vec![],
        m_z: vec![0.99, -0.5, f64::MIN_POSITIVE, 5e-324, 1.0],
    }
}

fn signal() -> Signal {
    Signal {
        header: header("narma10_src", 0, 0),
        step: u64::MAX,
        values: vec![0.25, -1.0, 1e300],
    }
}

fn device_status() -> DeviceStatus {
    DeviceStatus {
        header: header("ab", 1_700_000_000, 500),
        backend: "llg".into(),
        contacts: 8,
        slot_duration: 2e-10,
        processed: 10_001,
        rejected: 9,
        rejected_length: 1,
        rejected_non_finite: 2,
        rejected_order: 3,
        rejected_contacts: 1,
        rejected_slot_duration: 0,
        rejected_oversize: 1,
        rejected_undecodable: 1,
        gaps: 4,
        last_rejection: "current_density has 7 values, expected 8 (slots x contacts)".into(),
        last_step: 10_004,
        queue_depth: 5,
        real_time_factor: 3.5e-3,
        lag: 1.5e-4,
        max_lag: 0.0625,
    }
}

fn readout_status() -> ReadoutStatus {
    ReadoutStatus {
        header: header("abc", 42, 7),
        mode: "closed_loop".into(),
        signals: 5301,
        encoded: 5270,
        received: 5269,
        accept_until: 5782,
        trained: 5000,
        predicted: 12,
        rejected: 0,
        gaps: 1,
        last_rejection: String::new(),
        nrmse: 0.1875,
        vpt: -1.0,
        done: false,
    }
}

fn recorder_status() -> RecorderStatus {
    RecorderStatus {
        header: header("recorder", 9, 11),
        path: "run.mcap".into(),
        topics: vec!["/spinwave/signal".into(), "/a".into()],
        counts: vec![11_000, 3],
        messages: 11_003,
        bytes: 1 << 33,
        chunks: 17,
        accept_until: 6_012,
        ready: true,
        closed: false,
    }
}

// ---------------------------------------------------------------------------------------

/// (type name, fields as serialised by the mirror) for the package messages.
fn mirror_fields() -> Vec<(&'static str, Vec<(String, String)>)> {
    fn one<M: SpinwaveMessage + Serialize>(m: &M) -> (&'static str, Vec<(String, String)>) {
        (M::NAME, shape_of(m).fields())
    }
    vec![
        one(&current_waveform()),
        one(&contact_readout_nonempty()),
        one(&signal()),
        one(&device_status()),
        one(&readout_status()),
        one(&recorder_status()),
    ]
}

/// A readout with every array non-empty (element types are read from the elements).
fn contact_readout_nonempty() -> ContactReadout {
    ContactReadout {
        m_y: vec![0.0],
        ..contact_readout()
    }
}

fn pairs(spec: &[(&str, &str)]) -> Vec<(String, String)> {
    spec.iter()
        .map(|(n, t)| (n.to_string(), t.to_string()))
        .collect()
}

fn msg_files_parse_and_match_the_rust_mirrors() {
    let python = rosidl_python().unwrap_or_else(|why| panic!("{why}"));
    let out = run_python(
        &python,
        "validate_msgs.py",
        &[],
        "",
        "apt-get install -y python3-rosidl python3-catkin-pkg (Debian packages, used by /usr/bin/python3)",
    );
    let v: serde_json::Value = serde_json::from_str(&out)
        .unwrap_or_else(|e| panic!("validate_msgs.py output is not JSON: {e}\n{out}"));
    assert_eq!(v["package"], swrc::wire::msgs::PACKAGE, "package.xml name");
    let msgs = v["messages"].as_object().expect("messages object");

    let mirrors = mirror_fields();
    let mut names: Vec<&str> = mirrors.iter().map(|(n, _)| *n).collect();
    let mut files: Vec<&str> = msgs.keys().map(String::as_str).collect();
    names.sort_unstable();
    files.sort_unstable();
    assert_eq!(files, names, ".msg files in msgs/msg vs. Rust mirrors");

    for (name, fields) in &mirrors {
        let from_msg: Vec<(String, String)> = msgs[*name]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| {
                (
                    f["name"].as_str().unwrap().to_string(),
                    f["type"].as_str().unwrap().to_string(),
                )
            })
            .collect();
        assert_eq!(
            fields, &from_msg,
            "{name}: the Rust mirror's fields (left) differ from msgs/msg/{name}.msg (right)"
        );
    }

    // The two standard types, as ROS 2 defines them.
    assert_eq!(
        shape_of(&header("x", 1, 2)).fields(),
        pairs(&[("stamp", "builtin_interfaces/Time"), ("frame_id", "string")]),
        "std_msgs/Header mirror"
    );
    assert_eq!(
        shape_of(&Time { sec: 1, nanosec: 2 }).fields(),
        pairs(&[("sec", "int32"), ("nanosec", "uint32")]),
        "builtin_interfaces/Time mirror"
    );
}

/// One message for the reference encoder: its schema name, schema text and value.
fn case<M: SpinwaveMessage + Serialize>(m: &M) -> (String, serde_json::Value, Vec<u8>) {
    let name = format!("{}/msg/{}", swrc::wire::msgs::PACKAGE, M::NAME);
    let item = serde_json::json!({
        "name": name,
        "schema": ros2msg_schema::<M>(),
        "value": serde_json::to_value(m).unwrap(),
    });
    (name, item, to_cdr(m).unwrap())
}

fn cdr_bytes_equal_the_reference_encoder() {
    let cases = vec![
        case(&current_waveform()),
        case(&contact_readout()),
        case(&signal()),
        case(&device_status()),
        case(&readout_status()),
        case(&recorder_status()),
        case(&RecorderStatus {
            topics: vec![],
            counts: vec![],
            closed: true,
            ..recorder_status()
        }),
        // Variants: the other bool, all arrays empty, an empty string after an odd one.
        case(&CurrentWaveform {
            reset: false,
            current_density: vec![],
            header: header("odd", 3, 4),
            ..current_waveform()
        }),
        case(&ContactReadout {
            m_x: vec![],
            m_z: vec![],
            ..contact_readout()
        }),
        case(&ReadoutStatus {
            done: true,
            mode: "x".into(),
            last_rejection: "order: step 3 after 5".into(),
            ..readout_status()
        }),
        case(&Signal {
            header: header("", 0, 0),
            values: vec![],
            ..signal()
        }),
    ];
    let input = serde_json::Value::Array(cases.iter().map(|(_, item, _)| item.clone()).collect());
    let python = common::python();
    let out = run_python(
        &python,
        "cdr_bytes.py",
        &[],
        &input.to_string(),
        "pip install mcap mcap-ros2-support (for the interpreter in SWRC_PYTHON, default python3)",
    );
    let hexes: Vec<String> = serde_json::from_str(&out).unwrap();
    assert_eq!(hexes.len(), cases.len());
    for ((name, _, rust), hex) in cases.iter().zip(&hexes) {
        let rust_hex: String = rust.iter().map(|b| format!("{b:02x}")).collect();
        assert_eq!(
            &rust_hex,
            hex,
            "{name}: to_cdr (left, {} bytes) differs from mcap_ros2 (right, {} bytes)",
            rust.len(),
            hex.len() / 2
        );
    }
}

fn main() {
    common::run(vec![
        trial!(msg_files_parse_and_match_the_rust_mirrors, rosidl_python),
        trial!(cdr_bytes_equal_the_reference_encoder, MCAP_READER),
    ]);
}
