use std::sync::atomic::{AtomicUsize, Ordering};

use super::node::shell_split;
use super::*;
use crate::launch::ros_args::split_ros_args;

/// The message of an error result.
fn err_text<T: std::fmt::Debug>(r: Result<T>) -> String {
    r.unwrap_err().to_string()
}

fn no_env(_: &str) -> Option<String> {
    None
}

fn pairs(overrides: &[(&str, &str)]) -> Vec<(String, String)> {
    overrides
        .iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect()
}

fn parse_with(text: &str, overrides: &[(&str, &str)]) -> Result<LaunchPlan> {
    parse_impl(text, None, Path::new("/base"), &pairs(overrides), &no_env)
}

fn parse(text: &str) -> Result<LaunchPlan> {
    parse_with(text, &[])
}

/// Asserts that the error `e` of `case` holds every one of `needles`.
fn assert_mentions(e: &str, needles: &[&str], case: &str) {
    for n in needles {
        assert!(e.contains(n), "{case}: '{e}' lacks '{n}'");
    }
}

fn assert_err(text: &str, needles: &[&str]) {
    assert_mentions(&err_text(parse(text)), needles, text);
}

/// [`assert_err`] for each `(entity, needles)`, the entity alone in a launch list.
fn assert_entity_errs(cases: &[(&str, &[&str])]) {
    for (entity, needles) in cases {
        assert_err(&format!("launch:\n- {entity}\n"), needles);
    }
}

fn strings(items: &[&str]) -> Vec<String> {
    items.iter().map(|s| s.to_string()).collect()
}

/// The whitespace-separated words of `text`.
fn words(text: &str) -> Vec<String> {
    text.split_whitespace().map(str::to_string).collect()
}

