import numpy as np
import pytest

from zonoreach.sets import Interval


def test_interval_basics():
    box = Interval([0.0, -1.0], [2.0, 1.0])
    assert box.dim == 2 and box.volume() == 4.0
    assert box.support([1.0, -1.0]) == 3.0
    Z = box.to_zonotope()
    assert Z.interval() == box
    assert (box + [1.0, 1.0]) == Interval([1.0, 0.0], [3.0, 2.0])
    assert (box & Interval([1.0, 0.0], [3.0, 3.0])) == Interval([1.0, 0.0], [2.0, 1.0])
    assert (box & Interval([5.0, 5.0], [6.0, 6.0])) is None
    np.testing.assert_array_equal(box.contains([[1.0, 0.0], [3.0, 0.0]]), [True, False])


def test_interval_errors():
    with pytest.raises(ValueError, match="lo must be <= hi"):
        Interval([1.0], [0.0])
    with pytest.raises(ValueError, match="hi"):
        Interval([0.0, 0.0], [1.0])
    with pytest.raises(ValueError, match="lo"):
        Interval([np.nan], [1.0])
