//! Rust mirrors of `msgs/msg/*.msg` (package `spinwave_msgs`) and of the two standard
//! types they use. Field order and types follow the .msg files exactly, so serde + CDR
//! (XCDR1, little endian) gives the bytes a ROS 2 node built from those files sends.
//! The full .msg texts are embedded for MCAP `ros2msg` schemas.

use serde::{Deserialize, Serialize};

/// The interface package's name.
pub const PACKAGE: &str = "spinwave_msgs";

/// `builtin_interfaces/Time`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Time {
    /// Whole seconds since the Unix epoch.
    pub sec: i32,
    /// Nanoseconds past `sec`, below 1e9.
    pub nanosec: u32,
}

impl Time {
    /// Wall-clock time now (ROS time without a `/clock`).
    pub fn now() -> Self {
        Self::from_nanos(
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_nanos() as u64)
                .unwrap_or(0),
        )
    }

    /// From nanoseconds since the Unix epoch.
    pub fn from_nanos(ns: u64) -> Self {
        Time {
            sec: (ns / 1_000_000_000) as i32,
            nanosec: (ns % 1_000_000_000) as u32,
        }
    }

    /// Nanoseconds since the Unix epoch (0 for negative times).
    pub fn as_nanos(&self) -> u64 {
        if self.sec < 0 {
            return 0;
        }
        self.sec as u64 * 1_000_000_000 + self.nanosec as u64
    }
}

/// `std_msgs/Header`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// When the message was made (wall clock).
    pub stamp: Time,
    /// The publishing node's name.
    pub frame_id: String,
}

impl Header {
    /// A header stamped now with `frame_id`.
    pub fn now(frame_id: &str) -> Self {
        Header {
            stamp: Time::now(),
            frame_id: frame_id.to_string(),
        }
    }
}

/// `spinwave_msgs/CurrentWaveform`: drive currents of one input step, `[slot][contact]`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CurrentWaveform {
    /// Stamp and sender.
    pub header: Header,
    /// Input step index n; consecutive messages carry n, n + 1, ...
    pub step: u64,
    /// Reset the device to its relaxed state before this step (a new episode starts here).
    pub reset: bool,
    /// Slot duration theta, s.
    pub slot_duration: f64,
    /// Number of contacts Np.
    pub contacts: u32,
    /// Current density, A/m^2, row-major `[slot][contact]`: slots * contacts values.
    pub current_density: Vec<f64>,
}

/// `spinwave_msgs/ContactReadout`: m per contact at the end of every slot, `[slot][contact]`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ContactReadout {
    /// Stamp and sender.
    pub header: Header,
    /// Input step index n of the [`CurrentWaveform`] this answers.
    pub step: u64,
    /// Simulated device time at the end of the step, s.
    pub sim_time: f64,
    /// Number of contacts Np.
    pub contacts: u32,
    /// x component of m, row-major `[slot][contact]`.
    pub m_x: Vec<f64>,
    /// y component of m, row-major `[slot][contact]`.
    pub m_y: Vec<f64>,
    /// z component of m, row-major `[slot][contact]`.
    pub m_z: Vec<f64>,
}

/// `spinwave_msgs/Signal`: one sample of an input, target or prediction stream.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Signal {
    /// Stamp and sender.
    pub header: Header,
    /// Step index n.
    pub step: u64,
    /// The sample, one value per dimension.
    pub values: Vec<f64>,
}

