"""Who may do what on the bus: one grant per identity, rendered into Zenoh's own access control for the router.

The router authenticates every session by user name and password (``transport/auth/usrpwd``) and applies the
rendered ``access_control`` with ``default_permission: deny``: a message passes only if a rule of its sender's
(or receiver's) identity allows it and no rule denies it. Keys are relative to ``binpick/`` and get the stack's
namespace in front, as they travel on the wire (Zenoh's ``namespace`` option prefixes every key).

What the stack's grants say (``stack_policy``):
- a service (sim, recognition, grasp, path, cell, recorder, router) alone declares the queryables under
  ``<service>/**`` and replies there, and alone puts on ``<service>/**`` (its streams), ``tap/<service>/**``,
  ``log/<service>``, ``config/<service>`` and the liveliness token ``alive/<service>``;
- only the cell queries ``sim/*`` (moves the arm, resets the world, clears a protective stop), and it queries
  recognition, grasp and path;
- the recorder subscribes to everything and queries ``*/config`` (and ``router/drain``, its barrier at shutdown);
- ``operator`` (the CLI commands that drive the cell: demo, run, bench, replay --drive) queries ``cell/*``,
  recognition, grasp, path and ``recorder/status``, and reads the streams;
- ``readonly`` (status, live views) reads the streams and liveliness and nothing else;
- nobody but the recorder reads ``config/*`` or the taps of ``*/config`` (each process's argv);
- a fleet's cell ``cell<k>`` (``cell_grants``): ``cell<k>_sim`` serves ``cell<k>/sim/**``, ``cell<k>`` serves
  ``cell<k>/cell/**`` and alone queries ``cell<k>/sim/*``; both reach nothing of another cell; pooled workers
  keep their kind's identity and answer on ``<kind>/<worker>/<verb>`` too.
"""

from __future__ import annotations

import re
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, field_validator

ROUTER_CN = "binpick-router"  # common.security.tls signs the router certificate with this common name

__all__ = ["SERVICE_IDENTITIES", "Grant", "Policy", "cell_grants", "render_acl", "service_grant", "stack_policy"]

SERVICE_IDENTITIES = ("router", "recorder", "sim", "recognition", "grasp", "path", "cell")
_NAME = re.compile(r"^[a-z][a-z0-9_]{0,31}$")
_HIDDEN = ("config/**", "tap/*/config/**", "tap/*/*/config/**")  # each process's argv and config: the recorder's only
_ALL_MESSAGES = ("put", "delete", "declare_subscriber", "query", "declare_queryable", "reply",
                 "liveliness_token", "liveliness_query", "declare_liveliness_subscriber")


class Grant(BaseModel):
    """What one identity may do. Key expressions are relative to ``binpick/``."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    identity: str
    serves: tuple[str, ...] = Field((), description="services whose queryables, streams, taps, log, config "
                                    "and liveliness token this identity alone owns")
    queries: tuple[str, ...] = Field((), description="key expressions it may query")
    denied_queries: tuple[str, ...] = Field((), description="key expressions it may not query (wins)")
    subscribes: tuple[str, ...] = Field((), description="key expressions it may receive puts on")
    hidden: tuple[str, ...] = Field((), description="keys within ``subscribes`` it never receives (wins)")
    publishes: tuple[str, ...] = Field((), description="more key expressions it may put on")
    liveliness: bool = Field(True, description="may read liveliness tokens (get and subscribe)")
    everything: bool = Field(False, description="every message both ways: a router joining this one")

    @field_validator("identity")
    @classmethod
    def _identity(cls, v: str) -> str:
        if not _NAME.match(v):
            raise ValueError(f"identity must match {_NAME.pattern}, got '{v}'")
        return v


class Policy(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    grants: tuple[Grant, ...]

    def identities(self) -> tuple[str, ...]:
        return tuple(g.identity for g in self.grants)

    def with_grants(self, *grants: Grant) -> Policy:
        """This policy with ``grants`` added (replacing any of the same identity)."""
        names = {g.identity for g in grants}
        return Policy(grants=tuple(g for g in self.grants if g.identity not in names) + grants)


def service_grant(name: str, **more: Any) -> Grant:
    """A service that only does its own work (answers its queryables, publishes its streams)."""
    return Grant(identity=name, serves=(name,), **more)


def cell_grants(cell: str, planners: tuple[str, ...]) -> tuple[Grant, Grant]:
    """The two identities of one cell of a fleet: ``<cell>`` (its loop) and ``<cell>_sim`` (its hardware), each
    confined to the cell's own keys ``<cell>/...``: only ``<cell>`` moves ``<cell>``'s arm, and it reaches no
    other cell's."""
    loads = tuple(f"{k}/*/load" for k in ("recognition", "grasp", "path"))
    return (Grant(identity=f"{cell}_sim", serves=(f"{cell}/sim",)),
            Grant(identity=cell, serves=(f"{cell}/cell",), queries=(f"{cell}/sim/*", *planners),
                          denied_queries=("*/*/config",),
                          subscribes=(f"{cell}/sim/joint_state", f"{cell}/sim/truth", *loads)))


