"""The helpers that put this machine's other cores to work change no result, only the time."""

import os

import numpy as np
import pytest

from volskel.parallel import Beside, can_fork, cores_per_job, cpu_budget, forked_rows

needs_fork = pytest.mark.skipif(not can_fork(), reason="fork-based helpers run on Linux only")


def test_cpu_budget_is_a_jobs_workers_share_when_set(monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    assert cpu_budget() == 1
    monkeypatch.setenv("OMP_NUM_THREADS", "not a number")
    assert cpu_budget() == len(os.sched_getaffinity(0))
    monkeypatch.delenv("OMP_NUM_THREADS")
    assert cpu_budget() == len(os.sched_getaffinity(0))


def test_jobs_share_the_cpu_set_not_the_hosts_cores(monkeypatch):
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    monkeypatch.setattr(os, "cpu_count", lambda: 16)  # a container on a big host, limited to 2 CPUs
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1}, raising=False)
    assert [cores_per_job(j) for j in (1, 2, 3)] == [2, 1, 1]
    monkeypatch.setenv("OMP_NUM_THREADS", "8")
    assert [cores_per_job(j) for j in (1, 2, 3)] == [8, 4, 2]


@needs_fork
@pytest.mark.parametrize("processes", [1, 2, 3, 8])
def test_forked_rows_equal_the_rows_computed_here(processes):
    rng = np.random.default_rng(0)
    table = rng.random((5, 1000))
    rows = forked_rows(lambda i: np.sqrt(table[i]) * i, 5, 1000, processes)
    np.testing.assert_array_equal(rows, np.sqrt(table) * np.arange(5)[:, None])


@needs_fork
def test_a_failing_child_leaves_its_rows_to_the_parent():
    parent = os.getpid()

    def row(i):
        if os.getpid() != parent:
            raise RuntimeError("the child fails")
        return np.full(3, float(i))

    np.testing.assert_array_equal(forked_rows(row, 4, 3, 2), np.repeat(np.arange(4.0)[:, None], 3, axis=1))


def test_beside_runs_at_once_on_one_core_and_keeps_errors_for_result(monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    order = []
    with Beside() as beside:
        assert beside.pool is None
        later = beside.submit(order.append, "helper")
        order.append("here")
        failed = beside.submit(lambda: 1 / 0)
    assert order == ["helper", "here"] and later.result() is None
    with pytest.raises(ZeroDivisionError):
        failed.result()


def test_beside_does_not_queue_a_task_behind_a_long_one(monkeypatch):
    """With a core to spare, a second task starts while the first still runs (the features'
    shape diameter must not wait for the symmetry search): here the first waits for the second."""
    import threading

    monkeypatch.setenv("OMP_NUM_THREADS", "2")
    second_ran = threading.Event()
    with Beside() as beside:
        first = beside.submit(second_ran.wait, 10.0)
        second = beside.submit(second_ran.set)
        assert first.result() is True and second.result() is None


def test_features_and_rig_do_not_depend_on_the_cores(monkeypatch):
    """The features (helper threads for Embree's rays and the symmetry search, a forked distance
    march) and the skin weights (forked fast marches) are bit-identical on one core and on two."""
    from volskel.data.synth.generate import generate_character
    from volskel.features import compute_features
    from volskel.io.mesh import TriangleMesh
    from volskel.rig import Skeleton
    from volskel.skin import geodesic_weights

    V, F, S, _ = generate_character(3, 0, plan="humanoid")
    mesh = TriangleMesh(V, F)
    bare = Skeleton(S.names, S.positions, S.parents)
    monkeypatch.setenv("OMP_NUM_THREADS", "2")
    two = compute_features(mesh, grid=32, symmetry=True)
    w_two = geodesic_weights(V, F, bare, processes=2).toarray()
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    one = compute_features(mesh, grid=32, symmetry=True)
    w_one = geodesic_weights(V, F, bare, processes=1).toarray()
    np.testing.assert_array_equal(one.channels, two.channels)
    np.testing.assert_array_equal(one.faces, two.faces)
    np.testing.assert_array_equal(one.plane.normal, two.plane.normal)
    assert (one.plane.offset, one.plane.score) == (two.plane.offset, two.plane.score) and one.plane.symmetric
    np.testing.assert_array_equal(w_one, w_two)


@needs_fork
def test_a_forked_value_is_computed_once_and_an_unread_child_is_reaped(monkeypatch):
    from volskel.parallel import Forked

    monkeypatch.setenv("OMP_NUM_THREADS", "2")
    calls = []
    later = Forked(lambda: np.arange(6.0).reshape(2, 3) + len(calls), (2, 3))
    calls.append("parent")  # the child forked before this: its value does not see it
    assert later.pid is not None
    np.testing.assert_array_equal(later.result(), np.arange(6.0).reshape(2, 3))
    assert later.result() is later.result()
    unread = Forked(lambda: np.zeros(4), (4,))
    pid = unread.pid
    del unread
    with pytest.raises(ChildProcessError):
        os.waitpid(pid, 0)


def test_a_workers_tree_queries_keep_to_its_share_of_the_cores(monkeypatch):
    """scipy's workers=-1 means every CPU of the machine: a --jobs worker (OMP_NUM_THREADS=1)
    must query its trees on one thread, or two workers run four threads on two cores."""
    import scipy.spatial

    from volskel.data.synth.generate import generate_character
    from volskel.features import compute_features, symmetry, volume
    from volskel.io.mesh import TriangleMesh

    asked = []

    class Tree(scipy.spatial.cKDTree):
        def query(self, *args, **kwargs):
            asked.append(kwargs.get("workers", 1))
            return super().query(*args, **kwargs)

    monkeypatch.setattr(volume, "cKDTree", Tree)
    monkeypatch.setattr(symmetry, "cKDTree", Tree)
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    V, F, _, _ = generate_character(3, 0, plan="humanoid")
    compute_features(TriangleMesh(V, F), grid=32, symmetry=True)
    assert len(asked) >= 10 and set(asked) == {1}


def test_a_folder_gets_one_process_per_core_with_two_meshes_each_by_default():
    from volskel.parallel import batch_jobs

    assert [batch_jobs(n, cores=2) for n in (0, 1, 2, 3, 4, 5, 20)] == [1, 1, 1, 1, 2, 2, 2]
    assert [batch_jobs(n, cores=16) for n in (3, 8, 31, 32, 100)] == [1, 4, 15, 16, 16]
    assert batch_jobs(20, cores=1) == 1
