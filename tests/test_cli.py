"""The command line's conventions: --version, plain-text help, --json where a script reads the output, and a
one-line ``binpick: ...`` error with a non-zero exit for a file that is missing, unreadable or not what it should
be (no traceback)."""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys

import pytest

from cli.main import build_parser, main
from conftest import REPO


def _parsers(p: argparse.ArgumentParser, name: str = "binpick"):
    yield name, p
    for action in p._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub_name, sub in action.choices.items():
                yield from _parsers(sub, f"{name} {sub_name}")


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert capsys.readouterr().out.strip() == "binpick 0.1.0"


def test_help_is_plain_text():
    names = []
    for name, p in _parsers(build_parser()):
        text = p.format_help()
        names.append(name)
        for markup in ("``", "`", ":py:", ":func:", ":class:"):
            assert markup not in text, f"'{name} --help' shows reStructuredText/markdown markup {markup!r}"
        assert not re.search(r"^\s*\.\. ", text, flags=re.M), f"'{name} --help' shows an RST directive"
    assert {"binpick view", "binpick status", "binpick bench planning", "binpick part list"} <= set(names)


def test_info_on_a_missing_file_is_one_line_and_fails():
    out = subprocess.run([sys.executable, "-m", "cli.main", "info", "missing.mcap"], cwd=REPO, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode != 0 and out.stdout == ""
    assert out.stderr.splitlines() == ["binpick: no recording at 'missing.mcap'"]


@pytest.mark.parametrize("command", ["info", "view", "replay"])
def test_recordings_that_are_not_readable_mcap_files_are_named(command, tmp_path, capsys):
    text = tmp_path / "notes.txt"
    text.write_text("not a recording")
    locked = tmp_path / "locked.mcap"
    locked.write_bytes(b"\x89MCAP0\r\n")
    locked.chmod(0)
    cases = {str(tmp_path / "gone.mcap"): "no recording at", str(tmp_path): "is a directory",
             str(text): "is not an MCAP recording"}
    if not os.access(locked, os.R_OK):  # root reads anything
        cases[str(locked)] = "permission denied"
    for path, words in cases.items():
        code, _, err = _run(capsys, command, path, "--port", "1") if command == "replay" else \
            _run(capsys, command, path)
        assert code == 2 and len(err.splitlines()) == 1 and err.startswith("binpick: ") and words in err, err


def test_run_with_a_missing_or_invalid_scene_is_one_line(tmp_path, capsys):
    code, _, err = _run(capsys, "run", "--scene", str(tmp_path / "nope.json"), "--run-dir", str(tmp_path / "r"))
    assert code == 2 and err.count("\n") == 1 and "nope.json" in err
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"objects": [{"name": "a"}]}))
    code, _, err = _run(capsys, "run", "--scene", str(bad), "--run-dir", str(tmp_path / "r"))
    assert code == 2 and err.count("\n") == 1 and "bad.json" in err and "model_id" in err
    assert not (tmp_path / "r").exists()  # nothing was started


def test_an_unwritable_output_is_one_line(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    code, _, err = _run(capsys, "scene", "-o", str(blocker / "scene.json"))
    assert code == 2 and err.count("\n") == 1 and str(blocker) in err


def test_status_json_without_a_stack(tmp_path, capsys):
    code, out, _ = _run(capsys, "status", "--json", "--run-dir", str(tmp_path / "run"))
    assert code == 1
    assert json.loads(out) == {"running": False, "run_dir": str((tmp_path / "run").resolve()), "services": []}


def test_part_list_shows_the_builtin_catalogue(capsys):
    code, out, _ = _run(capsys, "part", "list", "--json")
    parts = {p["name"]: p for p in json.loads(out)["parts"]}
    assert code == 0 and parts["cylinder_r30_l150"]["shape"] == "cylinder"
    assert parts["pillar_s40_l150"]["extents_mm"] == [40.0, 40.0, 150.0]
    code, out, _ = _run(capsys, "part", "list")
    assert code == 0 and "cylinder_r30_l150" in out and "40 x 40 x 150" in out


def test_view_needs_a_file_or_a_live_source(capsys):
    code, _, err = _run(capsys, "view")
    assert code == 2 and "--live" in err
    code, _, err = _run(capsys, "view", "--live", "--connect", "rerun+http://10.1.2.3:9876/proxy")
    assert code == 2 and "not on this machine" in err


def test_scanset_json_lists_the_files_it_wrote(tmp_path, capsys):
    code, out, _ = _run(capsys, "scanset", "--kind", "paper", "--seeds", "5:6", "--sigma-mm", "1", "-o",
                        str(tmp_path), "--json")
    (f,) = json.loads(out)["files"]
    assert code == 0 and f["path"] == str(tmp_path / "paper_s1mm_5.npz") and f["points"] == 9000
    assert f["objects"] == 3 and f["settled"]
