"""Free nodes that only limp (crushed) tets hold are carried by the nodes of their tets that
something holds (sim.fracture.limp), instead of flying off as free mass points."""
import numpy as np

from fissure.sim.fracture.limp import carry, limp_followers
from fissure.sim.model.body import FIXED, FREE

# two tets sharing the face (1, 2, 3): node 0 only in the first, node 4 only in the second
T = np.array([[0, 1, 2, 3], [4, 3, 2, 1]])
REST = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 1.0, 1.0]])


def test_a_node_only_limp_tets_hold_follows_its_carriers_at_its_rest_offset():
    followers = limp_followers(T, np.array([1.0, 0.0]), np.full(5, FREE), REST)
    assert followers.nodes.tolist() == [4]
    assert sorted(followers.carriers.tolist()) == [1, 2, 3]
    shift, turn = np.array([0.3, -0.2, 0.5]), np.array([0.1, 0.0, 0.0])
    x = REST + shift
    x[4] = [50.0, 50.0, 50.0]  # flung away
    v = np.tile(turn, (5, 1))
    v[4] = [-30.0, 0.0, 0.0]
    carry(followers, x, v)
    assert np.allclose(x[4], REST[4] + shift)  # back on its piece, moved as its carriers moved
    assert np.allclose(v[4], turn)
    assert np.allclose(x[:4], REST[:4] + shift)  # nothing else touched


def test_nodes_a_sound_tet_or_a_constraint_holds_are_left_alone():
    assert limp_followers(T, np.array([1.0, 1.0]), np.full(5, FREE), REST).empty
    bc = np.full(5, FREE)
    bc[4] = FIXED
    assert limp_followers(T, np.array([1.0, 0.0]), bc, REST).empty
    both = limp_followers(T, np.array([0.0, 0.0]), np.full(5, FREE), REST)
    assert both.empty  # every node only limp tets hold: nothing holds the cluster, it stays free
