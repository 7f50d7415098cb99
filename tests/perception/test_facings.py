"""Which way a tag faces, from its sightings' outward normals."""

from __future__ import annotations

import math

import pytest

from fetchd.perception.facings import TagFacings


def _normal(heading: float, up: float = 0.0):
    return (math.cos(heading), math.sin(heading), up)


def test_the_facing_is_the_mean_heading_of_the_recent_normals_across_the_wrap():
    f = TagFacings(keep=4)
    for h in (math.pi - 0.05, -math.pi + 0.05, math.pi - 0.02, -math.pi + 0.02):
        assert f.add("tag:0", _normal(h))
    assert abs(math.remainder(f.heading("tag:0") - math.pi, 2 * math.pi)) < 1e-6
    assert f.heading("tag:1") is None


def test_only_the_last_sightings_count():
    f = TagFacings(keep=3)
    for _ in range(5):
        f.add("tag:0", _normal(0.0))
    for _ in range(3):
        f.add("tag:0", _normal(1.0))
    assert f.heading("tag:0") == pytest.approx(1.0)


def test_a_tag_lying_flat_or_a_bad_normal_says_nothing_about_a_side():
    f = TagFacings()
    assert not f.add("tag:0", (0.1, 0.0, -0.99))
    assert not f.add("tag:0", (math.nan, 0.0, 0.0))
    assert not f.add("tag:0", "north")
    assert f.heading("tag:0") is None


def test_sightings_that_disagree_give_no_facing_and_forget_clears():
    f = TagFacings()
    f.add("tag:0", _normal(0.0))
    f.add("tag:0", _normal(math.pi / 2 + 0.3))
    assert f.heading("tag:0") is None
    f.add("tag:2", _normal(0.5))
    f.forget("tag:2")
    assert f.heading("tag:2") is None
    with pytest.raises(ValueError, match="at least 1"):
        TagFacings(keep=0)
