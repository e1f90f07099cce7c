"""Test client (run as a subprocess): wait for the node, `rosbag play` a bag into it, record
what it publishes on ~landmarks and ~map, write it as JSON.

argv: out.json node_name bag rate
"""

import json
import subprocess
import sys
import time

from hybridfocus.ros.ros1 import import_rospy

rospy = import_rospy()
from nav_msgs.msg import OccupancyGrid  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from hybridfocus.ros.convert import grid_from_msg, landmarks_from_markers  # noqa: E402

out_path, node, bag, rate = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4]
rospy.init_node("hybridfocus_bag_client", anonymous=True, disable_signals=True)
got = {"landmarks": [], "map": []}
rospy.Subscriber(f"/{node}/landmarks", MarkerArray, lambda m: got["landmarks"].append(
    {"frame": m.markers[0].header.frame_id, "landmarks": landmarks_from_markers(m)}))
rospy.Subscriber(f"/{node}/map", OccupancyGrid, lambda m: got["map"].append(
    {"frame": m.header.frame_id, "occupied": int((grid_from_msg(m)[0] == 100).sum())}))
deadline = time.monotonic() + 120
while time.monotonic() < deadline:
    topics = {t for t, _ in rospy.get_published_topics()}
    if f"/{node}/landmarks" in topics:
        break
    time.sleep(0.2)
time.sleep(1.5)  # the node's subscriptions connect to the player's publishers
play = subprocess.run(["rosbag", "play", "--quiet", "-r", rate, bag], capture_output=True, text=True, timeout=300)
time.sleep(2.0)
got.update(play_rc=play.returncode, play_err=play.stderr[-2000:])
with open(out_path, "w") as fh:
    json.dump(got, fh)
