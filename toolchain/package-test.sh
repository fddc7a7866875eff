#!/usr/bin/env bash
# The sensor package round trip, on this (amd64) machine, loopback only:
# builds seamtrack-sensor_<version>_amd64.deb with CPack, checks what it holds,
# installs it with dpkg, starts the daemon from it the way its systemd unit
# does (systemctl where systemd runs, else the unit's own ExecStart as its
# User), triggers it once with the packaged `seamtrack probe`, stops it,
# purges the package and checks that nothing of it is left.
#
#   toolchain/package-test.sh               build, package, round trip
#   SEAMTRACK_JOBS=N toolchain/...          build jobs (default 2)
#   SEAMTRACK_KEEP_INSTALLED=1 toolchain/... leave the package installed
#
# Needs root (dpkg); re-runs itself through sudo. Build directory:
# build/deploy (native, sensor-only). Exits non-zero on any failure.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "$(id -u)" -ne 0 ]; then
  exec sudo SEAMTRACK_JOBS="${SEAMTRACK_JOBS:-2}" "$0" "$@"
fi
jobs=${SEAMTRACK_JOBS:-2}
dir=build/deploy
pkg=seamtrack-sensor
work=$(mktemp -d /tmp/seamtrack-package-test.XXXXXX)
chmod 0755 "$work"
daemon_pid=""

fail() { echo "package-test: FAIL: $*" >&2; exit 1; }
now() { date +%s; }
cleanup() {
  if [ -n "$daemon_pid" ] && kill -0 "$daemon_pid" 2>/dev/null; then
    kill -TERM "$daemon_pid" 2>/dev/null || true
    sleep 1
    kill -KILL "$daemon_pid" 2>/dev/null || true
  fi
  if [ "${SEAMTRACK_KEEP_INSTALLED:-0}" != 1 ] && dpkg-query -W "$pkg" >/dev/null 2>&1; then
    dpkg --purge "$pkg" >/dev/null 2>&1 || true
  fi
  rm -rf "$work"
}
trap cleanup EXIT

start=$(now)
echo "== deps"
toolchain/install-deps.sh

echo "== build ($dir)"
cmake --preset default -B "$dir" --log-level=WARNING \
  -DSEAMTRACK_SENSOR_ONLY=ON -DSEAMTRACK_BUILD_BENCH=OFF -DCMAKE_SKIP_INSTALL_ALL_DEPENDENCY=ON
cmake --build "$dir" -j "$jobs" --target seamtrack seamtrackd
t_build=$(now)

echo "== package"
rm -f "$dir"/packages/*.deb
(cd "$dir" && cpack -G DEB >/dev/null)
deb=$(ls "$dir"/packages/${pkg}_*_amd64.deb 2>/dev/null | head -n1)
[ -n "$deb" ] || fail "cpack made no ${pkg}_*_amd64.deb in $dir/packages"
echo "   $deb ($(du -h "$deb" | cut -f1))"
dpkg-deb --contents "$deb" | awk '{print $NF}' | sed 's|^\./|/|' >"$work/contents"
for path in /usr/bin/seamtrackd /usr/bin/seamtrack /etc/seamtrack/seamtrackd.yaml \
            /usr/share/seamtrack/sensor.yaml /usr/share/seamtrack/examples/seamtrackd.yaml \
            /usr/share/doc/seamtrack-sensor/README.md /usr/share/doc/seamtrack-sensor/PROTOCOL.md \
            /usr/lib/x86_64-linux-gnu/wireshark/plugins/seamtrack.lua \
            /lib/systemd/system/seamtrackd.service; do
  grep -qx "$path" "$work/contents" || fail "the package does not hold $path"
done
unit=/lib/systemd/system/seamtrackd.service
etc_files=$(grep '^/etc/seamtrack/.' "$work/contents" | grep -vx /etc/seamtrack/seamtrackd.yaml | tr '\n' ' ' || true)
[ -z "$etc_files" ] || fail "the package puts more than its conffile in /etc/seamtrack: $etc_files"
[ "$(dpkg-deb -f "$deb" Architecture)" = amd64 ] || fail "Architecture is not amd64"
dpkg-deb --ctrl-tarfile "$deb" | tar -xO ./conffiles 2>/dev/null | grep -qx /etc/seamtrack/seamtrackd.yaml ||
  fail "/etc/seamtrack/seamtrackd.yaml is not a conffile"
# The fixed Depends used for arm64 (no dpkg-shlibdeps there) must cover what
# dpkg-shlibdeps found for amd64.
shlib_depends=$(dpkg-deb -f "$deb" Depends | tr ',' '\n' | sed 's/(.*//; s/ //g' | grep -v '^$' | sort -u)
fixed_depends=$(cat "$dir/deb/bookworm-depends" |
  tr ',' '\n' | sed 's/(.*//; s/ //g' | grep -v '^$' | sort -u)
