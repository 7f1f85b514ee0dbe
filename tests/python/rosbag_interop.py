#!/usr/bin/python3
"""Independent oracle for reachcast's bag I/O: Debian's Python rosbag.

  rosbag_interop.py write BAG     writes a bag whose every value follows a formula that
                                  io_test.cpp checks on reading
  rosbag_interop.py summarize BAG prints, as JSON, each topic's count, stamps (ns) and the
                                  values reachcast wrote, as Python reads them
"""
import json
import struct
import sys

import rosbag
import rospy
from sensor_msgs.msg import CameraInfo, FluidPressure, Image, Imu, MagneticField, PointCloud2, PointField
from std_msgs.msg import String

T0 = 1700000000 * 10**9


def stamp(ns):
    return rospy.Time(ns // 10**9, ns % 10**9)


def write(path):
    with rosbag.Bag(path, "w") as bag:
        for k in range(7):
            t = T0 + k * 10_000_000 + 123
            m = Imu()
            m.header.stamp = stamp(t)
            m.orientation_covariance[0] = -1
            m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z = k * 0.5, -k * 0.25, 9.80665
            m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z = k * 0.01, k * 0.02, -k * 0.03
            bag.write("/imu/data", m, stamp(t))
            g = MagneticField()
            g.header.stamp = stamp(t + 1)
            g.magnetic_field.x, g.magnetic_field.y, g.magnetic_field.z = 30e-6 + k * 1e-7, -4e-6, -35e-6
            bag.write("/imu/mag", g, stamp(t + 1))
            p = FluidPressure()
            p.header.stamp = stamp(t + 2)
            p.fluid_pressure = 97000.0 + k * 0.5
            bag.write("/imu/pressure", p, stamp(t + 2))
        for k in range(3):
            t = T0 + k * 66_666_667
            w, h = 5, 4
            img = Image()
            img.header.stamp = stamp(t)
            img.header.frame_id = "depth_camera_link"
            img.width, img.height = w, h
            if k < 2:
                img.encoding, img.step = "16UC1", w * 2
                img.data = struct.pack("<%dH" % (w * h), *[(y * w + x) * 10 + k for y in range(h) for x in range(w)])
            else:
                img.encoding, img.step = "32FC1", w * 4
                img.data = struct.pack("<%df" % (w * h), *[0.5 + (y * w + x) * 0.001 for y in range(h) for x in range(w)])
            bag.write("/depth/image_raw", img, stamp(t))
            info = CameraInfo()
            info.header.stamp = stamp(t)
            info.width, info.height = w, h
            info.K = [100.0, 0, 2.0, 0, 101.0, 1.5, 0, 0, 1]
            bag.write("/depth/camera_info", info, stamp(t))
            c = PointCloud2()
            c.header.stamp = stamp(t + 5)
            c.height, c.width = 1, (468 if k != 1 else 0)
            c.fields = [PointField(n, 4 * i, PointField.FLOAT32, 1) for i, n in enumerate("xyz")]
            c.point_step, c.row_step, c.is_dense = 12, 12 * c.width, True
            c.data = struct.pack("<%df" % (c.width * 3), *[(i * 0.001 + k) for i in range(c.width * 3)])
            bag.write("/face_mesh/landmarks", c, stamp(t + 5))
        cue = {"event": "cue", "participant": 2, "set": 3, "trial": 4, "target": "CR", "target_index": 5,
               "countdown_start": "1700000000.000000000", "cue_time": "1700000003.000000000"}
        bag.write("/experiment/cue", String(json.dumps(cue)), stamp(T0 + 3 * 10**9))


def summarize(path):
    out = {}
    with rosbag.Bag(path) as bag:
        for topic, msg, t in bag.read_messages():
            e = out.setdefault(topic, {"count": 0, "stamps": [], "values": []})
            e["count"] += 1
            if hasattr(msg, "header"):
                e["stamps"].append(msg.header.stamp.to_nsec())
            else:
                e["stamps"].append(t.to_nsec())
            if msg._type == "sensor_msgs/Imu":
                a, w = msg.linear_acceleration, msg.angular_velocity
                e["values"].append([a.x, a.y, a.z, w.x, w.y, w.z])
            elif msg._type == "sensor_msgs/MagneticField":
                m = msg.magnetic_field
                e["values"].append([m.x, m.y, m.z])
            elif msg._type == "sensor_msgs/FluidPressure":
                e["values"].append([msg.fluid_pressure])
            elif msg._type == "sensor_msgs/Image":
                px = struct.unpack("<%dH" % (msg.width * msg.height), msg.data)
                e["values"].append([msg.encoding, msg.width, msg.height, sum(px), px[0], px[-1]])
            elif msg._type == "sensor_msgs/PointCloud2":
                n = msg.width * msg.height
                v = struct.unpack("<%df" % (n * 3), msg.data[: n * 12])
                e["values"].append([n, sum(v), v[0] if n else 0.0, v[-1] if n else 0.0])
            elif msg._type == "sensor_msgs/CameraInfo":
                e["values"].append([msg.width, msg.height] + list(msg.K))
            elif msg._type == "std_msgs/String":
                e["values"].append([msg.data])
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    {"write": write, "summarize": summarize}[sys.argv[1]](sys.argv[2])
