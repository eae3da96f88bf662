"""docker-compose.auth.yml: every service of the topology logs in as a user that config/acl.yaml knows."""

from __future__ import annotations

from pathlib import Path

import yaml

from mobman import CONFIG_DIR
from mobman.bus.acl import load_roles

ROOT = Path(__file__).resolve().parents[1]  # the checkout: compose files are deployment files
AUTH = ROOT / "docker-compose.auth.yml"
BASE = ROOT / "docker-compose.yml"


def test_every_service_of_the_topology_has_credentials_of_a_known_user():
    """Each service of docker-compose.yml is overridden with client mode and the env file of a user in acl.yaml."""
    base = yaml.safe_load(BASE.read_text())["services"]
    auth = yaml.safe_load(AUTH.read_text())["services"]
    users = {u for role in load_roles(CONFIG_DIR / "acl.yaml") for u in role.users}
    assert set(auth) == set(base)
    for name, spec in auth.items():
        if name == "zenoh":
            continue
        assert spec["environment"]["MOBMAN_BUS_MODE"] == "client", name
        (env_file,) = spec["env_file"]
        assert Path(env_file).stem in users, (name, env_file)


def test_router_enforces_the_roles_file_with_authentication():
    """The authenticated router runs services.router with --acl acl.yaml (the packaged roles file) and a users dictionary."""
    router = yaml.safe_load(AUTH.read_text())["services"]["zenoh"]
    command = router["command"]
    assert command[:3] == ["python", "-m", "services.router"]
    assert command[command.index("--acl") + 1] == "acl.yaml"
    assert "--users" in command
    assert (CONFIG_DIR / command[command.index("--acl") + 1]).is_file()
