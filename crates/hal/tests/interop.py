#!/usr/bin/env python3
"""Interop partner of crates/hal/tests/interop.rs, using the Python `mcap` and
`mcap-ros2-support` packages (the reference ROS 2 MCAP implementation).

    interop.py write OUT.mcap   write a bag with their writer; print what was written as JSON
    interop.py read IN.mcap     read a bag with their reader; print every message as JSON

Floats are printed as the integer bits of their IEEE-754 double, so the Rust side can
compare bit for bit; byte arrays as lists of integers.
"""

import json
import struct
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from mcap_ros2.writer import Writer

SEP = "=" * 80 + "\n"

TIME = "int32 sec\nuint32 nanosec\n"
HEADER = "builtin_interfaces/Time stamp\nstring frame_id\n"
DEPS_HEADER = SEP + "MSG: std_msgs/Header\n" + HEADER + SEP + "MSG: builtin_interfaces/Time\n" + TIME
QUAT = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"
VEC3 = "float64 x\nfloat64 y\nfloat64 z\n"

# The definitions as the ROS 2 .msg files write them (Float64MultiArray refers to its
# layout by a package-relative name, as the real file does).
IMAGE = (
    "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\n"
    "uint8 is_bigendian\nuint32 step\nuint8[] data\n" + DEPS_HEADER
)
IMU = (
    "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\n"
    "float64[9] orientation_covariance\ngeometry_msgs/Vector3 angular_velocity\n"
    "float64[9] angular_velocity_covariance\ngeometry_msgs/Vector3 linear_acceleration\n"
    "float64[9] linear_acceleration_covariance\n"
    + DEPS_HEADER
    + SEP + "MSG: geometry_msgs/Quaternion\n" + QUAT
    + SEP + "MSG: geometry_msgs/Vector3\n" + VEC3
)
POSE = (
    "std_msgs/Header header\ngeometry_msgs/Pose pose\n"
    + DEPS_HEADER
    + SEP + "MSG: geometry_msgs/Pose\nPoint position\nQuaternion orientation\n"
    + SEP + "MSG: geometry_msgs/Point\n" + VEC3
    + SEP + "MSG: geometry_msgs/Quaternion\n" + QUAT
)
F64ARRAY = (
    "MultiArrayLayout layout\nfloat64[] data\n"
    + SEP + "MSG: std_msgs/MultiArrayLayout\nMultiArrayDimension[] dim\nuint32 data_offset\n"
    + SEP + "MSG: std_msgs/MultiArrayDimension\nstring label\nuint32 size\nuint32 stride\n"
)


def bits(x):
    return struct.unpack("<Q", struct.pack("<d", float(x)))[0]


def to_json(value):
    if isinstance(value, float):
        return {"f64": bits(value)}
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    if isinstance(value, (list, tuple)):
        return [to_json(v) for v in value]
    if isinstance(value, dict):
        return {k: to_json(v) for k, v in value.items()}
    if isinstance(value, (int, str, bool)) or value is None:
        return value
    if hasattr(value, "__slots__"):
        return {k: to_json(getattr(value, k)) for k in value.__slots__}
    if hasattr(value, "tolist"):  # numpy arrays, if the decoder gives them
        return to_json(value.tolist())
    raise TypeError(f"cannot convert {type(value)}")


def header(sec, nanosec, frame_id):
    return {"stamp": {"sec": sec, "nanosec": nanosec}, "frame_id": frame_id}


def write(path):
    written = []
    with open(path, "wb") as f:
        w = Writer(f)
        s_image = w.register_msgdef("sensor_msgs/msg/Image", IMAGE)
        s_imu = w.register_msgdef("sensor_msgs/msg/Imu", IMU)
        s_pose = w.register_msgdef("geometry_msgs/msg/PoseStamped", POSE)
        s_arr = w.register_msgdef("std_msgs/msg/Float64MultiArray", F64ARRAY)
        base = 1_700_000_000
        for i in range(5):
            sec, ns = base + i, 250_000_000 * (i % 4) + 7
            t = sec * 1_000_000_000 + ns
            mono = {
                "header": header(sec, ns, "cam0"),
                "height": 2, "width": 3, "encoding": "mono8", "is_bigendian": 0,
                "step": 4,  # padded rows
                "data": bytes([i, 1, 2, 99, 3, 4, 255, 99]),
            }
            rgb = {
                "header": header(sec, ns, "cam1"),
                "height": 1, "width": 2, "encoding": "bgr8", "is_bigendian": 0,
                "step": 6, "data": bytes([1, 2, 3, 4, 5, 6 + i]),
            }
            flt = {
                "header": header(sec, ns, "depth"),
                "height": 1, "width": 2, "encoding": "32FC1", "is_bigendian": 0,
                "step": 8, "data": struct.pack("<2f", 0.25 * i, -1.5),
            }
            imu = {
                "header": header(sec, ns, "imu"),
                "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
                "orientation_covariance": [-1.0] + [0.0] * 8,
                "angular_velocity": {"x": 0.1 * i, "y": -0.2, "z": 1.0 / 3.0},
                "angular_velocity_covariance": [0.0] * 9,
                "linear_acceleration": {"x": 0.0, "y": 9.81, "z": -0.5 * i},
                "linear_acceleration_covariance": [0.0] * 9,
            }
            pose = {
                "header": header(sec, ns, "world"),
                "pose": {
                    "position": {"x": 1.0 + i, "y": 2.0, "z": -3.0},
                    "orientation": {"x": 0.0, "y": 0.0, "z": 0.6, "w": 0.8},
                },
            }
            arr = {
                "layout": {"dim": [{"label": "vx,wz", "size": 2, "stride": 2}], "data_offset": 0},
                "data": [0.5 * i, -0.25],
            }
            for topic, schema, msg in [
                ("/cam0/image_raw", s_image, mono),
                ("/cam1/image_color", s_image, rgb),
                ("/depth", s_image, flt),
                ("/imu", s_imu, imu),
                ("/pose", s_pose, pose),
                ("/cmd", s_arr, arr),
            ]:
                w.write_message(topic, schema, msg, log_time=t, publish_time=t, sequence=i)
                written.append({"topic": topic, "log_time": t, "msg": to_json(msg)})
        w.finish()
    json.dump(written, sys.stdout)


def read(path):
    out = []
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        stats = summary.statistics if summary is not None else None
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            out.append({
                "topic": channel.topic,
                "type": schema.name,
                "metadata": dict(channel.metadata),
                "log_time": message.log_time,
                "msg": to_json(decoded),
            })
    json.dump({"summary_message_count": stats.message_count if stats else None, "messages": out}, sys.stdout)


if __name__ == "__main__":
    if len(sys.argv) != 3 or sys.argv[1] not in ("write", "read"):
        sys.exit(__doc__)
    {"write": write, "read": read}[sys.argv[1]](sys.argv[2])
