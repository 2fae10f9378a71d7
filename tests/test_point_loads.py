"""Point loads: the scene's interface (F_i, validation) and the solver's physics under them."""
from __future__ import annotations

import numpy as np
import pytest

from granforce.dem.scene import lattice_scene, paper_scene


def test_a_scene_without_points_is_the_papers():
    scene = paper_scene()
    assert scene.points.shape == (23, 2) and not scene.points.any() and not scene.has_points
    assert scene.f_in == scene.load == 0.01
    assert scene.fext[-1] == -0.01 and not scene.fext[:-1].any()


def test_f_in_is_the_top_load_plus_the_downward_points():
    scene = paper_scene().with_loads(0.001, {18: (0.5, -0.004)})
    assert scene.f_in == pytest.approx(0.005)
    assert scene.points[18].tolist() == [0.5, -0.004] and np.count_nonzero(scene.points) == 2
    assert scene.fext[36:38].tolist() == [0.5, -0.004]
    # with_load keeps the points, with_loads(top) drops them
    assert scene.with_load(0.002).f_in == pytest.approx(0.006)
    assert not scene.with_loads(0.002).has_points
    arr = np.zeros((23, 2))
    arr[19] = (0.0, -0.002)
    assert scene.with_loads(0.002, arr).f_in == pytest.approx(0.004)


@pytest.mark.parametrize("top, points, word", [
    (0.001, {18: (0.0, 0.002)}, "F_i"),       # pulls up harder than the top load presses
    (0.0, {18: (0.0, -0.002)}, "0.0"),        # the top wall needs a load
    (0.01, {23: (0.0, -0.002)}, "23"),
    (0.01, {-1: (0.0, -0.002)}, "-1"),
    (0.01, np.zeros((22, 2)), "(22, 2)"),
])
def test_bad_loads_are_refused_naming_the_value(top, points, word):
    with pytest.raises(ValueError, match=word.replace("(", r"\(").replace(")", r"\)")):
        paper_scene().with_loads(top, points)


def test_a_point_on_a_vacancy_is_refused():
    scene = lattice_scene(vacancies=(11,))
    with pytest.raises(ValueError, match="11.*vacancy"):
        scene.with_loads(0.01, {11: (0.0, -0.001)})
    assert scene.with_loads(0.01, {11: (0.0, 0.0)}).f_in == 0.01
