//! Recording a live graph over real DDS (loopback): `swrc launch ... record:=FILE` writes
//! every stream to MCAP, an independent reader (Python `mcap` + `mcap-ros2-support`)
//! decodes every message, `swrc eval` scores the file to the live run's NRMSE, a recorder
//! killed with SIGKILL leaves a file `swrc recover` restores up to its last complete chunk,
//! SIGINT / SIGTERM close the file cleanly, and what is recorded is the sender's bytes
//! (malformed samples refused and counted).
//!
//! DDS traffic must stay on this machine (tests/common's `dds_isolation`); without it, or
//! without the Python reader, the tests are reported as ignored with the reason.

mod common;

use common::{MCAP_READER, Proc, dds_isolation, domain_id, python, start_node, trial, work_dir};
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

fn swrc() -> Command {
    Command::new(env!("CARGO_BIN_EXE_swrc"))
}

/// Runs `cmd`, asserting success; returns stdout.
fn run_ok(mut cmd: Command, what: &str) -> String {
    let out = cmd.output().unwrap_or_else(|e| panic!("{what}: {e}"));
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{what} failed ({}):\n{stdout}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

fn last_json(stdout: &str, what: &str) -> serde_json::Value {
    let last = stdout.lines().last().unwrap_or_default();
    serde_json::from_str(last)
        .unwrap_or_else(|e| panic!("{what}: no JSON last line ({e}):\n{stdout}"))
}

/// The Python reader's report on `file` (script in tests/interop).
fn py_report(script: &str, file: &Path) -> serde_json::Value {
    let mut cmd = Command::new(python());
    cmd.arg(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/interop")
            .join(script),
    )
    .arg(file)
    .env("PYTHONDONTWRITEBYTECODE", "1");
    let out = cmd.output().expect("python runs");
    assert!(
        out.status.success(),
        "{script} failed ({}); install: pip install mcap mcap-ros2-support\n{}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    last_json(&String::from_utf8_lossy(&out.stdout), script)
}

fn narma10_launch_recording_is_read_independently_and_evaluates_to_the_live_nrmse() {
    let dir = work_dir("ros_recording", "narma10");
    let file = dir.join("narma10.mcap");
    let ns = format!("/t_rec_{}", std::process::id());
    let (burn_in, train, test) = (200u64, 600u64, 300u64);
    let mut cmd = swrc();
    cmd.arg("launch")
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("launch_configs/narma10.yaml"))
        .args([
            format!("namespace:={ns}"),
            "seed:=3".into(),
            format!("burn_in:={burn_in}"),
            format!("train:={train}"),
            format!("test:={test}"),
            format!("record:={}", file.display()),
        ])
        .env("ROS_DOMAIN_ID", domain_id(220, 4, 0).to_string())
        .env_remove("ROS_AUTOMATIC_DISCOVERY_RANGE");
    let live = last_json(&run_ok(cmd, "swrc launch narma10.yaml record:="), "launch");
    let live_nrmse = live["nrmse"].as_f64().expect("live nrmse");

    // The independent reader decodes every message of every topic.
    let r = py_report("read_mcap.py", &file);
    let n = burn_in + train + test;
    let topic = |t: &str| &r["topics"][format!("{ns}/{t}")];
    for (t, count) in [
        ("signal", n),
        ("target", n),
        ("current", n),
        ("readout", n),
        ("prediction", test),
    ] {
        let tp = topic(t);
        assert_eq!(tp["count"].as_u64(), Some(count), "{t}: {tp}\n{r}");
        assert_eq!(
            tp["steps_consecutive"], true,
            "{t} steps not consecutive: {tp}"
        );
        let first = if t == "prediction" {
            burn_in + train
        } else {
            0
        };
        assert_eq!(tp["first_step"].as_u64(), Some(first), "{t}: {tp}");
        assert_eq!(tp["last_step"].as_u64(), Some(n - 1), "{t}: {tp}");
    }
    for t in ["device_status", "readout_status"] {
        assert!(topic(t)["count"].as_u64().unwrap_or(0) >= 1, "{t}: {r}");
    }
    assert_eq!(r["profile"], "ros2", "{r}");

    // Offline evaluation from the file alone gives the live score.
    let mut cmd = swrc();
    cmd.args(["eval", "--task", "narma10", "--json"]).arg(&file);
    let e = last_json(&run_ok(cmd, "swrc eval"), "eval");
    let nrmse = e["nrmse"].as_f64().expect("eval nrmse");
    assert!(
        (nrmse - live_nrmse).abs() < 1e-9,
        "eval {nrmse} vs live {live_nrmse}"
    );
    let a = &e["agreement"];
    assert_eq!(a["currents_checked"].as_u64(), Some(n), "{e}");
    assert_eq!(a["currents_equal"].as_u64(), Some(n), "{e}");
    assert_eq!(a["predictions_checked"].as_u64(), Some(test), "{e}");
    assert_eq!(a["predictions_max_abs_diff"].as_f64(), Some(0.0), "{e}");
    assert_eq!(a["live_nrmse"].as_f64(), Some(live_nrmse), "{e}");
}

/// Nodes of a paced NARMA10 graph with a recorder, each a separate process.
fn paced_graph(
    ns: &str,
    domain: u32,
    dir: &Path,
    file: &Path,
    recorder: &[(&str, String)],
) -> Vec<Proc> {
    let sched = [
        ("seed", "5".to_string()),
        ("burn_in", "100".into()),
        ("train", "1400".into()),
        ("test", "500".into()),
    ];
    let mut nodes = Vec::new();
    nodes.push(start_node("device", ns, None, domain, &sched[..1], dir));
    let mut ro: Vec<(&str, String)> = sched.to_vec();
    ro.push(("task", "narma10".into()));
    nodes.push(start_node("readout", ns, None, domain, &ro, dir));
    let mut rec: Vec<(&str, String)> = vec![
        ("output", file.display().to_string()),
        ("task", "narma10".into()),
    ];
    rec.extend(sched.iter().cloned());
    rec.extend(recorder.iter().cloned());
    nodes.push(start_node("recorder", ns, None, domain, &rec, dir));
    let mut src: Vec<(&str, String)> = sched.to_vec();
    src.push(("rate", "500".into()));
    src.push(("wait_for_recorder", "true".into()));
    nodes.push(start_node("source", ns, None, domain, &src, dir));
    nodes
}

fn logs(nodes: &[Proc]) -> String {
    nodes
        .iter()
        .map(Proc::report)
        .collect::<Vec<_>>()
        .join("\n")
}

/// Waits until the recording on disk holds `chunks` complete chunks and some steps of the
/// source's `signal`: status topics alone fill chunks while the source still waits for the
/// recorder's subscriptions to match, which takes seconds on a loaded machine.
fn wait_for_chunks(file: &Path, chunks: u64, limit: Duration, nodes: &[Proc]) {
    let t0 = Instant::now();
    loop {
        if file.exists() {
            let r = py_report("mcap_prefix.py", file);
            let streaming = r["topics"].as_object().is_some_and(|t| {
                t.iter()
                    .any(|(name, n)| name.ends_with("/signal") && n.as_u64() > Some(0))
            });
            if streaming && r["chunks"].as_u64().unwrap_or(0) >= chunks {
                return;
            }
        }
        assert!(
            t0.elapsed() < limit,
            "the recording did not reach {chunks} chunks in {limit:?}\n{}",
            logs(nodes)
        );
        std::thread::sleep(Duration::from_millis(200));
    }
}

fn sigkilled_recorder_file_is_recovered_up_to_its_last_complete_chunk() {
    let dir = work_dir("ros_recording", "sigkill");
    let file = dir.join("killed.mcap");
    let ns = format!("/t_kill_{}", std::process::id());
    let mut nodes = paced_graph(
        &ns,
        domain_id(220, 4, 4),
        &dir,
        &file,
        &[
            ("flush_period", "0.2".into()),
            ("chunk_size", "65536".into()),
        ],
    );
    // Mid-run: a few chunks are on disk, the source is still publishing (500 steps/s).
    wait_for_chunks(&file, 4, Duration::from_secs(60), &nodes);
    let recorder = &mut nodes[2];
    assert!(recorder.still_running(), "{}", recorder.report());
    // SIGKILL: no handler runs, nothing more is written.
    recorder.child.kill().unwrap();
    recorder.child.wait().unwrap();
    let cut = std::fs::metadata(&file).unwrap().len();
    drop(nodes);

    // The independent reader counts the messages of the complete chunks of the cut file.
    let prefix = py_report("mcap_prefix.py", &file);
    let expected = prefix["messages"].as_u64().unwrap();
    assert!(
        expected > 0 && prefix["chunks"].as_u64().unwrap() >= 4,
        "{prefix}"
    );
    // The cut file is reported as damaged, with what could be read.
    let out = swrc().arg("info").arg(&file).output().unwrap();
    assert_eq!(out.status.code(), Some(1), "swrc info on a killed file");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("recover") && err.contains(&format!("{expected} messages")),
        "{err}"
    );

    let fixed = dir.join("recovered.mcap");
    let out = swrc()
        .arg("recover")
        .arg(&file)
        .arg(&fixed)
        .arg("--json")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let rep = last_json(&stdout, "recover");
    // A kill between flushes leaves whole chunks (nothing lost: exit 0); one during a
    // write leaves a cut record (lost, listed: exit 3).
    let lossless = rep["lossless"].as_bool().unwrap();
    assert_eq!(
        out.status.code(),
        Some(if lossless { 0 } else { 3 }),
        "swrc recover: {stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        rep["messages"].as_u64(),
        Some(expected),
        "{rep} vs {prefix}"
    );
    if !lossless {
        assert_eq!(rep["damaged"][0]["end"].as_u64(), Some(cut), "{rep}");
    }

    // The restored file is complete: strict read, and the Python reader decodes it all.
    let info = last_json(
        &run_ok(
            {
                let mut c = swrc();
                c.arg("info").arg(&fixed).arg("--json");
                c
            },
            "swrc info recovered",
        ),
        "info",
    );
    assert_eq!(info["messages"].as_u64(), Some(expected), "{info}");
    let full = py_report("read_mcap.py", &fixed);
    assert_eq!(full["messages"].as_u64(), Some(expected), "{full}");
    for (t, c) in prefix["topics"].as_object().unwrap() {
        assert_eq!(
            full["topics"][t]["count"], *c,
            "{t}: recovered vs complete chunks"
        );
    }
    eprintln!("killed at {cut} bytes: {expected} messages recovered");
}