missing=$(comm -23 <(echo "$shlib_depends") <(printf '%s\npasswd\n' "$fixed_depends" | sort -u) | tr '\n' ' ')
[ -z "$missing" ] || fail "SEAMTRACK_DEB_BOOKWORM_DEPENDS (the arm64 Depends) lacks: $missing"
echo "   Depends: $(dpkg-deb -f "$deb" Depends)"

echo "== install"
if dpkg-query -W "$pkg" >/dev/null 2>&1; then
  echo "   (purging a $pkg left from before)"
  dpkg --purge "$pkg" >/dev/null
fi
dpkg -i "$deb" >/dev/null || fail "dpkg -i $deb"
getent passwd seamtrack >/dev/null || fail "postinst made no user 'seamtrack'"
for path in /usr/bin/seamtrackd /usr/bin/seamtrack; do [ -x "$path" ] || fail "$path not installed"; done
/usr/bin/seamtrack sensor check /usr/share/seamtrack/sensor.yaml >/dev/null ||
  fail "the packaged sensor model does not pass 'seamtrack sensor check'"
if command -v tshark >/dev/null; then
  tshark -G plugins 2>/dev/null | grep -q "/wireshark/plugins/seamtrack.lua" ||
    fail "tshark does not load the packaged dissector (tshark -G plugins)"
fi
if [ -d /run/systemd/system ] && systemctl --quiet is-active seamtrackd.service; then
  fail "installing started the daemon (it must wait for the integrator)"
fi
pgrep -x seamtrackd >/dev/null && fail "installing started a seamtrackd"
/usr/bin/seamtrackd --config /etc/seamtrack/seamtrackd.yaml --check ||
  fail "the packaged default config does not pass 'seamtrackd --check'"
t_install=$(now)

echo "== start the daemon from the package"
# The test's config: the packaged default, on loopback, port 0 (the daemon
# prints the port it got).
cfg="$work/seamtrackd.yaml"
sed -e 's/^\(  bind_address:\).*/\1 127.0.0.1/' -e 's/^\(  port:\).*/\1 0/' \
    -e 's/^\(  interface:\).*/\1 ""/' /etc/seamtrack/seamtrackd.yaml >"$cfg"
grep -q '^  bind_address: 127.0.0.1$' "$cfg" && grep -q '^  port: 0$' "$cfg" ||
  fail "could not put the default config on loopback (network.bind_address / network.port not found)"
chmod 0644 "$cfg"
log="$work/seamtrackd.log"
if [ -d /run/systemd/system ]; then
  # systemd runs here: the unit itself, with the loopback config in place of
  # the default one (purged with the package). Not exercised in a container.
  cp "$cfg" /etc/seamtrack/seamtrackd.yaml
  since=$(date '+%Y-%m-%d %H:%M:%S')
  systemctl start seamtrackd.service || fail "systemctl start seamtrackd"
  daemon_pid=$(systemctl show -p MainPID --value seamtrackd.service)
  read_log() { journalctl -u seamtrackd.service --since "$since" -o cat >"$log" 2>/dev/null || true; }
