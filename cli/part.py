"""``binpick part add | list | show | remove | examples``: a user's CAD parts in a catalogue directory.

``part add FILE --name NAME [--unit mm|cm|m|in] [--catalogue DIR] [--force]`` reads an STL, OBJ or PLY file, checks
it (watertight, manifold, not degenerate, fits the gripper and the bin; ``common.parts.importer``), moves it
into the model frame in metres, decomposes it into convex pieces (CoACD), samples its antipodal grasps
(``services.grasp.antipodal``), renders a preview and writes the part atomically (``common.parts.store``).
Every problem is one line ``binpick: ...`` and a non-zero exit, and nothing half-written is left behind.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

from common.errors import GeometryError

__all__ = ["add_part", "add_part_parser"]


def _catalogue_dir(args: argparse.Namespace) -> Path:
    from common.parts import default_catalogue_dir

    return Path(args.catalogue).expanduser().resolve() if args.catalogue else default_catalogue_dir()


def _note(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def add_part(path: str | Path, name: str, catalogue_dir: str | Path, unit: str = "mm", force: bool = False,
             preview: bool = True, note=_note) -> Path:
    """Import a user's mesh file as part ``name`` into ``catalogue_dir`` (see the module doc); its directory."""
    from common.parts import MeshModel, load_catalogue
    from common.parts.decompose import decompose
    from common.parts.importer import import_mesh
    from common.parts.store import check_name, write_part
    from services.grasp.antipodal import sample_grasp_set

    check_name(name)
    root = Path(catalogue_dir).expanduser().resolve()
    if (root / name).exists() and not force:
        raise GeometryError(f"a part named '{name}' exists already in {root}; use --force to replace it")
    t0 = time.perf_counter()
    mesh = import_mesh(path, unit)
    ext = mesh.extents_m * 1e3
    note(f"  read {path}: {len(mesh.faces)} triangles, {ext[0]:.1f} x {ext[1]:.1f} x {ext[2]:.1f} mm, "
         f"{mesh.volume_m3 * 1e9:.0f} mm^3, symmetry: {_symmetry_text(mesh.symmetry)}")
    note(f"  convex decomposition (CoACD; seconds for a simple part, minutes for {len(mesh.faces)} triangles of "
         "fine detail) ..." if len(mesh.faces) > 2000 else "  convex decomposition (CoACD) ...")
    t1 = time.perf_counter()
    pieces = decompose(mesh.vertices, mesh.faces)
    note(f"  {len(pieces)} convex pieces in {time.perf_counter() - t1:.0f} s")
    with tempfile.TemporaryDirectory(prefix="binpick-part-") as tmp:
        staged = write_part(tmp, name, mesh.vertices, mesh.faces, mesh.symmetry, pieces, [], {})
        model = load_catalogue(tmp).get(name)
        assert isinstance(model, MeshModel)
        sampled = sample_grasp_set(model)
        note(f"  {sampled.summary()}")
        if not sampled.grasps:
            raise GeometryError(f"'{path}': no antipodal grasp for the two-finger hand on this part; a part the "
                                "hand cannot take cannot be picked")
        png = None
        if preview:
            from sim.preview import part_preview_png
            from sim.render import RenderError

            try:
                png = part_preview_png(model, sampled.grasps)
            except RenderError as exc:
                note(f"  no preview: {exc}")
        del staged
    info = {"source": str(Path(path).resolve()), "unit": unit, "extents_mm": [round(float(x), 3) for x in ext],
            "volume_mm3": round(mesh.volume_m3 * 1e9, 1), "T_source_model": mesh.T_source_model.round(9).tolist(),
            "pieces": len(pieces), "grasps": len(sampled.grasps), "added": time.strftime("%Y-%m-%dT%H:%M:%S")}
    dest = write_part(root, name, mesh.vertices, mesh.faces, mesh.symmetry, pieces, sampled.grasps, info, png,
                      force=force)
    note(f"  wrote {dest} in {time.perf_counter() - t0:.1f} s")
    return dest


def _symmetry_text(sym) -> str:
    parts = ["continuous about z" if sym.continuous_z else f"{sym.z_order}-fold about z" if sym.z_order > 1 else "",
             "end for end" if sym.flip else ""]
    return " + ".join(p for p in parts if p) or "none"


def add_part_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("part", help="your own parts: add a CAD mesh, list, show, remove (see docs/PARTS.md)")
    ps = p.add_subparsers(dest="part_command", required=True)

    def catalogue(q: argparse.ArgumentParser) -> None:
        q.add_argument("--catalogue", default=None, metavar="DIR",
                       help="the catalogue directory (default: $BINPICK_CATALOGUE, else ./parts)")

    add = ps.add_parser("add", help="import an STL, OBJ or PLY file as a part")
    add.add_argument("file", help="the mesh file (a watertight solid)")
    add.add_argument("--name", required=True, help="the part's name (a letter, then letters, digits, _)")
    add.add_argument("--unit", choices=("mm", "cm", "m", "in"), default="mm",
                     help="the file's length unit (in: inches; default mm)")
    add.add_argument("--force", action="store_true", help="replace a part of the same name")
    add.add_argument("--no-preview", action="store_true", help="skip the preview picture")
    catalogue(add)
    add.set_defaults(func=cmd_add)

    ls = ps.add_parser("list", help="the part models of the catalogue: shape, size, symmetry, pieces, grasps")
    ls.add_argument("--json", action="store_true", help="one JSON object on stdout")
    catalogue(ls)
    ls.set_defaults(func=cmd_list)

    show = ps.add_parser("show", help="one part's files and figures")
    show.add_argument("name")
    show.add_argument("--json", action="store_true", help="one JSON object on stdout")
    catalogue(show)
    show.set_defaults(func=cmd_show)

    rm = ps.add_parser("remove", help="delete a part from the catalogue")
    rm.add_argument("name")
    catalogue(rm)
    rm.set_defaults(func=cmd_remove)

    ex = ps.add_parser("examples", help="write the example parts (hex bolt, L-angle, T-pipe, bracket) as mm STL "
                       "files and add them")
    ex.add_argument("-o", "--output", default=None, help="where to write the STL files (default: DIR/_sources)")
    ex.add_argument("--only", default=None, metavar="A,B", help="only these examples")
    ex.add_argument("--force", action="store_true", help="replace parts of the same names")
    catalogue(ex)
    ex.set_defaults(func=cmd_examples)


