"""``binpick paper``'s report (pure): the paper's Fig. 14 counts, Tables 1-2 and picks beside ours, as text,
from the figures ``services.cell.paper_eval.evaluate`` makes."""

from __future__ import annotations

import math

__all__ = ["render_paper"]

_FIG14_ROWS = (
    ("tried", "starts"),
    ("converged", "converged"),
    ("under_threshold", "under the threshold (e < 10 mm)"),
    ("on_upper", "  of them on the upper object, Fig. 14(a)"),
    ("on_lower", "  of them on a lower object, Fig. 14(b)"),
    ("local_minima", "local minima (on no object), Fig. 14(c)"),
    ("local_minima_under_threshold", "  of them under the threshold"),
    ("on_object_over_threshold", "on an object, e over the threshold"),
    ("e_matched_upper_mm", "lowest e on the upper object [mm]"),
    ("e_matched_lower_mm", "lowest e on a lower object [mm]"),
    ("e_unmatched_mm", "lowest e of a local minimum [mm]"),
)


def _num(v, width: int, digits: int = 0) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return f"{'-':>{width}}"
    if isinstance(v, float) or digits:
        return f"{v:>{width}.{digits}f}"
    return f"{v:>{width}}"


def _fig14(f: dict) -> list[str]:
    methods = list(f["ours"])
    head = f"{'':<44}{'published':>10}" + "".join(f"{m:>10}" for m in methods)
    rows = ["Fig. 14: the first scan's results (section 3.1)", head]
    pub = f["paper"]["fig14"]
    for key, label in _FIG14_ROWS:
        digits = 1 if key.startswith("e_") else 0
        cells = [_num(pub.get(key), 10, digits)] + [_num(f["ours"][m]["fig14"].get(key), 10, digits)
                                                   for m in methods]
        rows.append(f"  {label:<42}" + "".join(cells))
    notes = [f"{m}: {f['ours'][m]['fig14']['counted']}" for m in methods]
    rows.append("  (published e: one example of each class; counted: " + "; ".join(notes) + ")")
    return rows


def _pose_cells(p: dict) -> str:
    return "".join(_num(p.get(k), 7) for k in ("x_mm", "y_mm", "z_mm", "th_x_deg", "th_y_deg", "th_z_deg"))


def _tables(f: dict) -> list[str]:
    rows = ["", "Tables 1-2: the targets in the order picked (paper's frame; x, y, z [mm]; theta x, y, z [deg] of the "
            "representative nearest the published pose)",
            f"{'target':<8}{'from':<10}{'x':>7}{'y':>7}{'z':>7}{'th_x':>7}{'th_y':>7}{'th_z':>7}{'e':>7}  "
            f"{'object':<10} error vs truth"]
    pub = {**f["paper"]["table1"], **f["paper"]["table2"]}
    truth = {t["target"]: t for t in f["setup"]["truth"]}
    for key, p in pub.items():
        rows.append(f"{key:<8}{'published':<10}{_pose_cells(p)}{_num(p.get('e_mm'), 7, 1)}")
        t = truth[key]
        rows.append(f"{'':<8}{'truth':<10}{_pose_cells(t)}{'':>7}  {t['object']:<10} "
                    f"({t['from_paper_mm']:.0f} mm, {t['from_paper_axis_deg']:.0f} deg from the published pose)")
        for m, o in f["ours"].items():
            row = next((r for r in o["targets"] if r["target"] == key), None)
            if row is None:
                continue
            if not row["found"]:
                rows.append(f"{'':<8}{m:<10}  nothing found in cycle {row['cycle']}")
                continue
            err = f"{row['t_err_mm']:.1f} mm, {row['axis_err_deg']:.1f} deg"
            if row["role"] == "local_minimum":
                err += " (on no object)"
            elif not row["as_paper"]:
                err += " (not the published target)"
            rows.append(f"{'':<8}{m:<10}{_pose_cells(row)}{_num(row['e_mm'], 7, 1)}  {row['object']:<10} {err}")
    return rows


def _picks(f: dict) -> list[str]:
    rows = ["", f"Picks through the cell ({f['setup']['picking_method']} recognition; the paper's order: "
            f"{f['paper']['setup']['order']})",
            f"{'#':>2} {'target':<7} {'object':<10} {'pattern':<11} {'phi_s':>6} {'e':>5}  result",
            f"{'':>2} {'':<7} {'':<10} {'':<11} {'[rad]':>6} {'[mm]':>5}"]
    for p in f["picks"]:
        res = p["result"] + (f" ({p['reason']})" if p["reason"] else "")
        if p["contacts"]:
            res += " contacts: " + ", ".join(p["contacts"])
        rows.append(f"{p['cycle']:>2} {p['target'] or '-':<7} {p['object'] or '-':<10} {p['pattern'] or '-':<11} "
                    f"{p['phi_s_rad']:>6.2f} {p['e_mm']:>5.1f}  {res}")
    rows.append(f"picked {f['picked']} of {f['objects']} (published: {f['paper']['setup']['picked']} of "
                f"{f['paper']['setup']['objects']}); contacts with non-targets: {f['contacts_non_target']}; "
                f"stopped: {f['stop_reason']}")
    return rows


def render_paper(f: dict) -> str:
    """The human report of ``evaluate``'s figures (after ``jsonable``: None where a class is empty)."""
    s = f["setup"]
    head = [
        "binpick paper: Hikizu, Mikami and Seki (2016), section 3, rerun in simulation",
        f"  range noise sigma {s['noise_mm']:.2f} mm ({s['noise_reading']}), seed {s['seed']}"
        + (f", {s['lines_per_view']} scan lines per view" if s.get("lines_per_view") else ""),
        f"  points: published about {f['paper']['setup']['points']}; ours {s['points_in']} measured from "
        f"{', '.join(f['paper']['setup']['views'])}, {s['points_used']} kept after the crop and the table",
        f"  the paper's frame: our base frame with z {s['paper_table_z_mm']:+.1f} mm (its table top, fitted to "
        "its z values)",
        "",
    ]
    return "\n".join(head + _fig14(f) + _tables(f) + _picks(f))
