"""A depth camera as the ros2 robot's range source: a synthetic depth picture of a table's apron
ahead (its underside 0.6 m up, nothing below it but the floor), back-projected through a tf chain
odom → base_link → camera; what blocks a robot of each height, and the free height under it."""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest
import zenoh
from anyuser_robot_ros2.config import Ros2Config
from anyuser_robot_ros2.depth import back_project, clearance, lane
from anyuser_robot_ros2.messages import Messages
from anyuser_robot_ros2.node import Ros2Node, zenoh_config
from anyuser_robot_ros2.robot import Ros2Robot
from anyuser_robot_ros2.simserve import SimRos2, SimRos2Config
from anyuser_robot_ros2.tf import TfBuffer

from anyuser.testing.kinematic import KinematicRobot
from anyuser.testing.workers import free_port

W, H, F = 160, 120, 100.0
K = np.array([F, 0, W / 2, 0, F, H / 2, 0, 0, 1.0])
CAM_XYZ = (0.3, 0.0, 0.3)  # on the base, looking ahead
R_BASE_OPTICAL = np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]], float)  # optical z ahead, x right, y down
APRON_X, APRON_Z = (1.0, (0.6, 1.0))


def T_base_cam() -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R_BASE_OPTICAL
    T[:3, 3] = CAM_XYZ
    return T


def apron_depth() -> np.ndarray:
    """Depth along the optical axis of each pixel: the apron's face at x = 1 m where the ray meets
    it between 0.6 and 1.0 m up, else the floor, else nothing."""
    v, u = np.mgrid[0:H, 0:W]
    d = np.stack([(u - K[2]) / F, (v - K[5]) / F, np.ones_like(u, float)], axis=-1)
    b = d @ R_BASE_OPTICAL.T  # the ray in the base frame, per unit optical depth
    t_apron = (APRON_X - CAM_XYZ[0]) / np.where(b[..., 0] > 0, b[..., 0], np.nan)
    z_apron = CAM_XYZ[2] + t_apron * b[..., 2]
    t_floor = -CAM_XYZ[2] / np.where(b[..., 2] < 0, b[..., 2], np.nan)
    depth = np.where((z_apron >= APRON_Z[0]) & (z_apron <= APRON_Z[1]), t_apron, np.nan)
    depth = np.where(np.isnan(depth) & (t_floor < 6), t_floor, depth)
    return np.nan_to_num(depth, nan=0.0)


def test_a_tables_apron_blocks_a_tall_robot_and_not_a_low_one_and_gives_the_free_height():
    pts = back_project(apron_depth(), K, T_base_cam(), stride=1)
    assert len(lane(pts, 0.25, 0.3, 0.5)) == 0  # 0.5 m tall: it passes under
    tall = lane(pts, 0.25, 0.3, 1.2)
    assert abs(tall[:, 0].min() - APRON_X) < 1e-6
    assert abs(clearance(pts, 0.25, 0.3) - APRON_Z[0]) < 0.01  # the underside, 0.6 m
    assert clearance(pts[pts[:, 2] < 0.01], 0.25, 0.3) is None  # the floor alone: nothing ahead


def test_tf_chains_compose_and_a_missing_link_is_none():
    node_msgs = Messages()
    tf = TfBuffer()
    tf.on_tf(_tf_message(node_msgs, [("odom", "base_link", (1.0, 2.0, 0.0), math.pi / 2),
                                     ("base_link", "cam", (0.3, 0.0, 0.3), 0.0)]))
    T = tf.lookup("odom", "cam")
    assert np.allclose(T[:3, 3], [1.0, 2.3, 0.3])  # 0.3 m ahead of a base facing +y
    assert tf.lookup("map", "cam") is None and tf.lookup("odom", "odom") is not None


def _tf_message(m, links):
    out = []
    for parent, child, xyz, yaw in links:
        t = m.new("geometry_msgs/msg/Transform", translation=m.vector3(*xyz), rotation=m.quaternion_yaw(yaw))
        out.append(m.new("geometry_msgs/msg/TransformStamped", header=m.header(0.0, parent),
                         child_frame_id=child, transform=t))
    return m.new("tf2_msgs/msg/TFMessage", transforms=out)


def _optical_rotation_msg(m):
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(R_BASE_OPTICAL).as_quat()
    return m.new("geometry_msgs/msg/Quaternion", x=float(x), y=float(y), z=float(z), w=float(w))


@pytest.fixture
def depth_rig():
    """A simulated base on loopback, and a camera node publishing the apron's depth picture with
    the tf chain base_link → camera (odometry gives odom → base_link)."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    session = zenoh.open(zenoh_config(mode="peer", listen=[endpoint]))
    base = KinematicRobot()
    sim = SimRos2(SimRos2Config("kinematic", scan_hz=0.0), robot=base, session=session)
    threads = [threading.Thread(target=sim.run, daemon=True)]
    cam = Ros2Node(session, "depth_camera")
    m = cam.msgs
    image = cam.publisher("/depth/image_raw", "sensor_msgs/msg/Image")
    info = cam.publisher("/depth/camera_info", "sensor_msgs/msg/CameraInfo")
    tf = cam.publisher("/tf_static", "tf2_msgs/msg/TFMessage")
    stop = threading.Event()
    depth = apron_depth().astype(np.float32)
    roi = m.new("sensor_msgs/msg/RegionOfInterest", x_offset=0, y_offset=0, height=0, width=0,
                do_rectify=False)

    def publish():
        while not stop.wait(0.05):
            now = time.time()
            t = m.new("geometry_msgs/msg/Transform", translation=m.vector3(*CAM_XYZ),
                      rotation=_optical_rotation_msg(m))
            tf.publish(m.new("tf2_msgs/msg/TFMessage", transforms=[m.new(
                "geometry_msgs/msg/TransformStamped", header=m.header(now, "base_link"), child_frame_id="cam",
                transform=t)]))
            info.publish(m.new("sensor_msgs/msg/CameraInfo", header=m.header(now, "cam"), height=H, width=W,
                               distortion_model="plumb_bob", d=np.zeros(5), k=K, r=np.eye(3).reshape(-1),
                               p=np.zeros(12), binning_x=0, binning_y=0, roi=roi))
            image.publish(m.new("sensor_msgs/msg/Image", header=m.header(now, "cam"), height=H, width=W,
                                encoding="32FC1", is_bigendian=0, step=4 * W,
                                data=np.frombuffer(depth.tobytes(), np.uint8)))

    threads.append(threading.Thread(target=publish, daemon=True))
    for t in threads:
        t.start()
    yield endpoint, sim
    stop.set()
    sim.stop()
    for t in threads:
        t.join(5)
    cam.close()
    sim.close()
    session.close()


@pytest.mark.parametrize(("height_m", "blocked"), [(0.5, False), (1.2, True)])
def test_the_robot_senses_the_apron_through_the_tf_chain(depth_rig, height_m, blocked):
    endpoint, _ = depth_rig
    r = Ros2Robot(Ros2Config.from_options({
        "connect": endpoint, "scan": "", "depth_image": "depth/image_raw", "depth_info": "depth/camera_info",
        "depth_frame": "cam", "height_m": height_m, "front_m": 0.25, "half_width_m": 0.3}))
    try:
        ahead = r.range_ahead()
        if blocked:
            assert ahead is not None and abs(ahead - (APRON_X - 0.25)) < 0.01
            assert r.obstacle_ahead(0.8) and not r.obstacle_ahead(0.7)
        else:
            assert ahead is None
        assert abs(r.clearance_under() - APRON_Z[0]) < 0.01
    finally:
        r.close()
