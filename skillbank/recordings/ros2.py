"""What a franka_ros2 FR3 publishes: topics, message types and their ros2msg schemas.

Topic names are those of ``franka_robot_state_broadcaster``; a real setup may put a
namespace in front (``/fr3/franka_robot_state_broadcaster/...``), so readers match them
by suffix.
"""

from __future__ import annotations

_SEP = "=" * 80

_TIME = "int32 sec\nuint32 nanosec\n"
_HEADER = "builtin_interfaces/Time stamp\nstring frame_id\n"
_VECTOR3 = "float64 x\nfloat64 y\nfloat64 z\n"
_POINT = "float64 x\nfloat64 y\nfloat64 z\n"
_QUATERNION = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"


def _schema(main: str, *deps: tuple[str, str]) -> bytes:
    # rosbag2 stores the .msg text, then each dependency after a line of 80 '=' and MSG:
    parts = [main] + [f"{_SEP}\nMSG: {name}\n{text}" for name, text in deps]
    return "".join(parts).encode()


SCHEMAS: dict[str, bytes] = {
    "sensor_msgs/msg/JointState": _schema(
        "std_msgs/Header header\n\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n",
        ("std_msgs/Header", _HEADER),
        ("builtin_interfaces/Time", _TIME),
    ),
    "geometry_msgs/msg/PoseStamped": _schema(
        "std_msgs/Header header\nPose pose\n",
        ("std_msgs/Header", _HEADER),
        ("builtin_interfaces/Time", _TIME),
        ("geometry_msgs/Pose", "Point position\nQuaternion orientation\n"),
        ("geometry_msgs/Point", _POINT),
        ("geometry_msgs/Quaternion", _QUATERNION),
    ),
    "geometry_msgs/msg/WrenchStamped": _schema(
        "std_msgs/Header header\nWrench wrench\n",
        ("std_msgs/Header", _HEADER),
        ("builtin_interfaces/Time", _TIME),
        ("geometry_msgs/Wrench", "Vector3 force\nVector3 torque\n"),
        ("geometry_msgs/Vector3", _VECTOR3),
    ),
}

BROADCASTER = "/franka_robot_state_broadcaster"
JOINT_STATES = f"{BROADCASTER}/measured_joint_states"
CURRENT_POSE = f"{BROADCASTER}/current_pose"
EXTERNAL_WRENCH = f"{BROADCASTER}/external_wrench_in_base_frame"

TOPIC_TYPES: dict[str, str] = {
    JOINT_STATES: "sensor_msgs/msg/JointState",
    CURRENT_POSE: "geometry_msgs/msg/PoseStamped",
    EXTERNAL_WRENCH: "geometry_msgs/msg/WrenchStamped",
}

# The state broadcaster's publishers: reliable, volatile, keep last (rosbag2's YAML form).
QOS_PROFILES = """- history: 1
  depth: 10
  reliability: 1
  durability: 2
  deadline:
    sec: 9223372036
    nsec: 854775807
  lifespan:
    sec: 9223372036
    nsec: 854775807
  liveliness: 1
  liveliness_lease_duration:
    sec: 9223372036
    nsec: 854775807
  avoid_ros_namespace_conventions: false
"""


def match_topic(available: list[str], wanted: str) -> str | None:
    """The available topic that is ``wanted`` or ``wanted`` under a namespace prefix."""
    exact = [t for t in available if t == wanted]
    if exact:
        return exact[0]
    suffixed = sorted(t for t in available if t.endswith(wanted))
    return suffixed[0] if suffixed else None