def stack_policy(cells: tuple[str, ...] = ()) -> Policy:
    """The grants of a binpick stack (see the module doc); ``cells``: the cells of a fleet (``cell0``, ...),
    each with its own identities (``cell_grants``) beside the single cell's."""
    planners = ("recognition/*", "grasp/*", "path/*")
    pooled = (*planners, "recognition/*/*", "grasp/*/*", "path/*/*")  # a pool's workers: <kind>/<worker>/<verb>
    return Policy(grants=(
        Grant(identity="router", serves=("router",), everything=True),
        service_grant("recorder", subscribes=("**",), queries=("*/config", "*/*/config", "router/drain")),
        service_grant("sim"),
        service_grant("recognition"),
        service_grant("grasp"),
        service_grant("path"),
        service_grant("cell", queries=("sim/*", *pooled), denied_queries=("*/*/config",),
                      subscribes=("sim/joint_state", "sim/truth", *(f"{p[:-2]}/*/load" for p in planners))),
        *(g for c in cells for g in cell_grants(c, pooled)),
        Grant(identity="operator", queries=("cell/*", "*/cell/*", "recorder/status", *pooled),
              denied_queries=("*/config", "*/*/config"), subscribes=("**",), hidden=_HIDDEN),
        Grant(identity="readonly", subscribes=("**",), hidden=_HIDDEN),
    ))


def _rule(rid: str, messages: tuple[str, ...], flow: str, keys: list[str], permission: str = "allow") -> dict:
    return {"id": rid, "messages": list(messages), "flows": [flow], "key_exprs": keys, "permission": permission}


def _rules_of(g: Grant, k) -> list[dict]:
    if g.everything:
        return [_rule("all-in", _ALL_MESSAGES, "ingress", [k("**")]),
                _rule("all-out", _ALL_MESSAGES, "egress", [k("**")])]
    out: list[dict] = []
    own = [k(f"{s}/**") for s in g.serves]
    if own:
        out += [_rule("serve", ("declare_queryable", "reply"), "ingress", own),
                _rule("answer", ("query",), "egress", own),
                _rule("token", ("liveliness_token",), "ingress",
                      [k(f"alive/{s}{w}") for s in g.serves for w in ("", "/*")])]
    # ``<s>/*``: a pooled worker of ``s`` (its log, config and token under ``<s>/<worker>``)
    puts = own + [k(p) for s in g.serves for p in (f"tap/{s}/**", f"log/{s}", f"log/{s}/*", f"config/{s}",
                                                     f"config/{s}/*")]
    puts += [k(p) for p in g.publishes]
    if puts:
        # a declared publisher sends only when it knows of a matching subscriber; a subscription's key (the
        # recorder's ``binpick/**``) must be included in the rule's, so this one names the whole tree
        out += [_rule("put", ("put",), "ingress", puts),
                _rule("see-subscribers", ("declare_subscriber",), "egress", [k("**")])]
    if g.queries:
        out += [_rule("query", ("query",), "ingress", [k(q) for q in g.queries]),
                _rule("replies", ("reply", "declare_queryable"), "egress", [k(q) for q in g.queries])]
    if g.denied_queries:
        out.append(_rule("no-query", ("query",), "ingress", [k(q) for q in g.denied_queries], "deny"))
    if g.subscribes:
        out += [_rule("subscribe", ("declare_subscriber",), "ingress", [k(s) for s in g.subscribes]),
                _rule("receive", ("put",), "egress", [k(s) for s in g.subscribes])]
    if g.hidden:
        out.append(_rule("hidden", ("put",), "egress", [k(h) for h in g.hidden], "deny"))
    if g.liveliness:
        out += [_rule("alive-read", ("liveliness_query", "declare_liveliness_subscriber"), "ingress",
                      [k("alive/**")]),
                _rule("alive-see", ("liveliness_token", "reply"), "egress", [k("alive/**")])]
    return out


def render_acl(policy: Policy, namespace: str = "") -> dict:
    """The router's ``access_control`` section for ``policy``, keys as they travel with ``namespace``."""
    prefix = f"{namespace}/binpick/" if namespace else "binpick/"

    def k(rel: str) -> str:
        return prefix + rel

    rules, subjects, policies = [], [], []
    for g in policy.grants:
        ids = []
        for r in _rules_of(g, k):
            r["id"] = f"{g.identity}:{r['id']}"
            rules.append(r)
            ids.append(r["id"])
        subjects.append({"id": g.identity, "usernames": [g.identity]})
        names = [g.identity]
        if g.everything:
            # a router this one joins authenticates it by password; the other way (this router connects to
            # another) the one seen is the listener, known by its certificate (TLS between hosts)
            subjects.append({"id": f"{g.identity}-cert", "cert_common_names": [ROUTER_CN]})
            names.append(f"{g.identity}-cert")
        if ids:
            policies.append({"id": g.identity, "rules": ids, "subjects": names})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}
