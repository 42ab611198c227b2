//! The recording types, writer and reader report, and the ROS 2 nodes' parameters,
//! pairing and waveform intake, through the public API and without DDS: schema names and
//! checks, rosbag2's QoS metadata, write failures and options, what a scan says it could
//! read, node parameters and their errors, writer pairing and credit, and the device's
//! rejection of malformed waveforms.

mod types {
    use swrc::recording::types::{MessageType, check_schema};

    #[test]
    fn names_round_trip_and_schemas_check() {
        for t in MessageType::ALL {
            assert_eq!(MessageType::from_schema_name(&t.schema_name()), Some(t));
            assert_eq!(
                check_schema(&t.schema_name(), "ros2msg", t.schema_text().as_bytes()).unwrap(),
                t
            );
        }
        assert_eq!(
            MessageType::from_schema_name("spinwave_msgs/Signal"),
            Some(MessageType::Signal)
        );
        assert!(MessageType::from_schema_name("std_msgs/msg/String").is_none());
        let bad = MessageType::Signal
            .schema_text()
            .replace("uint64 step", "uint32 step");
        let e = check_schema("spinwave_msgs/msg/Signal", "ros2msg", bad.as_bytes())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("uint32 step") && e.contains("uint64 step"),
            "{e}"
        );
        let e = check_schema("spinwave_msgs/msg/Signal", "ros2idl", b"")
            .unwrap_err()
            .to_string();
        assert!(e.contains("ros2idl"), "{e}");
    }
}

mod writer {
    use std::path::Path;
    use swrc::recording::types::MessageType;
    use swrc::recording::writer::{
        ChunkCompression, MAX_CHUNK_SIZE, OfferedQos, RecordOptions, write_failure,
    };

    #[test]
    fn qos_yaml_is_rosbag2_integer_form() {
        let v: serde_norway::Value = serde_norway::from_str(&OfferedQos::stream().yaml()).unwrap();
        let p = &v.as_sequence().expect("a YAML list")[0];
        assert_eq!(p["history"], 1);
        assert_eq!(p["reliability"], 1);
        assert_eq!(p["durability"], 2);
        assert_eq!(p["liveliness"], 1);
        assert_eq!(p["depth"], swrc::wire::STREAM_DEPTH as u64);
        assert_eq!(p["deadline"]["nsec"], 854775807);
        let v: serde_norway::Value = serde_norway::from_str(
            &OfferedQos {
                depth: 1,
                reliable: false,
                transient_local: true,
            }
            .yaml(),
        )
        .unwrap();
        assert_eq!(v[0]["reliability"], 2);
        assert_eq!(v[0]["durability"], 1);
        assert_eq!(
            OfferedQos::for_type(MessageType::Signal),
            OfferedQos::stream()
        );
        assert_eq!(
            OfferedQos::for_type(MessageType::DeviceStatus),
            OfferedQos::status()
        );
    }

    #[test]
    fn a_full_disk_is_called_one() {
        let p = Path::new("/nonexistent/dir/run.mcap");
        let full = std::io::Error::from_raw_os_error(libc::ENOSPC);
        let e = write_failure(p, &full, Some(&full)).to_string();
        assert!(
            e.contains("disk full")
                && e.contains("/nonexistent/dir/run.mcap")
                && e.contains("after 0 bytes"),
            "{e}"
        );
        let other = std::io::Error::from_raw_os_error(libc::EIO);
        let e = write_failure(p, &other, Some(&other)).to_string();
        assert!(
            !e.contains("disk full") && e.contains("write failed"),
            "{e}"
        );
    }

    #[test]
    fn options_are_checked() {
        assert!(RecordOptions::default().validate().is_ok());
        for bad in [0, 1023, MAX_CHUNK_SIZE + 1, 1 << 30] {
            let o = RecordOptions {
                chunk_size: bad,
                ..Default::default()
            };
            assert!(o.validate().is_err(), "{bad}");
        }
        for (name, c) in [
            ("zstd", ChunkCompression::Zstd),
            ("none", ChunkCompression::None),
        ] {
            assert_eq!(ChunkCompression::parse(name).unwrap(), c);
        }
        let e = ChunkCompression::parse("gzip").unwrap_err().to_string();
        assert!(e.contains("compression") && e.contains("zstd"), "{e}");
    }
}

