"""Recognition service (phases 1b-2 of Hikizu et al. 2016): find known objects in merged LRF scans.

``core.recognize(RecognizeRequest, RecognitionConfig) -> RecognizeReply`` is the pure entry point;
``service.register(bus, cfg)`` serves it on ``binpick/recognition/recognize``; ``bench`` is
``binpick bench recognition DIR``.

Two modes (``RecognitionConfig.mode`` or ``RecognizeRequest.mode``):

- ``paper`` (``paper.py``): the published method, reproducible — random starts, point-to-point ICP of the
  model onto the measured points with only the model points facing a viewpoint (Eq. 2, re-evaluated every
  iteration), e by Eq. 1, results under the 10 mm threshold kept; counts tried / converged / under.
- ``robust`` (default, ``search.py``):
  1. preprocessing (``preprocess.py``): merge, crop, downsample, isolated voxels out, normals toward each
     point's own sensor origin, environment planes out (``planes.py``: larger than any model, bounding the
     scene, in a table-and-walls layout, with or without the floor among the points; a thin wall seen from
     both sides goes with both faces, its inner one the environment) — their points stay as free-space
     evidence;
  2. hypotheses (``hypotheses.py``): measured points offset inward by the model's inradius gather on its
     axis; local PCA (and the measured normals) give axis lines, their support the centre, normals the
     roll; two rounds (the second on what the first left unexplained), plus model swaps;
  3. coarse then fine point-to-plane fits on the model's exact normals, each measured point matched only
     to model points facing its own origin (Eq. 2 per point), Tukey weights (``icp.py``);
  4. verification (``verify.py``): explained points (tight fits score more), Eq. 2 support, free space —
     rays that pass through the solid, measured points it would hide, no sinking into the table or sitting
     just behind a wall; an axial search (``axial.py``) places long objects along their axis (scored on a
     cylinder's or pillar's exact surface and normals, the middle of a plateau of equal scores: with no end
     cap seen, only the side points' extent says where the object ends);
  5. NMS of symmetric duplicates, greedy selection by explained points, joint refinement with exclusive
     point ownership (``select.py``, ``search.py``).
  Warm start (``RecognizeRequest.prior``, ``prior.py``): the previous scan's detections are fitted and
  verified first (a picked or moved object fails like any hypothesis; a verified prior must stay near its
  old pose), and steps 2-3 run only on the connected patches they leave unexplained. No prior: as above.

Output poses are ``ObjectModel.canonical_pose`` (``common.parts``): with an end-for-end flip, z points up
(ties by x, then y); a cylinder's x is the unit vector perpendicular to z nearest base +x; a pillar's x is
the face normal nearest to up. Detections are ordered upper first (highest centre first). Lengths in metres
except ``e_mm``.
"""
