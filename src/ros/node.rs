//! What every swrc node shares: the DDS participant (one per node, loopback unless the
//! user opts in), the ROS 2 node with its `--ros-args` applied, QoS profiles, typed topic
//! helpers, parameters and shutdown on SIGINT / SIGTERM.

use crate::launch::ros_args::{
    DiscoveryRange, ParamValue, RosArgs, discovery_range_from, domain_id_from,
};
use crate::wire::STREAM_DEPTH;
use crate::wire::msgs::{PACKAGE, SpinwaveMessage};
use crate::{Error, Result};
use ros2_client::dds::rustdds::sample_limit::{SampleLimit, set_max_sample_size};
use ros2_client::dds::rustdds::{DomainParticipantBuilder, TopicDescription};
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::{Context, MessageTypeName, Name, Node, NodeName, NodeOptions, QosProfile};
use std::net::{IpAddr, Ipv4Addr};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// QoS of the data topics: reliable, volatile, deep keep-last.
pub fn stream_qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::Block)
        .durability(Durability::Volatile)
        .history(History::KeepLast {
            depth: STREAM_DEPTH,
        })
}

/// QoS of status topics: ROS 2's default profile (reliable, volatile, keep-last 10).
pub fn status_qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::Wait(Duration::from_millis(100)))
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 10 })
}

/// How the process's environment asks DDS to behave.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NetworkSettings {
    /// DDS domain (`ROS_DOMAIN_ID`, 0 when unset).
    pub domain_id: u16,
    /// How far discovery reaches.
    pub range: DiscoveryRange,
}

impl NetworkSettings {
    /// From `ROS_DOMAIN_ID`, `ROS_AUTOMATIC_DISCOVERY_RANGE` and `ROS_LOCALHOST_ONLY`.
    ///
    /// # Errors
    /// A variable with a value outside what ROS 2 allows.
    pub fn from_env() -> Result<Self> {
        let var = |k: &str| std::env::var(k).ok();
        Ok(NetworkSettings {
            domain_id: domain_id_from(var("ROS_DOMAIN_ID").as_deref())?,
            range: discovery_range_from(
                var("ROS_AUTOMATIC_DISCOVERY_RANGE").as_deref(),
                var("ROS_LOCALHOST_ONLY").as_deref(),
            )?,
        })
    }
}

/// A DDS participant for one node. Unless the range is `Subnet`, every socket is on
/// loopback: unicast listeners and the sender bound to 127.0.0.1, multicast listeners bound
/// to the group with membership on `lo` only and `IP_MULTICAST_ALL` off (the vendored
/// RustDDS's loopback-only mode, vendor/rustdds/PATCHES.md; FINDINGS risk 1). `Subnet` binds
/// 0.0.0.0 and joins the group on every multicast interface (docs/NETWORK.md).
///
/// # Errors
/// [`Error::Middleware`] when discovery is off or the participant cannot be created.
pub fn new_context(net: NetworkSettings) -> Result<Context> {
    let mut builder = DomainParticipantBuilder::new(net.domain_id);
    match net.range {
        DiscoveryRange::Localhost => {
            // Loopback only (the patched RustDDS binds every socket to loopback for this
            // filter); same-host unicast discovery covers a `lo` without multicast.
            builder = builder
                .with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)])
                .same_host_loopback(true);
        }
        DiscoveryRange::Subnet => {}
        DiscoveryRange::Off => {
            return Err(Error::middleware(
                "ROS_AUTOMATIC_DISCOVERY_RANGE",
                "OFF: discovery is disabled, so no node could talk to another",
            ));
        }
    }
    let dp = builder
        .build()
        .map_err(|e| Error::middleware("DomainParticipant", e))?;
    Context::from_domain_participant(dp).map_err(|e| Error::middleware("Context", e))
}

/// Checks a parameter change: `None` accepts it, `Some(reason)` refuses it.
pub type ParameterCheck =
    Box<dyn Fn(&str, &ros2_client::ParameterValue) -> Option<String> + Send + Sync>;

/// A ROS 2 node with its command line applied.
pub struct RosNode {
    /// The ros2-client node.
    pub node: Node,
    /// The node's `--ros-args`: remaps, parameters, log level.
    pub args: RosArgs,
    /// Namespace the node runs under (after a `__ns` remap).
    pub namespace: String,
    /// Base name the node runs under (after a `__node` remap).
    pub name: String,
    /// Kept alive for the node's lifetime.
    _context: Context,
}

impl RosNode {
    /// Creates the node `default_name` (renamed by `-r __node:=`, placed by `-r __ns:=`),
    /// declaring `params` with the values the command line gives.
    ///
    /// # Errors
    /// Invalid names, environment or middleware failure.
    pub fn new(default_name: &str, args: RosArgs, params: &[(String, ParamValue)]) -> Result<Self> {
        Self::with_validator(default_name, args, params, None)
    }