/// `spinwave_msgs/DeviceStatus`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DeviceStatus {
    /// Stamp and sender.
    pub header: Header,
    /// Device backend: `response`, `llg` or `kernel`.
    pub backend: String,
    /// Number of contacts Np.
    pub contacts: u32,
    /// Slot duration theta, s.
    pub slot_duration: f64,
    /// Steps processed and published.
    pub processed: u64,
    /// Messages rejected, all reasons.
    pub rejected: u64,
    /// Rejected: `current_density` of the wrong length.
    pub rejected_length: u64,
    /// Rejected: a non-finite current density.
    pub rejected_non_finite: u64,
    /// Rejected: a step repeated or out of order.
    pub rejected_order: u64,
    /// Rejected: the wrong number of contacts.
    pub rejected_contacts: u64,
    /// Rejected: a slot duration other than the device's.
    pub rejected_slot_duration: u64,
    /// Samples over `max_message_bytes`, refused before reassembly.
    pub rejected_oversize: u64,
    /// Samples that do not decode.
    pub rejected_undecodable: u64,
    /// Steps missing between accepted messages (a jump from n to n + k counts k - 1).
    pub gaps: u64,
    /// Reason of the last rejection (empty if none).
    pub last_rejection: String,
    /// Last accepted step (meaningless while `processed` is 0).
    pub last_step: u64,
    /// Messages received but not yet processed.
    pub queue_depth: u32,
    /// Simulated seconds per wall second over the last status period.
    pub real_time_factor: f64,
    /// Wall time from the last waveform's header stamp to its readout being published, s.
    pub lag: f64,
    /// Largest `lag` so far, s.
    pub max_lag: f64,
}

/// `spinwave_msgs/ReadoutStatus`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ReadoutStatus {
    /// Stamp and sender.
    pub header: Header,
    /// Current mode: `auto` (the configured schedule), `train`, `predict` or `closed_loop`.
    pub mode: String,
    /// Input samples received.
    pub signals: u64,
    /// Steps encoded (currents published).
    pub encoded: u64,
    /// Device readouts received.
    pub received: u64,
    /// Flow control: a source may publish input steps below this one (credit).
    pub accept_until: u64,
    /// Rows used for training.
    pub trained: u64,
    /// Predictions published.
    pub predicted: u64,
    /// Messages rejected (wrong length, non-finite, order, contacts).
    pub rejected: u64,
    /// Steps missing between accepted messages.
    pub gaps: u64,
    /// Reason of the last rejection (empty if none).
    pub last_rejection: String,
    /// Test NRMSE of the finished narma10 run; NaN until known.
    pub nrmse: f64,
    /// Valid prediction time of the finished closed-loop run, Lyapunov times; NaN until known.
    pub vpt: f64,
    /// True once the configured schedule has finished.
    pub done: bool,
}

/// `spinwave_msgs/RecorderStatus`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RecorderStatus {
    /// Stamp and sender.
    pub header: Header,
    /// The MCAP file being written.
    pub path: String,
    /// Topics recorded, fully qualified.
    pub topics: Vec<String>,
    /// Messages written per topic, in the order of `topics`.
    pub counts: Vec<u64>,
    /// Messages written so far.
    pub messages: u64,
    /// Bytes written so far.
    pub bytes: u64,
    /// Complete chunks on disk.
    pub chunks: u64,
    /// Flow control: a source may publish input steps below this one (credit).
    pub accept_until: u64,
    /// True once every recorded data topic has a matched publisher.
    pub ready: bool,
    /// True once the file has been closed (summary written).
    pub closed: bool,
}

/// A message type of this package: its name and its .msg text.
pub trait SpinwaveMessage:
    Serialize + for<'de> Deserialize<'de> + Clone + Send + Sync + 'static
{
    /// Type name inside the package, e.g. `ContactReadout`.
    const NAME: &'static str;
    /// The .msg file's text.
    const MSG: &'static str;
}

macro_rules! message {
    ($t:ident, $file:literal) => {
        impl SpinwaveMessage for $t {
            const NAME: &'static str = stringify!($t);
            const MSG: &'static str = include_str!(concat!("../../msgs/msg/", $file));
        }
    };
}
message!(CurrentWaveform, "CurrentWaveform.msg");
message!(ContactReadout, "ContactReadout.msg");
message!(Signal, "Signal.msg");
message!(DeviceStatus, "DeviceStatus.msg");
message!(ReadoutStatus, "ReadoutStatus.msg");
message!(RecorderStatus, "RecorderStatus.msg");