mod reader {
    use swrc::recording::ScanReport;

    #[test]
    fn readable_says_what_could_be_read() {
        let mut r = ScanReport {
            messages: 1,
            chunks: 1,
            good_bytes: 100,
            ..Default::default()
        };
        assert_eq!(
            r.readable(),
            "1 message on 0 topics in 1 complete chunk could be read (up to byte 100)"
        );
        r.messages = 0;
        r.chunks = 2;
        assert!(
            r.readable()
                .starts_with("0 messages on 0 topics in 2 complete chunks")
        );
    }
}

#[cfg(feature = "ros")]
mod node_params {
    use swrc::launch::ros_args::ParamValue;
    use swrc::ros::params::NodeParams;

    fn p(k: &str, v: ParamValue) -> (String, ParamValue) {
        (k.to_string(), v)
    }

    fn err(given: &[(String, ParamValue)], own: &[(&str, ParamValue)]) -> String {
        NodeParams::parse(given, own).unwrap_err().to_string()
    }

    #[test]
    fn config_keys_and_own_keys() {
        let given = [
            p("theta", ParamValue::Double(1e-10)),
            p("np", ParamValue::Int(4)),
            p("rate", ParamValue::Int(1000)),
        ];
        let np = NodeParams::parse(&given, &[("rate", ParamValue::Double(0.0))]).unwrap();
        assert_eq!(np.config.theta, 1e-10);
        assert_eq!(np.config.np, 4);
        assert_eq!(np.f64("rate"), 1000.0);
    }

    #[test]
    fn negative_counts_are_reported_as_given_with_their_range() {
        let own = [
            ("window", ParamValue::Int(512)),
            ("steps", ParamValue::Int(0)),
        ];
        for (key, value, fragments) in [
            ("window", -1, &["window = -1", "0 <= window <= 1048576"][..]),
            ("steps", -5, &["steps = -5"]),
            ("window", 1 << 21, &["window = 2097152"]),
        ] {
            let e = err(&[p(key, ParamValue::Int(value))], &own);
            assert!(fragments.iter().all(|f| e.contains(f)), "{e}");
        }
        let ok = NodeParams::parse(&[p("window", ParamValue::Int(8))], &own).unwrap();
        assert_eq!(ok.u64("window"), 8);
    }

    #[test]
    fn only_the_keys_the_node_uses_are_checked() {
        // absorbing_alpha below alpha is an llg error, but the response backend ignores it.
        let bad_llg = [p("absorbing_alpha", ParamValue::Double(1e-9))];
        NodeParams::parse(&bad_llg, &[]).unwrap();
        let mut llg = bad_llg.to_vec();
        llg.push(p("backend", ParamValue::Str("llg".into())));
        let e = err(&llg, &[]);
        assert!(e.contains("absorbing_alpha"), "{e}");
        // mc_max_delay >= train matters to mc, not to narma10.
        let short = [
            p("train", ParamValue::Int(50)),
            p("mc_max_delay", ParamValue::Int(100)),
        ];
        let narma = [("task", ParamValue::Str("narma10".into()))];
        NodeParams::parse(&short, &narma).unwrap();
        // A lorenz source checks the lorenz keys.
        let lorenz = [("task", ParamValue::Str("lorenz".into()))];
        let e = err(
            &[p("lorenz_trajectories", ParamValue::Int(1 << 30))],
            &lorenz,
        );
        assert!(e.contains("lorenz_trajectories"), "{e}");
    }

