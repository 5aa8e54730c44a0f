"""Messages of the recognition phase (phase 2): ``binpick/recognition/recognize``."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from common.messages.base import Float32Array, Part, Pose, Reply, Request

__all__ = [
    "Detection",
    "Fit",
    "HypothesisCounts",
    "RecognizeReply",
    "RecognizeRequest",
    "Scan",
    "StageTimings",
]


class Scan(Part):
    """One view: measured points and the sensor origin each was measured from, both in the base frame [m]."""

    points: Float32Array(3) = Field(description="(N, 3) measured points [m], base frame")
    origins: Float32Array(3) = Field(description="(N, 3) sensor origin of each point [m], base frame")


class Detection(Part):
    """One recognised object. ``T_base_object`` is in the model's canonical symmetric representative
    (``common.parts.ObjectModel.canonical_pose``)."""

    model_id: str
    T_base_object: Pose
    e_mm: float = Field(description="the paper's error e (Eq. 1) at the final pose [mm]")
    n_model_points: int = Field(ge=0, description="N of Eq. 1: model points facing a viewpoint (Eq. 2)")
    inlier_fraction: float = Field(ge=0, le=1, description="share of those N within the inlier distance")
    n_explained: int = Field(ge=0, description="measured points explained by this object")
    see_through: float = Field(ge=0, le=1, description="share of evidence from rays that pass through it")


class Fit(Part):
    """One start of the paper's multi-start ICP where it ended (section 3.1: the 36 converged results of which
    Fig. 14 shows examples), for evaluating its results against a truth. ``T_base_object`` is the fitted pose
    as it came out (not canonicalised)."""

    model_id: str
    T_base_object: Pose
    e_mm: float = Field(ge=0, description="the paper's error e (Eq. 1) at the end of the fit [mm]")
    n_model_points: int = Field(ge=0, description="N of Eq. 1: model points facing a viewpoint (Eq. 2)")
    converged: bool = Field(description="e stopped changing within the iteration budget")
    under_threshold: bool = Field(description="converged with e below the threshold")


class RecognizeRequest(Request):
    """Find instances of the given models in the merged scans."""

    scans: list[Scan] = Field(description="the views to merge (the paper: front, up, left, right)")
    model_ids: list[str] = Field(min_length=1, description="model ids to look for (catalogue keys)")
    models: dict[str, dict] = Field(
        default_factory=dict, description="optional specs overriding the catalogue: id -> "
        "{'shape': 'cylinder', 'radius_m', 'length_m'} | {'shape': 'square_pillar', 'side_m', 'length_m'}")
    mode: Literal["default", "robust", "paper"] = Field(
        "default", description="'paper': the published multi-start ICP; 'robust': ours; 'default': config")
    max_objects: int = Field(20, ge=1, le=200, description="at most this many detections")
    seed: int | None = Field(None, description="random seed; None: the service's configured seed")
    crop_min_m: tuple[float, float, float] | None = Field(
        None, description="crop box lower corner [m], base frame, for this request (the cell's workspace, e.g. the "
        "bin); with crop_max_m it replaces the service's configured box; None: the configured one")
    crop_max_m: tuple[float, float, float] | None = Field(None, description="crop box upper corner [m], base")
    report_fits: bool = Field(False, description="paper mode: also return every start's fit (``fits``), for "
                              "evaluating the multi-start against a truth (Fig. 14)")
    paper_seeding: Literal["random", "axis"] = Field(
        "random", description="paper mode's starts: 'random', the paper's (random poses at random measured "
        "points); 'axis', the robust mode's axis seeds with the paper's ICP, Eqs. 1-2 and threshold (what the "
        "seeding alone changes)")
    prior: list[Detection] = Field(
        default_factory=list, description="warm start: the previous scan's detections of the same scene (e.g. "
        "the last cycle's, before a pick). Each pose is tried first, for every requested model, and verified "
        "like any hypothesis (a picked or moved object simply fails); the usual search then runs only where "
        "the cloud is not explained by the verified priors. Empty: a cold search. Robust mode only")
    confirm_prior: bool = Field(False, description="robust mode with a prior: a prior that passes verification "
                                "at its pose with its Eq. 2 error under the service's bound keeps its pose "
                                "unfitted (a part that did not move); the rest are fitted as a warm start")
    search_boxes_m: list[tuple[tuple[float, float, float], tuple[float, float, float]]] = Field(
        default_factory=list, max_length=512, description="robust mode: search for new parts only among the "
        "points inside these boxes ((min xyz, max xyz) [m], base; e.g. where the pile changed since the prior "
        "was seen); the priors are verified wherever they are. Empty: everywhere")


class HypothesisCounts(Part):
    """As the paper reports them (36 converged, 11 under the threshold)."""

    tried: int = Field(0, ge=0)
    converged: int = Field(0, ge=0)
    under_threshold: int = Field(0, ge=0, description="converged with e below the threshold")


class StageTimings(Part):
    """Wall time of each stage [s]."""

    preprocess_s: float = 0.0
    hypotheses_s: float = 0.0
    coarse_s: float = 0.0
    fine_s: float = 0.0
    select_s: float = 0.0
    total_s: float = 0.0


class RecognizeReply(Reply):
    """Detections ordered upper first (highest centre first), with counts and stage timings."""

    detections: list[Detection] = Field(default_factory=list)
    counts: HypothesisCounts = Field(default_factory=HypothesisCounts)
    fits: list[Fit] = Field(default_factory=list, description="paper mode with report_fits: every start's fit "
                            "with a finite e, in start order")
    timings: StageTimings = Field(default_factory=StageTimings)
    n_points_in: int = Field(0, ge=0, description="points received (all scans)")
    n_points_used: int = Field(0, ge=0, description="points kept after preprocessing")
    mode: str = ""
