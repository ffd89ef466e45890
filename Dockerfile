# Lab deployment image: the official ROS 2 Jazzy image (Ubuntu 24.04), the stack built by the
# same tools/bootstrap.sh that CI runs (here in its "system ROS" mode: rclpy and the message
# packages come from /opt/ros/jazzy; the pinned Python dependencies of requirements-core.txt
# go into /opt/ctr/.venv, numpy pinned to the one ROS was compiled against).
#
#   docker build -t ctr-control .
#   docker run --rm -it --network host ctr-control                 # simulated stack (default)
#   docker run --rm -it --network host ctr-control tools/run_tests.sh
#
# CAN: SocketCAN interfaces live in the host's network namespace; --network host lets the
# container open the host's vcan0 / can0 (bring them up on the host: `ip link add dev vcan0
# type vcan && ip link set vcan0 up`, or `ip link set can0 up type can bitrate 1000000`), then
# start the driver with interface: socketcan, channel: can0 in config/can_motor_driver.yaml.
FROM ros:jazzy-ros-base

SHELL ["/bin/bash", "-o", "pipefail", "-c"]
RUN apt-get update \
 && apt-get install -y --no-install-recommends \
      python3-venv python3-pip python3-dev cmake gcc g++ can-utils iproute2 \
 && rm -rf /var/lib/apt/lists/*

WORKDIR /opt/ctr
# Dependencies first, so that a source change does not re-run pip.
COPY requirements-core.txt requirements-system-ros.txt requirements.txt constraints.txt ./
COPY tools/ tools/
COPY src/ src/
COPY ros2_ws/colcon_defaults.yaml ros2_ws/
COPY config/ config/
COPY tests/ tests/
COPY pytest.ini pyproject.toml README.md ./
ENV CTR_SYSTEM_ROS=1
RUN tools/bootstrap.sh

CMD ["tools/run_stack.sh"]
