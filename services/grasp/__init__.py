"""Grasp planning service (phase 3, the paper's section 2.4): the axis-based search of Figs. 6-8 with the hand
interference model of Figs. 9-10, exact checks against the fitted objects and the bin, swept approach,
reachability by IK and the arm at grasp and pre-grasp.

``core.plan_grasps`` is the pure entry point; ``service.register`` wires it on ``binpick/grasp/plan``.
"""
