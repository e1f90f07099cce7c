"""ROS 2 test client (run as a subprocess in the ROS 2 environment): publish a synthetic
survey, record what the hybridfocus node publishes, write it as JSON.

argv: out.json image_topic node_name n_frames goals(0|1)
With goals: odometry at the origin (frame "odom") on /odom and a 360-beam scan with every
range 2 m on /scan before every frame.
"""

import json
import sys
import time

import numpy as np
import rclpy
from geometry_msgs.msg import PointStamped, PoseStamped
from nav_msgs.msg import OccupancyGrid, Odometry
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import Image, LaserScan

from hybridfocus.ros.convert import (
    grid_from_msg,
    image_to_msg,
    landmarks_from_markers,
    odom_to_msg,
    perplexity_from_msg,
    pose_from_pose_stamped,
    scan_to_msg,
    stamp_ns_of,
)
from hybridfocus.sim.underwater import make_survey
from hybridfocus.types import LaserScan2D, Pose2D

out_path, topic, node_name, n_frames, goals = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]), sys.argv[5] == "1"
T0 = 1_700_000_000_000_000_000
survey = list(make_survey(image_wh=(256, 192), n_frames=n_frames, onset=n_frames // 3, object_size_px=56,
                          drift_px=(2.0, 1.0), seed=2, distractors=0))
rclpy.init()
node = rclpy.create_node("hybridfocus_test_client")
got = {"focus": [], "perplexity": [], "goal": [], "diagnostics": [], "map": [], "landmarks": []}
node.create_subscription(PointStamped, f"/{node_name}/focus",
                         lambda m: got["focus"].append([stamp_ns_of(m.header), m.point.x, m.point.y, m.point.z, m.header.frame_id]), 50)
node.create_subscription(Image, f"/{node_name}/perplexity",
                         lambda m: got["perplexity"].append([stamp_ns_of(m.header), list(perplexity_from_msg(m, 32).values.shape), m.encoding]), 50)
node.create_subscription(PoseStamped, f"/{node_name}/goal", lambda m: got["goal"].append(
    [stamp_ns_of(m.header), *(lambda p: (p.x_m, p.y_m, p.yaw_rad))(pose_from_pose_stamped(m)), m.header.frame_id]),
    QoSProfile(depth=5, durability=DurabilityPolicy.TRANSIENT_LOCAL))
latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
node.create_subscription(OccupancyGrid, f"/{node_name}/map", lambda m: got["map"].append(
    (lambda g: {"frame": m.header.frame_id, "shape": list(g[0].shape), "occupied": int((g[0] == 100).sum())})(grid_from_msg(m))), latched)
try:
    from visualization_msgs.msg import MarkerArray

    node.create_subscription(MarkerArray, f"/{node_name}/landmarks", lambda m: got["landmarks"].append(
        landmarks_from_markers(m)), latched)
except ImportError:
    got["landmarks_error"] = "no visualization_msgs in the ROS 2 environment (pip install ros-visualization-msgs)"
try:
    from diagnostic_msgs.msg import DiagnosticArray

    node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: got["diagnostics"].extend(
        {kv.key: kv.value for kv in st.values} for st in m.status if node_name in st.name), 10)
except ImportError:  # the test then fails on the missing diagnostics, with this hint
    got["diagnostics_error"] = "no diagnostic_msgs in the ROS 2 environment (pip install ros-diagnostic-msgs)"
pub = node.create_publisher(Image, topic, 10)
pub_odom = node.create_publisher(Odometry, "/odom", 5)
pub_scan = node.create_publisher(LaserScan, "/scan", 5)


def spin_for(seconds, until=lambda: False):
    end = time.monotonic() + seconds
    while time.monotonic() < end and not until():
        rclpy.spin_once(node, timeout_sec=0.01)


# discovery: the node's subscription and publishers must be matched before frames go out
spin_for(90, lambda: pub.get_subscription_count() > 0 and node.count_publishers(f"/{node_name}/perplexity") > 0)
spin_for(1.0)
sent, wait_s = [], 60.0  # the first frames may wait for numba to compile (cold cache)
for i, f in enumerate(survey):
    ns = T0 + f.stamp_ns
    if goals:
        pub_odom.publish(odom_to_msg(Pose2D(0.0, 0.0, 0.0), ns, "odom", Odometry))
        pub_scan.publish(scan_to_msg(LaserScan2D(np.full(360, 2.0, np.float32), -np.pi, np.pi / 180, 0.1, 8.0, ns), "base_scan", LaserScan))
        spin_for(0.02)
    before = len(got["perplexity"])
    pub.publish(image_to_msg(f.image, ns, "camera", Image))
    sent.append(ns)
    # lock-step: every frame after the node's first is answered (with the previous frame's map);
    # a frame sent while discovery completes may be lost, so the first answers may not come
    spin_for(wait_s if before else 2.0, lambda: len(got["perplexity"]) > before)
    if before and len(got["perplexity"]) == before:
        wait_s = 0.0  # the node stopped answering (--max-frames): just send the rest
    elif got["perplexity"] and wait_s:
        wait_s = 10.0  # compiled: answers come in milliseconds now
spin_for(1.0)
got.update(sent=sent, connected=pub.get_subscription_count())
with open(out_path, "w") as fh:
    json.dump(got, fh)
node.destroy_node()
rclpy.shutdown()
