"""Test client (run as a subprocess): publish a synthetic survey on an image topic, record
what the hybridfocus node publishes, write it as JSON.

argv: out.json image_topic node_name n_frames compressed(0|1) bad_frame(-1: none) [goals(0|1)]
With goals: also odometry (robot at the origin, frame "odom") on /odom and a 360-beam scan
with every range 2 m (a round room) on /scan before every frame.
"""

import json
import sys
import time

import numpy as np

from hybridfocus.ros.ros1 import import_rospy

rospy = import_rospy()
import cv2  # noqa: E402
from geometry_msgs.msg import PointStamped  # noqa: E402
from sensor_msgs.msg import CompressedImage, Image  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from nav_msgs.msg import Odometry  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from sensor_msgs.msg import LaserScan  # noqa: E402

from nav_msgs.msg import OccupancyGrid  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from hybridfocus.ros.convert import (  # noqa: E402
    grid_from_msg,
    image_from_msg,
    image_to_msg,
    landmarks_from_markers,
    odom_to_msg,
    perplexity_from_msg,
    pose_from_pose_stamped,
    scan_to_msg,
    set_stamp,
    stamp_ns_of,
)
from hybridfocus.types import LaserScan2D, Pose2D  # noqa: E402
from hybridfocus.sim.underwater import make_survey  # noqa: E402

out_path, topic, node, n_frames, compressed, bad = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]), sys.argv[5] == "1", int(sys.argv[6])
goals = len(sys.argv) > 7 and sys.argv[7] == "1"
T0 = 1_700_000_000_000_000_000
survey = list(make_survey(image_wh=(256, 192), n_frames=n_frames, onset=n_frames // 3, object_size_px=56,
                          drift_px=(2.0, 1.0), seed=2, distractors=0))
rospy.init_node("hybridfocus_test_client", anonymous=True, disable_signals=True)
got = {"focus": [], "perplexity": [], "decision": [], "goal": [], "map": [], "landmarks": [], "overlay": []}
rospy.Subscriber(f"/{node}/focus", PointStamped,
                 lambda m: got["focus"].append([stamp_ns_of(m.header), m.point.x, m.point.y, m.point.z, m.header.frame_id]))
rospy.Subscriber(f"/{node}/perplexity", Image,
                 lambda m: got["perplexity"].append([stamp_ns_of(m.header), list(perplexity_from_msg(m, 32).values.shape), m.encoding]))
rospy.Subscriber(f"/{node}/decision", String, lambda m: got["decision"].append(m.data))
rospy.Subscriber(f"/{node}/goal", PoseStamped, lambda m: got["goal"].append(
    [stamp_ns_of(m.header), *(lambda p: (p.x_m, p.y_m, p.yaw_rad))(pose_from_pose_stamped(m)), m.header.frame_id]))
rospy.Subscriber(f"/{node}/overlay", Image, lambda m: got["overlay"].append(
    [stamp_ns_of(m.header), list(image_from_msg(m, "overlay").shape), m.encoding]))
if goals:
    def _grid(m):
        st, res, origin = grid_from_msg(m)
        got["map"].append({"frame": m.header.frame_id, "shape": list(st.shape), "resolution": res, "origin": list(origin),
                           "occupied_xy": [[origin[0] + (c + 0.5) * res, origin[1] + (r + 0.5) * res]
                                           for r, c in zip(*np.nonzero(st == 100))]})
    rospy.Subscriber(f"/{node}/map", OccupancyGrid, _grid)
    rospy.Subscriber(f"/{node}/landmarks", MarkerArray, lambda m: got["landmarks"].append(
        {"frame": m.markers[0].header.frame_id, "landmarks": landmarks_from_markers(m)}))
pub = rospy.Publisher(topic, CompressedImage if compressed else Image, queue_size=50)
if goals:
    pub_odom = rospy.Publisher("/odom", Odometry, queue_size=5, latch=True)
    pub_scan = rospy.Publisher("/scan", LaserScan, queue_size=5)
deadline = time.monotonic() + 90
while (pub.get_num_connections() == 0 or (goals and pub_scan.get_num_connections() == 0)) and time.monotonic() < deadline:
    time.sleep(0.05)
time.sleep(1.0)  # the node's publishers connect to our subscribers
sent = []
n_used = 0
wait_s = 60.0  # the first frames may wait for numba to compile (cold cache)
for i, f in enumerate(survey):
    ns = T0 + f.stamp_ns
    if goals:
        pub_odom.publish(odom_to_msg(Pose2D(0.0, 0.0, 0.0), ns, "odom", Odometry))
        scan = LaserScan2D(np.full(360, 2.0, np.float32), -np.pi, np.pi / 180, 0.1, 8.0, ns)
        pub_scan.publish(scan_to_msg(scan, "base_scan", LaserScan))
        time.sleep(0.01)
    if compressed:
        msg = CompressedImage()
        set_stamp(msg.header, ns, "camera")
        msg.format = "png"
        msg.data = cv2.imencode(".png", f.image)[1].tobytes()
    else:
        msg = image_to_msg(f.image, ns, "camera", Image)
        if i == bad:
            msg.encoding = "32FC1"  # a frame the node cannot use
    pub.publish(msg)
    sent.append(ns)
    n_used += i != bad
    # lock-step: wait for the node's answer to this frame (the map of the previous one), so
    # that no frame is dropped by the node's one-frame queue
    deadline = time.monotonic() + wait_s
    while len(got["perplexity"]) < n_used - 1 and time.monotonic() < deadline:
        time.sleep(0.005)
    if len(got["perplexity"]) < n_used - 1:
        wait_s = 0.0  # the node stopped answering (e.g. --max-frames): just send the rest
    elif got["perplexity"] and wait_s:
        wait_s = 10.0  # compiled: answers come in milliseconds now
    time.sleep(0.02)
time.sleep(1.0)
masks = {T0 + f.stamp_ns: f.mask for f in survey}
ok = []
for ns, x, y, _z, _fid in got["focus"]:
    m = masks.get(ns)
    if m is not None and ns >= T0 + survey[n_frames // 3].stamp_ns:
        yy, xx = np.nonzero(m)
        ok.append(bool(((xx - x) ** 2 + (yy - y) ** 2).min() <= 16.0 ** 2))
got.update(sent=sent, post_onset_hits=ok, connected=pub.get_num_connections())
with open(out_path, "w") as fh:
    json.dump(got, fh)
