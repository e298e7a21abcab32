import numpy as np
import pytest

from rigs_util import biped, chain_skeleton
from volskel.errors import InputError
from volskel.rig import Skeleton, reroot_forest


def test_valid_skeleton_properties():
    s = biped().validate()
    assert s.root == 0 and len(s) == 7
    assert s.depth_first() == [0, 1, 2, 3, 4, 5, 6]
    assert sorted(map(tuple, s.bones.tolist())) == [(0, 1), (0, 3), (0, 5), (1, 2), (3, 4), (5, 6)]


@pytest.mark.parametrize("broken,message", [
    (lambda s: Skeleton(s.names, s.positions, [-1, 0, 1, 0, 3, -1, 5]), "exactly one root"),
    (lambda s: Skeleton(s.names, s.positions, [-1, 2, 1, 0, 3, 0, 5]), "not a tree"),
    (lambda s: Skeleton(s.names[:-1] + ["hips"], s.positions, s.parents), "used twice"),
    (lambda s: Skeleton(s.names[:-1] + ["r foot"], s.positions, s.parents), "whitespace"),
    (lambda s: Skeleton(s.names, np.where(np.eye(7, 3) > 0, np.nan, s.positions), s.parents), "NaN"),
    (lambda s: Skeleton([], np.zeros((0, 3)), []), "no joints"),
])
def test_validate_rejects(broken, message):
    with pytest.raises(InputError, match=message):
        broken(biped()).validate()


def test_reroot_forest_keeps_biggest_tree_and_attaches_nearest():
    pos = np.array([[0, 0, 0], [0, 1, 0], [0, 2, 0], [5, 2.1, 0], [5, 3, 0]], float)
    parents = np.array([-1, 0, 1, -1, 3])
    out = reroot_forest(parents, pos)
    assert list(out) == [-1, 0, 1, 2, 3]


def test_chain():
    s = chain_skeleton(3)
    assert list(s.children(0)) == [1] and s.root == 0
