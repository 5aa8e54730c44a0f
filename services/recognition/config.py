"""Configuration of the recognition service: frozen pydantic models with documented defaults and units."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

__all__ = ["PreprocessConfig", "RecognitionConfig", "SearchConfig"]

_FROZEN = ConfigDict(frozen=True, extra="forbid")



class PreprocessConfig(BaseModel):
    """Merging, cropping, plane removal, outlier removal, downsampling, normals."""

    model_config = _FROZEN

    crop_min_m: tuple[float, float, float] | None = Field(None, description="crop box lower corner [m], base")
    crop_max_m: tuple[float, float, float] | None = Field(None, description="crop box upper corner [m], base")
    max_points: int = Field(200_000, gt=0, description="clouds with more points are refused")
    outlier_radius_m: float = Field(0.010, gt=0, description="radius of the neighbour count [m]")
    outlier_min_neighbours: int = Field(4, ge=0, description="fewer neighbours within the radius: outlier")
    outlier_spacing_factor: float = Field(
        2.0, ge=0, description="the radius grows to this factor x the cloud's median distance to the "
        "(min + 1)-th nearest voxel when that is larger (a sparser scan: 10 mm is ~2 x that median at "
        "the 4 mm voxel, so dense clouds keep 10 mm); 0: the radius alone")
    voxel_m: float = Field(0.004, gt=0, description="downsampling voxel for the search cloud [m]")
    normal_radius_m: float = Field(0.012, gt=0, description="normal estimation radius [m]")
    plane_dist_m: float = Field(0.006, gt=0, description="plane inlier distance for table/wall removal [m]")
    plane_max_count: int = Field(6, ge=0, description="at most this many environment planes are removed")
    plane_min_points: int = Field(400, gt=0, description="a smaller plane (search cloud points) is no table")
    plane_extent_factor: float = Field(
        1.15, gt=0, description="a connected plane is environment (table, wall) when it is longer than this "
        "factor times the largest model's length ...")
    plane_width_factor: float = Field(
        0.5, gt=0, description="... and wider than this factor times the model's second extent (a partly "
        "hidden bin wall is still a wall; a strip of tangent points along a cylinder is not)")


class SearchConfig(BaseModel):
    """Hypotheses, ICP, verification and selection."""

    model_config = _FROZEN

    model_spacing_m: float = Field(0.005, gt=0, description="model sampling for the coarse fit [m]")
    fine_spacing_m: float = Field(0.0025, gt=0, description="model sampling for the final fit [m]")
    seeds_per_model: int = Field(45, gt=0, description="seeds per model, round 1 (round 2: half)")
    seed_spacing_m: float = Field(0.035, gt=0, description="more seeds until they are this close [m]")
    max_seeds: int = Field(240, gt=0, description="at most this many seeds per model and round")
    coarse_voxel_m: float = Field(0.006, gt=0, description="voxel of the cloud for coarse fits [m]")
    coarse_iterations: int = Field(8, gt=0, description="point-to-plane iterations of a coarse fit")
    coarse_gate_m: float = Field(0.03, gt=0, description="first correspondence gate of the coarse fit [m]")
    coarse_max_points: int = Field(120, gt=0, description="measured points per coarse fit (seeded subset)")
    max_candidates: int = Field(12, gt=0, description="coarse results per model (after NMS) refined finely")
    fine_iterations: int = Field(8, gt=0, description="iterations of a fine fit (and of the joint refit)")
    fine_max_points: int = Field(1500, gt=0, description="measured points per fine fit (seeded subset)")
    mesh_fine_gate_m: float = Field(0.008, gt=0, description="first correspondence gate of the fine fits of a part "
                                    "that is not axial [m] (the primitives': 15 mm, 10 mm jointly): a bolt started "
                                    "at its true pose slid 20 deg off onto its neighbours within 15 mm, 3 deg "
                                    "within 8 mm")
    inlier_dist_m: float = Field(0.006, gt=0, description="a scene point within this of the model is explained")
    min_inliers: int = Field(60, gt=0, description="fewer explained points (search cloud): rejected")
    min_support: float = Field(0.45, ge=0, le=1, description="least share of expected model points seen")
    support_spacing_factor: float = Field(
        1.5, ge=0, description="a model point counts as seen when a measured point lies within max(inlier "
        "distance, this factor x the local point spacing around the pose, verify.coverage_radius): the "
        "inlier distance is 1.5 spacings of the search cloud at its 4 mm voxel, the same ratio at any "
        "density (dense scans: 6-6.6 mm); 0: the inlier distance alone")
    max_see_through: float = Field(0.12, ge=0, le=1, description="most share of rays through the solid "
                                   "among the evidence (through + explained)")
    penetration_depth_m: float = Field(0.008, gt=0, description="surface points deeper than this in a "
                                       "removed table or wall [m] count; over 5 % of them: rejected")
    max_penetration: float = Field(0.12, ge=0, le=1, description="most share of model points inside another")
    ppf_spacing_factor: float = Field(0.05, gt=0, le=0.2, description="point-pair features of a part that is "
                                      "not axial (a user's mesh): model sampling and distance step as this "
                                      "share of its diameter (clipped to 3-10 mm)")
    ppf_refs: int = Field(150, gt=0, description="scene reference points a PPF round votes from")
    ppf_max_neighbours: int = Field(300, gt=0, description="neighbours paired with each reference")
    ppf_max_bin: int = Field(200, ge=0, description="model pairs a feature may share and still vote (two points "
                             "of one flat face share one feature with thousands); 0: no cap")
    ppf_poses: int = Field(100, gt=0, description="merged PPF poses per model and round, best voted first")
    ppf_starts: int = Field(40, gt=0, description="of those, the starts fitted (most points near their "
                             "surface, as a share of the model's) ...")
    ppf_starts_extra: int = Field(12, ge=0, description="... ranked over every model of the request together, "
                                  "plus this many per further model (a mixed pile holds no more parts than a "
                                  "pile of one) ...")
    ppf_starts_floor: int = Field(8, ge=0, description="... each model keeping at least its best this many")
    ppf_gate_m: float = Field(0.012, gt=0, description="first correspondence gate of the coarse fit of a PPF "
                              "start [m] (the axis seeds' coarse_gate_m is wider)")
    turns_refitted: int = Field(3, ge=0, description="turns of a selected fit of a part that is not axial "
                                "(half and quarter turns about its axes, ``turns.py``) refitted, those "
                                "explaining the most points as they are; 0: none")
    turn_margin: float = Field(0.05, ge=0, description="a turn replaces the fit when its score is higher by "
                               "this share (a near tie is the scan's noise, not evidence)")
    turn_cheap_share: float = Field(0.8, ge=0, description="a refitted turn gets the fine fit and the free-space "
                                    "test when its cheap score is at least this share of the fit's")
    free_space_margin_m: float = Field(0.002, gt=0, description="the raw cloud's free-space test of a part that "
                                       "is not axial (``freespace.py``): a ray through its solid shrunk by this "
                                       "contradicts the pose [m]")
    free_space_near_m: float = Field(0.003, gt=0, description="a raw point within this of the posed surface "
                                     "confirms it [m]")
    free_space_weight: float = Field(6.0, ge=0, description="a turn is preferred by confirmed points less this "
                                     "weight per contradicting ray")
    max_free_space_share: float = Field(0.12, ge=0, le=1, description="contradicting rays / (those + confirmed "
                                        "points) above this: the pose is rejected (right fits: under 0.08 on "
                                        "the example parts' piles; fits stuck a turn off: 0.14-0.32)")
    turn_overlap: float = Field(0.5, ge=0, le=1, description="a refitted turn or rescue start must still explain "
                                "this share of the fit's points (else it went over to a neighbour)")
    turn_fine_points: int = Field(600, gt=0, description="measured points of a turn's fine fit (seeded subset; "
                                  "the joint refit of the selected pose uses fine_max_points)")
    rescue_share: float = Field(0.08, ge=0, le=1, description="a fit whose free-space share is over this (right "
                                "fits: 0.01-0.08) gets a PPF vote of its own ...")
    rescue_refs: int = Field(40, gt=0, description="... from this many reference points around it ...")
    rescue_starts: int = Field(8, gt=0, description="... and its best starts refitted and judged with its turns")
    e_threshold_mm: float = Field(10.0, gt=0, description="the paper's e threshold (Eq. 1), LRF precision")
    confirm_margin_mm: float = Field(1.0, gt=0, description="a prior is confirmed unmoved (kept without a fit, "
                                     "``RecognizeRequest.confirm_prior``) when it passes verification at its pose "
                                     "and its Eq. 2 e rose by less than this over the e it was detected with [mm] "
                                     "(e itself is 2-12 mm in a pile: occluded model points count)")
    paper_starts: int = Field(48, gt=0, description="random starts of the paper's multi-start ICP")
    paper_iterations: int = Field(40, gt=0, description="ICP iterations per start of the paper mode")


class RecognitionConfig(BaseModel):
    """Top-level configuration of the recognition service."""

    model_config = _FROZEN

    mode: Literal["robust", "paper"] = Field(
        "robust", description="'paper': multi-start point-to-point ICP with Eq. 2 culling, as published; "
        "'robust': geometric seeds, point-to-plane, free-space verification, greedy selection")
    seed: int = Field(0, description="seed of every random choice (deterministic output)")
    catalogue_path: str | None = Field(None, description="catalogue JSON (None: common/parts/catalogue.json)")
    models: dict[str, dict] = Field(default_factory=dict, description="extra models: id -> spec "
                                    "(common.parts.model_from_spec), on top of the catalogue")
    preprocess: PreprocessConfig = PreprocessConfig()
    search: SearchConfig = SearchConfig()
