# colcon defaults of this workspace (tools/bootstrap.sh sets COLCON_DEFAULTS_FILE to this file).
# Run from ros2_ws/: the packages live in ../src.
build:
  base-paths: ["../src"]
  build-base: build
  install-base: install
  # ament_python packages are installed as links to src/: editing a module needs no rebuild.
  symlink-install: true
  cmake-args: ["-DBUILD_TESTING=OFF"]
  event-handlers: ["console_cohesion-", "status-", "summary+"]
test:
  base-paths: ["../src"]
  build-base: build
  install-base: install
