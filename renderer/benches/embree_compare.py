#!/usr/bin/env python3
"""Embree's side of the ray-casting benchmark, and the ray-for-ray check.

Run the dusk side first; it writes the mesh, the rays and its hits:

    cargo bench -p dusk-renderer --bench raycast -- --out /tmp/raycast
    .venv/bin/python renderer/benches/embree_compare.py /tmp/raycast

or let this script run it, alternating with Embree round by round so that
both engines see the same machine noise (what `make bench-embree` does):

    .venv/bin/python renderer/benches/embree_compare.py /tmp/raycast --rounds 3 --dusk

This builds the same mesh in Embree
(`embreex`, robust mode), casts the same rays through its one-ray-at-a-time
API on 1 thread and on 2 (two processes, each with its own copy of the
scene), and compares every ray with dusk's answer:

- hit distances where both hit, relative difference;
- hit-or-miss disagreements, with how close each is to a triangle edge
  (its smallest barycentric weight): disagreements are allowed only at the
  silhouette, within a float step or two of an edge;
- leaks: rays that Embree stops at a surface but that dusk lets through to
  a farther surface (or out of the mesh), away from any edge. There must be
  none.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import re
import statistics
import subprocess
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from embreex import rtcore_scene as rtcs
from embreex.mesh_construction import TriangleMesh

# Relative tolerance on hit distances, and how close to an edge (smallest
# barycentric) a hit-or-miss disagreement may be. A hit point is stored in
# f32, so no engine resolves t better than about an ulp of the point's
# coordinates: for hits closer than 2^-7 of the point's magnitude (where
# 1e-5 of t is less than ~1.3 ulps) the tolerance is taken on that scale.
#
# A hit at grazing incidence (cosine c between ray and normal) is
# ill-conditioned: rounding of the hit point moves t by that much over c.
# Below c = 0.1 the difference is therefore weighed by c / 0.1, i.e.
# measured across the surface rather than along the ray (such rays are a
# few in a million).
DISTANCE_TOLERANCE = 1e-5
EDGE_TOLERANCE = 1e-5
SHORT_HIT_SCALE = 2.0**-7
GRAZING_COSINE = 0.1


@dataclass
class Agreement:
    rays: int
    hits_embree: int
    hits_dusk: int
    both_hit: int
    distance_max_rel: float
    distance_over_tolerance: int
    disagreements: int
    disagreements_off_edge: int
    disagreement_max_edge_distance: float
    leaks: int


def load(data: Path, name: str) -> tuple[np.ndarray, np.ndarray]:
    rays = np.fromfile(data / f"{name}_rays.f32", dtype="<f4").reshape(-1, 6)
    return np.ascontiguousarray(rays[:, :3]), np.ascontiguousarray(rays[:, 3:])


def load_mesh(data: Path) -> tuple[np.ndarray, np.ndarray]:
    positions = np.fromfile(data / "positions.f32", dtype="<f4").reshape(-1, 3)
    triangles = (
        np.fromfile(data / "triangles.u32", dtype="<u4").reshape(-1, 3).astype(np.int32)
    )
    return positions, triangles


def embree_scene(positions: np.ndarray, triangles: np.ndarray) -> rtcs.EmbreeScene:
    scene = rtcs.EmbreeScene(robust=True)
    TriangleMesh(scene, positions, triangles)
    return scene


def embree_cast(
    scene: rtcs.EmbreeScene, origins: np.ndarray, dirs: np.ndarray
) -> dict[str, np.ndarray]:
    return scene.run(origins, dirs, output=1)


def _worker(args: tuple[str, str, int, int, Any]) -> float:
    """One process of the 2-thread Embree run: own scene, its half of the rays."""
    data, name, part, parts, barrier = args
    positions, triangles = load_mesh(Path(data))
    scene = embree_scene(positions, triangles)
    origins, dirs = load(Path(data), name)
    o = np.ascontiguousarray(np.array_split(origins, parts)[part])
    d = np.ascontiguousarray(np.array_split(dirs, parts)[part])
    embree_cast(scene, o[:1024], d[:1024])  # warm-up
    barrier.wait()
    start = time.perf_counter()
    embree_cast(scene, o, d)
    return time.perf_counter() - start


def embree_parallel_seconds(data: Path, name: str, parts: int) -> float:
    with mp.Manager() as manager:
        barrier = manager.Barrier(parts)
        with mp.get_context("fork").Pool(parts) as pool:
            times = pool.map(
                _worker, [(str(data), name, k, parts, barrier) for k in range(parts)]
            )
    return max(times)


def compare(
    dusk: np.ndarray,
    embree: dict[str, np.ndarray],
    origins: np.ndarray,
    dirs: np.ndarray,
) -> Agreement:
    t_d = dusk[:, 0]
    tri_d = dusk[:, 1].view(np.int32)
    b_d = np.stack([1.0 - dusk[:, 2] - dusk[:, 3], dusk[:, 2], dusk[:, 3]], axis=1)
    tri_e = embree["primID"]
    t_e = embree["tfar"]
    b_e = np.stack([1.0 - embree["u"] - embree["v"], embree["u"], embree["v"]], axis=1)
    hit_d = tri_d >= 0
    hit_e = tri_e >= 0
    both = hit_d & hit_e

    rel = np.zeros(len(t_d))
    point = origins[both] + dirs[both] * t_e[both, None]
    scale = np.maximum(t_e[both], SHORT_HIT_SCALE * np.abs(point).max(axis=1))
    ng = embree["Ng"][both]
    cosine = np.abs(np.sum(ng * dirs[both], axis=1)) / np.maximum(
        np.linalg.norm(ng, axis=1), 1e-30
    )
    weight = np.minimum(1.0, cosine / GRAZING_COSINE)
    rel[both] = weight * np.abs(t_d[both] - t_e[both]) / np.maximum(scale, 1e-30)
    edge_d = np.min(b_d, axis=1)
    edge_e = np.min(b_e, axis=1)

    differ = hit_d != hit_e
    # Distance to an edge of whichever engine reported a hit.
    edge_of_disagreement = np.where(hit_d, edge_d, edge_e)[differ]
    off_edge = int(np.sum(edge_of_disagreement > EDGE_TOLERANCE))

    # Leaks: Embree stops the ray well inside a triangle; dusk goes on to
    # another, farther triangle, or nowhere.
    embree_solid = hit_e & (edge_e > EDGE_TOLERANCE)
    farther = both & (tri_d != tri_e) & (rel > DISTANCE_TOLERANCE) & (t_d > t_e)
    leaks = int(np.sum(embree_solid & (farther | ~hit_d)))

    return Agreement(
        rays=len(t_d),
        hits_embree=int(hit_e.sum()),
        hits_dusk=int(hit_d.sum()),
        both_hit=int(both.sum()),
        distance_max_rel=float(rel[both].max()) if both.any() else 0.0,
        distance_over_tolerance=int(np.sum(rel[both] > DISTANCE_TOLERANCE)),
        disagreements=int(differ.sum()),
        disagreements_off_edge=off_edge,
        disagreement_max_edge_distance=(
            float(edge_of_disagreement.max()) if differ.any() else 0.0
        ),
        leaks=leaks,
    )


def run(data: Path, runs: int, parallel: bool) -> dict[str, Any]:
    positions, triangles = load_mesh(data)
    builds = []
    for _ in range(runs):
        start = time.perf_counter()
        scene = embree_scene(positions, triangles)
        embree_cast(
            scene, np.zeros((1, 3), np.float32), np.ones((1, 3), np.float32)
        )  # commit
        builds.append(time.perf_counter() - start)
    result: dict[str, Any] = {
        "triangles": len(triangles),
        "embree_build_s": statistics.median(builds),
        "sets": {},
    }
    for name in ("primary", "incoherent"):
        origins, dirs = load(data, name)
        embree_cast(scene, origins[:4096], dirs[:4096])  # warm-up
        single = []
        hits: dict[str, np.ndarray] = {}
        for _ in range(runs):
            start = time.perf_counter()
            hits = embree_cast(scene, origins, dirs)
            single.append(time.perf_counter() - start)
        entry: dict[str, Any] = {
            "rays": len(origins),
            "embree_1_thread_mrays": len(origins) / statistics.median(single) / 1e6,
        }
        if parallel:
            two = [embree_parallel_seconds(data, name, 2) for _ in range(runs)]
            entry["embree_2_threads_mrays"] = (
                len(origins) / statistics.median(two) / 1e6
            )
        dusk = np.fromfile(data / f"{name}_dusk.f32", dtype="<f4").reshape(-1, 4)
        entry["agreement"] = asdict(compare(dusk, hits, origins, dirs))
        result["sets"][name] = entry
    return result


ROOT = Path(__file__).resolve().parents[2]


def run_dusk(data: Path, runs: int) -> dict[tuple[str, int], float]:
    """One run of the dusk raycast bench (medians of `runs` casts); its Mrays/s by (ray set, threads)."""
    out = subprocess.run(
        [
            "cargo",
            "bench",
            "--quiet",
            "-p",
            "dusk-renderer",
            "--bench",
            "raycast",
            "--",
            "--runs",
            str(runs),
            "--out",
            str(data),
        ],
        cwd=ROOT,
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    rates = {}
    for name, threads, rate in re.findall(
        r"^\| (primary|incoherent) \| (\d) \| ([0-9.]+) \|", out, re.M
    ):
        rates[(name, int(threads))] = float(rate)
    build = re.search(r"BVH build .*median ([0-9.]+) s", out)
    if build:
        rates[("build", 1)] = float(build.group(1))
    return rates


def side_by_side(data: Path, rounds: int, runs: int) -> None:
    """Alternates dusk and Embree runs (each the median of `runs` casts per ray set) and prints medians and ratios."""
    dusk_runs: list[dict[tuple[str, int], float]] = []
    embree_runs: list[dict[str, Any]] = []
    for r in range(rounds):
        dusk_runs.append(run_dusk(data, runs))
        embree_runs.append(run(data, runs, True))
        print(f"round {r + 1}/{rounds} done", file=sys.stderr)
    med = statistics.median
    print(
        f"mesh: {embree_runs[0]['triangles']} triangles; medians of {rounds} alternating rounds of {runs} casts each"
    )
    print(
        f"BVH build, 1 thread: dusk {med(d[('build', 1)] for d in dusk_runs):.3f} s, "
        f"Embree {med(e['embree_build_s'] for e in embree_runs):.3f} s"
    )
    print("| rays | threads | dusk Mrays/s | Embree Mrays/s | dusk / Embree |")
    print("|---|---|---|---|---|")
    for name in ("primary", "incoherent"):
        for threads, key in (
            (1, "embree_1_thread_mrays"),
            (2, "embree_2_threads_mrays"),
        ):
            d = med(run[(name, threads)] for run in dusk_runs)
            e = med(run["sets"][name][key] for run in embree_runs)
            print(f"| {name} | {threads} | {d:.2f} | {e:.2f} | {d / e:.2f} |")
    for name, entry in embree_runs[-1]["sets"].items():
        print(f"{name}: {json.dumps(entry['agreement'])}")


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "data", type=Path, help="folder written by the raycast bench's --out"
    )
    parser.add_argument(
        "--runs", type=int, default=3, help="casts per ray set (per round with --dusk)"
    )
    parser.add_argument(
        "--no-parallel", action="store_true", help="skip the 2-process Embree run"
    )
    parser.add_argument("--json", type=Path, help="also write the results here")
    parser.add_argument(
        "--dusk",
        action="store_true",
        help="run dusk's bench too, alternating, and print both",
    )
    parser.add_argument(
        "--rounds", type=int, default=3, help="alternating rounds with --dusk"
    )
    args = parser.parse_args(argv)
    if args.dusk:
        side_by_side(args.data.resolve(), args.rounds, args.runs)
        return 0
    result = run(args.data, args.runs, not args.no_parallel)
    print(
        f"Embree (embreex, robust) on {result['triangles']} triangles: build {result['embree_build_s']:.3f} s"
    )
    print("| rays | Embree 1 thread Mrays/s | Embree 2 threads Mrays/s |")
    print("|---|---|---|")
    for name, entry in result["sets"].items():
        two = entry.get("embree_2_threads_mrays")
        print(
            f"| {name} | {entry['embree_1_thread_mrays']:.2f} | {'' if two is None else f'{two:.2f}'} |"
        )
    for name, entry in result["sets"].items():
        print(f"{name}: {json.dumps(entry['agreement'])}")
    if args.json:
        args.json.write_text(json.dumps(result, indent=1) + "\n")
    bad = [
        name
        for name, e in result["sets"].items()
        if e["agreement"]["leaks"]
        or e["agreement"]["disagreements_off_edge"]
        or e["agreement"]["distance_over_tolerance"]
    ]
    if bad:
        print(f"disagreement beyond tolerance in: {', '.join(bad)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
