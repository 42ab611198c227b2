//! The message types a recording may hold: their MCAP schema names and texts, and typed
//! decoding of recorded payloads.

use crate::error::RecordingError;
use crate::wire::msgs::{
    ContactReadout, CurrentWaveform, DeviceStatus, Header, PACKAGE, ReadoutStatus, RecorderStatus,
    Signal, SpinwaveMessage, from_cdr, ros2msg_schema,
};
use crate::{Error, Result};

/// Declares [`MessageType`] and [`AnyMessage`] over the `spinwave_msgs` mirrors, with the
/// matches that go from one to the other.
macro_rules! message_types {
    ($($ty:ident: $doc:literal),+ $(,)?) => {
        /// One of the `spinwave_msgs` types.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum MessageType {
            $(#[doc = concat!("[`", stringify!($ty), "`]: ", $doc)] $ty,)+
        }

        /// A decoded recorded message.
        #[derive(Debug, Clone, PartialEq)]
        pub enum AnyMessage {
            $(#[doc = concat!("[`", stringify!($ty), "`]: ", $doc)] $ty($ty),)+
        }

        impl MessageType {
            /// Every type, in a fixed order.
            pub const ALL: [MessageType; [$(stringify!($ty)),+].len()] = [$(MessageType::$ty),+];

            /// The type's name inside the package (`ContactReadout`).
            pub fn short_name(self) -> &'static str {
                match self {
                    $(MessageType::$ty => $ty::NAME,)+
                }
            }

            /// The `ros2msg` schema text this build writes.
            pub fn schema_text(self) -> String {
                match self {
                    $(MessageType::$ty => ros2msg_schema::<$ty>(),)+
                }
            }

            /// Decodes a CDR payload of this type.
            ///
            /// # Errors
            /// [`Error::Format`] for a payload that does not decode as this type.
            pub fn decode(self, data: &[u8]) -> Result<AnyMessage> {
                Ok(match self {
                    $(MessageType::$ty => AnyMessage::$ty(from_cdr(data)?),)+
                })
            }
        }

        impl AnyMessage {
            /// The message's type.
            pub fn message_type(&self) -> MessageType {
                match self {
                    $(AnyMessage::$ty(_) => MessageType::$ty,)+
                }
            }

            /// The message's header (its stamp is the sender's time).
            pub fn header(&self) -> &Header {
                match self {
                    $(AnyMessage::$ty(m) => &m.header,)+
                }
            }
        }
    };
}

message_types! {
    CurrentWaveform: "drive currents of one input step.",
    ContactReadout: "m per contact at the end of every slot of one step.",
    Signal: "one sample of an input, target or prediction stream.",
    DeviceStatus: "health of a device node.",
    ReadoutStatus: "progress of a readout node.",
    RecorderStatus: "progress of a recorder node.",
}

impl MessageType {
    /// The MCAP schema name, `spinwave_msgs/msg/ContactReadout`.
    pub fn schema_name(self) -> String {
        format!("{PACKAGE}/msg/{}", self.short_name())
    }

    /// The type of a schema name (`spinwave_msgs/msg/Signal`, also `spinwave_msgs/Signal`).
    pub fn from_schema_name(name: &str) -> Option<Self> {
        let short = name
            .strip_prefix(PACKAGE)
            .and_then(|r| r.strip_prefix("/msg/").or_else(|| r.strip_prefix('/')))?;
        Self::ALL.into_iter().find(|t| t.short_name() == short)
    }

    /// Whether this is a per-step data type (Signal, CurrentWaveform, ContactReadout), which
    /// travels on the deep stream profile; the others are status types.
    pub fn is_data(self) -> bool {
        matches!(
            self,
            MessageType::Signal | MessageType::CurrentWaveform | MessageType::ContactReadout
        )
    }
}

impl AnyMessage {
    /// The step index of a data message (`None` for status messages).
    pub fn step(&self) -> Option<u64> {
        match self {
            AnyMessage::CurrentWaveform(m) => Some(m.step),
            AnyMessage::ContactReadout(m) => Some(m.step),
            AnyMessage::Signal(m) => Some(m.step),
            _ => None,
        }
    }
}

/// Checks that a recorded schema is one this build can decode: a known name, encoding
/// `ros2msg` and the same message definition (comments and blank lines aside).
///
/// # Errors
/// [`RecordingError::Schema`] naming the schema and what differs.
pub fn check_schema(name: &str, encoding: &str, data: &[u8]) -> Result<MessageType> {
    let schema_error = |detail: String| -> Error {
        RecordingError::Schema {
            name: name.to_string(),
            detail,
        }
        .into()
    };
    let ty = MessageType::from_schema_name(name).ok_or_else(|| {
        schema_error(format!(
            "'{name}' is not a {PACKAGE} type this build knows (known: {})",
            MessageType::ALL
                .iter()
                .map(|t| t.schema_name())
                .collect::<Vec<_>>()
                .join(", ")
        ))
    })?;
    if encoding != "ros2msg" {
        return Err(schema_error(format!(
            "'{name}' has encoding '{encoding}', expected ros2msg"
        )));
    }
    let text = std::str::from_utf8(data)
        .map_err(|e| schema_error(format!("'{name}' text is not UTF-8: {e}")))?;
    let (got, want) = (definition(text), definition(&ty.schema_text()));
    if got != want {
        let first = got
            .iter()
            .zip(&want)
            .position(|(a, b)| a != b)
            .unwrap_or(got.len().min(want.len()));
        return Err(schema_error(format!(
            "'{name}' does not match this build's definition: field line {} is '{}', expected '{}'",
            first + 1,
            got.get(first).map_or("(none)", |s| s.as_str()),
            want.get(first).map_or("(none)", |s| s.as_str()),
        )));
    }
    Ok(ty)
}

/// The definition lines of a `ros2msg` text: comments, blank lines and spacing removed.
fn definition(text: &str) -> Vec<String> {
    text.lines()
        .map(|l| l.split('#').next().unwrap_or("").trim())
        .filter(|l| !l.is_empty())
        .map(|l| l.split_whitespace().collect::<Vec<_>>().join(" "))
        .collect()
}