fn recorder_closes_the_file_on_sigint_and_sigterm() {
    for (i, sig) in [libc::SIGINT, libc::SIGTERM].into_iter().enumerate() {
        let dir = work_dir("ros_recording", &format!("signal{sig}"));
        let file = dir.join("closed.mcap");
        let ns = format!("/t_sig{sig}_{}", std::process::id());
        let mut nodes = paced_graph(
            &ns,
            domain_id(220, 4, 8 + i as u32),
            &dir,
            &file,
            &[("flush_period", "0.2".into())],
        );
        wait_for_chunks(&file, 2, Duration::from_secs(60), &nodes);
        let pid = nodes[2].child.id() as i32;
        // SAFETY: signalling a child process this test started.
        unsafe {
            libc::kill(pid, sig);
        }
        let code = nodes[2].wait_for(Duration::from_secs(15));
        assert_eq!(
            code,
            Some(0),
            "recorder after signal {sig}\n{}",
            logs(&nodes)
        );
        let log = std::fs::read_to_string(&nodes[2].log).unwrap_or_default();
        drop(nodes);
        // A clean close: the strict reader accepts it, and the Python reader reads it all.
        let info = last_json(
            &run_ok(
                {
                    let mut c = swrc();
                    c.arg("info").arg(&file).arg("--json");
                    c
                },
                "swrc info",
            ),
            "info",
        );
        assert_eq!(info["summary"], "present", "{info}");
        let r = py_report("read_mcap.py", &file);
        assert_eq!(r["messages"], info["messages"], "{r}\n{info}");
        assert_eq!(
            r["statistics_message_count"], info["messages"],
            "summary statistics: {r}"
        );
        // Everything written reached the file: its closing report equals the file's count.
        let closing: serde_json::Value = log
            .lines()
            .rev()
            .find_map(|l| serde_json::from_str(l).ok())
            .unwrap_or_else(|| panic!("no closing JSON in the recorder log:\n{log}"));
        assert_eq!(closing["messages"], info["messages"], "{closing}");
        let signal = &r["topics"][format!("{ns}/signal")];
        assert_eq!(signal["steps_consecutive"], true, "{signal}");
    }
}

