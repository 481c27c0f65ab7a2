#!/usr/bin/env bash
# The ROS tests: ramm-hal's ROS 1 backend against Debian's real ROS 1 master and a fake HSR-B
# written with rospy (hal/tests/ros/fake_hsr.py).
#
#   1. Debian's ROS 1 packages when missing (needs root): ros-core (roscore, rosmsg, rostopic,
#      rosbag), python3-rospy and the message packages;
#   2. the message types' MD5 sums in hal/src/ros/msg.rs against `rosmsg md5`;
#   3. a roscore on a free port and the fake HSR on it, logs under target/ros/;
#   4. the unit tests of the ROS client, then the live tests (hal/tests/ros_live.rs, release,
#      one at a time), then `ramm deploy` end to end (hal/tests/ros/deploy_check.py), then the
#      dead-master test, which kills the master;
#   5. the closed loop: `ramm sim-ros` (the simulator behind a ROS façade) driven by `ramm deploy`
#      on a second master, its successes within 2 of 10 of the same episodes in-process, the
#      session recorded with rosbag;
#   6. the recorded session replayed through the controller (`ramm replay-bag`): every tick's
#      twist identical; another student must not replay it.
#
# Exit status: 0 all passed; 1 a check failed.
# Usage: scripts/ros-test.sh
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
OUT="$ROOT/target/ros"
mkdir -p "$OUT"
log() { printf 'ros-test: %s\n' "$*"; }
fail() { printf 'ros-test: FAILED: %s\n' "$*" >&2; exit 1; }

# --- 1. packages ---------------------------------------------------------------------------------
PKGS="ros-core python3-rospy python3-rostopic python3-rosbag python3-std-msgs python3-geometry-msgs
      python3-sensor-msgs python3-nav-msgs python3-trajectory-msgs"
missing=""
for p in $PKGS; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing="$missing $p"
done
if [ -n "$missing" ]; then
    [ "$(id -u)" = 0 ] || fail "missing Debian packages:$missing (run as root to install them)"
    log "installing$missing"
    apt-get update -qq >/dev/null
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $missing >/dev/null
fi

# Debian's rospy is for Debian's Python, whatever `python3` is first on PATH.
PY=/usr/bin/python3

# --- 2. MD5 sums ---------------------------------------------------------------------------------
n=0
while read -r ty md5; do
    got="$(rosmsg md5 "$ty")"
    [ "$got" = "$md5" ] || fail "$ty: msg.rs says $md5, rosmsg md5 says $got"
    n=$((n + 1))
done < <(awk -F'"' '/const TYPE: .* = "/ {t=$2} /const MD5: .* = "/ {print t, $2}' hal/src/ros/msg.rs)
[ "$n" -ge 10 ] || fail "found only $n message types in msg.rs"
log "$n message MD5 sums agree with rosmsg"
# The full definitions sent in connection headers (and stored in bags) are genpy's.
$PY - <<'EOF' || fail "a message definition in hal/src/ros/definitions differs from genpy's"
import os, sys, roslib.message
d = "hal/src/ros/definitions"
bad = [f for f in sorted(os.listdir(d))
       if open(os.path.join(d, f)).read() != roslib.message.get_message_class(f[:-4].replace("__", "/"))._full_text]
print("ros-test: %d message definitions agree with genpy" % (len(os.listdir(d)) - len(bad)))
sys.exit(1 if bad else 0)
EOF

# --- 3. master and fake robot --------------------------------------------------------------------
free_port() { $PY -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }
# Until the master at ROS_MASTER_URI answers.
wait_master() {
    for _ in $(seq 100); do
        $PY -c "import xmlrpc.client; xmlrpc.client.ServerProxy('$ROS_MASTER_URI').getPid('/t')" 2>/dev/null && return
        sleep 0.2
    done
}
PORT="$(free_port)"
export ROS_MASTER_URI="http://127.0.0.1:$PORT" ROS_IP=127.0.0.1 ROS_HOME="$OUT/home"
RECORD="$OUT/commands.jsonl"
: > "$RECORD"
PIDS=()
cleanup() { for p in "${PIDS[@]}"; do kill "$p" 2>/dev/null || true; done; }
trap cleanup EXIT
# roscore starts the master (rosmaster) and rosout; the dead-master test kills the master itself.
roscore -p "$PORT" > "$OUT/roscore.log" 2>&1 &
PIDS+=("$!")
wait_master
MASTER="$(pgrep -f "rosmaster --core -p $PORT" | head -n1)"
[ -n "$MASTER" ] || fail "roscore started no master: $(tail -5 "$OUT/roscore.log")"
PIDS+=("$MASTER")
$PY hal/tests/ros/fake_hsr.py "$RECORD" > "$OUT/fake_hsr.log" 2>&1 &
PIDS+=("$!")
for _ in $(seq 100); do grep -q 'fake_hsr: ready' "$OUT/fake_hsr.log" && break; sleep 0.1; done
grep -q 'fake_hsr: ready' "$OUT/fake_hsr.log" || fail "the fake HSR did not start: $(tail -5 "$OUT/fake_hsr.log")"
log "master on $ROS_MASTER_URI (pid $MASTER), fake HSR up"

