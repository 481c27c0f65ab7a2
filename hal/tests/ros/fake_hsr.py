#!/usr/bin/env python3
"""A fake HSR-B for ramm's ROS tests, written with rospy.

It publishes what an HSR-B publishes (joint states and odometry at 50 Hz, the head Xtion's
640x480 32FC1 depth image and camera_info at 10 Hz, the run-stop button and the bumpers at
10 Hz), follows the base twist and the arm/head/gripper trajectories it is sent (the base
stops 0.5 s after the last twist, the HSR's default command_timeout), and appends every
command it receives to a JSON-lines record, one object per message with the wall time.

Faults are injected by a std_msgs/String on /fake_hsr/fault (each also written to the record):
  reset             pose, joints and faults back to the start
  runstop           the run-stop button reads pressed
  bumper            the front bumper reads in contact
  silence TOPIC     stop publishing TOPIC (joint_states, odom, depth, runstop)
  stale             header stamps 1 s in the past
  stall SECONDS     publish nothing for SECONDS
  missing_joint     joint states without arm_roll_joint
  nan_joint         arm_flex_joint reads NaN
  encoding          depth images in rgb8
  wall METRES       the depth image sees a wall at METRES

Usage: fake_hsr.py RECORD.jsonl   (ROS_MASTER_URI names the master)
"""
import array
import json
import math
import sys
import threading
import time

import rospy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import Bool, String
from trajectory_msgs.msg import JointTrajectory

ARM = ["arm_lift_joint", "arm_flex_joint", "arm_roll_joint", "wrist_flex_joint", "wrist_roll_joint"]
HAND = "hand_motor_joint"
HEAD = ["head_pan_joint", "head_tilt_joint"]
Q0 = {"arm_lift_joint": 0.3, "arm_flex_joint": -1.57, "arm_roll_joint": 0.0,
      "wrist_flex_joint": 0.0, "wrist_roll_joint": 0.0, HAND: 1.24,
      "head_pan_joint": 0.0, "head_tilt_joint": 0.0}
# rad/s (m/s for the lift), the HSR's joint velocity limits
SPEED = {"arm_lift_joint": 0.15, "arm_flex_joint": 1.2, "arm_roll_joint": 2.0,
         "wrist_flex_joint": 1.5, "wrist_roll_joint": 1.5, HAND: 1.0,
         "head_pan_joint": 1.0, "head_tilt_joint": 1.0}
W, H = 640, 480
K = [554.256, 0.0, 319.5, 0.0, 554.256, 239.5, 0.0, 0.0, 1.0]


