# The mobman stack: one Zenoh router and one container per service, all from one image of this
# repository (Dockerfile). This file is THE definition of the topology: `mobman up` reads it and
# runs the same services, commands and environment as local processes (no containers; a Python
# Zenoh router replaces the eclipse/zenoh one), and tests/test_launch_compose.py checks it.
#
#   docker compose up --build                         # sim, twil_ctrl, wam_ctrl, ident, supervisor
#   docker compose --profile record up                # … and the recorder (out/stack.mcap)
#   MOBMAN_WORLD=twil MOBMAN_SIM_MODE=realtime docker compose up
#   docker compose run --rm cli mobman control list    # any mobman command against the stack
#   MOBMAN_BASE_IMAGE=mobman-base:bookworm MOBMAN_WHEELHOUSE=wheelhouse docker compose up --build
#                                                     # no registry, no index (scripts/base-image.sh, wheelhouse.sh)
#
# Variables (also set by `mobman up` options): MOBMAN_PREFIX (key prefix, default mobman),
# MOBMAN_WORLD (twil | wam | twil_wam), MOBMAN_SIM_MODE (lockstep | realtime),
# MOBMAN_RECORD (recording path inside the container), MOBMAN_CONTROLLERS (controllers.yaml),
# MOBMAN_BASE_IMAGE and MOBMAN_WHEELHOUSE (the image's build arguments).
#
# x-mobman (ignored by docker compose) tells `mobman up` the liveliness token each service
# declares (<prefix>/alive/<alive>) and, for the router, what runs locally instead of zenohd.
#
# This is the thesis robot's topology. `mobman up --robot robot.yaml` runs any robot file on it:
# the controller hosts (alive host/...) make way for one `services.ctrl` host <group>_ctrl per
# group of the robot, ident (the Twil's identification) is left out, and the sim, recorder and
# supervisor get the robot file and its controllers.yaml (mobman.runtime.stack.robot_topology).

x-mobman:
  # Placements: which services share a process (`mobman up --placement NAME`, `mobman scenario …
  # --placement NAME`). `isolated` (every service its own process, as below) is what docker compose
  # runs; `colocated` runs the controller hosts inside the simulator's process (`services.sim
  # --colocate "<host command>"`), as gz_ros2_control runs the controller manager inside Gazebo.
  placements:
    colocated:
      sim: [twil_ctrl, wam_ctrl]

x-bus: &bus
  MOBMAN_BUS_MODE: peer
  MOBMAN_BUS_CONNECT: tcp/zenoh:7447
  MOBMAN_BUS_PREFIX: ${MOBMAN_PREFIX:-mobman}
  # What publishers do when a subscriber's link is full: block (lockstep: complete recordings, the
  # slowest subscriber paces the run) or drop (give MOBMAN_CONGESTION_CONTROL=drop together with
  # MOBMAN_SIM_MODE=realtime, as `mobman up --realtime` does: a frozen observer must not stall the
  # control loop). A realtime simulator drops whatever this says.
  MOBMAN_BUS_CONGESTION_CONTROL: ${MOBMAN_CONGESTION_CONTROL:-block}
  PYTHONUNBUFFERED: "1"

# The control path (the simulator in realtime mode, the controller hosts) runs under SCHED_FIFO at
# this priority when the process may (root or CAP_SYS_NICE; else a warning), so the observers'
# load never delays a tick (measured, realtime twil_wam isolated with every service: 53 % of
# owner-ticks fresh as ordinary processes, 100 % under SCHED_FIFO). 0 turns it off.
x-control: &control
  <<: *bus
  MOBMAN_RT_PRIORITY: ${MOBMAN_RT_PRIORITY:-10}

# A service is healthy once its liveliness token is on the bus (`python -m mobman.bus.health KEY`,
# ~0.2 s of CPU a check), so `depends_on: condition: service_healthy` orders start-up.
x-health: &health
  interval: 10s
  timeout: 8s
  retries: 3
  start_period: 120s

# The image: FROM $MOBMAN_BASE_IMAGE (python:3.11-slim), pip from PyPI, or from the wheels in
# $MOBMAN_WHEELHOUSE (a folder here) where containers reach no index (scripts/wheelhouse.sh).
x-build: &build
  context: .
  args:
    BASE_IMAGE: ${MOBMAN_BASE_IMAGE:-python:3.11-slim}
    WHEELHOUSE: ${MOBMAN_WHEELHOUSE:-}

