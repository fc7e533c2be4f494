"""Lineage: ids registered in order, generation counts the ancestry, arrays grow by doubling."""

import numpy as np
import pytest

from avid_warp.events.lineage import COLUMNS, Lineage


def test_roots_and_two_generations():
    lin = Lineage()
    lin.add_roots(0, 3, 0.0)
    lin.add_children(3, 2, parent=1, event=0, t=10.0)          # fragments of object 1
    lin.add_children(5, 3, parent=4, event=1, t=25.5)          # fragments of fragment 4
    lin.add_children(8, 2, parent=np.array([0, 6]), event=2, t=30.0)  # a collision of a root and a 2nd-gen one
    lin.add_roots(10, 1, 40.0)
    a = lin.arrays()
    assert len(lin) == 11
    assert a["parent"].tolist() == [-1, -1, -1, 1, 1, 4, 4, 4, 0, 6, -1]
    assert a["generation"].tolist() == [0, 0, 0, 1, 1, 2, 2, 2, 1, 3, 0]
    assert a["birth_event"].tolist() == [-1, -1, -1, 0, 0, 1, 1, 1, 2, 2, -1]
    assert a["birth_time"].tolist() == [0.0] * 3 + [10.0] * 2 + [25.5] * 3 + [30.0] * 2 + [40.0]
    for name, (dtype, _, _) in COLUMNS.items():
        assert a[name].dtype == dtype
    # arrays() returns copies
    a["parent"][:] = 99
    assert lin.arrays()["parent"][0] == -1


def test_growth_by_doubling_keeps_every_row():
    lin = Lineage()
    lin.add_roots(0, 5, 0.0)
    first = 5
    for k in range(200):  # 200 events of 7 children, each the child of the previous event's first child
        lin.add_children(first, 7, parent=first - 7 if k else 0, event=k, t=float(k))
        first += 7
    a = lin.arrays()
    assert len(lin) == 5 + 1400 and a["parent"].size == 1405
    assert lin._cols["parent"].size == 2048  # 16 doubled to the first power of two >= 1405
    assert a["generation"][5::7].tolist() == list(range(1, 201))
    assert np.all(a["birth_event"][5:] == np.repeat(np.arange(200), 7))


def test_children_without_parent_are_generation_zero():
    lin = Lineage()
    lin.add_children(0, 2, parent=-1, event=3, t=1.0)
    a = lin.arrays()
    assert a["parent"].tolist() == [-1, -1] and a["generation"].tolist() == [0, 0]
    assert a["birth_event"].tolist() == [3, 3]


def test_clear_errors():
    lin = Lineage()
    lin.add_roots(0, 2, 0.0)
    with pytest.raises(ValueError, match=r"add_roots: first_id must be 2 \(the next unregistered id"):
        lin.add_roots(3, 1, 0.0)
    with pytest.raises(ValueError, match=r"add_children: first_id must be 2"):
        lin.add_children(0, 1, parent=0, event=0, t=0.0)
    with pytest.raises(ValueError, match=r"parent must be -1 or a registered object id in \[0, 2\), got 2"):
        lin.add_children(2, 1, parent=2, event=0, t=0.0)
    with pytest.raises(ValueError, match=r"parent must be one id or one per child \(3,\), got shape \(2,\)"):
        lin.add_children(2, 3, parent=[0, 1], event=0, t=0.0)
    with pytest.raises(TypeError, match="parent must be an integer"):
        lin.add_children(2, 1, parent=0.5, event=0, t=0.0)
    with pytest.raises(ValueError, match="event must be >= 0"):
        lin.add_children(2, 1, parent=0, event=-1, t=0.0)
    with pytest.raises(ValueError, match=r"t must be finite \[s\], got nan"):
        lin.add_children(2, 1, parent=0, event=0, t=float("nan"))
    with pytest.raises(TypeError, match="n must be an integer"):
        lin.add_roots(2, 1.0, 0.0)
    with pytest.raises(ValueError, match="n must be >= 0"):
        lin.add_roots(2, -1, 0.0)
    assert len(lin) == 2  # nothing half-registered by the refused calls