# --- 4. tests ------------------------------------------------------------------------------------
cargo test -p ramm-hal --features ros --locked --lib ros
# Negative control: without the master's address the live tests must fail, not pass.
if cargo test --release -p ramm-hal --features ros --locked --test ros_live -- --ignored \
    --exact the_runstop_button_stops_the_base >/dev/null 2>&1; then
    fail "a live test passed without RAMM_ROS_MASTER"
fi
export RAMM_ROS_MASTER="$ROS_MASTER_URI" RAMM_ROS_RECORD="$RECORD"
cargo test --release -p ramm-hal --features ros --locked --test ros_live -- --ignored \
    --test-threads=1 --nocapture --skip a_dead_master
# `ramm deploy` end to end: refusal, head, goal, refusals, SIGTERM.
cargo build --release -p ramm --locked --bin ramm
$PY hal/tests/ros/deploy_check.py "$ROOT/target/release/ramm" "$RECORD"
RAMM_ROSCORE_PID="$MASTER" cargo test --release -p ramm-hal --features ros --locked \
    --test ros_live -- --ignored --nocapture --exact a_dead_master_stops_the_base_and_latches

# --- 5. closed loop: the simulator behind a ROS façade, ramm deploy driving it -------------------
# A second master (the first is dead), the simulated HSR-B (`ramm sim-ros`) with the Xtion camera
# model playing 10 episodes of seed 1000 in real time, and `ramm deploy` with the student trained
# for the Xtion; sim-ros plays the same episodes in-process first and fails when the successes
# over ROS differ by more than 2.
PORT2="$(free_port)"
export ROS_MASTER_URI="http://127.0.0.1:$PORT2"
rosmaster --core -p "$PORT2" > "$OUT/rosmaster2.log" 2>&1 &
PIDS+=("$!")
wait_master
# The session is recorded (rosbag, from before deploy starts) and replayed offline below.
T=/hsrb/head_rgbd_sensor/depth_registered
rm -f "$OUT/session.bag" "$OUT/session.bag.active"
rosbag record -O "$OUT/session.bag" /ramm/tick /hsrb/joint_states /hsrb/odom /hsrb/command_velocity \
    "$T/image" "$T/camera_info" > "$OUT/rosbag.log" 2>&1 &
BAG=$!
PIDS+=("$BAG")
# Until the recorder has registered its subscriptions (the publishers then wait for it).
for _ in $(seq 100); do
    $PY -c "
import sys, xmlrpc.client
subs = dict(xmlrpc.client.ServerProxy('$ROS_MASTER_URI').getSystemState('/t')[2][1])
sys.exit(0 if '/ramm/tick' in subs and '/hsrb/joint_states' in subs else 1)" 2>/dev/null && break
    sleep 0.1
done
XTION=weights/blobs/nav-student-cpu-xtion.rmw
target/release/ramm sim-ros --episodes 10 --seed 1000 --camera xtion --policy "$XTION" \
    --margin 2 > "$OUT/sim-ros.log" 2>&1 &
SIM=$!
PIDS+=("$SIM")
# The student trained for the Xtion, on the simulated Xtion: accepted without --allow-other-camera.
target/release/ramm deploy --no-realtime --depth-range 0,10 --weights "$XTION" > "$OUT/deploy-sim.log" 2>&1 &
DEPLOY=$!
PIDS+=("$DEPLOY")
rc=0
wait "$SIM" || rc=$?
kill -TERM "$DEPLOY" 2>/dev/null || true
wait "$DEPLOY" || true
cat "$OUT/sim-ros.log"
[ "$rc" = 0 ] || fail "closed loop over ROS: $(tail -3 "$OUT/sim-ros.log")"
kill -INT "$BAG"
wait "$BAG" || true
# The recorder renames session.bag.active once it has written its index.
for _ in $(seq 100); do [ -f "$OUT/session.bag" ] && [ ! -f "$OUT/session.bag.active" ] && break; sleep 0.1; done

# --- 6. the recorded session replayed through the controller: identical twists, tick by tick ------
target/release/ramm replay-bag --bag "$OUT/session.bag" --depth-range 0,10 --weights "$XTION" \
    || fail "the replay of the recorded session differs"
# Negative control: another student must not replay the session.
if target/release/ramm replay-bag --bag "$OUT/session.bag" --depth-range 0,10 \
    --weights weights/blobs/nav-student-cpu.rmw > "$OUT/replay-other.log" 2>&1; then
    fail "the session replayed identically with another student"
fi
log "all passed"
