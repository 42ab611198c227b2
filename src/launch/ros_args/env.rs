// The ROS 2 environment variables are interpreted by rcl/rmw in C; no crate reads them.
//! The ROS environment variables: the DDS domain and how far discovery reaches.

use crate::{Error, Result};

/// The DDS domain from the value of `ROS_DOMAIN_ID`: unset or empty is 0, otherwise an integer
/// 0..=232 (the range in which every RMW maps the domain to valid UDP ports).
pub fn domain_id_from(value: Option<&str>) -> Result<u16> {
    let Some(v) = given(value) else {
        return Ok(0);
    };
    match v.parse::<u16>() {
        Ok(d) if d <= 232 => Ok(d),
        _ => Err(Error::invalid(
            "ROS_DOMAIN_ID",
            format!("'{v}'"),
            "an integer 0..=232 (unset or empty means 0)",
        )),
    }
}

/// The value of a variable that is set and not blank, trimmed: unset and empty read alike.
fn given(value: Option<&str>) -> Option<&str> {
    value.map(str::trim).filter(|v| !v.is_empty())
}

/// How far DDS discovery reaches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DiscoveryRange {
    /// Loopback only: the product's default, so nothing leaves the machine unless asked.
    #[default]
    Localhost,
    /// The local subnet (normal DDS multicast discovery).
    Subnet,
    /// No discovery with other processes.
    Off,
}

/// The discovery range from the values of `ROS_AUTOMATIC_DISCOVERY_RANGE` and
/// `ROS_LOCALHOST_ONLY`.
///
/// Unset, empty, `LOCALHOST` and `SYSTEM_DEFAULT` give [`DiscoveryRange::Localhost`] (unlike
/// ROS 2, whose system default is the subnet: this product binds to loopback unless the user
/// opts in), `SUBNET` gives `Subnet`, `OFF` gives `Off` (case-insensitive).
/// `ROS_LOCALHOST_ONLY=1` forces `Localhost`; it may otherwise be unset, empty or `0`.
pub fn discovery_range_from(
    automatic_discovery_range: Option<&str>,
    localhost_only: Option<&str>,
) -> Result<DiscoveryRange> {
    let range = match given(automatic_discovery_range) {
        None => DiscoveryRange::Localhost,
        Some(v) => match v.to_ascii_uppercase().as_str() {
            "LOCALHOST" | "SYSTEM_DEFAULT" => DiscoveryRange::Localhost,
            "SUBNET" => DiscoveryRange::Subnet,
            "OFF" => DiscoveryRange::Off,
            _ => {
                return Err(Error::invalid(
                    "ROS_AUTOMATIC_DISCOVERY_RANGE",
                    format!("'{v}'"),
                    "SUBNET, LOCALHOST, OFF or SYSTEM_DEFAULT (unset means LOCALHOST)",
                ));
            }
        },
    };
    match given(localhost_only) {
        None | Some("0") => Ok(range),
        Some("1") => Ok(DiscoveryRange::Localhost),
        Some(v) => Err(Error::invalid(
            "ROS_LOCALHOST_ONLY",
            format!("'{v}'"),
            "1 (force localhost), 0 or unset",
        )),
    }
}
