"""Validates the spinwave_msgs interface package in msgs/ without a ROS installation.

Checks every msgs/msg/*.msg with rosidl's own parser, package.xml with catkin_pkg and
CMakeLists.txt's rosidl_generate_interfaces list, then prints on stdout, as JSON,
{"package": name, "messages": {Type: [{"name": field, "type": rosidl type}, ...]}}.
Exits 1 with the problems on stderr when a check fails, 2 when a dependency is missing.

Needs Debian's python3-rosidl and python3-catkin-pkg (run it with /usr/bin/python3).
"""
import argparse
import glob
import json
import os
import re
import sys

sys.dont_write_bytecode = True

SYSTEM_PYTHON = "/usr/bin/python3"
try:
    from rosidl_adapter.parser import parse_message_file
except ImportError as e:
    # Debian's python3-rosidl lives in the system interpreter's dist-packages.
    if os.path.realpath(sys.executable) != os.path.realpath(SYSTEM_PYTHON) and os.path.exists(SYSTEM_PYTHON):
        os.execv(SYSTEM_PYTHON, [SYSTEM_PYTHON] + sys.argv)
    sys.stderr.write(f"validate_msgs: cannot import rosidl_adapter ({e}); "
                     "install it with `apt-get install -y python3-rosidl` and run /usr/bin/python3\n")
    sys.exit(2)
try:
    from catkin_pkg.package import parse_package
except ImportError as e:
    sys.stderr.write(f"validate_msgs: cannot import catkin_pkg ({e}); "
                     "install it with `apt-get install -y python3-catkin-pkg` and run /usr/bin/python3\n")
    sys.exit(2)

# Packages a field type may come from besides this one, and the dependency each needs.
KNOWN_DEPENDENCIES = {"std_msgs", "builtin_interfaces"}


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    default_root = os.path.normpath(os.path.join(here, "..", "..", "msgs"))
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("msgs_dir", nargs="?", default=default_root, help="the interface package folder")
    args = ap.parse_args()
    root = args.msgs_dir
    problems = []

    # package.xml
    pkg = parse_package(os.path.join(root, "package.xml"))
    pkg.validate()
    name = pkg.name
    if pkg.package_format != 3:
        problems.append(f"package.xml: format {pkg.package_format}, expected 3")
    groups = [g.name for g in pkg.member_of_groups]
    if "rosidl_interface_packages" not in groups:
        problems.append("package.xml: not a member_of_group rosidl_interface_packages")
    buildtool = {d.name for d in pkg.buildtool_depends}
    for need in ("ament_cmake", "rosidl_default_generators"):
        if need not in buildtool:
            problems.append(f"package.xml: missing <buildtool_depend>{need}</buildtool_depend>")
    if "rosidl_default_runtime" not in {d.name for d in pkg.exec_depends}:
        problems.append("package.xml: missing <exec_depend>rosidl_default_runtime</exec_depend>")
    build_types = [e.content for e in pkg.exports if e.tagname == "build_type"]
    if build_types != ["ament_cmake"]:
        problems.append(f"package.xml: export build_type {build_types}, expected ['ament_cmake']")
    build_deps = {d.name for d in pkg.build_depends}
    exec_deps = {d.name for d in pkg.exec_depends}

    # msg files
    files = sorted(glob.glob(os.path.join(root, "msg", "*.msg")))
    if not files:
        problems.append(f"no .msg files under {root}/msg")
    messages = {}
    used_packages = set()
    for path in files:
        try:
            spec = parse_message_file(name, path)
        except Exception as e:  # rosidl raises NameError, ValueError, InvalidSpecification...
            problems.append(f"{path}: {type(e).__name__}: {e}")
            continue
        if spec.msg_name != os.path.splitext(os.path.basename(path))[0]:
            problems.append(f"{path}: message name {spec.msg_name} differs from the file name")
        fields = []
        for f in spec.fields:
            fields.append({"name": f.name, "type": str(f.type)})
            if not f.type.is_primitive_type():
                used_packages.add(f.type.pkg_name)
        if spec.constants:
            for c in spec.constants:
                fields.append({"name": c.name, "type": f"constant {c.type}", "value": repr(c.value)})
        messages[spec.msg_name] = fields
    for dep in sorted(used_packages - {name}):
        if dep not in KNOWN_DEPENDENCIES:
            problems.append(f"field type from unexpected package {dep}")
        if dep not in build_deps or dep not in exec_deps:
            problems.append(f"package.xml: uses {dep} but does not <depend> on it")

    # CMakeLists.txt
    cmake = open(os.path.join(root, "CMakeLists.txt"), encoding="utf-8").read()
    m = re.search(r"^\s*project\(\s*([A-Za-z0-9_]+)", cmake, flags=re.MULTILINE)
    if not m or m.group(1) != name:
        problems.append(f"CMakeLists.txt: project() is {m.group(1) if m else None}, expected {name}")
    m = re.search(r"rosidl_generate_interfaces\(\s*\$\{PROJECT_NAME\}(.*?)\)", cmake, flags=re.DOTALL)
    if not m:
        problems.append("CMakeLists.txt: no rosidl_generate_interfaces(${PROJECT_NAME} ...)")
    else:
        body = m.group(1)
        listed = re.findall(r'"(msg/[^"]+\.msg)"', body)
        on_disk = ["msg/" + os.path.basename(p) for p in files]
        for f in on_disk:
            if f not in listed:
                problems.append(f"CMakeLists.txt: {f} is not in rosidl_generate_interfaces")
        for f in listed:
            if f not in on_disk:
                problems.append(f"CMakeLists.txt: lists {f}, which does not exist")
        if len(set(listed)) != len(listed):
            problems.append("CMakeLists.txt: a msg file is listed twice")
        dm = re.search(r"DEPENDENCIES\s+([A-Za-z0-9_ \t\n]+)", body)
        cmake_deps = set(dm.group(1).split()) if dm else set()
        for dep in sorted(used_packages - {name}):
            if dep not in cmake_deps:
                problems.append(f"CMakeLists.txt: DEPENDENCIES lacks {dep}")
            if not re.search(r"find_package\(\s*" + dep + r"\s+REQUIRED", cmake):
                problems.append(f"CMakeLists.txt: no find_package({dep} REQUIRED)")
    if "ament_package()" not in cmake:
        problems.append("CMakeLists.txt: no ament_package()")

    if problems:
        for p in problems:
            sys.stderr.write(f"validate_msgs: {p}\n")
        sys.exit(1)
    json.dump({"package": name, "messages": messages}, sys.stdout, indent=1)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
