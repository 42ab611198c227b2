#!/usr/bin/env bash
# The test command: installs what the tests need into the project and runs the whole suite,
# `cargo test --release --workspace` (the release profile reuses `cargo build --release`),
# inside a private network namespace when it can make one. Arguments go to cargo test:
# `scripts/test.sh --test ros_pipeline`.
#
# 1. Debian packages without a pip equivalent (python3-rosidl, python3-catkin-pkg), and
#    python3-venv and iproute2, with apt, when one is missing and root or passwordless sudo
#    allows it.
# 2. The Python peers of tests/requirements.txt into a virtual environment under the
#    target directory (test-venv, with the system's packages visible for rosidl); pip runs
#    only when the file changed. SWRC_PYTHON names its interpreter for the tests.
# 3. The crates, before the namespace, which has no network.
# 4. As root: a network namespace with multicast on loopback, so that no DDS packet can
#    leave this machine; the tests run in it.
#
# A step that cannot be done is reported with the tests it leaves ignored, and the run goes
# on. Only when every step was done is SWRC_TEST_REQUIRE_PEERS=1 set, making a missing peer
# a failure. The output is kept in the target directory (test-output.log); the last line is
# the total over every test binary: `N passed, F failed, I ignored`.
set -euo pipefail
cd "$(dirname "$0")/.."

target="${CARGO_TARGET_DIR:-target}"
mkdir -p "$target"
target="$(cd "$target" && pwd)"
venv="$target/test-venv"
log="$target/test-output.log"
complete=1
say() { echo "scripts/test.sh: $*" >&2; }

if [ "$(id -u)" = 0 ]; then
    root=yes
    as_root() { "$@"; }
elif command -v sudo >/dev/null && sudo -n true 2>/dev/null; then
    root=sudo
    as_root() { sudo -n "$@"; }
else
    root=no
fi

# Debian installs rosidl for its own interpreter; the virtual environment is made from it
# so that the system's packages it sees include rosidl.
base_python=/usr/bin/python3
[ -x "$base_python" ] || base_python="$(command -v python3 || echo python3)"

# 1. Debian packages, only those missing.
missing=()
"$base_python" -c 'import rosidl_adapter.parser, catkin_pkg.package' 2>/dev/null ||
    missing+=(python3-rosidl python3-catkin-pkg)
"$base_python" -c 'import ensurepip, venv' 2>/dev/null || missing+=(python3-venv)
command -v ip >/dev/null || missing+=(iproute2)
if [ ${#missing[@]} -gt 0 ]; then
    if [ "$root" != no ] && command -v apt-get >/dev/null &&
        as_root env DEBIAN_FRONTEND=noninteractive apt-get update -qq &&
        as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null; then
        say "installed ${missing[*]} (apt)"
    else
        say "cannot install ${missing[*]} with apt (needs root or passwordless sudo, and apt-get):" \
            "msgs_package's rosidl check, or the tests with Python peers or namespaces, will be ignored"
        complete=0
    fi
fi

# 2. The Python peers, in the project's virtual environment.
stamp="$venv/swrc-requirements.txt"
want="$("$base_python" -V 2>&1 || true) $base_python
$(cat tests/requirements.txt)"
if [ -x "$venv/bin/python" ] && [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
    say "Python peers up to date in $venv"
elif "$base_python" -m venv --clear --system-site-packages "$venv" &&
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check \
        -r tests/requirements.txt; then
    printf '%s' "$want" >"$stamp"
    say "installed tests/requirements.txt into $venv"
else
    say "cannot install tests/requirements.txt into $venv (no network, or no python3-venv):" \
        "the tests with Python peers (cyclonedds, mcap, numpy) will be ignored"
    rm -f "$stamp"
    complete=0
fi
if [ -x "$venv/bin/python" ]; then
    export SWRC_PYTHON="$venv/bin/python"
fi

# 3. Everything from the registries, while there is a network (cargo test reports what is
# missing when this fails).
cargo fetch --locked || say "cargo fetch failed: the build needs the crates of Cargo.lock"

# 4. A private network namespace for the DDS tests.
ns=""
if [ "$root" = yes ] && command -v ip >/dev/null; then
    ns="swrc-test-$$"
    if ip netns add "$ns" 2>/dev/null; then
        trap 'ip netns del "$ns" 2>/dev/null || true' EXIT
        trap 'exit 130' INT TERM
        ip -n "$ns" link set lo up
        ip -n "$ns" link set lo multicast on
        ip -n "$ns" route add 224.0.0.0/4 dev lo
    else
        ns=""
    fi
fi
if [ -z "$ns" ]; then
    say "no private network namespace (needs root and \`ip netns\`):" \
        "the DDS tests (ros_*, limits' node test) will be ignored"
    complete=0
elif [ ! -e /dev/net/tun ]; then
    say "no /dev/net/tun: ros_netns's impaired-link test will be ignored"
    complete=0
fi

if [ "$complete" = 1 ]; then
    export SWRC_TEST_REQUIRE_PEERS=1
fi

cmd=(cargo test --release --workspace --locked --no-fail-fast)
if [ -n "$ns" ]; then
    cmd=(ip netns exec "$ns" "${cmd[@]}" --offline)
fi
set +e
"${cmd[@]}" "$@" 2>&1 | tee "$log"
status=${PIPESTATUS[0]}
set -e

# The sum of every harness summary (`test result: ok. 3 passed; 0 failed; 1 ignored; ...`).
read -r passed failed ignored < <(
    sed 's/\x1b\[[0-9;]*m//g' "$log" | awk '
        /^test result: / {
            for (i = 2; i <= NF; i++) {
                if ($i ~ /^passed;/) p += $(i - 1)
                if ($i ~ /^failed;/) f += $(i - 1)
                if ($i ~ /^ignored;/) g += $(i - 1)
            }
        }
        END { print p + 0, f + 0, g + 0 }'
)
if [ "$status" != 0 ]; then
    say "cargo test exited with status $status (output in $log)"
fi
echo "$passed passed, $failed failed, $ignored ignored"
[ "$status" = 0 ] && [ "$failed" = 0 ]
