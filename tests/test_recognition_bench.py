"""``binpick bench recognition DIR``: figures on simulated scan sets; a directory without any is named."""

from __future__ import annotations

import argparse
import json
import shutil

import pytest

from common.errors import ConfigError
from services.recognition import bench


def _args(*argv: str) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    bench.add_arguments(p)
    return p.parse_args(list(argv))


def test_bench_finds_the_simulated_paper_piles(scan_set, tmp_path):
    for seed in (80000, 80001):
        shutil.copy(scan_set("paper", seed, 1), tmp_path)
    figures = bench.run(_args(str(tmp_path), "--no-baseline"))
    json.dumps(figures)
    ours = figures["methods"]["ours"]
    assert ours["all"]["scenes"] == 2 and ours["all"]["found"] == ours["all"]["instances"] == 6
    assert ours["all"]["false"] == 0 and ours["all"]["top_first"] == 2
    assert ours["sets"]["paper_s1mm"]["t_mm_p90"] < 2
    assert "paper_s1mm" in bench.render(figures)


def test_a_directory_without_scan_sets_is_named(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(ConfigError, match=r"no scan-set \.npz files in .*empty"):
        bench.run(_args(str(tmp_path / "empty")))
