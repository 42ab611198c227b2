//! The launch layer through its public API: `--ros-args`, parameter values, ROS 2 names,
//! the ROS environment variables, params files and the launcher's override and exit-status forms.

use std::path::PathBuf;
use std::process::Command;

use swrc::Result;
use swrc::launch::ros_args::{
    DiscoveryRange, ParamValue, RosArgs, discovery_range_from, domain_id_from, parse_param_value,
    read_params_file, split_ros_args, split_ros_args_for, validate_namespace, validate_node_name,
    validate_topic_name,
};
use swrc::launch::run::{describe_status, parse_override};

/// A unique temporary file holding `text`.
fn temp_file(tag: &str, text: &str) -> PathBuf {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static N: AtomicUsize = AtomicUsize::new(0);
    let path = std::env::temp_dir().join(format!(
        "swrc-args-test-{}-{}-{tag}.yaml",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    std::fs::write(&path, text).unwrap();
    path
}

/// The message of an error result.
fn err_text<T: std::fmt::Debug>(r: Result<T>) -> String {
    r.unwrap_err().to_string()
}

/// `--ros-args` sections, name rules, remaps and parameters.
mod split {
    use super::*;

    /// The shell words of `line`.
    fn argv(line: &str) -> Vec<String> {
        shlex::split(line).unwrap()
    }

    #[test]
    fn splits_the_argv_that_ros2_launch_passes() {
        let a = argv(
            "--seed 42 --ros-args -r __node:=device -r __ns:=/spinwave -p n_contacts:=4 \
             -p leak_rate:=0.3 -p solver.dt:=1e-12 -p mode:=train -p 'x:=[1.0, 2.0]' \
             -r m_x:=/spinwave/readout/m_x",
        );
        let (rest, ros) = split_ros_args(&a).unwrap();
        assert_eq!(rest, argv("--seed 42"));
        assert_eq!(ros.node_name.as_deref(), Some("device"));
        assert_eq!(ros.namespace.as_deref(), Some("/spinwave"));
        assert_eq!(
            ros.remaps,
            vec![("m_x".to_string(), "/spinwave/readout/m_x".to_string())]
        );
        assert_eq!(ros.param("n_contacts"), Some(&ParamValue::Int(4)));
        assert_eq!(ros.param("leak_rate"), Some(&ParamValue::Double(0.3)));
        assert_eq!(ros.param("solver.dt"), Some(&ParamValue::Double(1e-12)));
        assert_eq!(ros.param("mode"), Some(&ParamValue::Str("train".into())));
        assert_eq!(
            ros.param("x"),
            Some(&ParamValue::DoubleArray(vec![1.0, 2.0]))
        );
        assert_eq!(ros.param("absent"), None);
        assert_eq!(
            ros.resolve_topic("/", "device_node", "m_x").unwrap(),
            "/spinwave/readout/m_x"
        );
        assert_eq!(
            ros.node_fqn("/", "device_node").unwrap(),
            "/spinwave/device"
        );
    }

    #[test]
    fn sections_end_at_double_dash_and_may_repeat() {
        let a = argv("a --ros-args -p x:=1 -- b --ros-args -p x:=2 --ros-args");
        let (rest, ros) = split_ros_args(&a).unwrap();
        assert_eq!(rest, argv("a b"));
        assert_eq!(ros.params.len(), 2);
        assert_eq!(ros.param("x"), Some(&ParamValue::Int(2)));

        let (rest, ros) = split_ros_args(&argv("--ros-args")).unwrap();
        assert!(rest.is_empty());
        assert_eq!(ros, RosArgs::default());

        let (rest, ros) = split_ros_args(&argv("--seed 1 -- x")).unwrap();
        assert_eq!(rest, argv("--seed 1 -- x"));
        assert_eq!(ros, RosArgs::default());
    }

    #[test]
    fn accepts_long_forms_aliases_and_logging_flags() {
        let a = argv(
            "--ros-args --remap __name:=dev --remap __ns:=/spinwave/ --param g:=2 \
             --log-level DEBUG --enclave /spinwave --disable-rosout-logs \
             --log-config-file cfg.txt",
        );
        let (rest, ros) = split_ros_args(&a).unwrap();
        assert!(rest.is_empty());
        assert_eq!(ros.node_name.as_deref(), Some("dev"));
        assert_eq!(ros.namespace.as_deref(), Some("/spinwave"));
        assert_eq!(ros.param("g"), Some(&ParamValue::Int(2)));
        assert_eq!(ros.log_level.as_deref(), Some("DEBUG"));
        assert_eq!(ros.enclave.as_deref(), Some("/spinwave"));

        let (_, ros) = split_ros_args(&argv("--ros-args --log-level device:=warn -e /")).unwrap();
        assert_eq!(ros.log_level.as_deref(), Some("device:=warn"));
        let (_, ros) = split_ros_args(&argv("--ros-args -r __ns:=/")).unwrap();
        assert_eq!(ros.namespace.as_deref(), Some("/"));
    }

    #[test]
    fn the_first_name_rule_wins_as_in_rcl() {
        let a = argv("--ros-args -r __node:=first -r __node:=second -r __ns:=/a -r __ns:=/b");
        let (_, ros) = split_ros_args(&a).unwrap();
        assert_eq!(ros.node_name.as_deref(), Some("first"));
        assert_eq!(ros.namespace.as_deref(), Some("/a"));
    }

    #[test]
    fn node_specific_rules_apply_to_their_node_only() {
        let a = argv(
            "--ros-args -r other:__node:=nope -r device:__ns:=/spinwave -p device:gain:=2 \
             -p other:gain:=3 -r device:current:=/drive/current -r other:current:=/wrong",
        );
        let (_, ros) = split_ros_args_for(&a, "/", "device").unwrap();
        assert_eq!(ros.node_name, None);
        assert_eq!(ros.namespace.as_deref(), Some("/spinwave"));
        assert_eq!(ros.params, vec![("gain".to_string(), ParamValue::Int(2))]);
        for (node, want) in [
            ("device", "/drive/current"),
            ("other", "/wrong"),
            ("third", "/spinwave/current"),
        ] {
            assert_eq!(ros.resolve_topic("/", node, "current").unwrap(), want);
        }
        // Without a code name, node-specific name and parameter rules cannot match.
        let (_, ros) = split_ros_args(&a).unwrap();
        assert_eq!(ros.namespace, None);
        assert!(ros.params.is_empty());
    }

    #[test]
    fn argv_errors_name_the_argument_and_the_allowed_forms() {
        let cases: &[(&str, &[&str])] = &[
            ("--bogus", &["--bogus", "-r", "--params-file"]),
            ("-r", &["-r", "a value"]),
            ("-p", &["-p", "a value"]),
            ("-r foo", &["'foo'", "from:=to"]),
            ("-r __ns:=spinwave", &["__ns", "'spinwave'", "absolute"]),
            ("-r __node:=1dev", &["__node", "'1dev'", "digit"]),
            ("-r 'a b:=c'", &["a b", "character ' '"]),
            ("-r x:=y__z", &["y__z", "'__'"]),
            ("-p x=1", &["'x=1'", "name:=value"]),
            ("-p 'x:=[1, a]'", &["x:=[1, a]", "one type"]),
            ("-p 'bad name:=1'", &["bad name", "allowed"]),
            ("--log-level loud", &["--log-level", "'loud'", "debug"]),
            ("-e enc", &["-e enc", "absolute"]),
        ];
        for (args, needles) in cases {
            let e = err_text(split_ros_args(&argv(&format!("--ros-args {args}"))));
            for n in *needles {
                assert!(e.contains(n), "{args}: '{e}' lacks '{n}'");
            }
        }
    }

    #[test]
    fn resolves_relative_absolute_and_private_names() {
        let none = RosArgs::default();
        for (ns, topic, want) in [
            ("/spinwave", "current", "/spinwave/current"),
            ("/", "current", "/current"),
            ("", "a/b", "/a/b"),
            ("spinwave", "a", "/spinwave/a"),
            ("/spinwave", "/x", "/x"),
            ("/spinwave", "~/state", "/spinwave/device/state"),
            ("/", "~", "/device"),
        ] {
            assert_eq!(none.resolve_topic(ns, "device", topic).unwrap(), want);
        }

        // __ns and __node replace the code's namespace and name.
        let (_, ros) = split_ros_args(&argv("--ros-args -r __ns:=/lab -r __node:=dev")).unwrap();
        assert_eq!(
            ros.resolve_topic("/spinwave", "device", "current").unwrap(),
            "/lab/current"
        );
        assert_eq!(
            ros.resolve_topic("/", "device", "~/state").unwrap(),
            "/lab/dev/state"
        );

        assert!(err_text(none.resolve_topic("/", "device", "1bad")).contains("'1bad'"));
        assert!(err_text(none.resolve_topic("/", "9node", "x")).contains("'9node'"));
        assert!(none.resolve_topic("rel//x", "device", "x").is_err());
    }

    #[test]
    fn remaps_compare_expanded_names_and_the_first_match_wins() {
        let (_, ros) = split_ros_args(&argv(
            "--ros-args -r __ns:=/spinwave -r current:=/drive/current -r current:=/never \
             -r /spinwave/input:=feed -r ~/state:=status -r /abs:=~/private",
        ))
        .unwrap();
        let r = |t: &str| ros.resolve_topic("/", "device", t).unwrap();
        assert_eq!(r("current"), "/drive/current");
        assert_eq!(r("/spinwave/current"), "/drive/current");
        assert_eq!(r("input"), "/spinwave/feed");
        assert_eq!(r("~/state"), "/spinwave/status");
        assert_eq!(r("/abs"), "/spinwave/device/private");
        assert_eq!(r("other"), "/spinwave/other");
    }

    #[test]
    fn params_files_on_the_command_line_follow_argv_order() {
        let path = temp_file(
            "argv",
            "/spinwave/device:\n  ros__parameters:\n    gain: 5\n    seed: 1\n",
        );
        let mut a = argv("--ros-args -p gain:=1 --params-file");
        a.push(path.display().to_string());
        a.extend(argv("-p seed:=7 -r __ns:=/spinwave"));
        let (_, ros) = split_ros_args_for(&a, "/", "device").unwrap();
        assert_eq!(ros.param("gain"), Some(&ParamValue::Int(5)));
        assert_eq!(ros.param("seed"), Some(&ParamValue::Int(7)));
        assert_eq!(ros.params_files, vec![path.clone()]);
        // Unknown node name: entries keyed by a name cannot match.
        let (_, ros) = split_ros_args(&a).unwrap();
        assert_eq!(ros.param("gain"), Some(&ParamValue::Int(1)));
        let bad = argv("--ros-args --params-file /nonexistent/swrc.yaml");
        assert!(err_text(split_ros_args(&bad)).contains("/nonexistent/swrc.yaml"));
        std::fs::remove_file(path).unwrap();
    }
}

/// Parameter values typed as rcl types YAML.
mod values {
    use super::*;

    #[test]
    fn yaml_scalars_are_typed_like_rcl() {
        let p = |t: &str| parse_param_value("x", t).unwrap();
        assert_eq!(p("5"), ParamValue::Int(5));
        assert_eq!(p("-3"), ParamValue::Int(-3));
        assert_eq!(p("+2"), ParamValue::Int(2));
        assert_eq!(p("5.0"), ParamValue::Double(5.0));
        assert_eq!(p("1e-9"), ParamValue::Double(1e-9));
        assert_eq!(p("1e-10"), ParamValue::Double(1e-10));
        assert_eq!(p("1.0e-12"), ParamValue::Double(1e-12));
        assert_eq!(p(".5"), ParamValue::Double(0.5));
        assert_eq!(p("-.inf"), ParamValue::Double(f64::NEG_INFINITY));
        assert_eq!(p(".inf"), ParamValue::Double(f64::INFINITY));
        assert!(p(".nan").as_f64().unwrap().is_nan());
        assert_eq!(p("true"), ParamValue::Bool(true));
        assert_eq!(p("False"), ParamValue::Bool(false));
        assert_eq!(p("yes"), ParamValue::Bool(true));
        assert_eq!(p("off"), ParamValue::Bool(false));
        assert_eq!(p("y"), ParamValue::Str("y".into()));
        assert_eq!(p("train"), ParamValue::Str("train".into()));
        assert_eq!(p("'5'"), ParamValue::Str("5".into()));
        assert_eq!(p("\"a\\tb\""), ParamValue::Str("a\tb".into()));
        assert_eq!(p("'it''s'"), ParamValue::Str("it's".into()));
        assert_eq!(p("''"), ParamValue::Str(String::new()));
        assert_eq!(p("1e"), ParamValue::Str("1e".into()));
        assert_eq!(p("0x10"), ParamValue::Str("0x10".into()));
        assert_eq!(
            p("http://host:80"),
            ParamValue::Str("http://host:80".into())
        );
    }

    #[test]
    fn yaml_lists_are_homogeneous() {
        let p = |t: &str| parse_param_value("x", t).unwrap();
        assert_eq!(p("[1, 2]"), ParamValue::IntArray(vec![1, 2]));
        assert_eq!(p("[1.0, 2.0]"), ParamValue::DoubleArray(vec![1.0, 2.0]));
        assert_eq!(p("[1, 2.5]"), ParamValue::DoubleArray(vec![1.0, 2.5]));
        assert_eq!(p("[true, no]"), ParamValue::BoolArray(vec![true, false]));
        assert_eq!(
            p("[a, 'b, c', \"5\"]"),
            ParamValue::StrArray(vec!["a".into(), "b, c".into(), "5".into()])
        );
        assert_eq!(p("[1, 2, ]"), ParamValue::IntArray(vec![1, 2]));
        for (text, needle) in [
            ("[1, a]", "one type"),
            ("[1, true]", "one type"),
            ("[1, true, 2]", "got integer, bool"),
            ("[]", "empty list"),
            ("[[1], [2]]", "nested"),
            ("[1, 2", "']'"),
            ("'abc", "unclosed"),
            ("", "null"),
            ("~", "null"),
            ("{a: 1}", "map"),
            ("99999999999999999999", "64-bit"),
            ("'a' b", "after the closing quote"),
            ("[1,,2]", "null"),
        ] {
            let e = err_text(parse_param_value("gain", text));
            assert!(e.contains("gain"), "{e}");
            assert!(e.contains(text), "{e}");
            assert!(e.contains(needle), "{text}: {e}");
        }
    }

    #[test]
    fn yaml_string_round_trips() {
        let values = vec![
            ParamValue::Bool(true),
            ParamValue::Int(-7),
            ParamValue::Double(1.0),
            ParamValue::Double(1e-12),
            ParamValue::Double(0.3),
            ParamValue::Double(1e21),
            ParamValue::Double(f64::NEG_INFINITY),
            ParamValue::Str("train".into()),
            ParamValue::Str("5".into()),
            ParamValue::Str("true".into()),
            ParamValue::Str("".into()),
            ParamValue::Str("it's".into()),
            ParamValue::Str("a, b".into()),
            ParamValue::Str(" padded ".into()),
            ParamValue::Str("x: y".into()),
            ParamValue::Str("-x".into()),
            ParamValue::Str("line\nbreak \"q\" \\".into()),
            ParamValue::Str("/spinwave/readout".into()),
            ParamValue::BoolArray(vec![true, false]),
            ParamValue::IntArray(vec![1, -2]),
            ParamValue::DoubleArray(vec![1.0, 2.5]),
            ParamValue::StrArray(vec!["a".into(), "b, c".into(), "7".into()]),
        ];
        for v in values {
            let text = v.to_yaml_string();
            assert_eq!(parse_param_value("x", &text).unwrap(), v, "{text}");
            assert_eq!(v.to_string(), text);
        }
        assert_eq!(ParamValue::Double(1.0).to_yaml_string(), "1.0");
        assert_eq!(ParamValue::Str("train".into()).to_yaml_string(), "train");
        assert_eq!(ParamValue::Str("5".into()).to_yaml_string(), "'5'");
        assert!(parse_param_value("x", ".nan").unwrap().to_yaml_string() == ".nan");
    }

    #[test]
    fn accessors_convert_only_where_lossless() {
        assert_eq!(ParamValue::Int(3).as_f64(), Some(3.0));
        assert_eq!(ParamValue::Double(3.5).as_f64(), Some(3.5));
        assert_eq!(ParamValue::Double(3.0).as_i64(), None);
        assert_eq!(ParamValue::Int(3).as_i64(), Some(3));
        assert_eq!(ParamValue::Bool(true).as_bool(), Some(true));
        assert_eq!(ParamValue::Int(1).as_bool(), None);
        assert_eq!(ParamValue::Str("a".into()).as_str(), Some("a"));
        assert_eq!(ParamValue::Int(1).as_str(), None);
        assert_eq!(ParamValue::Str("a".into()).as_f64(), None);
        assert_eq!(ParamValue::DoubleArray(vec![]).type_name(), "double_array");
    }
}

/// The ROS 2 name rules.
mod names {
    use super::*;

    #[test]
    fn validates_topic_names() {
        for ok in "a /a/b ~/a ~ _hidden a1/b_2 /spinwave/readout/m_x".split_whitespace() {
            validate_topic_name(ok).unwrap();
        }
        for (bad, why) in [
            ("", "empty"),
            ("1abc", "digit"),
            ("a/2b", "digit"),
            ("a__b", "'__'"),
            ("a//b", "'//'"),
            ("a/", "ends with"),
            ("/", "ends with"),
            ("a~", "'~'"),
            ("~x", "'~'"),
            ("a b", "' '"),
            ("a-b", "'-'"),
            ("{node}/x", "'{'"),
        ] {
            let e = err_text(validate_topic_name(bad));
            assert!(e.contains(&format!("'{bad}'")), "{e}");
            assert!(e.contains(why), "{bad}: {e}");
        }
        validate_node_name("device_1").unwrap();
        assert!(err_text(validate_node_name("a/b")).contains("'a/b'"));
        assert_eq!(validate_namespace("/a/b/").unwrap(), "/a/b");
        assert!(err_text(validate_namespace("/a//b")).contains("'/a//b'"));
    }
}

/// `ROS_DOMAIN_ID` and the discovery range.
mod env {
    use super::*;

    #[test]
    fn domain_id_parsing() {
        assert_eq!(domain_id_from(None).unwrap(), 0);
        assert_eq!(domain_id_from(Some("")).unwrap(), 0);
        assert_eq!(domain_id_from(Some(" 7 ")).unwrap(), 7);
        assert_eq!(domain_id_from(Some("232")).unwrap(), 232);
        for bad in ["233", "-1", "abc", "1.5", "70000"] {
            let e = err_text(domain_id_from(Some(bad)));
            assert!(
                e.contains("ROS_DOMAIN_ID") && e.contains(bad) && e.contains("0..=232"),
                "{e}"
            );
        }
    }

    #[test]
    fn discovery_range_parsing() {
        use DiscoveryRange::*;
        for (range, localhost_only, want) in [
            (None, None, Localhost),
            (Some(""), Some(""), Localhost),
            (Some("SUBNET"), None, Subnet),
            (Some("subnet"), Some("0"), Subnet),
            (Some("LOCALHOST"), None, Localhost),
            (Some("OFF"), None, Off),
            (Some("SYSTEM_DEFAULT"), None, Localhost),
            (Some("SUBNET"), Some("1"), Localhost),
            (Some("OFF"), Some("1"), Localhost),
        ] {
            let got = discovery_range_from(range, localhost_only).unwrap();
            assert_eq!(got, want, "{range:?} {localhost_only:?}");
        }
        assert_eq!(DiscoveryRange::default(), Localhost);
        let e = err_text(discovery_range_from(Some("WAN"), None));
        assert!(
            e.contains("ROS_AUTOMATIC_DISCOVERY_RANGE")
                && e.contains("WAN")
                && e.contains("SUBNET")
        );
        let e = err_text(discovery_range_from(None, Some("true")));
        assert!(
            e.contains("ROS_LOCALHOST_ONLY") && e.contains("true"),
            "{e}"
        );
    }
}

/// `--params-file` entries and their errors.
mod params_file {
    use super::*;

    #[test]
    fn params_file_entries_match_by_fqn_name_and_wildcards() {
        let path = temp_file(
            "match",
            r#"
/**:
  ros__parameters:
    use_sim_time: false
    gain: 1
/spinwave/device:
  ros__parameters:
    n_contacts: 4
    solver:
      dt: 1.0e-12
      method: rk45
      tol: [1.0e-6, 1]
    names: [a, b]
    flags: [true, false]
    ids: [1, 2, 3]
/**/device:
  ros__parameters:
    gain: 2
device:
  ros__parameters:
    bare: yes
/other/node:
  ros__parameters:
    gain: 99
/spinwave:
  device:
    ros__parameters:
      nested_ns: 1
/spinwave/*:
  ros__parameters:
    star: 1
/*:
  ros__parameters:
    root_star: 1
"#,
        );
        let got = read_params_file(&path, "/spinwave/device").unwrap();
        let names: Vec<&str> = got.iter().map(|(n, _)| n.as_str()).collect();
        let want = "use_sim_time gain n_contacts solver.dt solver.method solver.tol names flags \
                    ids gain bare nested_ns star";
        assert_eq!(names, want.split_whitespace().collect::<Vec<_>>());
        let find = |n: &str| {
            got.iter()
                .rev()
                .find(|(k, _)| k == n)
                .map(|(_, v)| v.clone())
        };
        assert_eq!(find("gain"), Some(ParamValue::Int(2)));
        assert_eq!(find("solver.dt"), Some(ParamValue::Double(1e-12)));
        assert_eq!(find("solver.method"), Some(ParamValue::Str("rk45".into())));
        assert_eq!(
            find("solver.tol"),
            Some(ParamValue::DoubleArray(vec![1e-6, 1.0]))
        );
        assert_eq!(
            find("names"),
            Some(ParamValue::StrArray(vec!["a".into(), "b".into()]))
        );
        assert_eq!(
            find("flags"),
            Some(ParamValue::BoolArray(vec![true, false]))
        );
        assert_eq!(find("ids"), Some(ParamValue::IntArray(vec![1, 2, 3])));
        // serde_norway reads YAML 1.2, where an unquoted `yes` in a file is a string.
        assert_eq!(find("bare"), Some(ParamValue::Str("yes".into())));

        let root = read_params_file(&path, "/device").unwrap();
        let names: Vec<&str> = root.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["use_sim_time", "gain", "gain", "bare", "root_star"]);
        let other = read_params_file(&path, "/other/node").unwrap();
        assert_eq!(
            other.last(),
            Some(&("gain".to_string(), ParamValue::Int(99)))
        );
        std::fs::remove_file(path).unwrap();
    }

    #[test]
    fn params_file_errors_name_the_file_key_and_value() {
        let cases: &[(&str, &[&str])] = &[
            ("- a\n- b\n", &["root must be a map"]),
            (
                "/n:\n  ros__parameters:\n    x: [1, a]\n",
                &["'x'", "[1, a]", "one type"],
            ),
            ("/n:\n  ros__parameters:\n    x:\n", &["'x'", "null"]),
            (
                "/n:\n  ros__parameters:\n    x: [[1]]\n",
                &["'x'", "nested"],
            ),
            ("/n: 5\n", &["'/n'", "5", "ros__parameters"]),
            (
                "/n:\n  ros__parameters: {x: 1}\n  extra: 2\n",
                &["extra", "ros__parameters"],
            ),
            ("/n:\n  ros__parameters: 7\n", &["ros__parameters", "7"]),
            ("/n: {ros__parameters: {a: 1}\n", &["not valid YAML"]),
        ];
        for (text, needles) in cases {
            let path = temp_file("err", text);
            let e = err_text(read_params_file(&path, "/n"));
            assert!(e.contains(&path.display().to_string()), "{e}");
            for n in *needles {
                assert!(e.contains(n), "{text:?}: '{e}' lacks '{n}'");
            }
            std::fs::remove_file(path).unwrap();
        }
        let missing = std::env::temp_dir().join("swrc-args-test-does-not-exist.yaml");
        let e = err_text(read_params_file(&missing, "/n"));
        assert!(e.contains("swrc-args-test-does-not-exist.yaml"), "{e}");
        // An empty file is an empty set of parameters.
        let path = temp_file("empty", "");
        assert!(read_params_file(&path, "/n").unwrap().is_empty());
        std::fs::remove_file(path).unwrap();
    }
}

/// The launcher's argument and exit-status forms.
mod launcher {
    use super::*;

    #[test]
    fn parse_override_forms() {
        assert_eq!(
            parse_override("a:=b:=c").unwrap(),
            ("a".to_string(), "b:=c".to_string())
        );
        assert_eq!(
            parse_override("a:=").unwrap(),
            ("a".to_string(), String::new())
        );
        for bad in ["a=b", ":=b", "a b:=c", "plain"] {
            let e = parse_override(bad).unwrap_err().to_string();
            assert!(e.contains(bad) && e.contains("NAME:=VALUE"), "{e}");
        }
    }

    #[test]
    fn a_node_killed_by_a_signal_is_reported_as_such() {
        let st = Command::new("sh")
            .args(["-c", "kill -9 $$"])
            .status()
            .unwrap();
        assert_eq!(describe_status(st), (137, "killed by signal 9".to_string()));
        let st = Command::new("sh").args(["-c", "exit 3"]).status().unwrap();
        assert_eq!(describe_status(st), (3, "exit code 3".to_string()));
    }
}
