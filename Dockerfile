# One image for every service of docker-compose.yml (the command picks the service).
#
#   docker build -t mobman .                                   # FROM python:3.11-slim, pip from PyPI
#   bash scripts/base-image.sh && bash scripts/wheelhouse.sh   # no registry, no index in containers
#   docker build -t mobman --build-arg BASE_IMAGE=mobman-base:bookworm --build-arg WHEELHOUSE=wheelhouse .
#
# BASE_IMAGE: any Debian-based image with python3 (python:3.11-slim, or a bare bookworm minbase
# made with debootstrap where registries cannot be reached: scripts/base-image.sh).
# WHEELHOUSE: a folder of the build context holding every wheel (scripts/wheelhouse.sh: pip
# download for Python 3.11), for sites whose containers reach no package index; empty = PyPI.
ARG BASE_IMAGE=python:3.11-slim
FROM ${BASE_IMAGE}
ARG WHEELHOUSE=""
# EXTRAS: pip extras of mobman installed in the image (viz: rerun-sdk, for the compose `viewer`
# service's `mobman view`; empty: services only, about 700 MB smaller).
ARG EXTRAS="viz"

ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1 MPLBACKEND=Agg \
    VIRTUAL_ENV=/opt/venv PATH=/opt/venv/bin:$PATH

# The system libraries the wheels need (pinocchio's wheel links libgomp.so.1, which slim images
# lack), and venv where the base is Debian's own python3.
RUN apt-get update \
 && apt-get install -y --no-install-recommends libgomp1 $(python3 -c "import ensurepip" 2>/dev/null || echo python3-venv) \
 && rm -rf /var/lib/apt/lists/* \
 && python3 -m venv /opt/venv \
 && useradd --create-home --uid 1000 --shell /usr/sbin/nologin mobman

WORKDIR /mobman

# Dependencies first (cached while only the sources change). With WHEELHOUSE the COPY also brings
# the wheels; without it, only pyproject.toml lands in /tmp/wheels.
COPY pyproject.toml ${WHEELHOUSE} /tmp/wheels/
COPY pyproject.toml README.md ./
COPY mobman/__init__.py mobman/__init__.py
COPY services/__init__.py services/__init__.py
RUN set -e; index=""; if [ -n "${WHEELHOUSE}" ]; then index="--no-index --find-links /tmp/wheels"; fi; \
    pip install -q $index --upgrade pip setuptools wheel 2>/dev/null || true; \
    spec=.; if [ -n "${EXTRAS}" ]; then spec=".[${EXTRAS}]"; fi; \
    pip install -q $index "$spec" && pip uninstall -q -y mobman && rm -rf /tmp/wheels

# The sources (not `COPY . .`: a wheelhouse in the context must not land in the image).
COPY mobman mobman
COPY services services
# mobman/data/docker-compose.yml (package data: the topology of `mobman up`) links to this file.
COPY docker-compose.yml docker-compose.yml
RUN pip install -q --no-index --no-build-isolation --no-deps -e . \
 && python -c "import mobman, services.sim, zenoh, pybullet, pinocchio" \
 && python -c "from mobman import resources as r; r.robot_file('twil_wam.urdf'); r.config_file('controllers.yaml'); assert (r.data_dir() / 'docker-compose.yml').is_file()" \
 && mkdir -p /mobman/out && chown mobman:mobman /mobman/out

USER mobman

# Zenoh: peer mode, connect to the compose router (override with MOBMAN_BUS_* variables).
ENV MOBMAN_BUS_MODE=peer MOBMAN_BUS_CONNECT=tcp/zenoh:7447
CMD ["mobman", "--help"]
