"""Failure analysis of benchmark trials: which class of failure (localisation, grasp, navigation,
manipulation, detection, drawer, placement, or one only scoring can see) ended each failed trial, as
the paper's failure analysis groups its real runs.

Pure functions: a trial's failed leaf and reason (``missions.executive.MissionResult``) and, for
fetch, what the simulator's carry log says happened to the target (:class:`Delivery`), for put-away
where it ended (:class:`Stowage`).
"""

from __future__ import annotations

from collections import Counter, defaultdict
from dataclasses import dataclass
from enum import Enum
from typing import Iterable, Sequence

from missions.executive import LeafFailure


class FailureClass(str, Enum):
    """Why a trial failed: the skill at fault, or a scoring-only class (the tree believed it succeeded,
    or the wrong body was handled)."""

    LOCALISATION = "localisation"
    GRASP = "grasp"
    NAVIGATION = "navigation"
    MANIPULATION = "manipulation"
    DETECTION = "detection"
    DRAWER = "drawer"
    PLACEMENT = "placement"
    WRONG_OBJECT = "wrong object"
    DROPPED = "dropped while carried"
    AWAY_FROM_DROP_SPOT = "released away from the drop spot"
    WRONG_POSITION = "search: wrong position"
    OTHER = "other"


LEAF_CLASSES: dict[str, FailureClass] = {
    # shared by fetch and search
    "remember start": FailureClass.LOCALISATION,
    "load scan": FailureClass.LOCALISATION,
    "stow arm": FailureClass.MANIPULATION,
    "re-localise": FailureClass.LOCALISATION,
    "re-localise at the view": FailureClass.LOCALISATION,
    # fetch (missions/trees/fetch.xml)
    "localize object": FailureClass.LOCALISATION,
    "object where expected?": FailureClass.DETECTION,
    "observe target": FailureClass.DETECTION,
    "estimate grasps": FailureClass.GRASP,
    "plan body pose": FailureClass.GRASP,
    "navigate to body pose": FailureClass.NAVIGATION,
    "correct the stance": FailureClass.NAVIGATION,
    "grasp": FailureClass.GRASP,
    "carry": FailureClass.MANIPULATION,
    "return to start": FailureClass.NAVIGATION,
    "release": FailureClass.MANIPULATION,
    # search (missions/trees/search.xml)
    "localize cabinets": FailureClass.LOCALISATION,
    "plan viewpoints": FailureClass.NAVIGATION,
    "navigate to view": FailureClass.NAVIGATION,
    "detect drawers": FailureClass.DETECTION,
    "fuse drawers": FailureClass.DETECTION,
    "plan drawer stand": FailureClass.NAVIGATION,
    "navigate to drawer": FailureClass.NAVIGATION,
    "correct the drawer stand": FailureClass.NAVIGATION,
    "correct drawers": FailureClass.DRAWER,
    "refine axis": FailureClass.DRAWER,
    "impedance pull": FailureClass.DRAWER,
    "inspect drawer": FailureClass.DETECTION,
    "object in this drawer?": FailureClass.DETECTION,
    "close drawer": FailureClass.DRAWER,
    "close drawer again": FailureClass.DRAWER,
    "report finding": FailureClass.DETECTION,
    # put away (missions/trees/put_away.xml)
    "object fits drawer?": FailureClass.PLACEMENT,
    "return to drawer": FailureClass.NAVIGATION,
    "re-localise at the drawer": FailureClass.LOCALISATION,
    "correct the placement stand": FailureClass.NAVIGATION,
    "plan placement stand": FailureClass.PLACEMENT,
    "step up to the drawer": FailureClass.NAVIGATION,
    "place in drawer": FailureClass.PLACEMENT,
    "step back to the drawer stand": FailureClass.NAVIGATION,
    "close drawer from its stand": FailureClass.DRAWER,
}
"""The class of each leaf's failure, by the leaf names the fetch and search trees use. Any other leaf
is "other": the safety guard (e-stop, lease, faults, battery), the executive (time limit, Ctrl-C)."""

SUMMARY_LEAVES = frozenset({"choose body pose and grasp", "report not found"})
"""Leaves whose failure only sums up earlier ones (every pair failed; no drawer held the object):
the earlier failure names the cause."""


def classify_leaf(leaf: str | None, reason: str, earlier: Sequence[LeafFailure] = ()) -> FailureClass:
    """The class of a failure of ``leaf`` with ``reason``; a summary leaf takes the class of the last
    ``earlier`` failure that is not one (every pair failed: the last pair's failure says why)."""
    if reason.startswith("internal error"):
        return FailureClass.OTHER  # a defect in the leaf, not a way the robot fails
    if leaf == "report not found" and reason.startswith("no drawer was detected"):
        return FailureClass.DETECTION
    if leaf in SUMMARY_LEAVES:
        causes = [f for f in earlier if f.leaf not in SUMMARY_LEAVES]
        if causes:
            return classify_leaf(causes[-1].leaf, causes[-1].reason)
        return FailureClass.GRASP if leaf == "choose body pose and grasp" else FailureClass.DETECTION
    return LEAF_CLASSES.get(leaf or "", FailureClass.OTHER)


@dataclass(frozen=True)
class Delivery:
    """What happened to a fetch's target, from the simulator's carry log (ground truth): whether it was
    ever grasped, how its last carry ended (dropped, released, or still held), how far from the drop
    spot it came to rest (x-y, m), and which other objects were grasped."""

    target_grasped: bool
    dropped: str | None  # why the last carry of the target ended in a drop, None if it did not
    released: bool
    distance: float | None  # from the drop spot, once released
    other_objects: tuple[str, ...] = ()


