#!/usr/bin/env bash
# The compose deployment, built and run for real: bash scripts/compose-test.sh [--auth]
#
#  1. installs docker.io (and Debian's docker-compose when no `docker compose` plugin exists);
#     MOBMAN_COMPOSE=v2 insists on Compose v2 (the `docker compose` plugin, else Debian's v2 build,
#     fetched from Debian's archive into $MOBMAN_CACHE), v1 on Debian's docker-compose 1.29;
#  2. starts dockerd when none runs (and stops it at the end);
#  3. builds the base image with debootstrap when $BASE_IMAGE is absent, and a wheelhouse on the
#     host (containers reach no package index here); both are cached in $MOBMAN_CACHE;
#  4. builds the image, brings the stack up with the recorder, on the local-router override;
#  5. from the host: lists the controllers, switches to backstepping and sends it a goal;
#  6. from the cli container: lists the controllers;
#  7. kills the wam_ctrl container mid-motion: the supervisor reports the lost host and falls back;
#  8. docker compose down;
#  9. validates the MCAP written to ./out through the volume, and that nothing is left.
# --auth: the same on top of docker-compose.auth.yml (every service logs in, the router enforces
# mobman/data/config/acl.yaml): passwords from `mobman auth init` (into secrets/, removed after unless it was
# there), the host's CLI logs in as the operator, and a session without credentials, from the
# host and from a container, is refused.
# Prints one summary line with the timings. Needs root (apt, dockerd).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
CACHE=${MOBMAN_CACHE:-$HOME/.cache/mobman}
BASE_IMAGE=${BASE_IMAGE:-mobman-base:bookworm}
PROJECT=${COMPOSE_PROJECT:-mobmantest}
RECORD=out/compose-test.mcap
t0=$(date +%s)
stamp() { echo $(( $(date +%s) - t0 )); }
say() { echo "compose-test [$(stamp) s]: $*"; }

AUTH=""
for arg in "$@"; do
  case "$arg" in
    --auth) AUTH=yes ;;
    *) echo "usage: $0 [--auth]" >&2; exit 2 ;;
  esac
done
FLAVOUR=${MOBMAN_COMPOSE:-auto}
case "$FLAVOUR" in auto|v1|v2) ;; *) echo "MOBMAN_COMPOSE=$FLAVOUR: use auto, v1 or v2" >&2; exit 2 ;; esac
apt_install() { DEBIAN_FRONTEND=noninteractive apt-get install -y -q "$@" >/dev/null || { apt-get update -q >/dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y -q "$@" >/dev/null; }; }

# 1. the tools
if ! command -v dockerd >/dev/null; then
  say "installing docker.io"
  apt_install docker.io
fi
command -v debootstrap >/dev/null || apt_install debootstrap  # for scripts/base-image.sh
# Compose v2 from Debian's archive (trixie ships it; bookworm only has 1.29): its static binary
# runs as a standalone docker-compose on any Debian
compose_v2() {
  local bin="$CACHE/compose-v2/docker-compose"
  if [ ! -x "$bin" ]; then
    say "fetching Debian's docker-compose v2"
    local tmp; tmp=$(mktemp -d)
    curl -fsSL -m 120 -o "$tmp/Packages.xz" http://deb.debian.org/debian/dists/trixie/main/binary-amd64/Packages.xz
    local file; file=$(xz -dc "$tmp/Packages.xz" | awk '/^Package: docker-compose$/{p=1} p&&/^Filename:/&&!f{print $2; f=1}')
    curl -fsSL -m 300 -o "$tmp/dc.deb" "http://deb.debian.org/debian/$file"
    dpkg-deb -x "$tmp/dc.deb" "$tmp/x"
    mkdir -p "$CACHE/compose-v2" && install -m 755 "$tmp/x/usr/libexec/docker/cli-plugins/docker-compose" "$bin"
    rm -rf "$tmp"
  fi
  COMPOSE=("$bin")
}
if [ "$FLAVOUR" != v1 ] && docker compose version >/dev/null 2>&1; then
  COMPOSE=(docker compose)
elif [ "$FLAVOUR" = v2 ]; then
  compose_v2