/// `std_msgs/Header` as ROS 2 defines it (for concatenated `ros2msg` schemas).
pub const HEADER_MSG: &str = "# Standard metadata for higher-level stamped data types.\n\
builtin_interfaces/Time stamp\n\
string frame_id\n";

/// `builtin_interfaces/Time` as ROS 2 defines it.
pub const TIME_MSG: &str = "int32 sec\nuint32 nanosec\n";

/// The `ros2msg` schema of `M`: its .msg text, then each dependency after a line of 80 `=`
/// and `MSG: name`, as rosbag2 writes it.
pub fn ros2msg_schema<M: SpinwaveMessage>() -> String {
    let rule = "=".repeat(80);
    format!(
        "{}\n{rule}\nMSG: std_msgs/Header\n{HEADER_MSG}\n{rule}\nMSG: builtin_interfaces/Time\n{TIME_MSG}",
        M::MSG.trim_end()
    )
}

/// Serialised payload as it travels on the wire and in MCAP: the CDR_LE encapsulation
/// header `00 01 00 00` followed by the XCDR1 body.
///
/// # Errors
/// [`crate::Error::Format`] if serialisation fails (it does not for these types).
pub fn to_cdr<M: Serialize>(msg: &M) -> crate::Result<Vec<u8>> {
    let mut out = vec![0x00, 0x01, 0x00, 0x00];
    let body = cdr_encoding::to_vec::<_, byteorder::LittleEndian>(msg)
        .map_err(|e| crate::Error::format("CDR encoding", e))?;
    out.extend(body);
    Ok(out)
}

/// Decodes a payload written by [`to_cdr`] (or any CDR_LE / CDR_BE ROS 2 publisher).
///
/// # Errors
/// [`crate::Error::Format`] for a short buffer, an unknown encapsulation or a body that does
/// not decode as `M`.
pub fn from_cdr<M: for<'de> Deserialize<'de>>(data: &[u8]) -> crate::Result<M> {
    if data.len() < 4 {
        return Err(crate::Error::format(
            "CDR payload",
            format!(
                "{} bytes, shorter than the 4-byte encapsulation header",
                data.len()
            ),
        ));
    }
    let decoded = match (data[0], data[1]) {
        (0x00, 0x01) => cdr_encoding::from_bytes::<M, byteorder::LittleEndian>(&data[4..]),
        (0x00, 0x00) => cdr_encoding::from_bytes::<M, byteorder::BigEndian>(&data[4..]),
        (a, b) => {
            return Err(crate::Error::format(
                "CDR payload",
                format!("encapsulation {a:02x} {b:02x}: expected 00 01 (CDR_LE) or 00 00 (CDR_BE)"),
            ));
        }
    };
    decoded
        .map(|(m, _)| m)
        .map_err(|e| crate::Error::format("CDR payload", e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cdr_round_trip_and_layout() {
        let msg = Signal {
            header: Header {
                stamp: Time { sec: 1, nanosec: 2 },
                frame_id: "ab".into(),
            },
            step: 7,
            values: vec![0.5],
        };
        let bytes = to_cdr(&msg).unwrap();
        // header 4 | sec 4 | nanosec 4 | len 4 | "ab\0" 3 + pad 1 | step 8 | len 4 + pad 4 | 8
        assert_eq!(bytes.len(), 4 + 4 + 4 + 4 + 4 + 8 + 8 + 8);
        assert_eq!(&bytes[..4], &[0, 1, 0, 0]);
        assert_eq!(&bytes[16..19], b"ab\0");
        assert_eq!(from_cdr::<Signal>(&bytes).unwrap(), msg);
        assert!(from_cdr::<Signal>(&bytes[..3]).is_err());
        assert!(from_cdr::<Signal>(&bytes[..20]).is_err());
    }

    #[test]
    fn schema_has_dependencies_in_ros2_form() {
        let s = ros2msg_schema::<ContactReadout>();
        assert!(s.starts_with("# Magnetisation"));
        assert!(s.contains("\nMSG: std_msgs/Header\n"));
        assert!(s.contains("\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"));
    }
}
