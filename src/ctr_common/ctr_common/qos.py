"""QoS profiles of the stack's own topics, defined once for every package.

Sensor streams use rclpy's sensor-data QoS.

A profile shared by a publisher and its subscribers lives here so the two sides cannot
disagree: a RELIABLE writer matched with a BEST_EFFORT reader silently delivers best effort,
which is how teleop's final zero-velocity set point was lost on a loaded machine (the driver
subscribed best effort, teleop published reliable: the shutdown tests caught it).
"""
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

# A reader of a stream in which every sample counts (the tracker's tips feed RLS: a lost one
# is a lost update): best effort like sensor data, but a reader whose process stalls keeps
# 0.2 s of samples at 240 Hz and works through them, where sensor-data QoS (depth 5) keeps
# 20 ms. (It did not change what the bench measures under load, ingest accepting 220-223 of
# 239.5 tracker samples a second in 120 s benches at load 2-6, so that loss has another cause;
# without the bench's probe, at load 2, ingest accepts every sample.)
EVERY_SAMPLE_QOS = QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT)

# The kinematic model: a late subscriber (teleop restarted) must get the newest estimate.
MODEL_QOS = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                       reliability=ReliabilityPolicy.RELIABLE)
# Joint set points (teleop -> CAN driver): only the newest is useful, but it must arrive —
# above all the last one, teleop's zero-velocity set point at shutdown, which it waits to see
# acknowledged. KEEP_LAST 1 never blocks the writer and repairs only the newest sample.
COMMAND_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