/// A fresh directory under the system temp dir, removed on drop.
struct TempDir(PathBuf);
impl TempDir {
    fn new(tag: &str) -> Self {
        static N: AtomicUsize = AtomicUsize::new(0);
        let p = std::env::temp_dir().join(format!(
            "swrc-launch-test-{}-{}-{tag}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        ));
        std::fs::create_dir_all(&p).unwrap();
        TempDir(p)
    }
    fn write(&self, name: &str, text: &str) -> PathBuf {
        let p = self.0.join(name);
        if let Some(d) = p.parent() {
            std::fs::create_dir_all(d).unwrap();
        }
        std::fs::write(&p, text).unwrap();
        p
    }
}
impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

const EXAMPLE: &str = r#"
launch:
- arg: {name: device_ns, default: "/spinwave", description: "namespace", choice: [{value: "/spinwave"}, {value: "/lab"}]}
- let: {name: log_dir, value: "$(env HOME)/runs"}
- group:
    scoped: true
    children:
    - push_ros_namespace: {namespace: "$(var device_ns)"}
    - set_parameter: {name: use_sim_time, value: false}
    - set_remap: {from: "input", to: "/drive/current"}
    - node:
        pkg: spinwave_device
        exec: device_node
        name: device
        args: "--seed 42 --log '$(var log_dir)/device.txt'"
        output: screen
        respawn: false
        sigterm_timeout: 5
        param:
        - {name: n_contacts, value: 4}
        - {name: leak_rate, value: 0.3, type: float}
        - {name: solver, param: [{name: dt, value: 1.0e-12}, {name: method, value: rk45}]}
        - {name: seed_text, value: "5"}
        remap:
        - {from: "m_x", to: "/spinwave/readout/m_x"}
- node: {exec: readout_node, name: readout, namespace: "$(var device_ns)", on_exit: shutdown}
"#;

fn example_env(name: &str) -> Option<String> {
    (name == "HOME").then(|| "/home/op".to_string())
}

fn example(overrides: &[(&str, &str)]) -> Result<LaunchPlan> {
    parse_impl(
        EXAMPLE,
        None,
        Path::new("/base"),
        &pairs(overrides),
        &example_env,
    )
}

#[test]
fn findings_example_gives_the_exact_argv() {
    let plan = example(&[]).unwrap();
    assert_eq!(plan.nodes.len(), 2);
    let device = &plan.nodes[0];
    assert_eq!(device.pkg.as_deref(), Some("spinwave_device"));
    assert_eq!(device.exec, "device_node");
    assert_eq!(device.output.as_deref(), Some("screen"));
    assert!(!device.on_exit_shutdown);
    assert_eq!(
        device.argv(),
        words(
            "--seed 42 --log /home/op/runs/device.txt --ros-args -r __node:=device \
             -r __ns:=/spinwave -p use_sim_time:=false -p n_contacts:=4 -p leak_rate:=0.3 \
             -p solver.dt:=1e-12 -p solver.method:=rk45 -p seed_text:=5 \
             -r input:=/drive/current -r m_x:=/spinwave/readout/m_x"
        )
    );
    let readout = &plan.nodes[1];
    assert_eq!(
        readout.argv(),
        words("--ros-args -r __node:=readout -r __ns:=/spinwave")
    );
    assert!(readout.on_exit_shutdown);
    assert!(readout.params.is_empty() && readout.remaps.is_empty());
}

#[test]
fn argv_round_trips_through_the_ros_args_parser() {
    let plan = example(&[]).unwrap();
    let device = &plan.nodes[0];
    let (rest, ros) = split_ros_args(&device.argv()).unwrap();
    assert_eq!(rest, device.args);
    assert_eq!(ros.node_name, device.name);
    assert_eq!(ros.namespace, device.namespace);
    assert_eq!(ros.params, device.params);
    assert_eq!(ros.remaps, device.remaps);
    assert_eq!(ros.param("seed_text"), Some(&ParamValue::Int(5)));
    assert_eq!(
        ros.resolve_topic("/", "device", "input").unwrap(),
        "/drive/current"
    );
}

#[test]
fn arg_overrides_and_choices() {
    let plan = example(&[("device_ns", "/lab")]).unwrap();
    assert_eq!(plan.nodes[0].namespace.as_deref(), Some("/lab"));
    assert_eq!(plan.nodes[1].namespace.as_deref(), Some("/lab"));

    for (overrides, needles) in [
        (
            [("device_ns", "/elsewhere")],
            &["device_ns", "/elsewhere", "/spinwave, /lab"][..],
        ),
        (
            [("devce_ns", "/lab")],
            &["devce_ns:=/lab", "declared arguments: device_ns"],
        ),
    ] {
        let case = format!("{overrides:?}");
        assert_mentions(&err_text(example(&overrides)), needles, &case);
    }
    let e = err_text(parse_with("launch:\n- log: {message: hi}\n", &[("x", "1")]));
    assert_mentions(&e, &["x:=1", "declares no arg"], "x:=1");

    // A required argument.
    let text = "launch:\n- arg: {name: topic}\n- node: {exec: n, args: \"$(var topic)\"}\n";
    assert_err(text, &["'topic'", "no default", "topic:=VALUE"]);
    let plan = parse_with(text, &[("topic", "/t")]).unwrap();
    assert_eq!(plan.nodes[0].args, strings(&["/t"]));
    // An argument declared only under a false condition may still be overridden.
    let text = "launch:\n- arg: {name: a, default: x, if: 'false'}\n";
    assert!(parse_with(text, &[("a", "y")]).is_ok());
    // Descriptions are not substituted, but must be text.
    assert!(parse("launch:\n- arg: {name: a, default: x, description: \"$(var nope)\"}\n").is_ok());
    assert_entity_errs(&[(
        "arg: {name: a, default: x, description: [d]}",
        &["'description'", "[d]"],
    )]);
    // Native YAML defaults become text.
    let plan = parse("launch:\n- arg: {name: n, default: 3}\n- arg: {name: b, default: true}\n- node: {exec: e, args: \"$(var n) $(var b)\"}\n").unwrap();
    assert_eq!(plan.nodes[0].args, strings(&["3", "true"]));
}

#[test]
fn groups_scope_everything_they_set() {
    let text = r#"
launch:
- let: {name: who, value: outer}
- group:
    children:
    - let: {name: who, value: inner}
    - arg: {name: extra, default: x}
    - push_ros_namespace: {namespace: ns1}
    - set_remap: {from: a, to: b}
    - set_parameter: {name: p, value: 1}
    - set_env: {name: E, value: "1"}
    - node: {exec: in_group, args: "$(var who) $(var extra) $(env E)"}
- node: {exec: after, args: "$(var who)"}
- group:
    scoped: false
    children:
    - let: {name: who, value: leaked}
    - push-ros-namespace: {namespace: /open}
- node: {exec: last, args: "$(var who)"}
"#;
    let plan = parse(text).unwrap();
    let [inside, after, last] = &plan.nodes[..] else {
        panic!("{plan:?}")
    };
    assert_eq!(inside.args, strings(&["inner", "x", "1"]));
    assert_eq!(inside.namespace.as_deref(), Some("/ns1"));
    assert_eq!(inside.remaps, vec![("a".to_string(), "b".to_string())]);
    assert_eq!(inside.params, vec![("p".to_string(), ParamValue::Int(1))]);
    assert_eq!(inside.env, vec![("E".to_string(), "1".to_string())]);
    assert_eq!(after.args, strings(&["outer"]));
    assert_eq!(after.namespace, None);
    assert!(after.remaps.is_empty() && after.params.is_empty() && after.env.is_empty());
    assert_eq!(last.args, strings(&["leaked"]));
    assert_eq!(last.namespace.as_deref(), Some("/open"));
    assert_err(
        "launch:\n- group: {children: [{node: {exec: x, args: \"$(var extra)\"}}]}\n- node: {exec: y, args: \"$(var extra)\"}\n",
        &["'extra'", "undefined"],
    );
}

#[test]
fn group_forwarding_and_keep() {
    let text = r#"
launch:
- let: {name: a, value: "1"}
- let: {name: b, value: "2"}
- group:
    forwarding: false
    keep: [{name: a, value: "$(var a)"}]
    children:
    - node: {exec: n, args: "$(var a)"}
"#;
    assert_eq!(parse(text).unwrap().nodes[0].args, strings(&["1"]));
    assert_err(
        &text.replace("$(var a)\"}\n", "$(var b)\"}\n"),
        &["'b'", "undefined"],
    );
    assert_entity_errs(&[(
        "group: {scoped: false, forwarding: false, children: []}",
        &["forwarding: false", "scoped: true"],
    )]);
}

#[test]
fn namespaces_compose() {
    let text = r#"
launch:
- push_ros_namespace: {namespace: a}
- push_ros_namespace: {namespace: b/}
- node: {exec: n1}
- node: {exec: n2, namespace: dev}
- node: {exec: n3, namespace: /abs/}
- node: {exec: n4, namespace: ""}
- push_ros_namespace: {namespace: /root}
- node: {exec: n5}
"#;
    let ns: Vec<Option<String>> = parse(text)
        .unwrap()
        .nodes
        .into_iter()
        .map(|n| n.namespace)
        .collect();
    let want = ["/a/b", "/a/b/dev", "/abs", "/a/b", "/root"];
    assert_eq!(ns, want.map(|s| Some(s.to_string())));
    assert_eq!(
        parse("launch:\n- node: {exec: n}\n").unwrap().nodes[0].namespace,
        None
    );
    assert_entity_errs(&[
        (
            "push_ros_namespace: {namespace: 'a b'}",
            &["namespace 'a b'"],
        ),
        ("node: {exec: n, namespace: '1x'}", &["'1x'"]),
    ]);
}

#[test]
fn include_passes_args_and_appends_nodes() {
    let dir = TempDir::new("include");
    dir.write(
        "sub/logger.launch.yaml",
        r#"
launch:
- arg: {name: topic}
- arg: {name: level, default: info}
- let: {name: only_here, value: "x"}
- node:
    exec: logger
    name: "logger"
    args: "--topic $(var topic) --level $(var level) --dir $(dirname) --self $(filename)"
    param: [{from: "params.yaml"}]
- include: {file: "leaf.launch.yaml", if: "$(equals $(var level) debug)"}
"#,
    );
    dir.write(
        "sub/params.yaml",
        "/**:\n  ros__parameters:\n    depth: 10\n/other:\n  ros__parameters:\n    depth: 1\n",
    );
    dir.write("sub/leaf.launch.yaml", "launch:\n- node: {exec: leaf}\n");
    let main = dir.write(
        "main.launch.yaml",
        r#"
launch:
- node: {exec: first}
- include:
    file: "$(dirname)/sub/logger.launch.yaml"
    arg: [{name: topic, value: /spinwave/readout}]
- include:
    file: "sub/logger.launch.yaml"
    arg: [{name: topic, value: /t2}, {name: level, value: debug}]
- node: {exec: last, args: "$(var only_here)"}
"#,
    );
    let e = err_text(load_launch_file(&main, &[]));
    assert_mentions(&e, &["'only_here'", "undefined"], "main.launch.yaml");

    let main2 = dir.write(
        "main2.launch.yaml",
        &std::fs::read_to_string(&main)
            .unwrap()
            .replace("args: \"$(var only_here)\"", "args: \"$(filename)\""),
    );
    let plan = load_launch_file(&main2, &[]).unwrap();
    let execs: Vec<&str> = plan.nodes.iter().map(|n| n.exec.as_str()).collect();
    assert_eq!(execs, ["first", "logger", "logger", "leaf", "last"]);
    let sub = dir.0.join("sub");
    let sub_file = sub.join("logger.launch.yaml");
    assert_eq!(
        plan.nodes[1].args,
        strings(&[
            "--topic",
            "/spinwave/readout",
            "--level",
            "info",
            "--dir",
            &sub.display().to_string(),
            "--self",
            &sub_file.display().to_string(),
        ])
    );
    assert_eq!(plan.nodes[2].args[1], "/t2");
    assert_eq!(plan.nodes[2].args[3], "debug");
    assert_eq!(
        plan.nodes[1].params,
        vec![("depth".to_string(), ParamValue::Int(10))]
    );
    assert_eq!(plan.nodes[4].args, strings(&[&main2.display().to_string()]));

    // An override may name an arg declared only in an included file.
    let plan = load_launch_file(&main2, &pairs(&[("level", "warn")])).unwrap();
    assert_eq!(plan.nodes[1].args[3], "warn");

    for (name, text, needles) in [
        (
            "missing.launch.yaml",
            "launch:\n- include: {file: nope.yaml}\n",
            &["nope.yaml", "include"][..],
        ),
        (
            "cycle.launch.yaml",
            "launch:\n- include: {file: cycle.launch.yaml}\n",
            &["cycle.launch.yaml", "deeper than 32"],
        ),
        (
            "bad.launch.yaml",
            "launch:\n- include: {file: sub/params.yaml}\n",
            &["params.yaml", "launch:"],
        ),
    ] {
        let e = err_text(load_launch_file(&dir.write(name, text), &[]));
        assert_mentions(&e, needles, name);
    }
    let e = err_text(load_launch_file(&dir.0.join("absent.yaml"), &[]));
    assert_mentions(&e, &["absent.yaml"], "absent.yaml");
}

#[test]
fn conditions() {
    let text = r#"
launch:
- arg: {name: on, default: "true"}
- node: {exec: a, if: "$(var on)"}
- node: {exec: b, unless: "$(var on)"}
- node: {exec: c, if: true}
- node: {exec: d, if: "0"}
- node: {exec: e, unless: "0"}
- node: {exec: f, if: "$(not $(var on))"}
- node: {exec: g, if: "$(and $(var on) 1)"}
- node: {exec: h, if: "$(or false $(var on))"}
- node: {exec: i, if: "$(equals $(var on) True)"}
- node: {exec: j, if: "$(not-equals 1 1.0)"}
- node: {exec: k, if: "$(eval '$(var on) == true')"}
- node: {exec: l, if: "$(eval \"'$(var on)' == 'true' and 2 > 1\")"}
- node: {exec: m, if: "$(eval '0.5 >= 1e-3')"}
- node: {exec: n, if: "$(all 1 true TRUE)"}
- node: {exec: o, if: "$(any 0 false)"}
- group: {if: "False", children: [{node: {exec: p}}]}
"#;
    let run = |ov: &[(&str, &str)]| -> Vec<String> {
        parse_with(text, ov)
            .unwrap()
            .nodes
            .into_iter()
            .map(|n| n.exec)
            .collect()
    };
    assert_eq!(run(&[]), words("a c e g h i k l m n"));
    assert_eq!(run(&[("on", "0")]), words("b c e f m n"));
    assert_entity_errs(&[
        (
            "node: {exec: a, if: maybe}",
            &[".if", "'maybe'", "true, false, 1 or 0"],
        ),
        ("node: {exec: a, unless: '2'}", &[".unless", "'2'"]),
        (
            "node: {exec: a, if: 'true', unless: 'false'}",
            &["'if'", "'unless'", "one of them"],
        ),
        (
            "node: {exec: a, if: '$(not maybe)'}",
            &["$(not maybe)", "'maybe'", "boolean"],
        ),
    ]);
}

#[test]
fn substitutions() {
    let env = |k: &str| match k {
        "HOME" => Some("/home/op".to_string()),
        "SWRC_SHARE" => Some("/opt/swrc".to_string()),
        "RUN" => Some("r7".to_string()),
        _ => None,
    };
    let text = r#"
launch:
- let: {name: y, value: RUN}
- let: {name: missing, value: NOPE}
- set_env: {name: SCOPED, value: "from-set-env"}
- node:
    exec: n
    name: "$(anon worker)"
    args: >-
      $(env HOME) $(env NOPE fallback) $(env $(var y)) $(env $(var missing) 'two words')
      $(env SCOPED) $(dirname) $(find-pkg-share spinwave_bringup)/launch
      $(eval 42) $(eval "'abc'") pre$(var y)post
- node: {exec: m, name: "$(anon worker)", args: "$(anon other)"}
"#;
    let plan = parse_impl(text, None, Path::new("/base"), &[], &env).unwrap();
    let n = &plan.nodes[0];
    assert_eq!(
        n.args,
        words(
            "/home/op fallback r7 two words from-set-env /base /opt/swrc/launch 42 abc preRUNpost"
        )
    );
    let anon = n.name.clone().unwrap();
    assert!(anon.starts_with("worker_"), "{anon}");
    // The same anon name within one launch is the same name; another base differs.
    assert_eq!(plan.nodes[1].name.as_deref(), Some(anon.as_str()));
    assert!(plan.nodes[1].args[0].starts_with("other_"));
    assert_ne!(plan.nodes[1].args[0], anon);

    // find-pkg-share falls back to the current directory.
    let plan = parse("launch:\n- node: {exec: \"$(find-pkg-share x)/bin\"}\n").unwrap();
    let cwd = std::env::current_dir().unwrap();
    assert_eq!(plan.nodes[0].exec, format!("{}/bin", cwd.display()));

    let deep = "$(not ".repeat(100);
    let cases: &[(&str, &[&str])] = &[
        ("$(var nope)", &["$(var nope)", "'nope'", "undefined"]),
        ("$(env NOPE_UNSET_VAR)", &["NOPE_UNSET_VAR", "not set"]),
        ("$(filename)", &["$(filename)", "launch text"]),
        ("$(bogus a)", &["'bogus'", "var, env"]),
        ("$(var a b)", &["$(var a b)", "takes 1 argument"]),
        ("$(var x", &["$(var x", "unclosed"]),
        ("$( )", &["substitution name"]),
        ("$(var 'x)", &["unclosed ' quote"]),
        ("$(eval 1 + 2)", &["eval not supported: '1 + 2'"]),
        ("$(eval 'abc')", &["eval not supported: 'abc'"]),
        ("$(eval __import__('os'))", &["eval not supported"]),
        ("$(eval 'a' < 1)", &["eval not supported"]),
        ("$(eval not 5)", &["eval not supported"]),
        ("$(and true)", &["takes 2 argument"]),
        (&deep, &["deeper than 64"]),
    ];
    for (text, needles) in cases {
        let e = err_text(parse(&format!(
            "launch:\n- node: {{exec: n, args: \"{text}\"}}\n"
        )));
        assert_mentions(&e, needles, text);
        assert_mentions(&e, &["launch[0].node.args"], text);
    }
}

#[test]
fn parameter_values() {
    let dir = TempDir::new("params");
    dir.write(
            "dev.yaml",
            "/spinwave/device:\n  ros__parameters:\n    from_file: 1\n    solver: {tol: 1.0e-6}\n/**/other:\n  ros__parameters:\n    no: 1\n",
        );
    let text = format!(
        r#"
launch:
- arg: {{name: k, default: "7"}}
- node:
    exec: d
    name: device
    namespace: /spinwave
    param:
    - {{name: a, value: "$(var k)"}}
    - {{name: b, value: "$(var k)", type: str}}
    - {{name: c, value: 2, type: float}}
    - {{name: d, value: [1, 2]}}
    - {{name: e, value: [1, 2.5]}}
    - {{name: f, value: ["$(var k)", "8"]}}
    - {{name: g, value: ["$(var k)", x], type: list_of_str}}
    - {{name: h, value: "[true, false]"}}
    - {{name: i, value: 1e-10}}
    - {{name: j, value: "1e-10"}}
    - {{name: k, value: yes}}
    - {{name: l, value: 3, type: str}}
    - {{name: m, param: [{{name: n, param: [{{name: o, value: deep}}]}}]}}
    - {{from: "{}"}}
    - {{from: "dev.yaml"}}
"#,
        dir.0.join("dev.yaml").display()
    );
    let plan = parse_impl(&text, None, &dir.0, &[], &no_env).unwrap();
    let p = &plan.nodes[0].params;
    let get = |n: &str| {
        p.iter()
            .rev()
            .find(|(k, _)| k == n)
            .map(|(_, v)| v.clone())
            .unwrap()
    };
    assert_eq!(get("a"), ParamValue::Int(7));
    assert_eq!(get("b"), ParamValue::Str("7".into()));
    assert_eq!(get("c"), ParamValue::Double(2.0));
    assert_eq!(get("d"), ParamValue::IntArray(vec![1, 2]));
    assert_eq!(get("e"), ParamValue::DoubleArray(vec![1.0, 2.5]));
    assert_eq!(get("f"), ParamValue::IntArray(vec![7, 8]));
    assert_eq!(get("g"), ParamValue::StrArray(vec!["7".into(), "x".into()]));
    assert_eq!(get("h"), ParamValue::BoolArray(vec![true, false]));
    assert_eq!(get("i"), ParamValue::Double(1e-10));
    assert_eq!(get("j"), ParamValue::Double(1e-10));
    assert_eq!(get("k"), ParamValue::Bool(true));
    assert_eq!(get("l"), ParamValue::Str("3".into()));
    assert_eq!(get("m.n.o"), ParamValue::Str("deep".into()));
    assert_eq!(get("from_file"), ParamValue::Int(1));
    assert_eq!(get("solver.tol"), ParamValue::Double(1e-6));
    assert_eq!(p.iter().filter(|(k, _)| k == "from_file").count(), 2);
    assert!(p.iter().all(|(k, _)| k != "no"));
    // Every value survives the -p round trip.
    let (_, ros) = split_ros_args(&plan.nodes[0].argv()).unwrap();
    assert_eq!(&ros.params, p);

    let cases: &[(&str, &[&str])] = &[
        ("{name: x, value: [1, a]}", &["'x'", "one type"]),
        (
            "{name: x, value: \"[1, a]\"}",
            &["'x'", "[1, a]", "one type"],
        ),
        ("{name: x, value: {a: 1}}", &["'x'", "map"]),
        ("{name: x, value: [[1]]}", &["'x'", "nested"]),
        ("{name: x, value: []}", &["'x'", "empty list"]),
        ("{name: x, value: ~}", &["'x'", "null"]),
        (
            "{name: x, value: 1.5, type: int}",
            &["'x'", "1.5", "type 'int'"],
        ),
        (
            "{name: x, value: 1, type: complex}",
            &["'x'", "'complex'", "list_of_float"],
        ),
        (
            "{name: x, value: 1, type: list_of_int}",
            &["'x'", "needs a list"],
        ),
        (
            "{name: x, value: 1, colour: red}",
            &["'colour'", "name, value, type, param, from"],
        ),
        ("{name: x}", &["'x'", "exactly one of 'value'"]),
        ("{name: x, value: 1, param: []}", &["'x'", "exactly one of"]),
        ("{value: 1}", &["missing required key 'name'"]),
        ("{name: 'a b', value: 1}", &["'a b'", "allowed"]),
        ("{from: f.yaml, name: x}", &["'from'", "'name'"]),
        ("{name: s, param: [{from: f.yaml}]}", &["f.yaml", "nested"]),
    ];
    for (param, needles) in cases {
        let e = err_text(parse(&format!(
            "launch:\n- node: {{exec: n, name: d, param: [{param}]}}\n"
        )));
        assert_mentions(&e, needles, param);
    }
    assert_entity_errs(&[
        (
            "node: {exec: n, param: [{from: dev.yaml}]}",
            &["dev.yaml", "needs the node's 'name:'"],
        ),
        (
            "node: {exec: n, name: d, param: [{from: /nonexistent/p.yaml}]}",
            &["/nonexistent/p.yaml"],
        ),
        ("set_parameter: {name: x}", &["'value'", "set_parameter"]),
    ]);
}

#[test]
fn node_fields_and_ignored_attributes() {
    let text = r#"
launch:
- set_env: {name: A, value: "1"}
- node:
    exec: /usr/bin/tool
    args: ["one word", "$(env A)"]
    ros_args: "--log-level debug -p 'msg:=hello world'"
    env: [{name: B, value: "2"}, {name: A, value: "3"}]
    cwd: /tmp
    respawn: "true"
    respawn_delay: 2.0
    launch-prefix: "gdb -ex run --args"
    emulate_tty: true
    sigterm_timeout: "5"
    sigkill_timeout: 5
"#;
    let n = &parse(text).unwrap().nodes[0];
    assert_eq!(n.pkg, None);
    assert_eq!(n.exec, "/usr/bin/tool");
    assert_eq!(n.args, strings(&["one word", "1"]));
    assert_eq!(
        n.ros_args,
        strings(&["--log-level", "debug", "-p", "msg:=hello world"])
    );
    assert_eq!(n.env, pairs(&[("A", "1"), ("B", "2"), ("A", "3")]));
    assert_eq!(n.cwd.as_deref(), Some("/tmp"));
    assert_eq!(
        n.argv(),
        strings(&[
            "one word",
            "1",
            "--ros-args",
            "--log-level",
            "debug",
            "-p",
            "msg:=hello world"
        ])
    );
    let (rest, ros) = split_ros_args(&n.argv()).unwrap();
    assert_eq!(rest, strings(&["one word", "1"]));
    assert_eq!(
        ros.param("msg"),
        Some(&ParamValue::Str("hello world".into()))
    );
}

#[test]
fn shell_splitting() {
    assert_eq!(
        shell_split(r#"a  'b c' "d \"e\" \$f" g\ h '' x"y"z"#).unwrap(),
        strings(&["a", "b c", "d \"e\" $f", "g h", "", "xyz"])
    );
    assert_eq!(shell_split("  ").unwrap(), Vec::<String>::new());
    assert_entity_errs(&[
        (
            "node: {exec: n, args: \"a 'b\"}",
            &["'args'", "a 'b", "unclosed"],
        ),
        (
            "node: {exec: n, ros_args: 'x \"y'}",
            &["'ros_args'", "unclosed"],
        ),
    ]);
}

#[test]
fn shell_words_keep_hashes_and_name_what_is_left_open() {
    // `shlex.split` in ros2 launch has no comments: a word may start with '#'.
    assert_eq!(
        shell_split("--tag #1 'a#b' x#y #").unwrap(),
        words("--tag #1 a#b x#y #")
    );
    assert_eq!(shell_split("\"é ü\" 'ß'").unwrap(), strings(&["é ü", "ß"]));
    for (text, why) in [
        ("a \\", "trailing backslash"),
        ("a 'b", "unclosed ' quote"),
        ("'b\\", "unclosed ' quote"),
        ("'b\"", "unclosed ' quote"),
        ("a \"b", "unclosed \" quote"),
        ("\"b\\", "unclosed \" quote"),
        ("\"b'", "unclosed \" quote"),
        ("#'", "unclosed ' quote"),
    ] {
        assert_eq!(shell_split(text), Err(why.to_string()), "{text}");
    }
}

#[test]
fn schema_errors_name_what_is_wrong() {
    let documents: &[(&str, &[&str])] = &[
        ("nodes: []\n", &["launch:", "nodes"]),
        ("launch: []\nextra: 1\n", &["launch:", "extra"]),
        ("- node: {exec: a}\n", &["root must be a map"]),
        ("launch: {node: {exec: a}}\n", &["list of entities"]),
        ("launch: [\n", &["not valid YAML"]),
    ];
    for (text, needles) in documents {
        assert_err(text, needles);
    }
    assert_entity_errs(&[
        (
            "node: {exec: a}\n  log: {message: b}",
            &["exactly one key", "node, log"],
        ),
        ("just text", &["exactly one key", "just text"]),
        (
            "executable: {cmd: x}",
            &["'executable'", "arg, let, node, group"],
        ),
        (
            "node: {exec: a, colour: red}",
            &["'colour'", "pkg, exec", "if, unless"],
        ),
        ("node: {pkg: p}", &["launch[0].node", "'exec'"]),
        ("node: {exec: ''}", &["'exec'", "''"]),
        (
            "node: {exec: a, name: 'bad-name'}",
            &["'name'", "'bad-name'"],
        ),
        (
            "node: {exec: a, on_exit: restart}",
            &["on_exit", "'restart'", "shutdown"],
        ),
        ("node: {exec: a, remap: [{from: x}]}", &["remap[0]", "'to'"]),
        (
            "node: {exec: a, remap: [{from: x, to: '1y'}]}",
            &["'to'", "'1y'"],
        ),
        (
            "node: {exec: a, remap: {from: x, to: y}}",
            &["'remap'", "list of maps"],
        ),
        (
            "node: {exec: a, env: [{name: 'A=B', value: x}]}",
            &["'A=B'", "without '='"],
        ),
        ("node: {exec: [a]}", &["'exec'", "[a]", "string"]),
        ("node: 5", &["'node'", "must be a map", "5"]),
        (
            "group: {children: [{bogus: {}}]}",
            &["children[0]", "'bogus'"],
        ),
        ("group: {scoped: perhaps}", &["scoped", "'perhaps'"]),
        (
            "arg: {name: a, default: x, choice: [{val: x}]}",
            &["'val'", "value"],
        ),
        ("set_remap: {from: a}", &["set_remap", "'to'"]),
        (
            "include: {file: x.yaml, arg: [{name: a}]}",
            &["arg[0]", "'value'"],
        ),
        ("log: {msg: hi}", &["'msg'", "message"]),
    ]);
    // An empty launch list and a log entity are fine.
    assert!(parse("launch:\n").unwrap().nodes.is_empty());
    assert!(
        parse("launch:\n- log: {message: \"loading $(dirname)\"}\n")
            .unwrap()
            .nodes
            .is_empty()
    );
}