    /// Like [`RosNode::new`], with a check of parameter changes made while running: a
    /// change it refuses gets `successful: false` and its reason, and the value stays.
    ///
    /// # Errors
    /// Invalid names, environment or middleware failure.
    pub fn with_validator(
        default_name: &str,
        args: RosArgs,
        params: &[(String, ParamValue)],
        validator: Option<ParameterCheck>,
    ) -> Result<Self> {
        let net = NetworkSettings::from_env()?;
        let context = new_context(net)?;
        let namespace = args.namespace.clone().unwrap_or_else(|| "/".into());
        let name = args
            .node_name
            .clone()
            .unwrap_or_else(|| default_name.to_string());
        let node_name = NodeName::new(&namespace, &name).map_err(|e| {
            Error::invalid(
                "node name",
                format!("{namespace} {name}"),
                &format!("a valid ROS 2 name ({e:?})"),
            )
        })?;
        let mut options = NodeOptions::new().enable_rosout(true);
        for (k, v) in params {
            options = options.declare_parameter(k, to_ros_value(v));
        }
        // Declarations at construction pass through the validator too; they are the
        // command line's values, already checked, so the check starts once the node exists.
        let started = Arc::new(AtomicBool::new(false));
        if let Some(check) = validator {
            let started = started.clone();
            options = options.parameter_validator(Box::new(move |name, value| {
                if !started.load(Ordering::SeqCst) {
                    return Ok(());
                }
                check(name, value).map_or(Ok(()), Err)
            }));
        }
        let mut node = context
            .new_node(node_name, options)
            .map_err(|e| Error::middleware("new_node", format!("{e:?}")))?;
        started.store(true, Ordering::SeqCst);
        let spinner = node
            .spinner()
            .map_err(|e| Error::middleware("spinner", format!("{e:?}")))?;
        tokio::spawn(spinner.spin());
        Ok(RosNode {
            node,
            args,
            namespace,
            name,
            _context: context,
        })
    }

    /// The fully qualified topic name of `topic` (relative names live in the node's
    /// namespace), after the command line's remaps.
    ///
    /// # Errors
    /// An invalid name.
    pub fn resolve(&self, topic: &str) -> Result<String> {
        self.args.resolve_topic(&self.namespace, &self.name, topic)
    }

    fn topic<M: SpinwaveMessage>(
        &self,
        topic: &str,
        qos: &QosProfile,
    ) -> Result<ros2_client::dds::rustdds::Topic> {
        let fqn = self.resolve(topic)?;
        let (ns, base) = fqn.rsplit_once('/').unwrap_or(("", fqn.as_str()));
        let ns = if ns.is_empty() { "/" } else { ns };
        let name = Name::new(ns, base).map_err(|e| {
            Error::invalid("topic", &fqn, &format!("a valid ROS 2 topic name ({e:?})"))
        })?;
        self.node
            .create_topic(&name, MessageTypeName::new(PACKAGE, M::NAME), qos)
            .map_err(|e| Error::middleware("create_topic", format!("{fqn}: {e:?}")))
    }

    /// A publisher of `M` on `topic`.
    ///
    /// # Errors
    /// Invalid name or middleware failure.
    pub fn publisher<M: SpinwaveMessage>(
        &mut self,
        topic: &str,
        qos: QosProfile,
    ) -> Result<ros2_client::Publisher<M>> {
        let t = self.topic::<M>(topic, &qos)?;
        self.node
            .create_publisher::<M>(&t, Some(qos))
            .map_err(|e| Error::middleware("create_publisher", format!("{topic}: {e:?}")))
    }

    /// A subscription to `M` on `topic`.
    ///
    /// # Errors
    /// Invalid name or middleware failure.
    pub fn subscription<M: SpinwaveMessage>(
        &mut self,
        topic: &str,
        qos: QosProfile,
    ) -> Result<ros2_client::Subscription<M>> {
        let t = self.topic::<M>(topic, &qos)?;
        self.node
            .create_subscription::<M>(&t, Some(qos))
            .map_err(|e| Error::middleware("create_subscription", format!("{topic}: {e:?}")))
    }

    /// A subscription to `M` on `topic` whose samples over `max_bytes` (serialized) are
    /// refused by the DDS reader before reassembly, without blocking their writer; the
    /// returned counter says how many were.
    ///
    /// # Errors
    /// Invalid name or middleware failure.
    pub fn capped_subscription<M: SpinwaveMessage>(
        &mut self,
        topic: &str,
        qos: QosProfile,
        max_bytes: usize,
    ) -> Result<(ros2_client::Subscription<M>, Arc<SampleLimit>)> {
        let t = self.topic::<M>(topic, &qos)?;
        // Set before the reader exists, so no sample is ever taken uncapped.
        let limit = set_max_sample_size(&t.name(), max_bytes);
        let sub = self
            .node
            .create_subscription::<M>(&t, Some(qos))
            .map_err(|e| Error::middleware("create_subscription", format!("{topic}: {e:?}")))?;
        Ok((sub, limit))
    }