x-service: &service
  image: mobman:latest
  build: *build
  restart: "no"
  depends_on: [zenoh]
  working_dir: /mobman

services:
  zenoh:
    image: eclipse/zenoh:1.10.0
    command: ["--listen", "tcp/0.0.0.0:7447", "--no-multicast-scouting"]
    ports: ["7447:7447"]
    x-mobman:
      role: router
      local: ["python", "-m", "services.router", "--listen", "tcp/${MOBMAN_ROUTER_HOST:-127.0.0.1}:${MOBMAN_ROUTER_PORT:-7447}", "--prefix", "${MOBMAN_PREFIX:-mobman}"]
      alive: router

  sim:
    <<: *service
    # last: its first tick finds the hosts and the supervisor ready, so the claim table comes within
    # a few ticks (started first, an unowned arm fell under zero effort while they came up)
    depends_on:
      zenoh: {condition: service_started}
      twil_ctrl: {condition: service_healthy}
      wam_ctrl: {condition: service_healthy}
      supervisor: {condition: service_healthy}
    command: ["python", "-m", "services.sim", "--world", "${MOBMAN_WORLD:-twil_wam}", "--mode", "${MOBMAN_SIM_MODE:-lockstep}"]
    environment: *control
    healthcheck: {<<: *health, test: ["CMD", "python", "-m", "mobman.bus.health", "sim"]}
    x-mobman: {alive: sim}

  twil_ctrl:
    <<: *service
    command: ["python", "-m", "services.twil_ctrl", "--config", "${MOBMAN_CONTROLLERS:-controllers.yaml}", "--robot-description", "${MOBMAN_WORLD:-twil_wam}.urdf"]
    environment: *control
    healthcheck: {<<: *health, test: ["CMD", "python", "-m", "mobman.bus.health", "host/twil_ctrl"]}
    x-mobman: {alive: host/twil_ctrl}

  wam_ctrl:
    <<: *service
    command: ["python", "-m", "services.wam_ctrl", "--config", "${MOBMAN_CONTROLLERS:-controllers.yaml}", "--robot-description", "${MOBMAN_WORLD:-twil_wam}.urdf"]
    environment: *control
    healthcheck: {<<: *health, test: ["CMD", "python", "-m", "mobman.bus.health", "host/wam_ctrl"]}
    x-mobman: {alive: host/wam_ctrl}

  ident:
    <<: *service
    command: ["python", "-m", "services.ident", "--robot", "twil"]
    environment: *bus
    healthcheck: {<<: *health, test: ["CMD", "python", "-m", "mobman.bus.health", "ident"]}
    x-mobman: {alive: ident}

  supervisor:
    <<: *service
    command: ["python", "-m", "services.supervisor", "--config", "${MOBMAN_CONTROLLERS:-controllers.yaml}"]
    environment: *bus
    healthcheck: {<<: *health, test: ["CMD", "python", "-m", "mobman.bus.health", "supervisor"]}
    x-mobman: {alive: supervisor}

  recorder:
    <<: *service
    profiles: [record]
    command: ["python", "-m", "services.recorder", "-a", "-o", "${MOBMAN_RECORD:-/mobman/out/stack.mcap}", "--world", "${MOBMAN_WORLD:-twil_wam}"]
    environment: *bus
    volumes: ["./out:/mobman/out"]
    healthcheck: {<<: *health, test: ["CMD", "python", "-m", "mobman.bus.health", "recorder"]}
    x-mobman: {alive: recorder}

  viewer:
    <<: *service
    profiles: [view]
    command: ["mobman", "view", "--world", "${MOBMAN_WORLD:-twil_wam}", "--save", "/mobman/out/live.rrd"]
    environment: *bus
    volumes: ["./out:/mobman/out"]
    x-mobman:
      alive: null
      local: ["mobman", "view", "--world", "${MOBMAN_WORLD:-twil_wam}", "--spawn"]

  cli:
    <<: *service
    profiles: [cli]
    command: ["mobman", "--help"]
    environment: *bus
    x-mobman: {alive: null}
