"""``robust scenarios``: the built-in scenarios as the files they are.

``robust scenarios list`` prints each built-in's name, surface and description; ``robust scenarios
show NAME`` prints its TOML, which ``robust scan --scenario FILE`` accepts unchanged once saved
(cosim/scenario_file.py documents the format). ``show`` also takes a scenario file's path: it is
checked and printed, so a user file can be validated without running it.
"""

from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="action", metavar="{list,show}", required=True)
    sub.add_parser("list", help="the built-in scenarios: name, surface, description")
    show = sub.add_parser("show", help="print a scenario's TOML (a built-in's name, or a file: checked first)")
    show.add_argument("name", metavar="NAME|FILE")


def _surface_text(sc) -> str:
    s = sc.surface_spec
    what = {"builtin": f"phantom {s.builtin}", "plane": f"plane z={s.plane_z_m * 1e3:g} mm", "mesh": "mesh"}[s.kind]
    return what + (", press" if sc.press else "") + (", moving" if sc.moving else "")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from cosim.scenarios import SCENARIOS, resolve_scenario, scenario_world

    if args.action == "list":
        width = max(map(len, SCENARIOS))
        kinds = {n: _surface_text(sc) for n, sc in SCENARIOS.items()}
        kw = max(map(len, kinds.values()))
        for name, sc in SCENARIOS.items():
            print(f"{name:<{width}}  {kinds[name]:<{kw}}  {sc.description}")
        return 0
    sc = resolve_scenario(args.name)
    if sc.name not in SCENARIOS or SCENARIOS[sc.name] is not sc:
        scenario_world(sc)  # a user file: its surface and region checked too, before it is printed
    print(Path(sc.file).read_text(encoding="utf-8"), end="")
    return 0