    /// Waits until a subscriber of `topic` (as this node names it) is discovered.
    pub async fn wait_for_subscriber(&self, topic: &str) -> Result<()> {
        let fqn = self.resolve(topic)?;
        self.node.wait_for_subscription(&fqn).await;
        Ok(())
    }

    /// Waits until a publisher of `topic` is discovered.
    pub async fn wait_for_publisher(&self, topic: &str) -> Result<()> {
        let fqn = self.resolve(topic)?;
        self.node.wait_for_publisher(&fqn).await;
        Ok(())
    }

    /// Logs to stderr and `/rosout`.
    pub fn log(&self, msg: &str) {
        eprintln!("[{}] {msg}", self.name);
        ros2_client::rosout!(self.node, ros2_client::ros2::LogLevel::Info, "{msg}");
    }
}

/// The ROS 2 parameter value of a parsed command-line value.
pub fn to_ros_value(v: &ParamValue) -> ros2_client::ParameterValue {
    use ros2_client::ParameterValue as P;
    match v {
        ParamValue::Bool(b) => P::Boolean(*b),
        ParamValue::Int(i) => P::Integer(*i),
        ParamValue::Double(d) => P::Double(*d),
        ParamValue::Str(s) => P::String(s.clone()),
        ParamValue::BoolArray(a) => P::BooleanArray(a.clone()),
        ParamValue::IntArray(a) => P::IntegerArray(a.clone()),
        ParamValue::DoubleArray(a) => P::DoubleArray(a.clone()),
        ParamValue::StrArray(a) => P::StringArray(a.clone()),
    }
}

/// Resolves when the process gets SIGINT or SIGTERM.
pub async fn shutdown_signal() {
    use tokio::signal::unix::{SignalKind, signal};
    let (Ok(mut int), Ok(mut term)) = (
        signal(SignalKind::interrupt()),
        signal(SignalKind::terminate()),
    ) else {
        // Without handlers the default action (exit) still applies.
        std::future::pending::<()>().await;
        return;
    };
    tokio::select! {
        _ = int.recv() => {}
        _ = term.recv() => {}
    }
}

/// Parameter of the data-path nodes (source, device, readout): SCHED_FIFO priority of the
/// process.
pub const REALTIME_PRIORITY: &str = "realtime_priority";

/// Puts the calling thread, and every thread it starts afterwards (the runtime's workers,
/// the DDS event loop), under SCHED_FIFO at `priority` (1 to 99); 0 leaves the default
/// scheduler. Call it before the runtime and the DDS participant exist. On a busy host a
/// node that sleeps between steps otherwise waits behind other processes' time slices when
/// its sample arrives, which sets the latency tail, not the work per step. Without the
/// privilege (CAP_SYS_NICE) the node says so and runs with the default scheduler.
///
/// # Errors
/// A priority above 99.
pub fn set_realtime_priority(node: &str, priority: u64) -> Result<()> {
    if priority == 0 {
        return Ok(());
    }
    if priority > 99 {
        return Err(Error::invalid(
            REALTIME_PRIORITY,
            priority,
            "0 (default scheduler) or a SCHED_FIFO priority in 1..=99",
        ));
    }
    let param = libc::sched_param {
        sched_priority: priority as i32,
    };
    // SAFETY: sched_setscheduler reads `param` only; pid 0 is the calling thread.
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if rc != 0 {
        eprintln!(
            "[{node}] {REALTIME_PRIORITY} {priority} not applied ({}): running with the default scheduler",
            std::io::Error::last_os_error()
        );
    }
    Ok(())
}

/// The runtime of a data-path node process, under SCHED_FIFO first where its own
/// `realtime_priority` parameter (among `own`) asks for it: before any thread exists, so
/// that all of them inherit it.
///
/// # Errors
/// Bad parameters, a priority above 99, or no runtime.
pub fn data_path_runtime(
    node: &str,
    args: &crate::launch::ros_args::RosArgs,
    own: &[(&str, crate::launch::ros_args::ParamValue)],
) -> Result<tokio::runtime::Runtime> {
    let params = crate::ros::params::NodeParams::parse(&args.params, own)?;
    set_realtime_priority(node, params.u64(REALTIME_PRIORITY))?;
    runtime()
}

/// A current-thread-free runtime for one node process.
///
/// # Errors
/// [`Error::Middleware`] when the runtime cannot start.
pub fn runtime() -> Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(|e| Error::middleware("tokio runtime", e))
}

/// Nanoseconds since the Unix epoch now.
pub fn now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}
