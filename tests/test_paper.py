"""End to end: `binpick paper --json` reruns the paper's experiment through every real process and prints one
JSON object holding the published figures beside ours, with the three cylinders picked."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import pytest

from conftest import REPO, free_port


@pytest.mark.slow
def test_paper_json_holds_the_published_figures_beside_ours_and_3_of_3_picked(tmp_path):
    t0 = time.monotonic()
    out = subprocess.run([sys.executable, "-m", "cli.main", "paper", "--json", "--no-png", "--run-dir",
                          str(tmp_path / "run"), "--port", str(free_port()), "--namespace", "papertest",
                          "--recordings", str(tmp_path / "rec")], cwd=REPO, capture_output=True, text=True,
                         timeout=300)
    wall = time.monotonic() - t0
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-3000:]
    f = json.loads(out.stdout)  # one JSON object, nothing else on stdout
    pub = f["paper"]
    assert (pub["fig14"]["e_matched_upper_mm"], pub["fig14"]["e_matched_lower_mm"],
            pub["fig14"]["e_unmatched_mm"]) == (7.2, 9.6, 12.3)
    assert pub["table2"]["second"]["e_mm"] == 8.3 and pub["table2"]["third"]["e_mm"] == 7.8
    assert pub["fig14"]["converged"] == 36 and pub["fig14"]["under_threshold"] == 11
    assert f["picked"] == 3 and f["objects"] == 3 and f["contacts_non_target"] == 0
    assert [p["target"] for p in f["picks"]] == ["first", "second", "third"]
    assert set(f["ours"]) == {"paper", "seeded", "improved"}
    for m, o in f["ours"].items():
        fig = o["fig14"]
        assert fig["converged"] >= fig["under_threshold"] >= fig["on_upper"] + fig["on_lower"], m
        assert fig["e_matched_upper_mm"] is not None and 0 < fig["e_matched_upper_mm"] < 10, m
    # the paper's multi-start converges on the objects and elsewhere, as Fig. 14 shows
    paper = f["ours"]["paper"]["fig14"]
    assert paper["tried"] == 48 and paper["on_upper"] >= 1 and paper["on_lower"] >= 1 and paper["local_minima"] >= 5
    # the improved method finds each target within 2 mm and 2 deg of the settled pose, with e under 10 mm
    rows = f["ours"]["improved"]["targets"]
    assert [r["object"] for r in rows] == ["cyl_top", "cyl_left", "cyl_right"]
    assert all(r["t_err_mm"] < 2 and r["axis_err_deg"] < 2 and r["e_mm"] < 10 for r in rows)
    assert 5000 < f["setup"]["points_used"] < 20000  # the paper's "about 9000 points"
    assert len(list((tmp_path / "rec").glob("*_paper.mcap"))) == 1
    assert f["views"]["fig14_view"].endswith("_fig14.rrd") and "pictures" not in f["views"]
    assert wall < 120, f"binpick paper took {wall:.0f} s"



def test_a_bad_flag_is_one_line_before_any_process_starts(tmp_path):
    out = subprocess.run([sys.executable, "-m", "cli.main", "paper", "--noise-mm", "-1", "--run-dir",
                          str(tmp_path / "run")], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and out.stdout == ""
    assert out.stderr.strip() == "binpick: range noise -1.0 mm is out of range; valid: 0 to 100 mm"
    assert not (tmp_path / "run").exists()
