"""Open-vocabulary object lookup: a text query against a scan's per-mask features.

As in OpenMask3D's evaluation: encode "a {query} in a scene", take the cosine similarity with each
normalised mask feature (masks never seen score 0) and return the best mask's points.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from perception.scan import Scan
from perception.text_encoder import QUERY_TEMPLATE, TextEncoder

MAX_CANDIDATES = 10  # ranked masks kept in a match or a failure, for logs and fallbacks


@dataclass(frozen=True, eq=False)
class QueryMatch:
    """The mask that best matches a query, its points, and the runners-up (best first)."""

    query: str
    mask_index: int
    score: float
    point_indices: np.ndarray  # (K,) ascending indices into scan.points
    points: np.ndarray  # (K, 3) map frame
    centroid: np.ndarray  # (3,)
    candidates: tuple[tuple[int, float], ...]  # (mask_index, score), best first, this match first


class NoMatchError(ValueError):
    """No mask with enough points scores at least the threshold for the query."""

    def __init__(
        self, query: str, threshold: float, candidates: tuple[tuple[int, float], ...]
    ) -> None:
        self.query = query
        self.threshold = threshold
        self.candidates = tuple(candidates)
        if self.candidates:
            best = ", ".join(f"mask {index} ({score:.3f})" for index, score in self.candidates[:3])
            detail = f"best candidates: {best}"
        else:
            detail = "no mask has enough points to be a candidate"
        super().__init__(
            f"no object matches {query!r} with a score of at least {threshold:.3f}; {detail}"
        )

    def __reduce__(self):
        """Rebuild from the constructor's arguments, so the error crosses process pools."""
        return (type(self), (self.query, self.threshold, self.candidates))


def match_query(
    scan: Scan,
    encoder: TextEncoder,
    query: str,
    *,
    threshold: float = 0.5,
    template: str | None = None,
    min_points: int = 20,
) -> QueryMatch:
    """The mask of ``scan`` most similar to ``query``; raises NoMatchError below ``threshold``.

    ``template`` (default: the scan's ``query_template``) wraps the query before encoding; masks
    with fewer than ``min_points`` points are never candidates.
    """
    query = _checked_query(query)
    scores, eligible = _mask_scores(scan, encoder, [query], threshold, template, min_points)
    ranked = eligible[np.argsort(-scores[0, eligible], kind="stable")][:MAX_CANDIDATES]
    candidates = tuple((int(index), float(scores[0, index])) for index in ranked)
    if not candidates or candidates[0][1] < threshold:
        raise NoMatchError(query, threshold, candidates)
    return _match(scan, query, candidates[0][0], candidates[0][1], candidates)


def match_all(
    scan: Scan,
    encoder: TextEncoder,
    queries: Sequence[str],
    *,
    threshold: float = 0.5,
    template: str | None = None,
    min_points: int = 20,
) -> list[QueryMatch]:
    """Every mask similar to any of ``queries`` above ``threshold`` (e.g. all the cabinets),
    most similar first; each match names the query it is most similar to. May be empty."""
    queries = [_checked_query(q) for q in queries]
    if not queries:
        raise ValueError("queries is empty: give at least one thing to look for")
    scores, eligible = _mask_scores(scan, encoder, queries, threshold, template, min_points)
    best_query = scores.argmax(axis=0)
    best = scores.max(axis=0)
    chosen = [int(i) for i in eligible[np.argsort(-best[eligible], kind="stable")] if best[i] >= threshold]
    return [_match(scan, queries[best_query[i]], i, float(best[i]), ((i, float(best[i])),)) for i in chosen]


def _checked_query(query: str) -> str:
    if not isinstance(query, str) or not query.strip():
        raise ValueError(
            f"query is empty: give the object to look for, e.g. 'watering can' (got {query!r})"
        )
    return " ".join(query.split())


def _mask_scores(scan: Scan, encoder: TextEncoder, queries: list[str], threshold: float,
                 template: str | None, min_points: int) -> tuple[np.ndarray, np.ndarray]:
    """Cosine similarity (queries x masks) and the indices of masks with enough points."""
    template = scan.meta["query_template"] if template is None else template
    if not isinstance(template, str) or template.count("{}") != 1:
        raise ValueError(
            f"template must be a string with one '{{}}', e.g. {QUERY_TEMPLATE!r}; got {template!r}"
        )
    if not -1.0 <= threshold <= 1.0:
        raise ValueError(f"threshold is a cosine similarity in [-1, 1], got {threshold}")
    if min_points < 1:
        raise ValueError(f"min_points must be at least 1, got {min_points}")
    dim = scan.features.shape[1]
    if encoder.dim != dim:
        raise ValueError(
            f"scan {scan.folder} has {dim}-d mask features (made with "
            f"{scan.meta['text_encoder']!r}) but text encoder {encoder.name!r} gives "
            f"{encoder.dim}-d vectors: use the scan's encoder"
        )
    texts = encoder.encode([template.format(q) for q in queries])
    scores = np.stack([_cosine_scores(scan.features, text) for text in texts])
    return scores, np.flatnonzero(scan.mask_sizes >= min_points)


def _match(scan: Scan, query: str, mask: int, score: float, candidates) -> QueryMatch:
    indices = scan.mask_indices(mask)
    points = scan.points[indices]
    return QueryMatch(query=query, mask_index=mask, score=score, point_indices=indices,
                      points=points, centroid=points.mean(axis=0), candidates=candidates)


def _cosine_scores(features: np.ndarray, unit_text: np.ndarray) -> np.ndarray:
    """Cosine similarity of each feature row with a unit vector; zero rows score 0."""
    norms = np.linalg.norm(features, axis=1)
    dots = features @ unit_text
    return np.divide(dots, norms, out=np.zeros_like(dots), where=norms > 0).astype(np.float64)