@dataclass(frozen=True)
class Outcome:
    """A scored trial: success, else its failure class and the reason shown with it."""

    success: bool
    failure_class: FailureClass | None
    reason: str


def fetch_outcome(mission_success: bool, failed_leaf: str | None, reason: str,
                  failures: Sequence[LeafFailure], delivery: Delivery, tolerance: float) -> Outcome:
    """Score a fetch: success only if the target itself was grasped, its last carry ended in a
    commanded release (not a drop) and it came to rest within ``tolerance`` of the drop spot.

    A distractor handled instead of the target is a wrong object, a target dropped and not picked up
    again is dropped, whatever leaf then failed; otherwise a failed tree is classed by its leaf, and a
    tree that succeeded by where the target ended.
    """
    if tolerance <= 0:
        raise ValueError(f"tolerance must be a positive distance in metres, got {tolerance!r}")
    failed = _failed_on_the_way(delivery, "fetched", mission_success, failed_leaf, reason, failures)
    if failed is not None:
        return failed
    if not delivery.released:
        held = "the target is still held" if delivery.target_grasped else "the target was never grasped"
        return Outcome(False, FailureClass.OTHER, f"mission reported success but {held}")
    if delivery.distance is None or delivery.distance > tolerance:
        where = "" if delivery.distance is None else f" {delivery.distance:.2f} m"
        return Outcome(False, FailureClass.AWAY_FROM_DROP_SPOT,
                       f"the target came to rest{where} from the drop spot (tolerance {tolerance:.2f} m)")
    return Outcome(True, None, reason)


def search_outcome(mission_success: bool, failed_leaf: str | None, reason: str,
                   failures: Sequence[LeafFailure], correct_position: bool) -> Outcome:
    """Score a search: success only if the tree succeeded and reported where the object truly is."""
    if not mission_success:
        return Outcome(False, classify_leaf(failed_leaf, reason, failures), reason)
    if not correct_position:
        return Outcome(False, FailureClass.WRONG_POSITION, "reported a position away from the object")
    return Outcome(True, None, reason)


@dataclass(frozen=True)
class Stowage:
    """Where a put-away's target ended, from the simulator's ground truth: whether it was grasped, why its
    last carry ended in a drop (None if it did not), the drawer whose inside holds it (None if none),
    whether that drawer is closed, and which other objects were grasped."""

    target_grasped: bool
    dropped: str | None
    drawer: str | None
    drawer_closed: bool
    other_objects: tuple[str, ...] = ()


def put_away_outcome(mission_success: bool, failed_leaf: str | None, reason: str,
                     failures: Sequence[LeafFailure], stowage: Stowage) -> Outcome:
    """Score a put-away: success only if the tree succeeded and the target itself lies inside a drawer that
    is closed. A distractor handled instead is a wrong object, a target dropped on the way is dropped; a
    failed tree is classed by its leaf; a tree that succeeded with the target elsewhere is a placement
    failure, with the target in a drawer left open a drawer failure."""
    failed = _failed_on_the_way(stowage, "put away", mission_success, failed_leaf, reason, failures)
    if failed is not None:
        return failed
    if stowage.drawer is None:
        return Outcome(False, FailureClass.PLACEMENT, "mission reported success but the target is not inside a drawer")
    if not stowage.drawer_closed:
        return Outcome(False, FailureClass.DRAWER, f"the target is in {stowage.drawer}, which was left open")
    return Outcome(True, None, reason)


def _failed_on_the_way(carried: Delivery | Stowage, handled: str, mission_success: bool, failed_leaf: str | None,
                       reason: str, failures: Sequence[LeafFailure]) -> Outcome | None:
    """The failure of a trial that carried an object (``handled``: the verb its reason uses) before where the
    target ended counts: a distractor handled instead, the target dropped on the way, or a failed tree
    classed by its leaf; None when none of these happened."""
    if not carried.target_grasped and carried.other_objects:
        return Outcome(False, FailureClass.WRONG_OBJECT,
                       f"{handled} {', '.join(carried.other_objects)} instead of the target")
    if carried.dropped is not None:
        return Outcome(False, FailureClass.DROPPED, f"the target was dropped while carried ({carried.dropped})")
    if not mission_success:
        return Outcome(False, classify_leaf(failed_leaf, reason, failures), reason)
    return None


def breakdown(failed: Iterable[tuple[str, str | None]]) -> dict[str, dict]:
    """Failure class -> {"count", "leaves": leaf -> count} over ``(failure class, failed leaf)`` pairs of
    the failed trials, the most frequent class first."""
    leaves: dict[str, Counter] = defaultdict(Counter)
    for failure_class, leaf in failed:
        leaves[FailureClass(failure_class).value][leaf or "(no leaf)"] += 1
    ranked = sorted(leaves.items(), key=lambda item: (-sum(item[1].values()), item[0]))
    return {name: {"count": sum(counts.values()), "leaves": dict(counts.most_common())} for name, counts in ranked}


def format_breakdown(classes: dict[str, dict], trials: int) -> str:
    """The failure breakdown as printed beside the success table: class, count, the leaves under it."""
    failed = sum(entry["count"] for entry in classes.values())
    lines = [f"failure breakdown ({failed} of {trials} trials failed):"]
    for name, entry in classes.items():
        under = ", ".join(f"{leaf} {count}" for leaf, count in entry["leaves"].items())
        lines.append(f"  {name:<34} {entry['count']:>3}   {under}")
    return "\n".join(lines)