else
  command -v docker-compose >/dev/null || { say "installing docker-compose"; apt_install docker-compose; }
  COMPOSE=(docker-compose)
  v1_version=$(docker-compose version 2>/dev/null || true)  # into a variable: grep -q ending a pipe early is a SIGPIPE under pipefail
  if [ "$FLAVOUR" = v1 ] && [[ "$v1_version" != *"version 1."* ]]; then
    say "FAILED: MOBMAN_COMPOSE=v1 but $(command -v docker-compose) is not Compose 1.x"; exit 1
  fi
fi
compose_version=$("${COMPOSE[@]}" version 2>/dev/null || true)
compose_version=$(grep -o -E '[0-9]+\.[0-9]+\.[0-9]+' <<<"$compose_version" | head -1 || true)
say "compose: ${COMPOSE[*]} $compose_version${AUTH:+, authenticated}"

# 2. the engine
STARTED_DOCKERD=""
if ! docker info >/dev/null 2>&1; then
  say "starting dockerd"
  dockerd >/tmp/mobman-dockerd.log 2>&1 &
  STARTED_DOCKERD=$!
  for _ in $(seq 60); do docker info >/dev/null 2>&1 && break; sleep 1; done
fi
if [ -n "$AUTH" ]; then
  FILES=(-f docker-compose.yml -f docker-compose.auth.yml)  # its router is the image's Python one
else
  FILES=(-f docker-compose.yml -f docker-compose.local-router.yml)
fi
dc() { "${COMPOSE[@]}" -p "$PROJECT" "${FILES[@]}" "$@"; }
MADE_SECRETS=""
cleanup() {
  dc --profile record --profile cli down -v --remove-orphans >/dev/null 2>&1 || true
  rm -rf "$ROOT/wheelhouse"
  if [ -n "$MADE_SECRETS" ]; then rm -rf "$ROOT/secrets"; fi
  if [ -n "$STARTED_DOCKERD" ]; then kill "$STARTED_DOCKERD" 2>/dev/null || true; wait "$STARTED_DOCKERD" 2>/dev/null || true; fi
}
trap cleanup EXIT
t_tools=$(stamp)

# 3. base image and wheelhouse (cached)
bash scripts/base-image.sh "$BASE_IMAGE" | sed "s/^/compose-test [$(stamp) s]: /"
PY=${PYTHON:-python3}
[ -x "$ROOT/.venv/bin/python" ] && PY="$ROOT/.venv/bin/python"
bash scripts/wheelhouse.sh "$CACHE/wheelhouse" | sed "s/^/compose-test [$(stamp) s]: /"
rm -rf "$ROOT/wheelhouse" && cp -al "$CACHE/wheelhouse" "$ROOT/wheelhouse" 2>/dev/null || cp -r "$CACHE/wheelhouse" "$ROOT/wheelhouse"
t_base=$(stamp)

# 4. image and stack
say "building mobman:latest FROM $BASE_IMAGE"
docker build -q -t mobman:latest --build-arg BASE_IMAGE="$BASE_IMAGE" --build-arg WHEELHOUSE=wheelhouse . >/dev/null
rm -rf "$ROOT/wheelhouse"
t_build=$(stamp)
mkdir -p out && chmod a+rwx out && rm -f "$RECORD"
export MOBMAN_RECORD=/mobman/$RECORD
MOBMAN=("$PY" -m mobman.cli)
unset MOBMAN_CONNECT MOBMAN_BUS_USER MOBMAN_BUS_PASSWORD
if [ -n "$AUTH" ] && [ ! -f secrets/users.txt ]; then
  MADE_SECRETS=yes
  "${MOBMAN[@]}" auth init secrets/ >/dev/null
fi
if ! dc --profile record up -d >/tmp/mobman-compose-up.log 2>&1; then
  tail -20 /tmp/mobman-compose-up.log; dc ps; say "FAILED: the stack did not come up"; exit 1
fi
t_up=$(stamp)
say "stack up"

# 5. from the host (the router's port is published on 7447)
if [ -n "$AUTH" ]; then
  # no credentials: the router refuses the session
  if MOBMAN_BUS_MODE=client "${MOBMAN[@]}" control list --wait 5 >/tmp/mobman-compose-anon.log 2>&1; then
    cat /tmp/mobman-compose-anon.log; say "FAILED: a session without credentials listed the controllers"; exit 1
  fi
  say "refused without credentials: $(grep -m1 -o 'error:.*' /tmp/mobman-compose-anon.log | cut -c1-80)"
  set -a; source secrets/operator.env; set +a  # the operator's CLI
  export MOBMAN_BUS_MODE=client
