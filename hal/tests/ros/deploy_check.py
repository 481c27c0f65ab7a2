#!/usr/bin/env python3
"""`ramm deploy` end to end against the fake HSR (fake_hsr.py) on a real ROS master.

Run by scripts/ros-test.sh with the master and the fake robot up:

  1. the default start is refused: the shipped student was trained for a wider camera than the
     fake Xtion (the error names both cameras);
     the student trained for the Xtion (weights/blobs/nav-student-cpu-xtion.rmw) starts as it is;
  2. with --allow-other-camera --min-coverage 0.2 the shipped student starts (reprojected), commands the head to tilt -30 degrees, and stands still
     until a goal arrives;
  3. a goal in `odom` on /ramm/goal: the base drives (twists at the robot) and /ramm/status says
     mode=policy;
  4. a beta outside the manifest's range and a goal in an unknown frame are refused and counted
     (status), and the robot keeps driving;
  5. SIGTERM: the process exits 0 and the last twist the robot received is zero, within 0.2 s;
     nothing moving arrives after it.

Usage: deploy_check.py RAMM_BINARY RECORD.jsonl
Exit status 0 when every check passed.
"""
import json
import os
import signal
import subprocess
import sys
import time

import rospy
from geometry_msgs.msg import PointStamped
from std_msgs.msg import Float64, String

BIN, RECORD = sys.argv[1], sys.argv[2]
status = {}


def fail(msg):
    print(f"deploy-check: FAILED: {msg}", flush=True)
    sys.exit(1)


def on_status(m):
    status.clear()
    status.update(kv.split("=", 1) for kv in m.data.split())


def records(since, topic):
    out = []
    with open(RECORD) as f:
        for line in f:
            r = json.loads(line)
            if r["t"] >= since and r["topic"] == topic:
                out.append(r)
    return out


def wait_for(cond, secs, what):
    t = time.time()
    while time.time() - t < secs:
        if cond():
            return
        time.sleep(0.05)
    fail(f"{what} (status: {status})")


def main():
    rospy.init_node("deploy_check", disable_signals=True)
    rospy.Subscriber("/ramm/status", String, on_status)
    goal = rospy.Publisher("/ramm/goal", PointStamped, queue_size=1, latch=True)
    beta = rospy.Publisher("/ramm/beta", Float64, queue_size=1, latch=True)
    fault = rospy.Publisher("/fake_hsr/fault", String, queue_size=1, latch=True)
    time.sleep(0.5)
    fault.publish(String("reset"))

    # 1. refused by default
    r = subprocess.run([BIN, "deploy", "--no-realtime", "--name", "ramm_deploy_refused"],
                       capture_output=True, text=True, timeout=60)
    if r.returncode == 0 or "not the one the student was trained with" not in r.stderr:
        fail(f"the default start was not refused for the camera: rc {r.returncode}, {r.stderr[-400:]}")
    why = next(l for l in r.stderr.splitlines() if "trained with" in l)
    print("deploy-check: refused by default:", why.strip(), flush=True)

    # 1b. the student trained for the Xtion starts on the (fake) Xtion without an override
    r = subprocess.run([BIN, "deploy", "--no-realtime", "--name", "ramm_deploy_xtion", "--ticks", "30",
                        "--weights", "weights/blobs/nav-student-cpu-xtion.rmw"],
                       capture_output=True, text=True, timeout=60)
    if r.returncode != 0 or "stopped (MaxTicks) after 30 ticks" not in r.stderr:
        fail(f"the Xtion student did not start on the Xtion: rc {r.returncode}, {r.stderr[-400:]}")
    print("deploy-check: the Xtion student starts on the Xtion without --allow-other-camera", flush=True)

    # 2. started with a lower coverage bound
    t0 = time.time()
    p = subprocess.Popen([BIN, "deploy", "--no-realtime", "--allow-other-camera", "--min-coverage", "0.2"],
                         stderr=subprocess.PIPE, text=True)
    try:
        drive(p, goal, beta, t0)
    finally:
        if p.poll() is None:
            p.kill()


def drive(p, goal, beta, t0):
    wait_for(lambda: status.get("mode") == "no-goal", 30, "deploy did not come up waiting for a goal")
    head = records(t0, "head")
    if not head or abs(head[-1]["q"][1] + 0.5236) > 1e-3:
        fail(f"the head was not commanded to tilt -30 degrees: {head[-1:]}")
    if any(any(v != 0 for v in r["v"]) for r in records(t0, "twist")):
        fail("the base moved without a goal")

    # 3. a goal: it drives
    g = PointStamped()
    g.header.frame_id = "odom"
    g.point.x, g.point.y, g.point.z = 1.5, 0.5, 0.7
    t1 = time.time()
    goal.publish(g)
    wait_for(lambda: status.get("mode") == "policy", 5, "the student did not take over")
    time.sleep(1.0)
    moving = [r for r in records(t1, "twist") if any(v != 0 for v in r["v"])]
    if len(moving) < 10:
        fail(f"only {len(moving)} moving twists reached the robot")
    print(f"deploy-check: driving, {len(moving)} moving twists in 1 s; status {status.get('goal')}", flush=True)

    # 4. refusals
    beta.publish(Float64(5.0))
    bad = PointStamped()
    bad.header.frame_id = "map"
    goal.publish(bad)
    wait_for(lambda: status.get("beta_refused") == "1" and status.get("goal_refused") == "1", 3,
             "the out-of-range beta and the goal in 'map' were not refused")
    if status.get("mode") != "policy":
        fail("a refused input stopped the robot")

    # 5. SIGTERM
    t2 = time.time()
    p.send_signal(signal.SIGTERM)
    try:
        rc = p.wait(timeout=5)
    except subprocess.TimeoutExpired:
        p.kill()
        fail("deploy did not exit within 5 s of SIGTERM")
    err = p.stderr.read()
    if rc != 0:
        fail(f"deploy exited {rc}: {err[-400:]}")
    time.sleep(0.3)
    after = records(t2, "twist")
    last_moving = max((r["t"] for r in after if any(v != 0 for v in r["v"])), default=t2)
    zeros = [r for r in after if all(v == 0 for v in r["v"]) and r["t"] >= last_moving]
    if not zeros:
        fail("no zero twist reached the robot after SIGTERM")
    if not after or any(v != 0 for v in after[-1]["v"]):
        fail(f"the last twist after SIGTERM moves: {after[-1:]}")
    print(f"deploy-check: SIGTERM -> zero twist at the robot after {1e3 * (zeros[0]['t'] - t2):.0f} ms, "
          f"exit 0", flush=True)
    if zeros[0]["t"] - t2 > 0.2:
        fail("the zero twist came later than 0.2 s after SIGTERM")
    print("deploy-check:", err.strip().splitlines()[-1], flush=True)


if __name__ == "__main__":
    main()
    print("deploy-check: all passed", flush=True)