fn a_second_recorder_on_the_same_file_is_refused() {
    let dir = work_dir("ros_recording", "two_recorders");
    let file = dir.join("one.mcap");
    let ns = format!("/t_two_{}", std::process::id());
    let domain = domain_id(200, 4, 0);
    let mut nodes = paced_graph(&ns, domain, &dir, &file, &[("flush_period", "0.2".into())]);
    wait_for_chunks(&file, 2, Duration::from_secs(60), &nodes);
    // A second recorder on the same file, with and without overwrite: refused at once,
    // naming the file, before it joins the graph.
    for (args, words) in [
        (
            vec!["record", "-o", file.to_str().unwrap(), "--overwrite"],
            "another process is writing",
        ),
        (
            vec!["record", "-o", file.to_str().unwrap()],
            "does not exist yet",
        ),
    ] {
        let t0 = Instant::now();
        let out = swrc()
            .args(&args)
            .args(["--ros-args", "-r", &format!("__ns:={ns}")])
            .env("ROS_DOMAIN_ID", domain.to_string())
            .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(
            err.contains(file.to_str().unwrap()) && err.contains(words),
            "{args:?}: {err}"
        );
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "{args:?}: refused late"
        );
    }
    // The first recorder goes on (more chunks reach the file); SIGINT closes it complete.
    wait_for_chunks(&file, 4, Duration::from_secs(60), &nodes);
    let pid = nodes[2].child.id() as i32;
    // SAFETY: signalling a child process this test started.
    unsafe {
        libc::kill(pid, libc::SIGINT);
    }
    assert_eq!(
        nodes[2].wait_for(Duration::from_secs(15)),
        Some(0),
        "{}",
        logs(&nodes)
    );
    drop(nodes);
    let info = last_json(
        &run_ok(
            {
                let mut c = swrc();
                c.arg("info").arg(&file).arg("--json");
                c
            },
            "swrc info",
        ),
        "info",
    );
    let r = py_report("read_mcap.py", &file);
    assert_eq!(r["messages"], info["messages"], "{r}\n{info}");
    assert_eq!(info["summary"], "present", "{info}");
    for t in ["signal", "readout"] {
        let tp = &r["topics"][format!("{ns}/{t}")];
        assert!(tp["count"].as_u64().unwrap_or(0) > 0, "{t}: {tp}");
        assert_eq!(tp["steps_consecutive"], true, "{t}: {tp}");
    }
}

