"""Head motion: unit quaternions, a few degrees at most, no jump above the documented limit."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from diviseme.errors import InputError
from diviseme.generator import generate
from diviseme.motion.combine import animate
from diviseme.motion.head_motion import quaternions, rotation_angles
from diviseme.motion.parameters import default_motion_parameters
from diviseme.readers import read_utterance
from diviseme.usd.joints import _multiply

STRESSED = "alignments/mfa/acoustic_corpus.TextGrid"


def _relative_angles(q: np.ndarray) -> np.ndarray:
    """Angle (degrees) between consecutive frames' rotations, per joint."""
    inverse = q[:-1] * np.array([-1, -1, -1, 1])
    return rotation_angles(_multiply(inverse, q[1:]))


@pytest.fixture(scope="module")
def speech(shared_data):
    return read_utterance(shared_data / STRESSED)


@pytest.mark.parametrize(("fps", "expressiveness", "seed"),
                         [(24, 1.0, 0), (24, 2.0, 1), (Fraction(24000, 1001), 2.0, 2),
                          (60, 2.0, 3), (25, 0.5, 4)])
def test_when_the_head_moves_then_it_is_bounded_and_smooth(speech, fps, expressiveness, seed):
    limits = default_motion_parameters()["head_motion"]
    tracks = animate(generate(speech, fps=fps), expressiveness=expressiveness, seed=seed)
    q = tracks.joints.rotations.astype(np.float64)
    assert q.shape == (len(tracks.times), 2, 4)
    assert tracks.joints.joint_names == ["root/neck", "root/neck/head"]
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-6)
    whole = _multiply(q[:, 0], q[:, 1])  # the head's rotation down the chain
    assert rotation_angles(whole).max() <= limits["max_angle"] + 1e-3
    assert rotation_angles(whole).max() > 0.3  # it does move
    step = limits["max_speed"] / float(Fraction(fps))
    assert _relative_angles(whole).max() <= step + 1e-3
    for j in range(2):
        assert _relative_angles(q[:, j]).max() <= step + 1e-3


def test_when_an_accent_comes_then_the_head_nods_down(speech):
    tracks = generate(speech)
    still = animate(tracks, seed=0).joints.angles
    params = default_motion_parameters()
    flat = {**params, "head_motion": {**params["head_motion"],
                                      "nod": {**params["head_motion"]["nod"], "amplitude": 0}}}
    no_nods = animate(tracks, seed=0, parameters=flat).joints.angles
    extra_pitch = still[:, 0] - no_nods[:, 0]
    assert extra_pitch.min() >= -1e-6  # positive pitch: the face dips
    assert extra_pitch.max() > 1.0


def test_when_expressiveness_is_zero_then_the_head_is_still(speech):
    tracks = animate(generate(speech), expressiveness=0.0)
    np.testing.assert_allclose(tracks.joints.rotations[..., 3], 1.0)
    assert not tracks.weight("browRaise").any()


def test_when_expressiveness_or_seed_is_out_of_range_then_it_is_refused(speech):
    tracks = generate(speech)
    with pytest.raises(InputError, match=r"expressiveness 2.5 must be in \[0.0, 2.0\]"):
        animate(tracks, expressiveness=2.5)
    with pytest.raises(InputError, match="seed -1"):
        animate(tracks, seed=-1)
    with pytest.raises(InputError, match="animate them only once"):
        animate(animate(tracks))


def test_when_the_seed_is_the_same_then_the_arrays_are_the_same(speech):
    tracks = generate(speech)
    a, b, c = animate(tracks, seed=7), animate(tracks, seed=7), animate(tracks, seed=8)
    np.testing.assert_array_equal(a.weights, b.weights)
    np.testing.assert_array_equal(a.joints.rotations, b.joints.rotations)
    assert not np.array_equal(a.joints.rotations, c.joints.rotations)


def test_when_rotation_vectors_become_quaternions_then_angles_survive():
    v = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [0.0, -2.0, 1.0], [1e-9, 0, 0]])
    q = quaternions(v)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0)
    np.testing.assert_allclose(rotation_angles(q), np.linalg.norm(v, axis=1), atol=1e-9)
    assert q[1, 0] > 0 and q[1, 3] > 0  # about +X, stored (x, y, z, w)
