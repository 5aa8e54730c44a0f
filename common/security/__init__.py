"""Security of the bus: credentials per identity, the access-control policy the router enforces, TLS
certificates. See docs/SECURITY.md."""

from common.security.credentials import Credentials, Identity, ensure_credentials, rotate_credentials
from common.security.policy import SERVICE_IDENTITIES, Grant, Policy, render_acl, service_grant, stack_policy

__all__ = ["SERVICE_IDENTITIES", "Credentials", "Grant", "Identity", "Policy", "ensure_credentials",
           "render_acl", "rotate_credentials", "service_grant", "stack_policy"]
