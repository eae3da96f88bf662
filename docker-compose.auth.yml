# The authenticated deployment: every service logs in to the router with its own user name and
# password and the router enforces acl.yaml (mobman/data/config) (default deny: only the sim publishes joint
# states, only controller hosts publish efforts, only the supervisor installs claim tables, only
# the operator may call switch). Use it on top of docker-compose.yml:
#
#   mobman auth init secrets/                  # random passwords: secrets/users.txt, secrets/<user>.env
#   docker compose -f docker-compose.yml -f docker-compose.auth.yml up --build
#   docker compose -f docker-compose.yml -f docker-compose.auth.yml run --rm cli mobman control list
#
# All services run in client mode, so every message passes through the router and its policy;
# the router is this repository's Python router (services/router), which reads the roles file.
# tests/test_launch_auth.py checks this file against docker-compose.yml and mobman/data/config/acl.yaml.

x-client: &client
  MOBMAN_BUS_MODE: client
  MOBMAN_BUS_CONNECT: tcp/zenoh:7447
  MOBMAN_BUS_PREFIX: ${MOBMAN_PREFIX:-mobman}
  PYTHONUNBUFFERED: "1"

services:
  zenoh:
    image: mobman:latest
    build:
      context: .
      args:
        BASE_IMAGE: ${MOBMAN_BASE_IMAGE:-python:3.11-slim}
        WHEELHOUSE: ${MOBMAN_WHEELHOUSE:-}
    working_dir: /mobman
    command: ["python", "-m", "services.router", "--listen", "tcp/0.0.0.0:7447", "--prefix", "${MOBMAN_PREFIX:-mobman}",
              "--acl", "acl.yaml", "--users", "/run/secrets/users.txt"]
    volumes: ["./secrets/users.txt:/run/secrets/users.txt:ro"]
    # root, as eclipse/zenoh runs: `mobman auth init` writes users.txt readable by its owner only
    # (0600), and its owner on the host is rarely the image's uid 1000; the other services get
    # their one password through env_file, which compose reads on the host
    user: root
  sim:
    environment: *client
    env_file: [secrets/sim.env]
  twil_ctrl:
    environment: *client
    env_file: [secrets/twil_ctrl.env]
  wam_ctrl:
    environment: *client
    env_file: [secrets/wam_ctrl.env]
  ident:
    environment: *client
    env_file: [secrets/ident.env]
  supervisor:
    environment: *client
    env_file: [secrets/supervisor.env]
  recorder:
    environment: *client
    env_file: [secrets/recorder.env]
  viewer:
    environment: *client
    env_file: [secrets/viewer.env]
  cli:
    environment: *client
    env_file: [secrets/operator.env]
