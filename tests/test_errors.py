"""Input errors cross process boundaries intact (a multiprocessing pool's worker may raise them)."""

import multiprocessing
import pickle

import pytest

from facade3d.errors import InputError, InputErrors


def _refuse(path):
    raise InputError(path, "not a façade", row=3)


def test_input_errors_survive_pickling():
    error = pickle.loads(pickle.dumps(InputError("a.tsv", "bad width", row=2)))
    assert (error.path, error.problem, error.row, str(error)) == ("a.tsv", "bad width", 2, "a.tsv, 2: bad width")
    both = pickle.loads(pickle.dumps(InputErrors([error, InputError("b.txt", "empty")])))
    assert [str(e) for e in both.errors] == ["a.tsv, 2: bad width", "b.txt: empty"] and str(both).startswith("2 input problem(s)")


def test_a_pool_worker_raising_an_input_error_fails_the_caller_instead_of_hanging():
    with multiprocessing.get_context("fork").Pool(1) as pool:
        result = pool.map_async(_refuse, ["photo.png"])
        with pytest.raises(InputError, match=r"photo.png, 3: not a façade"):
            result.get(timeout=30)
