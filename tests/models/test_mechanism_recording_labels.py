"""A recorded mechanism view's labels are 1-based (models/mechanism_recording.py make_view): 1 is the first location,
group and leg, 0 is refused with the cause named."""
import pytest

from legvision.models.errors import LegvisionError
from legvision.models.mechanism_recording import make_view

POINTS = [(1, 1, 1, 10.0, 20.0), (1, 1, 1, 30.0, 40.0), (1, 1, 2, 12.0, 20.0), (1, 1, 2, 32.0, 40.0)]


@pytest.mark.parametrize("kind", ["locked", "pose"])
def test_labels_from_one_are_the_first_location_group_and_leg(kind):
    view = make_view(7, 2_000_000_000, 1, kind, 1, 1, POINTS, "views.csv")
    assert (view.location, view.group, view.leg) == (0, 0, 0)
    assert sorted(view.edges) == [(0, 0)]
    assert [p.tolist() for p in view.edges[(0, 0)]] == [[[10.0, 20.0], [30.0, 40.0]], [[12.0, 20.0], [32.0, 40.0]]]


@pytest.mark.parametrize("location, group, leg", [(0, 1, 1), (1, 0, 1), (1, 1, 0)])
def test_a_zero_label_is_refused(location, group, leg):
    with pytest.raises(LegvisionError, match="numbered from 1"):
        make_view(7, 2_000_000_000, location, "locked", leg, group, POINTS, "views.csv")


def test_an_edge_point_of_leg_or_bar_zero_is_refused():
    with pytest.raises(LegvisionError, match="out of range"):
        make_view(7, 0, 1, "pose", 1, 1, [(0, 1, 1, 1.0, 2.0)] + POINTS, "views.csv")
    with pytest.raises(LegvisionError, match="out of range"):
        make_view(7, 0, 1, "pose", 1, 1, [(1, 0, 1, 1.0, 2.0)] + POINTS, "views.csv")
