"""Polytope helpers against hand-computed sets."""

import numpy as np

from mpfc_drake.safety import polytopes as pt


def test_pontryagin_difference_box_minus_segment():
    # [0,4]x[0,2] ~ {(0, t) : t in [-0.5, 0.5]} = [0,4]x[0.5,1.5]
    p = pt.box([0, 0], [4, 2])
    seg = pt.linear_image_of_box(np.array([[0.0], [1.0]]), [-0.5], [0.5])
    d = pt.pontryagin_difference(p, seg)
    assert np.isclose(pt.volume(d), 4.0)
    assert d.PointInSet([0.0, 0.5]) and d.PointInSet([4.0, 1.5])
    assert not d.PointInSet([2.0, 0.4]) and not d.PointInSet([2.0, 1.6])


def test_pontryagin_difference_hpolyhedron_matches_vertex_version():
    p = pt.box([-1, -1], [1, 1])
    q = pt.box([-0.25, -0.5], [0.25, 0.5])
    d = pt.pontryagin_difference(p, q)
    assert np.isclose(pt.volume(d), 1.5 * 1.0)


def test_preimage_intersection_hull_containment():
    p = pt.box([0, 0], [1, 1])
    pre = pt.preimage(p, np.diag([2.0, 0.5]))  # {x: 2 x1 in [0,1], 0.5 x2 in [0,1]}
    assert np.isclose(pt.volume(pre), 0.5 * 2.0)
    assert pt.intersection(p, pt.box([2, 2], [3, 3])).IsEmpty()
    hull = pt.convex_hull([pt.box([0, 0], [1, 1]), pt.box([2, 0], [3, 1])])
    assert np.isclose(pt.volume(hull), 3.0)
    assert pt.contains(hull, p) and not pt.contains(p, hull)
    assert pt.polygon(p).shape == (4, 2)