fi
"${MOBMAN[@]}" control list --wait 30 | grep twil_backstepping >/dev/null
"${MOBMAN[@]}" control switch --activate twil_backstepping --deactivate twil_effort >/dev/null
"${MOBMAN[@]}" control goal twil_backstepping 1 1 1.5708 --wait --timeout 180 --json > /tmp/mobman-compose-goal.json
goal_line=$("$PY" -c "import json; r=json.load(open('/tmp/mobman-compose-goal.json')); print(f\"goal {r['outcome']} {r['errors']['distance_m']*100:.1f} cm in {r['elapsed_s']:.0f} s\")")
t_goal=$(stamp)
say "$goal_line"

# 6. from the cli container
dc --profile cli run --rm cli mobman control list | grep wam_gravity_hold >/dev/null
say "cli container lists the controllers"
if [ -n "$AUTH" ]; then
  # a container on the stack's network without credentials
  network=$(docker network ls -q --filter "label=com.docker.compose.project=$PROJECT")
  network=${network%%$'\n'*}
  if docker run --rm --network "$network" -e MOBMAN_BUS_MODE=client -e MOBMAN_BUS_CONNECT=tcp/zenoh:7447 \
      mobman:latest mobman control list --wait 5 >/tmp/mobman-compose-anon.log 2>&1; then
    cat /tmp/mobman-compose-anon.log; say "FAILED: a container without credentials listed the controllers"; exit 1
  fi
  say "a container without credentials is refused"
fi

# 7. kill wam_ctrl mid-motion
"${MOBMAN[@]}" control switch --activate wam_trajectory --deactivate wam_gravity_hold >/dev/null
("${MOBMAN[@]}" control goal wam_trajectory home --wait --timeout 30 >/dev/null 2>&1 || true) &
goal_pid=$!
sleep 0.3
docker kill "$(dc ps -q wam_ctrl)" >/dev/null
detected=""
for _ in $(seq 30); do
  if dc logs supervisor 2>&1 | grep "host_lost.*wam_ctrl\|wam_ctrl.*lost" >/dev/null; then detected=yes; break; fi
  sleep 0.5
done
[ -n "$detected" ] || { dc logs supervisor | tail -20; say "FAILED: the supervisor did not report the killed wam_ctrl"; exit 1; }
wait "$goal_pid" || true  # only the goal: a bare `wait` would also wait for the dockerd this script started
say "killed wam_ctrl: $(dc logs supervisor 2>&1 | grep -o 'host_lost.*' | head -1 | cut -c1-100 || true)"

# 8. down
dc --profile record --profile cli down -v --remove-orphans >/dev/null 2>&1
t_down=$(stamp)

# 9. the recording and leftovers
"${MOBMAN[@]}" bag info "$RECORD" --json > /tmp/mobman-compose-info.json
rec_line=$("$PY" -c "import json; i=json.load(open('/tmp/mobman-compose-info.json')); assert i['finished'] and i['messages'] > 10000, i; print(f\"recording {i['messages']} messages, {i['duration_s']:.0f} s, lost {i['lost']}, gaps {i['gaps']}\")")
left=$(docker ps -aq --filter "label=com.docker.compose.project=$PROJECT" | wc -l)
nets=$(docker network ls -q --filter "label=com.docker.compose.project=$PROJECT" | wc -l)
vols=$(docker volume ls -q --filter "label=com.docker.compose.project=$PROJECT" | wc -l)
[ "$left$nets$vols" = "000" ] || { say "FAILED: left behind: $left containers, $nets networks, $vols volumes"; exit 1; }
echo "compose-test${AUTH:+ --auth}: ok with ${COMPOSE[*]##*/} $compose_version in $(stamp) s (tools ${t_tools} s, base+wheels $((t_base - t_tools)) s, build $((t_build - t_base)) s, up $((t_up - t_build)) s, $goal_line at $((t_goal - t_up)) s, down at ${t_down} s); $rec_line; nothing left"