    #[test]
    fn errors_name_the_parameter() {
        let rate = [("rate", ParamValue::Double(0.0))];
        for (given, own, fragments) in [
            (
                p("thetaa", ParamValue::Double(1.0)),
                &[][..],
                &["thetaa", "theta"][..],
            ),
            (p("theta", ParamValue::Double(1.0)), &[], &["theta"]),
            (
                p("rate", ParamValue::Str("fast".into())),
                &rate,
                &["rate", "fast"],
            ),
        ] {
            let e = err(&[given], own);
            assert!(fragments.iter().all(|f| e.contains(f)), "{e}");
        }
        let e = err(&[p("np", ParamValue::Double(1.5))], &[]);
        assert!(e.contains("np") || e.contains("integer"), "{e}");
    }
}

#[cfg(feature = "ros")]
mod pairing {
    use ros2_client::Gid;
    use std::sync::atomic::Ordering;
    use swrc::ros::pairing::{Credit, Partner, Verdict};

    fn gid(b: u8) -> Gid {
        let mut bytes = [0u8; 16];
        bytes[0] = b;
        Gid::from(bytes)
    }

    #[test]
    fn pairs_with_the_first_writer_and_counts_others() {
        let mut p = Partner::default();
        assert_eq!(p.check(gid(1), String::new), Verdict::Paired);
        assert_eq!(p.check(gid(1), String::new), Verdict::Partner);
        assert_eq!(
            p.check(gid(2), || "step 0".into()),
            Verdict::Foreign { first: true }
        );
        assert_eq!(
            p.check(gid(2), String::new),
            Verdict::Foreign { first: false }
        );
        assert_eq!(p.foreign_samples(), 2);
        let f = p.foreign();
        assert_eq!(f.len(), 1);
        assert_eq!(f[0].first, "step 0");
        assert!(f[0].guid.starts_with("02"), "{}", f[0].guid);
    }

    #[test]
    fn a_credit_never_runs_past_the_window_and_ignores_strangers() {
        let c = Credit::new(8);
        c.offer(gid(1), 20, 4, 8);
        assert_eq!(c.get(), 12, "capped at progress + window");
        c.offer(gid(3), u64::MAX, u64::MAX, 8);
        assert_eq!(c.get(), 12, "a stranger's credit is ignored");
        assert_eq!(c.foreign.load(Ordering::SeqCst), 1);
        c.offer(gid(1), 10, 10, 8);
        assert_eq!(c.get(), 12, "credit never shrinks");
        assert!(c.foreign_summary().unwrap().contains("1 samples"));
    }
}

#[cfg(feature = "ros")]
mod device_intake {
    use swrc::ros::device_node::{Intake, Rejection};
    use swrc::wire::msgs::CurrentWaveform;

    fn wave(step: u64, n: usize) -> CurrentWaveform {
        CurrentWaveform {
            step,
            slot_duration: 2e-10,
            contacts: 2,
            current_density: vec![1.0; n],
            ..Default::default()
        }
    }

    #[test]
    fn intake_rejects_each_kind_once_and_counts_gaps() {
        let mut i = Intake::new(2, 4, 2e-10, "response");
        assert!(i.admit(&wave(0, 8)).is_ok());
        let with = |f: fn(&mut CurrentWaveform)| {
            let mut w = wave(1, 8);
            f(&mut w);
            w
        };
        let checks = [
            (wave(1, 7), Rejection::Length),
            (
                with(|w| w.current_density[3] = f64::NAN),
                Rejection::NonFinite,
            ),
            (wave(0, 8), Rejection::Order),
            (with(|w| w.contacts = 3), Rejection::Contacts),
            (with(|w| w.slot_duration = 1e-10), Rejection::SlotDuration),
        ];
        for (w, kind) in checks {
            let (k, reason) = i.admit(&w).unwrap_err();
            assert_eq!(k, kind, "{reason}");
            i.count(k, reason);
        }
        assert_eq!(i.status.rejected, 5);
        assert!(i.admit(&wave(1, 8)).is_ok());
        assert!(i.admit(&wave(4, 8)).is_ok());
        assert_eq!(i.status.gaps, 2);
        // A reset starts a new episode at any step.
        let mut w = wave(0, 8);
        w.reset = true;
        assert!(i.admit(&w).is_ok());
        assert_eq!(i.status.gaps, 2);
    }
}
