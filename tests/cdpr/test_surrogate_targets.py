"""The horizontal-force target (cdpr.anfis.targets, cdpr.surrogate.fit_surrogate): the physics
that turns ln H into sag, a fitted model's round trip, its accuracy at the end effector, the
never-negative sag and the out-of-domain flag with its fallback."""

from __future__ import annotations

import json
from functools import cache

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from cdpr import presets
from cdpr.anfis import ANFIS, read_fis
from cdpr.anfis.fis import stated_statics
from cdpr.anfis.targets import HorizontalForce
from cdpr.forward import forward_kinematics
from cdpr.statics import inverse_kinematics
from cdpr.surrogate import fit_surrogate, out_of_domain, predict_sag

# Inside the paper robot's workspace, away from the box's lower corners.
BOX = (np.array([-2.5, -2.5, 0.6]), np.array([2.5, 2.5, 2.6]))


def target_of(robot, statics: str) -> HorizontalForce:  # type: ignore[no-untyped-def]
    return HorizontalForce(
        anchors=robot.anchors,
        weight_per_length=robot.weight_per_length,
        inverse_stiffness=robot.inverse_stiffness,
        wrench=robot.wrench,
        statics=statics,
        minimum_tension=float(robot.tension_limits[0]),
    )


@cache
def data(statics: str, n: int = 500) -> tuple[np.ndarray, np.ndarray]:
    robot = presets.paper()
    points = np.random.default_rng(3).uniform(*BOX, size=(n, 3))
    ik = inverse_kinematics(robot, points, tension_method="min_norm", statics=statics)
    return points[ik.ok], ik.sag_length[ik.ok]


@cache
def fitted() -> ANFIS:
    X, Y = data("decoupled")
    return fit_surrogate(
        presets.paper(),
        X[:400],
        Y[:400],
        X[400:],
        Y[400:],
        statics="decoupled",
        epochs=5,
        method="lm",
    )


@pytest.mark.parametrize("statics", ["decoupled", "coupled"])
def test_the_horizontal_force_of_the_data_is_the_statics_and_gives_back_its_sag(
    statics: str,
) -> None:
    """H inverted from the sag is the statics' own H, and ln H turned back into sag (the
    projection has nothing to move at an exact equilibrium) is the statics' sag: the
    catenary length and both equilibria are the core's."""
    robot = presets.paper()
    poses = np.array([[0.5, 0.3, 1.0], [2.0, -2.2, 0.7], [-1.5, 2.0, 2.4], [0.0, 0.0, 1.5]])
    ik = inverse_kinematics(robot, poses, tension_method="lp", statics=statics)
    assert ik.ok.all()
    target = target_of(robot, statics)
    H = target.horizontal_force(poses, ik.sag_length)
    assert_allclose(H, ik.horizontal_tension, rtol=1e-9)
    assert_allclose(target.sag(poses, np.log(ik.horizontal_tension)), ik.sag_length, atol=1e-10)
    # 5 % off every H: the projection restores an equilibrium, whose lengths hold the effector
    # at the pose under the exact physics (coupled) or as the decoupled statics does.
    sag = target.sag(poses, np.log(ik.horizontal_tension * 1.05))
    fk = forward_kinematics(robot, ik.chord_length + sag, initial_poses=poses)
    error = np.linalg.norm(fk.poses - poses, axis=1)
    assert error.max() < (1e-7 if statics == "coupled" else 5e-4)


def test_a_fitted_model_round_trips_with_its_target_and_exports_its_rule_base(tmp_path) -> None:  # type: ignore[no-untyped-def]
    model = fitted()
    assert isinstance(model.target_, HorizontalForce)
    X, _ = data("decoupled")
    document = json.loads(json.dumps(model.to_dict()))
    assert document["target"]["kind"] == "horizontal_force"
    loaded = ANFIS.from_dict(document)
    assert_array_equal(loaded.predict(X), model.predict(X))
    assert_array_equal(loaded.predict_rules(X), model.predict_rules(X))
    # An old document (no target) is a sag model, unchanged.
    document.pop("target")
    assert ANFIS.from_dict(document).target_ is None
    # The .fis files hold the rule base: its outputs are ln H, named so.
    texts = model.to_fis("sag")
    assert "Name='ln_H_1'" in texts[0]
    # ... and say the statics of their data, which an import gives the target back with.
    assert stated_statics(texts) == model.target_.statics == "decoupled"
    assert (
        stated_statics([texts[0], texts[1].replace("statics: decoupled", "statics: coupled")])
        is None
    )
    paths = []
    for i, text in enumerate(texts):
        path = tmp_path / f"sag_{i}.fis"
        path.write_text(text)
        paths.append(path)
    back = read_fis(paths)
    assert back.target_ is None
    assert_allclose(back.predict(X), model.predict_rules(X), rtol=1e-12, atol=1e-12)