/// Sends raw payloads under a chosen encapsulation: what a faulty publisher could put on a
/// topic, which a typed publisher never would.
struct RawBytes<const PL: bool>;

impl<const PL: bool> ros2_client::dds::rustdds::no_key::SerializerAdapter<Vec<u8>>
    for RawBytes<PL>
{
    type Error = std::io::Error;

    fn output_encoding() -> ros2_client::dds::rustdds::RepresentationIdentifier {
        use ros2_client::dds::rustdds::RepresentationIdentifier as R;
        if PL { R::PL_CDR_LE } else { R::CDR_LE }
    }

    fn to_bytes(value: &Vec<u8>) -> Result<ros2_client::dds::rustdds::bytes::Bytes, Self::Error> {
        Ok(value.clone().into())
    }
}

/// The raw recorder writes each payload exactly as a typed publisher serialized it (the
/// `to_cdr` bytes of the published message), with the source timestamp as publish time,
/// and refuses, counts and reports a sample with a foreign encapsulation and one whose
/// body does not decode, writing neither.
fn raw_recording_is_the_senders_bytes_and_malformed_samples_are_refused() {
    use ros2_client::dds::rustdds::{
        DataWriterStatus, StatusEvented, TopicKind, no_key::DataWriter,
    };
    use swrc::launch::ros_args::DiscoveryRange;
    use swrc::ros::node::{NetworkSettings, new_context, now_ns, status_qos, stream_qos};
    use swrc::wire::msgs::{ContactReadout, Header, RecorderStatus, Signal, Time, to_cdr};

    let dir = work_dir("ros_recording", "raw_bytes");
    let file = dir.join("raw.mcap");
    let ns = format!("/t_raw_{}", std::process::id());
    let domain = domain_id(200, 4, 4);
    let mut rec = start_node(
        "recorder",
        &ns,
        None,
        domain,
        &[
            ("output", file.display().to_string()),
            ("topics", "signal,readout".into()),
            ("status_period", "0.05".into()),
        ],
        &dir,
    );
    let signals: Vec<Signal> = (0..50u64)
        .map(|n| Signal {
            header: Header {
                stamp: Time::from_nanos(1_700_000_000_000_000_000 + n * 1000),
                frame_id: format!("sender_{n}"),
            },
            step: n,
            values: (0..n % 4).map(|k| k as f64 * 0.5 - n as f64).collect(),
        })
        .collect();
    let readouts: Vec<ContactReadout> = (0..20u64)
        .map(|n| ContactReadout {
            header: Header {
                stamp: Time::from_nanos(1_700_000_000_000_000_000 + n),
                frame_id: "dev".into(),
            },
            step: n,
            sim_time: n as f64 * 1e-9,
            contacts: 2,
            m_x: vec![0.1 * n as f64, f64::MIN_POSITIVE],
            m_y: vec![-0.0, f64::MAX],
            m_z: vec![1.0, (n as f64).sqrt()],
        })
        .collect();

    let rt = swrc::ros::node::runtime().unwrap();
    let t_start = now_ns();
    let outcome: Result<(), String> = rt.block_on(async {
        use futures::StreamExt;
        let ctx = new_context(NetworkSettings {
            domain_id: domain as u16,
            range: DiscoveryRange::Localhost,
        })
        .map_err(|e| e.to_string())?;
        let name = ros2_client::NodeName::new(&ns, "raw_sender").unwrap();
        let mut node = ctx
            .new_node(name, ros2_client::NodeOptions::new())
            .map_err(|e| format!("{e:?}"))?;
        tokio::spawn(node.spinner().map_err(|e| format!("{e:?}"))?.spin());
        let topic =
            |node: &mut ros2_client::Node, base: &str, ty: &str, qos: &ros2_client::QosProfile| {
                node.create_topic(
                    &ros2_client::Name::new(&ns, base).unwrap(),
                    ros2_client::MessageTypeName::new("spinwave_msgs", ty),
                    qos,
                )
                .unwrap()
            };
        let (sig_t, ro_t) = (
            topic(&mut node, "signal", "Signal", &stream_qos()),
            topic(&mut node, "readout", "ContactReadout", &stream_qos()),
        );
        let status_t = topic(
            &mut node,
            "recorder_status",
            "RecorderStatus",
            &status_qos(),
        );
        let sig_pub = node
            .create_publisher::<Signal>(&sig_t, Some(stream_qos()))
            .unwrap();
        let ro_pub = node
            .create_publisher::<ContactReadout>(&ro_t, Some(stream_qos()))
            .unwrap();
        let status = node
            .create_subscription::<RecorderStatus>(&status_t, Some(status_qos()))
            .unwrap();
        // The faulty writers, on the signal topic as DDS names it.
        let dp = ctx.domain_participant();
        let publisher = dp.create_publisher(&stream_qos().into()).unwrap();
        let dds_topic = dp
            .create_topic(
                format!("rt{ns}/signal"),
                "spinwave_msgs::msg::dds_::Signal_".into(),
                &stream_qos().into(),
                TopicKind::NoKey,
            )
            .unwrap();
        let pl: DataWriter<Vec<u8>, RawBytes<true>> = publisher
            .create_datawriter_no_key(&dds_topic, Some(stream_qos().into()))
            .unwrap();
        let cut: DataWriter<Vec<u8>, RawBytes<false>> = publisher
            .create_datawriter_no_key(&dds_topic, Some(stream_qos().into()))
            .unwrap();

        let mut statuses = Box::pin(status.async_stream());
        let deadline = Instant::now() + Duration::from_secs(60);
        let mut next_status = async || -> Result<RecorderStatus, String> {
            let left = deadline.saturating_duration_since(Instant::now());
            match tokio::time::timeout(left, statuses.next()).await {
                Ok(Some(Ok((s, _)))) => Ok(s),
                other => Err(format!("no recorder_status: {other:?}")),
            }
        };
        // Every writer matched to the recorder's readers before anything is sent
        // (volatile topics: a sample sent before matching reaches nobody).
        while !next_status().await?.ready {}
        // (The recorder's is the only reader of the signal topic on this domain.)
        let matched = |w: &dyn Fn() -> Option<DataWriterStatus>| {
            std::iter::from_fn(w)
                .any(|st| matches!(st, DataWriterStatus::PublicationMatched { .. }))
        };
        let (mut pl_matched, mut cut_matched) = (false, false);
        while !(pl_matched && cut_matched) {
            pl_matched |= matched(&|| pl.try_recv_status());
            cut_matched |= matched(&|| cut.try_recv_status());
            if Instant::now() > deadline {
                return Err("the faulty writers never matched the recorder".into());
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        sig_pub.wait_for_subscription(&node).await;
        ro_pub.wait_for_subscription(&node).await;

        for (n, s) in signals.iter().enumerate() {
            sig_pub
                .async_publish(s.clone())
                .await
                .map_err(|e| format!("{e:?}"))?;
            if n == 10 {
                // A parameter-list encapsulation, and a CDR body cut inside the header.
                pl.write(to_cdr(s).unwrap()[4..].to_vec(), None).unwrap();
                cut.write(to_cdr(s).unwrap()[4..14].to_vec(), None).unwrap();
            }
        }
        for r in &readouts {
            ro_pub
                .async_publish(r.clone())
                .await
                .map_err(|e| format!("{e:?}"))?;
        }
        loop {
            let s = next_status().await?;
            if s.counts == [signals.len() as u64, readouts.len() as u64] {
                break;
            }
        }
        Ok(())
    });
    let t_end = now_ns();
    // SAFETY: signalling a child process this test started.
    unsafe {
        libc::kill(rec.child.id() as i32, libc::SIGINT);
    }
    let code = rec.wait_for(Duration::from_secs(15));
    let log = std::fs::read_to_string(&rec.log).unwrap_or_default();
    assert!(outcome.is_ok(), "{outcome:?}\n{}", rec.report());
    assert_eq!(code, Some(0), "{}", rec.report());
    let closing: serde_json::Value = log
        .lines()
        .rev()
        .find_map(|l| serde_json::from_str(l).ok())
        .unwrap_or_else(|| panic!("no closing JSON in the recorder log:\n{log}"));
    let refused = &closing["refused_malformed"][format!("{ns}/signal")];
    assert_eq!(refused["encapsulation"], 1, "{closing}");
    assert_eq!(refused["body"], 1, "{closing}");
    assert_eq!(refused["oversize"], 0, "{closing}");
    assert!(
        closing["refused_malformed"]
            .get(format!("{ns}/readout"))
            .is_none(),
        "{closing}"
    );
    assert_eq!(
        closing["messages"].as_u64(),
        Some((signals.len() + readouts.len()) as u64),
        "{closing}"
    );

    // Every recorded payload is the sender's serialization, in order, byte for byte.
    let recording = swrc::recording::Recording::open(&file).unwrap();
    let mut got: Vec<(String, Vec<u8>, u64)> = Vec::new();
    recording
        .for_each(|m| {
            got.push((m.channel.topic.clone(), m.data.to_vec(), m.publish_time));
            Ok(())
        })
        .unwrap();
    let want_sig: Vec<Vec<u8>> = signals.iter().map(|s| to_cdr(s).unwrap()).collect();
    let want_ro: Vec<Vec<u8>> = readouts.iter().map(|s| to_cdr(s).unwrap()).collect();
    let of = |t: &str| -> Vec<&(String, Vec<u8>, u64)> {
        got.iter().filter(|g| g.0 == format!("{ns}/{t}")).collect()
    };
    for (t, want) in [("signal", &want_sig), ("readout", &want_ro)] {
        let have = of(t);
        assert_eq!(have.len(), want.len(), "{t}");
        for (k, (h, w)) in have.iter().zip(want.iter()).enumerate() {
            assert!(
                h.1 == *w,
                "{t} message {k}: recorded bytes differ from to_cdr"
            );
            // The DDS source timestamp (the send time), not the header's made-up stamp.
            assert!(
                (t_start..=t_end).contains(&h.2),
                "{t} {k}: publish_time {}",
                h.2
            );
        }
    }
    // And the independent reader decodes them all.
    let r = py_report("read_mcap.py", &file);
    assert_eq!(r["messages"].as_u64(), Some(70), "{r}");
    assert_eq!(
        r["topics"][format!("{ns}/signal")]["steps_consecutive"],
        true,
        "{r}"
    );
}

fn main() {
    common::run(vec![
        trial!(
            narma10_launch_recording_is_read_independently_and_evaluates_to_the_live_nrmse,
            dds_isolation,
            MCAP_READER
        ),
        trial!(
            sigkilled_recorder_file_is_recovered_up_to_its_last_complete_chunk,
            dds_isolation,
            MCAP_READER
        ),
        trial!(
            recorder_closes_the_file_on_sigint_and_sigterm,
            dds_isolation,
            MCAP_READER
        ),
        trial!(
            a_second_recorder_on_the_same_file_is_refused,
            dds_isolation,
            MCAP_READER
        ),
        trial!(
            raw_recording_is_the_senders_bytes_and_malformed_samples_are_refused,
            dds_isolation,
            MCAP_READER
        ),
    ]);
}
