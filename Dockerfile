# One image for every service of docker-compose.yml (the command picks the service).
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 PIP_NO_CACHE_DIR=1 MPLBACKEND=Agg
WORKDIR /mobman

# Dependencies first (cached while only the sources change).
COPY pyproject.toml README.md ./
COPY mobman/__init__.py mobman/__init__.py
COPY services/__init__.py services/__init__.py
RUN pip install -q . && pip uninstall -q -y mobman

COPY . .
RUN pip install -q --no-deps -e . && python -c "import mobman, services.sim, zenoh, pybullet, pinocchio"

# Zenoh: peer mode, connect to the compose router (override with MOBMAN_BUS_* variables).
ENV MOBMAN_BUS_MODE=peer MOBMAN_BUS_CONNECT=tcp/zenoh:7447
CMD ["mobman", "--help"]
