"""Load test client (a subprocess): publish 640x480 frames at a fixed rate for a while, stamped
with the current time; record when each of the node's perplexity maps arrives and the node's
/diagnostics; write JSON.

argv: out.json image_topic node_name seconds rate_hz
"""

import json
import sys
import time

import numpy as np

from hybridfocus.ros.ros1 import import_rospy

rospy = import_rospy()
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from sensor_msgs.msg import Image  # noqa: E402

from hybridfocus.ros.convert import image_to_msg, stamp_ns_of  # noqa: E402
from hybridfocus.sim.underwater import make_survey  # noqa: E402

out_path, topic, node, seconds, rate = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4]), float(sys.argv[5])
frames = [f.image for f in make_survey(image_wh=(640, 480), n_frames=30, onset=10, seed=5)]
rospy.init_node("hybridfocus_load_client", anonymous=True, disable_signals=True)
got = {"perplexity": [], "diagnostics": []}
rospy.Subscriber(f"/{node}/perplexity", Image, lambda m: got["perplexity"].append([stamp_ns_of(m.header), time.time_ns()]))


def on_diag(m):
    for st in m.status:
        if node in st.name:
            got["diagnostics"].append({"level": int(st.level if not isinstance(st.level, bytes) else st.level[0]),
                                       "message": st.message, "values": {kv.key: kv.value for kv in st.values}})


rospy.Subscriber("/diagnostics", DiagnosticArray, on_diag)
pub = rospy.Publisher(topic, Image, queue_size=2)
deadline = time.monotonic() + 60
while pub.get_num_connections() == 0 and time.monotonic() < deadline:
    time.sleep(0.05)
time.sleep(1.0)
msgs = [image_to_msg(f, 0, "camera", Image) for f in frames]
sent = 0
t0 = time.monotonic()
while time.monotonic() - t0 < seconds:
    target = t0 + sent / rate
    while time.monotonic() < target:
        time.sleep(0.0005)
    m = msgs[sent % len(msgs)]
    now = time.time_ns()
    m.header.stamp = rospy.Time(now // 1_000_000_000, now % 1_000_000_000)
    pub.publish(m)
    sent += 1
time.sleep(1.5)
got["sent"] = sent
got["rate_hz_sent"] = sent / (time.monotonic() - t0 - 1.5)
with open(out_path, "w") as fh:
    json.dump(got, fh)