class FakeHsr:
    def __init__(self, record):
        self.lock = threading.Lock()
        self.record = open(record, "a", buffering=1)
        self.reset()
        self.pub = {
            "joint_states": rospy.Publisher("/hsrb/joint_states", JointState, queue_size=10),
            "odom": rospy.Publisher("/hsrb/odom", Odometry, queue_size=10),
            "depth": rospy.Publisher("/hsrb/head_rgbd_sensor/depth_registered/image", Image, queue_size=2),
            "info": rospy.Publisher("/hsrb/head_rgbd_sensor/depth_registered/camera_info", CameraInfo, queue_size=2),
            "runstop": rospy.Publisher("/hsrb/runstop_button", Bool, queue_size=10),
            "bumper_f": rospy.Publisher("/hsrb/base_f_bumper_sensor", Bool, queue_size=10),
            "bumper_b": rospy.Publisher("/hsrb/base_b_bumper_sensor", Bool, queue_size=10),
        }
        rospy.Subscriber("/hsrb/command_velocity", Twist, self.on_twist)
        rospy.Subscriber("/hsrb/arm_trajectory_controller/command", JointTrajectory, self.on_traj("arm"))
        rospy.Subscriber("/hsrb/head_trajectory_controller/command", JointTrajectory, self.on_traj("head"))
        rospy.Subscriber("/hsrb/gripper_controller/command", JointTrajectory, self.on_traj("gripper"))
        rospy.Subscriber("/fake_hsr/fault", String, self.on_fault)

    def reset(self):
        self.x = self.y = self.yaw = 0.0
        self.cmd = (0.0, 0.0, 0.0)
        self.cmd_at = 0.0
        self.q = dict(Q0)
        self.target = dict(Q0)
        self.silent = set()
        self.stale = False
        self.stall_until = 0.0
        self.runstop = False
        self.bumper = False
        self.missing_joint = False
        self.nan_joint = False
        self.encoding = "32FC1"
        self.wall = 3.0
        self.frames = 0

    def log(self, **kw):
        kw["t"] = time.time()
        self.record.write(json.dumps(kw) + "\n")

    def on_twist(self, m):
        with self.lock:
            self.cmd = (m.linear.x, m.linear.y, m.angular.z)
            self.cmd_at = time.time()
            self.log(topic="twist", v=list(self.cmd))

    def on_traj(self, which):
        def cb(m):
            with self.lock:
                pos = list(m.points[0].positions) if m.points else []
                tfs = m.points[0].time_from_start.to_sec() if m.points else None
                self.log(topic=which, names=list(m.joint_names), q=pos, time_from_start=tfs)
                for n, p in zip(m.joint_names, pos):
                    if n in self.target:
                        self.target[n] = p
        return cb

    def on_fault(self, m):
        words = m.data.split()
        with self.lock:
            self.log(topic="fault", fault=m.data)
            if not words:
                return
            f, arg = words[0], (words[1] if len(words) > 1 else None)
            if f == "reset":
                self.reset()
            elif f == "runstop":
                self.runstop = True
            elif f == "bumper":
                self.bumper = True
            elif f == "silence":
                self.silent.add(arg)
            elif f == "stale":
                self.stale = True
            elif f == "stall":
                self.stall_until = time.time() + float(arg)
            elif f == "missing_joint":
                self.missing_joint = True
            elif f == "nan_joint":
                self.nan_joint = True
            elif f == "encoding":
                self.encoding = "rgb8"
            elif f == "wall":
                self.wall = float(arg)

    def stamp(self, now):
        return rospy.Time.from_sec(now - 1.0 if self.stale else now)

    def quiet(self, what, now):
        return what in self.silent or now < self.stall_until

    def step(self, dt):
        now = time.time()
        with self.lock:
            vx, vy, wz = self.cmd if now - self.cmd_at < 0.5 else (0.0, 0.0, 0.0)
            c, s = math.cos(self.yaw), math.sin(self.yaw)
            self.x += (c * vx - s * vy) * dt
            self.y += (s * vx + c * vy) * dt
            self.yaw = math.atan2(math.sin(self.yaw + wz * dt), math.cos(self.yaw + wz * dt))
            vel = {}
            for n in self.q:
                d = max(-SPEED[n] * dt, min(SPEED[n] * dt, self.target[n] - self.q[n]))
                self.q[n] += d
                vel[n] = d / dt
            stamp = self.stamp(now)
            if not self.quiet("joint_states", now):
                names = [n for n in ARM + [HAND] + HEAD if not (self.missing_joint and n == "arm_roll_joint")]
                js = JointState()
                js.header.stamp = stamp
                js.name = names + ["base_l_drive_wheel_joint"]
                js.position = [float("nan") if (self.nan_joint and n == "arm_flex_joint") else self.q[n]
                               for n in names] + [0.0]
                js.velocity = [vel[n] for n in names] + [0.0]
                js.effort = [0.0] * len(js.name)
                self.pub["joint_states"].publish(js)
            if not self.quiet("odom", now):
                o = Odometry()
                o.header.stamp = stamp
                o.header.frame_id = "odom"
                o.child_frame_id = "base_footprint"
                o.pose.pose.position.x, o.pose.pose.position.y = self.x, self.y
                o.pose.pose.orientation.z = math.sin(self.yaw / 2)
                o.pose.pose.orientation.w = math.cos(self.yaw / 2)
                o.twist.twist.linear.x, o.twist.twist.linear.y, o.twist.twist.angular.z = vx, vy, wz
                self.pub["odom"].publish(o)

    def slow(self, tick):
        now = time.time()
        with self.lock:
            stamp = self.stamp(now)
            if not self.quiet("runstop", now):
                self.pub["runstop"].publish(Bool(self.runstop))
                self.pub["bumper_f"].publish(Bool(self.bumper))
                self.pub["bumper_b"].publish(Bool(False))
            if self.quiet("depth", now):
                return
            self.frames += 1
            info = CameraInfo()
            info.header.stamp = stamp
            info.header.frame_id = "head_rgbd_sensor_rgb_frame"
            info.height, info.width = H, W
            info.distortion_model = "plumb_bob"
            info.D = [0.0] * 5
            info.K = K
            info.R = [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0]
            info.P = K[:3] + [0.0] + K[3:6] + [0.0] + K[6:] + [0.0]
            img = Image()
            img.header = info.header
            img.height, img.width = H, W
            img.encoding = self.encoding
            img.is_bigendian = 0
            # A flat wall, a millimetre nearer each frame over a 10-frame cycle (an unchanging
            # image would be a frozen camera).
            d = self.wall - 0.001 * (self.frames % 10)
            if self.encoding == "32FC1":
                img.step = W * 4
                img.data = array.array("f", [d]).tobytes() * (W * H)
            else:
                img.step = W * 3
                img.data = bytes(W * H * 3)
        self.pub["info"].publish(info)
        self.pub["depth"].publish(img)


def main():
    rospy.init_node("fake_hsr", disable_signals=True)
    fake = FakeHsr(sys.argv[1])
    period, tick = 0.02, 0
    next_t = time.time()
    print("fake_hsr: ready", flush=True)
    while not rospy.is_shutdown():
        fake.step(period)
        if tick % 5 == 0:
            fake.slow(tick)
        tick += 1
        next_t += period
        time.sleep(max(0.0, next_t - time.time()))


if __name__ == "__main__":
    main()
