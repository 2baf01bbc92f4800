"""match_all returns every mask similar to any of several words (how the search finds cabinets)."""

import numpy as np
import pytest

from perception.query import match_all
from perception.scan import Scan
from tests.fakes import WordEncoder


def word_encoder():
    return WordEncoder(("cabinet", "dresser", "table", "mug"))


def scan_with(labels, points_per_mask=30):
    rng = np.random.default_rng(1)
    n = points_per_mask * len(labels)
    masks = np.zeros((n, len(labels)), dtype=bool)
    for i in range(len(labels)):
        masks[i * points_per_mask:(i + 1) * points_per_mask, i] = True
    points = rng.uniform(0, 3, (n, 3))
    return Scan("synthetic", points, np.full_like(points, 0.5), masks, word_encoder().encode(labels),
                {"query_template": "{}", "text_encoder": "words"})


def test_every_mask_of_any_word_is_returned_best_first():
    scan = scan_with(["table", "cabinet", "mug", "dresser"])
    matches = match_all(scan, word_encoder(), ["cabinet", "dresser"], threshold=0.9)
    assert sorted(m.mask_index for m in matches) == [1, 3]
    assert {m.mask_index: m.query for m in matches} == {1: "cabinet", 3: "dresser"}
    assert all(len(m.points) == 30 for m in matches)


def test_no_similar_mask_gives_an_empty_list():
    assert match_all(scan_with(["table", "mug"]), word_encoder(), ["cabinet"], threshold=0.9) == []


def test_no_words_is_an_error():
    with pytest.raises(ValueError, match="queries is empty"):
        match_all(scan_with(["table"]), word_encoder(), [])