else
  exec_start=$(sed -n 's/^ExecStart=[-@:+!]*//p' "$unit" | tail -n1)
  run_user=$(sed -n 's/^User=//p' "$unit" | tail -n1)
  if [ -z "$run_user" ] && grep -qE '^DynamicUser=(yes|true|1)' "$unit"; then
    run_user=seamtrack   # an unprivileged system user, as systemd's dynamic one
  fi
  [ -n "$exec_start" ] || fail "$unit has no ExecStart"
  # No systemd (a container): the unit's own command line, as its User, with
  # the loopback config in place of the default one.
  cmdline=${exec_start//\/etc\/seamtrack\/seamtrackd.yaml/$cfg}
  [ "$cmdline" != "$exec_start" ] || fail "$unit's ExecStart does not use /etc/seamtrack/seamtrackd.yaml"
  echo "   as ${run_user:-root}: $cmdline"
  if [ -n "$run_user" ]; then
    # shellcheck disable=SC2086
    setpriv --reuid="$run_user" --regid="$run_user" --init-groups $cmdline >"$log" 2>&1 &
  else
    # shellcheck disable=SC2086
    $cmdline >"$log" 2>&1 &
  fi
  daemon_pid=$!
  read_log() { :; }
fi
addr=""
for _ in $(seq 1 200); do   # up to 20 s
  read_log
  addr=$(sed -n 's/^seamtrackd: listening on \([0-9.]*:[0-9]*\).*/\1/p' "$log" | head -n1)
  [ -n "$addr" ] && break
  kill -0 "$daemon_pid" 2>/dev/null || { cat "$log" >&2; fail "seamtrackd exited at start"; }
  sleep 0.1
done
[ -n "$addr" ] || { cat "$log" >&2; fail "seamtrackd did not say where it listens within 20 s"; }
echo "   listening on $addr"
t_start=$(now)

echo "== trigger once: seamtrack probe"
probe_rc=0
/usr/bin/seamtrack probe "$addr" --rate 10 --count 1 --drain 2 >"$work/probe.out" 2>&1 || probe_rc=$?
sed 's/^/   | /' "$work/probe.out"
[ "$probe_rc" = 0 ] || { read_log; cat "$log" >&2; fail "seamtrack probe $addr exited with $probe_rc"; }

echo "== stop"
rc=0
if [ -d /run/systemd/system ]; then
  systemctl stop seamtrackd.service
  rc=$(systemctl show -p ExecMainStatus --value seamtrackd.service)
  read_log
else
  kill -TERM "$daemon_pid"
  wait "$daemon_pid" || rc=$?
fi
daemon_pid=""
[ "$rc" = 0 ] || { cat "$log" >&2; fail "seamtrackd exited with $rc on SIGTERM"; }
grep -q 'SIGTERM, stopping' "$log" || { cat "$log" >&2; fail "seamtrackd did not stop on SIGTERM cleanly"; }
tail -n 5 "$log" | sed 's/^/   | /'

if [ "${SEAMTRACK_KEEP_INSTALLED:-0}" = 1 ]; then
  echo "== remove: skipped (SEAMTRACK_KEEP_INSTALLED=1; dpkg --purge $pkg removes it)"
else
  echo "== remove"
  dpkg --purge "$pkg" >/dev/null || fail "dpkg --purge $pkg"
  for path in /usr/bin/seamtrackd /usr/bin/seamtrack "$unit" /etc/seamtrack /usr/share/seamtrack /usr/share/doc/seamtrack-sensor \
              /usr/lib/x86_64-linux-gnu/wireshark/plugins/seamtrack.lua; do
    [ ! -e "$path" ] || fail "$path is still there after purge"
  done
fi
t_end=$(now)
echo "package-test: OK ($deb: built in $((t_build - start)) s, packaged and installed in" \
  "$((t_install - t_build)) s, daemon up in $((t_start - t_install)) s, whole round trip $((t_end - start)) s)"
