"""Authenticated deployment.

Roles (config/acl.yaml) → the router's Zenoh access-control config, and the user/password
credentials of every service.

The router sees every message (all services connect to it in client mode), so it is where the
policy is enforced: default deny, and per role an allow rule for each verb:

| verb | Zenoh messages allowed |
|---|---|
| publish | ``put``, ``delete`` in; ``declare_subscriber`` out (publishers send only to known subscribers) |
| subscribe | ``declare_subscriber`` in; ``put``, ``delete`` out to the role |
| serve | ``declare_queryable``, ``reply`` in; ``query`` out |
| call | ``query`` in; ``reply`` out |
| alive | ``liveliness_token`` in |
| watch | ``declare_liveliness_subscriber``, ``liveliness_query`` in; ``liveliness_token``, ``reply`` out |

Every typed publisher also declares a liveliness token ``{p}/_pub/<session>/<schema>/<key>``
(:meth:`mobman.bus.Keys.publisher_token`, read by ``mobman topic list``). A role may declare the
tokens of exactly what it may publish: each ``publish`` key ``{p}/K`` grants ``alive`` on
``{p}/_pub/*/*/K``, so a token can never claim a publisher the router would not let through.
"""

from __future__ import annotations

import secrets
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from mobman.bus.keys import PUBLISHER_TOKENS
from mobman.errors import ConfigError
from mobman.resources import config_path

VERBS: dict[str, list[tuple[str, list[str]]]] = {
    # A declared publisher only sends when it knows of a matching subscriber, so the publisher
    # must also see the subscribers' declarations.
    "publish": [("ingress", ["put", "delete"]), ("egress", ["declare_subscriber"])],
    "subscribe": [("ingress", ["declare_subscriber"]), ("egress", ["put", "delete"])],
    "serve": [("ingress", ["declare_queryable", "reply"]), ("egress", ["query"])],
    "call": [("ingress", ["query"]), ("egress", ["reply"])],
    "alive": [("ingress", ["liveliness_token"])],
    "watch": [
        ("ingress", ["declare_liveliness_subscriber", "liveliness_query"]),
        ("egress", ["liveliness_token", "reply"]),
    ],
}


@dataclass(frozen=True)
class Role:
    """A set of users and what they may do (verb → key expressions, ``{p}`` = prefix)."""

    name: str
    users: tuple[str, ...]
    grants: dict[str, tuple[str, ...]]


def load_roles(path: str | Path) -> list[Role]:
    """Read ``config/acl.yaml``.

    Raises:
        ConfigError: Unknown verb, missing users, or a malformed file.
    """
    data = yaml.safe_load(config_path(path).read_text()) or {}
    roles_data = data.get("roles")
    if not isinstance(roles_data, dict) or not roles_data:
        raise ConfigError("roles", "a table of roles", roles_data, source=str(path))
    roles = []
    seen_users: dict[str, str] = {}
    for name, spec in roles_data.items():
        if not isinstance(spec, dict):
            raise ConfigError(f"roles.{name}", "a table", spec, source=str(path))
        users = tuple(spec.get("users") or ())
        if not users:
            raise ConfigError(
                f"roles.{name}.users", "at least one user name", users, source=str(path)
            )
        for user in users:
            if user in seen_users:
                raise ConfigError(
                    f"roles.{name}.users",
                    f"a user in one role only ({user} is in {seen_users[user]})",
                    user,
                )
            seen_users[user] = name
        grants = {}
        for verb, keys in spec.items():
            if verb == "users":
                continue
            if verb not in VERBS:
                raise ConfigError(
                    f"roles.{name}.{verb}",
                    "one of users, " + ", ".join(VERBS),
                    verb,
                    source=str(path),
                )
            grants[verb] = tuple(keys)
        roles.append(Role(name, users, grants))
    return roles


def access_control(roles: list[Role], prefix: str) -> dict[str, Any]:
    """The router's ``access_control`` configuration for ``roles`` under ``prefix``."""
    rules: list[dict[str, Any]] = []
    subjects: list[dict[str, Any]] = []
    policies: list[dict[str, Any]] = []
    for role in roles:
        rule_ids = []
        for verb, keys in with_publisher_tokens(role.grants).items():
            key_exprs = [k.replace("{p}", prefix) for k in keys]
            for flow, messages in VERBS[verb]:
                rule_id = f"{role.name}:{verb}:{flow}"
                rules.append(
                    {
                        "id": rule_id,
                        "permission": "allow",
                        "flows": [flow],
                        "messages": messages,
                        "key_exprs": key_exprs,
                    }
                )
                rule_ids.append(rule_id)
        subjects.append({"id": f"subject:{role.name}", "usernames": list(role.users)})
        if rule_ids:
            policies.append(
                {
                    "id": f"policy:{role.name}",
                    "rules": rule_ids,
                    "subjects": [f"subject:{role.name}"],
                }
            )
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }


def with_publisher_tokens(grants: dict[str, tuple[str, ...]]) -> dict[str, tuple[str, ...]]:
    """``grants`` plus the ``alive`` grants of the publisher tokens of what they may publish.

    ``{p}/K`` → ``{p}/_pub/*/*/K``, see the module docstring.
    """
    published = grants.get("publish", ())
    if not published:
        return grants
    head = "{p}/"
    tokens = tuple(
        f"{{p}}/{PUBLISHER_TOKENS}/*/*/{key[len(head) :]}"
        for key in published
        if key.startswith(head)
    )
    out = dict(grants)
    out["alive"] = (*grants.get("alive", ()), *tokens)
    return out


def write_credentials(
    roles: list[Role], directory: str | Path, router_user: str = "router"
) -> dict[str, str]:
    """Create random passwords for every user (and the router) in ``directory``.

    Writes ``users.txt`` (the router's ``user:password`` dictionary) and one ``<user>.env`` per
    user with ``MOBMAN_BUS_USER`` / ``MOBMAN_BUS_PASSWORD`` for compose's ``env_file``.
    Returns user → password.
    """
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    passwords = {user: secrets.token_urlsafe(18) for role in roles for user in role.users}
    passwords[router_user] = secrets.token_urlsafe(18)
    (out / "users.txt").write_text("".join(f"{u}:{p}\n" for u, p in passwords.items()))
    for user, password in passwords.items():
        (out / f"{user}.env").write_text(
            f"MOBMAN_BUS_USER={user}\nMOBMAN_BUS_PASSWORD={password}\n"
        )
    for path in out.iterdir():
        path.chmod(0o600)
    return passwords


def router_overrides(
    roles: list[Role], prefix: str, users_file: str | Path | None
) -> dict[str, Any]:
    """Native Zenoh config entries of an authenticating, access-controlling router."""
    entries: dict[str, Any] = {"access_control": access_control(roles, prefix)}
    if users_file:
        entries["transport/auth/usrpwd/dictionary_file"] = str(users_file)
    return entries
