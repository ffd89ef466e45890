"""QoS profiles of the stack's own topics, chosen once (sensor streams use sensor-data QoS)."""
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

# The kinematic model: a late subscriber (teleop restarted) must get the newest estimate.
MODEL_QOS = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                       reliability=ReliabilityPolicy.RELIABLE)
# Joint set points: only the newest is useful, but it must arrive.
COMMAND_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
