# For sites that cannot pull eclipse/zenoh: the router is this repository's Python router
# (services/router), from the mobman image itself. Use it on top of docker-compose.yml:
#
#   docker compose -f docker-compose.yml -f docker-compose.local-router.yml up --build
#
# scripts/compose-test.sh runs the stack this way.

services:
  zenoh:
    image: mobman:latest
    build:
      context: .
      args:
        BASE_IMAGE: ${MOBMAN_BASE_IMAGE:-python:3.11-slim}
        WHEELHOUSE: ${MOBMAN_WHEELHOUSE:-}
    working_dir: /mobman
    command: ["python", "-m", "services.router", "--listen", "tcp/0.0.0.0:7447", "--prefix", "${MOBMAN_PREFIX:-mobman}"]
    environment:
      MOBMAN_BUS_PREFIX: ${MOBMAN_PREFIX:-mobman}
    healthcheck:
      test: ["CMD", "python", "-m", "mobman.bus.health", "router"]
      interval: 10s
      timeout: 8s
      retries: 3
      start_period: 60s
