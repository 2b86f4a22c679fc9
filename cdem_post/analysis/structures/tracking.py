"""Fault identity through time: overlapping traces are one fault; merges and splits (docs/STRUCTURE.md)."""

from __future__ import annotations

import numpy as np

from cdem_post.analysis.structures import faults as fl
from cdem_post.analysis.structures.rules import Snapshot, StructureRules


def track(snapshots: list[Snapshot], r: float, rules: StructureRules):
    """Give every fault of every snapshot an identity (module docstring); returns (ids per snapshot,
    history rows)."""
    tol = rules.track_r * r
    history: dict[int, dict] = {}
    last_seen: dict[int, tuple[int, np.ndarray]] = {}  # id -> (snapshot position, dense trace)
    ids_per = []
    next_id = 1
    for pos, snap in enumerate(snapshots):
        dense = [fl.dense(f.xy, r) for f in snap.faults]
        alive = {fid: xy for fid, (p, xy) in last_seen.items() if pos - p <= rules.memory}
        score = {(k, fid): max(fl.overlap(dense[k], xy, tol), fl.overlap(xy, dense[k], tol))
                 for k in range(len(dense)) for fid, xy in alive.items()}
        claims: dict[int, list[int]] = {}  # new fault -> old ids it overlaps
        for (k, fid), s in score.items():
            if s >= rules.min_overlap:
                claims.setdefault(k, []).append(fid)
        ids = [0] * len(dense)
        taken: set[int] = set()
        order = sorted(range(len(dense)), key=lambda k: -fl.polyline_length(snap.faults[k].xy))
        for k in order:  # longer traces choose first: a split continues as the longer one
            olds = [fid for fid in claims.get(k, []) if fid not in taken]
            if olds:
                keep = min(olds, key=lambda fid: (history[fid]["nucleated"], fid))  # the oldest survives a merge
                ids[k] = keep
                taken.add(keep)
                for other in olds:
                    if other != keep and history[other]["merged_into"] is None:
                        history[other]["merged_into"] = keep
                        taken.add(other)
                        last_seen.pop(other, None)
            else:
                ids[k] = next_id
                split = [fid for fid in claims.get(k, [])]
                history[next_id] = {"fault": next_id, "nucleated": snap.index, "merged_into": None,
                                    "split_from": split[0] if split else None}
                next_id += 1
        for k, fid in enumerate(ids):
            last_seen[fid] = (pos, dense[k])
        ids_per.append(ids)
    return ids_per, history
