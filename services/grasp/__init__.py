"""Grasp planning service (phase 3, the paper's section 2.4): ``binpick/grasp/plan``.

``core.plan_grasps(GraspRequest, GraspConfig) -> GraspReply`` is the pure entry point; ``service.register``
wires it on the bus; ``bench.grasp_figures`` feeds ``binpick bench planning``.

The search, per target:
1. ``frames``: the hand's starting frame from the grasp axis (Fig. 7): X_E along the axis, Z_E = C from the
   circumference point closest to the reference (the TCP at the waiting posture) toward the axis; a square
   pillar snaps C to a face normal and takes its four face turns (grasps across either pair of faces).
2. ``patterns``: the five search patterns (Fig. 8) as one table of candidates (~800 for the cylinder,
   ~1,200 for the pillar), both hand directions along the axis. A mesh part: its own grasp set
   (``antipodal``: antipodal grasps sampled on its mesh, stored with the part or sampled at first use), and
   the five patterns only along a grasp axis its part file declares.
3. Cheap checks on all at once (``candidates``, ``checks``): too wide for the gripper (a mesh part: widths
   measured under the finger pads on its mesh, ``mesh_grip``; a pad touching nothing or an inclined face,
   or the hand entering the part, refused there), the table under the hand and its approach (a TCP whose
   fingertips would touch the table is backed off up to 15 mm).
4. In rank order, a chunk of distance-tied candidates at a time (``search``): the hand vs the cloud at the
   grasp and along the straight approach (``cloud``: exact, the swept volume of axis-aligned boxes moved
   along Z_E being a longer box), the hand and the approach vs the other fitted objects and the bin walls
   (``obstacles``, python-fcl), IK over all 8 branches with joint limits and the pre-grasp on the same
   branch (``reach``), the arm at grasp and pre-grasp (``arm``, ``select``); stop once enough grasps are
   accepted. Cloud points explained by a fitted object or wall are left to those exact checks; the table's
   points to the table check; isolated points are dropped as outliers.
5. ``rank``: the grasp closest to the robot (tie groups of 5 mm), then the preferred patterns, then phi_s;
   a grasp of a part's grasp set as if (1 - its quality) x 50 mm farther.
"""
