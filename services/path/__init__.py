"""The path planning service (phase 4, the paper's section 2.5): IK branches, phi_s, sub-targets, checked
against the cloud; ``plan_path(request, cfg) -> PathReply`` served at ``binpick/path/plan``."""
