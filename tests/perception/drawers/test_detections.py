"""Detection2D and the DoorDetect class mapping."""

import math

import pytest

from perception.drawers import CLASS_NAMES, DOORDETECT_CLASSES, Detection2D, DrawerDetector, DrawerPerceptionError
from perception.drawers import GeometricDrawerDetector


def test_detection_stores_a_float_box_and_knows_its_area_and_centre():
    detection = Detection2D((10, 20, 30, 60), 0.5, "handle")
    assert detection.box == (10.0, 20.0, 30.0, 60.0)
    assert all(isinstance(v, float) for v in detection.box)
    assert detection.area == 800.0
    assert detection.center == (20.0, 40.0)


@pytest.mark.parametrize(
    "box",
    [(10, 20, 5, 60), (10, 20, 30, 20), (0, 0, 1), (0, 0, math.nan, 1), (0, 0, math.inf, 1)],
)
def test_detection_rejects_boxes_that_are_not_x0_y0_x1_y1_with_positive_size(box):
    with pytest.raises(DrawerPerceptionError, match="box"):
        Detection2D(box, 0.5, "drawer")


@pytest.mark.parametrize("confidence", [-0.1, 1.5, math.nan])
def test_detection_rejects_confidences_outside_0_1(confidence):
    with pytest.raises(DrawerPerceptionError, match="confidence"):
        Detection2D((0, 0, 1, 1), confidence, "drawer")


def test_detection_rejects_unknown_class_names():
    with pytest.raises(DrawerPerceptionError, match="cabinet door"):
        Detection2D((0, 0, 1, 1), 0.5, "cabinet door")  # DoorDetect's name; this package says "drawer"


def test_doordetect_ids_map_cabinet_door_to_drawer():
    assert DOORDETECT_CLASSES == {0: "door", 1: "handle", 2: "drawer", 3: "refrigerator door"}
    assert set(DOORDETECT_CLASSES.values()) == set(CLASS_NAMES)


def test_the_geometric_detector_is_a_drawer_detector():
    assert isinstance(GeometricDrawerDetector(), DrawerDetector)