def cmd_add(args: argparse.Namespace) -> int:
    add_part(args.file, args.name, _catalogue_dir(args), args.unit, args.force, not args.no_preview)
    return 0


def _symmetry_words(sym) -> str:
    words = ["continuous about z" if sym.continuous_z else f"{sym.z_order}-fold about z" if sym.z_order > 1 else "",
             "end for end" if sym.flip else ""]
    return " + ".join(w for w in words if w) or "none"


def cmd_list(args: argparse.Namespace) -> int:
    """Every model of the catalogue the cell would read (``--catalogue``, else ``./parts`` when it exists, else
    the built-in primitives), a user part with its pieces, grasps and source."""
    from common.parts import open_catalogue
    from common.parts.store import list_parts

    cat, root = open_catalogue(args.catalogue)
    stored = {p.name: p for p in list_parts(root)} if root is not None and root.is_dir() else {}
    rows = []
    for mid in cat.ids:
        model, spec, part = cat.get(mid), cat.spec(mid), stored.get(mid)
        sym = model.symmetry
        rows.append({"name": mid, "shape": spec.get("shape", "?"),
                     "extents_mm": [round(2000 * h, 3) for h in model.half_extents_m],
                     "symmetry": {"continuous_z": sym.continuous_z, "z_order": sym.z_order, "flip": sym.flip},
                     "symmetry_text": _symmetry_words(sym), "convex_pieces": len(spec.get("convex") or ()),
                     "grasps": part.n_grasps if part else 0, "source": part.source if part else "",
                     "path": str(part.path) if part else ""})
    where = str(root) if root is not None else "built-in (common/parts/catalogue.json)"
    if args.json:
        print(json.dumps({"catalogue": where, "parts": rows}))
        return 0
    print(f"catalogue: {where}")
    print(f"{'name':<20} {'shape':<14} {'extents [mm]':<18} {'pieces':>6} {'grasps':>6}  symmetry")
    for r in rows:
        ext = " x ".join(f"{x:.0f}" for x in r["extents_mm"])
        print(f"{r['name']:<20} {r['shape']:<14} {ext:<18} {r['convex_pieces']:>6} {r['grasps']:>6}  "
              f"{r['symmetry_text']}")
    if root is not None and not rows:
        print(f"no parts in {root} (binpick part add FILE --name NAME)")
    return 0


def cmd_show(args: argparse.Namespace) -> int:
    from common.parts import read_part_file
    from common.parts.store import check_name

    root = _catalogue_dir(args)
    d = root / check_name(args.name)
    if not (d / "part.json").is_file():
        from common.parts.store import list_parts

        known = ", ".join(p.name for p in list_parts(root)) or "none"
        raise GeometryError(f"no part named '{args.name}' in {root}; parts: {known}")
    part = read_part_file(d)
    files = sorted(str(f.relative_to(d)) for f in d.rglob("*") if f.is_file())
    if args.json:
        print(json.dumps({**part, "path": str(d), "files": files}))
        return 0
    info, spec = part.get("info", {}), part["spec"]
    print(f"{part['name']}  ({d})")
    for k in ("source", "unit", "extents_mm", "volume_mm3", "pieces", "grasps", "added"):
        if k in info:
            print(f"  {k:<12} {info[k]}")
    print(f"  {'symmetry':<12} {spec.get('symmetry')}")
    print(f"  {'preview':<12} {d / 'preview.png' if (d / 'preview.png').exists() else 'none'}")
    return 0


def cmd_remove(args: argparse.Namespace) -> int:
    from common.parts.store import remove_part

    print(f"removed {remove_part(_catalogue_dir(args), args.name)}")
    return 0


def cmd_examples(args: argparse.Namespace) -> int:
    from common.parts.examples import EXAMPLES, write_example_stl

    root = _catalogue_dir(args)
    names = [n.strip() for n in args.only.split(",")] if args.only else list(EXAMPLES)
    unknown = [n for n in names if n not in EXAMPLES]
    if unknown:
        raise GeometryError(f"unknown example part(s) {unknown}; examples: {', '.join(EXAMPLES)}")
    out = Path(args.output).resolve() if args.output else root / "_sources"
    for n in names:
        stl = write_example_stl(n, out / f"{n}.stl")
        _note(f"{n}: {stl}")
        add_part(stl, n, root, "mm", args.force)
    return 0