def test_a_small_fit_holds_the_effector_better_than_its_sag_would() -> None:
    """400 points, 5 epochs: the lengths of the model's sag put the effector within 0.5 mm
    of the pose (the decoupled statics itself leaves about 0.2 mm), straight cables 1 mm or
    more; a wrong length formula or projection would not."""
    robot = presets.paper()
    model = fitted()
    poses = np.random.default_rng(11).uniform(*BOX, size=(30, 3))
    ik = inverse_kinematics(robot, poses, tension_method="min_norm")
    poses = poses[ik.ok]
    chord = ik.chord_length[ik.ok]
    reached = {}
    for name, lengths in (("surrogate", chord + model.predict(poses)), ("straight", chord)):
        fk = forward_kinematics(robot, lengths, initial_poses=poses)
        reached[name] = np.linalg.norm(fk.poses - poses, axis=1)
    assert reached["surrogate"].max() < 5e-4
    assert np.median(reached["straight"]) > 2 * reached["surrogate"].max()


def test_the_sag_of_an_inextensible_cable_is_never_negative_even_far_outside() -> None:
    model = fitted()
    far = np.random.default_rng(5).uniform([-20, -20, -10], [20, 20, 3.9], size=(300, 3))
    sag = model.predict(far)
    assert np.all(np.isfinite(sag)) and sag.min() >= 0.0


def test_poses_outside_the_training_box_are_flagged_and_fall_back_to_the_exact_solve() -> None:
    robot = presets.paper()
    model = fitted()
    low, high = model.input_range_[:, 0], model.input_range_[:, 1]
    inside = 0.5 * (low + high)
    poses = np.array(
        [inside, inside + np.array([0.0, 0.0, 0.1]), [3.2, 3.2, 0.5], [0.0, 0.0, 2.95]]
    )
    assert_array_equal(out_of_domain(model, poses), [False, False, True, True])
    result = inverse_kinematics(robot, poses, tension_method="min_norm")
    plain = predict_sag(model, result, robot=robot)
    assert_array_equal(plain.out_of_domain, [False, False, True, True])
    assert_allclose(plain.sag, model.predict(poses), rtol=0, atol=0)
    fallback = predict_sag(model, result, robot=robot, fallback=True)
    assert_array_equal(fallback.out_of_domain, plain.out_of_domain)
    assert_array_equal(fallback.sag[:2], plain.sag[:2])
    assert_array_equal(fallback.sag[2:], result.sag_length[2:])
    assert_allclose(fallback.cable_length[2:], result.cable_length[2:], rtol=1e-12)
    # A model that does not know its box flags nothing.

    class NoBox:
        def predict(self, X: np.ndarray) -> np.ndarray:
            return np.zeros((len(X), 4))

    assert not predict_sag(NoBox(), result, robot=robot, fallback=True).out_of_domain.any()


def test_the_sag_target_is_the_seeds_and_a_target_needs_the_robot() -> None:
    X, Y = data("decoupled")
    model = fit_surrogate(None, X[:100], Y[:100], target="sag", epochs=2)
    assert model.target_ is None
    assert_array_equal(model.predict(X[:5]), model.predict_rules(X[:5]))
    with pytest.raises(ValueError, match="`robot` is required"):
        fit_surrogate(None, X[:100], Y[:100], epochs=2)
    with pytest.raises(ValueError, match="`target` must be one of"):
        fit_surrogate(presets.paper(), X[:100], Y[:100], target="tension")
    with pytest.raises(ValueError, match=r"target\.statics"):
        target_of(presets.paper(), "exact")


def test_measured_sag_at_or_below_zero_is_learned_as_a_bounded_force() -> None:
    """Noisy measurements (a sag of 0 or below: no finite H) neither fail nor dominate the fit."""
    robot = presets.paper()
    X, Y = data("decoupled")
    noisy = Y[:300].copy()
    noisy[::25] = -2e-4
    noisy[1::25] = 0.0
    model = fit_surrogate(robot, X[:300], noisy, statics="coupled", epochs=3, method="lm")
    assert np.isfinite(model.predict_rules(X)).all()
    # The targets learned were capped at ln(2 x 3000 N) (the fit records their range).
    assert_allclose(model.output_range_[:, 1], np.log(2 * robot.tension_limits[1]), rtol=1e-12)
    sag = model.predict(X)
    assert np.isfinite(sag).all() and sag.min() >= 0
