# Decodes every message of a tape with mcap_ros2.reader.read_ros2_messages and prints the
# flattened values as JSON, in the layout tape/interop.rs flattens dovetail's messages to.
# Usage: read_ros2.py TAPE.mcap
import json
import struct
import sys

from mcap_ros2.reader import read_ros2_messages


def vec(v):
    return [v.x, v.y, v.z]


rows = []
for m in read_ros2_messages(sys.argv[1]):
    topic, r = m.channel.topic, m.ros_msg
    row = [topic, r.header.stamp.sec, r.header.stamp.nanosec, r.header.frame_id]
    if topic == "/ins/imu":
        q = r.orientation
        row += [q.x, q.y, q.z, q.w] + list(r.orientation_covariance)
        row += vec(r.angular_velocity) + list(r.angular_velocity_covariance)
        row += vec(r.linear_acceleration) + list(r.linear_acceleration_covariance)
    elif topic in ("/ins/fix", "/gnss/fix"):
        row += [r.status.status, r.status.service, r.latitude, r.longitude, r.altitude]
        row += list(r.position_covariance) + [r.position_covariance_type]
    elif topic == "/ins/velocity":
        row += vec(r.twist.linear) + vec(r.twist.angular)
    elif topic == "/scanner/line":
        assert (r.height, r.encoding, r.is_bigendian, r.step) == (1, "mono16", 0, 2 * r.width)
        data = bytes(r.data)
        row += list(struct.unpack("<%dH" % r.width, data))
    else:
        raise SystemExit("unexpected topic " + topic)
    rows.append(row)
print(json.dumps(rows))
