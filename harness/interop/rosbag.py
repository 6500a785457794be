"""rosbag2 export with the pure-Python ``rosbags`` library (no ROS installation needed).

Topics, one message per frame each, stamped with the frame's ``t_s`` (seconds since the sequence
start; the bag's timestamps are the same, in ns):

- ``/stereo/left/image_raw``, ``/stereo/right/image_raw``: ``sensor_msgs/msg/Image``, ``mono16``,
  the sequence's 16-bit PNG values (DN << (16 - bit_depth));
- ``/stereo/left/camera_info``, ``/stereo/right/camera_info``: ``sensor_msgs/msg/CameraInfo``,
  plumb_bob, R = I, P = K [R | t] of each eye relative to the left one (so P[0, 3] = -fx * baseline
  for the right eye, as ROS's stereo convention has it);
- ``/truth/pose``: ``geometry_msgs/msg/PoseStamped``, the target in ``stereo_left_optical``;
- ``/tf``: ``tf2_msgs/msg/TFMessage``, ``stereo_left_optical`` -> ``target`` (the truth), and
  ``/tf_static``: ``stereo_left_optical`` -> ``stereo_right_optical``.

ROS's optical frames are OpenCV's (x right, y down, z forward), so no axis change is needed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from harness.core import se3
from harness.core.errors import MachineError
from harness.core.seqlayout import EYES, SequenceReader, image_relpath

LEFT_FRAME, RIGHT_FRAME, TARGET_FRAME = "stereo_left_optical", "stereo_right_optical", "target"
TOPICS = {
    "image": "/stereo/{eye}/image_raw",
    "info": "/stereo/{eye}/camera_info",
    "pose": "/truth/pose",
    "tf": "/tf",
    "tf_static": "/tf_static",
}


def _typestore():
    try:
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise MachineError("rosbag2 export needs the 'rosbags' package: pip install 'proxbench[ros]'") from None
    return get_typestore(Stores.ROS2_HUMBLE)


def stamp_ns(t_s: float) -> int:
    return round(float(t_s) * 1e9)


def export_rosbag2(seq: SequenceReader, out: Path) -> Path:
    """Write the sequence as a rosbag2 (sqlite3) folder ``out/bag``; returns its path."""
    import cv2
    from rosbags.rosbag2 import Writer

    ts = _typestore()
    bag = Path(out) / "bag"
    cams = {"left": seq.rig.left, "right": seq.rig.right}
    T_right_left = se3.invert(np.asarray(seq.rig.T_left_right, float))
    rel = {"left": np.eye(4), "right": T_right_left}
    with Writer(bag, version=9) as w:
        con = {}
        for eye in EYES:
            con[("image", eye)] = w.add_connection(
                TOPICS["image"].format(eye=eye), "sensor_msgs/msg/Image", typestore=ts
            )
            con[("info", eye)] = w.add_connection(
                TOPICS["info"].format(eye=eye), "sensor_msgs/msg/CameraInfo", typestore=ts
            )
        for k, msgtype in (
            ("pose", "geometry_msgs/msg/PoseStamped"),
            ("tf", "tf2_msgs/msg/TFMessage"),
            ("tf_static", "tf2_msgs/msg/TFMessage"),
        ):
            con[k] = w.add_connection(TOPICS[k], msgtype, typestore=ts)
        t0 = float(seq.frames_df["t_s"].iloc[0])
        static = ts.types["tf2_msgs/msg/TFMessage"](
            transforms=[_tf(ts, t0, LEFT_FRAME, RIGHT_FRAME, seq.rig.T_left_right)]
        )
        w.write(con["tf_static"], stamp_ns(t0), ts.serialize_cdr(static, "tf2_msgs/msg/TFMessage"))
        for i in range(len(seq)):
            t_s = float(seq.frames_df["t_s"].iloc[i])
            ns = stamp_ns(t_s)
            for eye in EYES:
                img = cv2.imread(str(seq.root / image_relpath(eye, i)), cv2.IMREAD_UNCHANGED)
                frame_id = LEFT_FRAME if eye == "left" else RIGHT_FRAME
                w.write(
                    con[("image", eye)], ns, ts.serialize_cdr(_image(ts, t_s, frame_id, img), "sensor_msgs/msg/Image")
                )
                info = _camera_info(ts, t_s, frame_id, cams[eye], rel[eye])
                w.write(con[("info", eye)], ns, ts.serialize_cdr(info, "sensor_msgs/msg/CameraInfo"))
            T = np.asarray(seq.truth_df.iloc[i]["T_left_target"], float).reshape(4, 4)
            w.write(con["pose"], ns, ts.serialize_cdr(_pose(ts, t_s, T), "geometry_msgs/msg/PoseStamped"))
            tf = ts.types["tf2_msgs/msg/TFMessage"](transforms=[_tf(ts, t_s, LEFT_FRAME, TARGET_FRAME, T)])
            w.write(con["tf"], ns, ts.serialize_cdr(tf, "tf2_msgs/msg/TFMessage"))
    return bag


def _header(ts, t_s: float, frame_id: str):
    ns = stamp_ns(t_s)
    Time = ts.types["builtin_interfaces/msg/Time"]
    return ts.types["std_msgs/msg/Header"](stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id=frame_id)


def _image(ts, t_s: float, frame_id: str, img: np.ndarray):
    h, w = img.shape
    data = np.ascontiguousarray(img.astype("<u2")).view(np.uint8).ravel()
    return ts.types["sensor_msgs/msg/Image"](
        header=_header(ts, t_s, frame_id), height=h, width=w, encoding="mono16", is_bigendian=0, step=2 * w, data=data
    )


def _camera_info(ts, t_s: float, frame_id: str, cam, T_eye_left: np.ndarray):
    K = cam.K
    P = K @ T_eye_left[:3, :]
    roi = ts.types["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
    return ts.types["sensor_msgs/msg/CameraInfo"](
        header=_header(ts, t_s, frame_id),
        height=cam.height_px,
        width=cam.width_px,
        distortion_model="plumb_bob",
        d=np.asarray(cam.dist, float),
        k=K.ravel(),
        r=np.eye(3).ravel(),
        p=P.ravel(),
        binning_x=0,
        binning_y=0,
        roi=roi,
    )


def _pose(ts, t_s: float, T: np.ndarray):
    q = se3.rotmat_to_quat(T[:3, :3])
    P = ts.types
    pose = P["geometry_msgs/msg/Pose"](
        position=P["geometry_msgs/msg/Point"](x=T[0, 3], y=T[1, 3], z=T[2, 3]),
        orientation=P["geometry_msgs/msg/Quaternion"](x=q[1], y=q[2], z=q[3], w=q[0]),
    )
    return P["geometry_msgs/msg/PoseStamped"](header=_header(ts, t_s, LEFT_FRAME), pose=pose)


def _tf(ts, t_s: float, parent: str, child: str, T: np.ndarray):
    q = se3.rotmat_to_quat(np.asarray(T)[:3, :3])
    P = ts.types
    tr = P["geometry_msgs/msg/Transform"](
        translation=P["geometry_msgs/msg/Vector3"](x=T[0, 3], y=T[1, 3], z=T[2, 3]),
        rotation=P["geometry_msgs/msg/Quaternion"](x=q[1], y=q[2], z=q[3], w=q[0]),
    )
    return P["geometry_msgs/msg/TransformStamped"](header=_header(ts, t_s, parent), child_frame_id=child, transform=tr)
