"""robots.py: the MuJoCo metrics of eval.json, on rollouts whose answers are known by hand."""

import numpy as np

import robots


def rollout(xs, ys=None):
    """A [T + 1, obs] rollout whose position (first entries) follows xs (and ys), other entries noise."""
    position = np.array([xs] if ys is None else [xs, ys], dtype=np.float64).T
    return np.concatenate([position, np.random.default_rng(0).normal(size=(len(xs), 3))], 1)


def test_a_skill_counts_forward_backward_or_in_place_by_its_mean_final_x_and_coverage_counts_metre_cells():
    trajectories = [[rollout([0, 1.2, 2.6]), rollout([0, 0.4, 1.0])],  # final x 2.6 and 1.0: mean 1.8, forward
                    [rollout([0, -0.2, -0.7]), rollout([0, -0.3, -0.5])],  # mean -0.6: backward
                    [rollout([0, 0.3, 0.5]), rollout([0, -0.9, -0.5])]]  # mean 0.0: in place (|x| <= 0.5)
    result = robots.metrics(trajectories, [[1.0, 3.0], [2.0, 2.0], [0.0, -1.0]], planar=True)
    assert result["final_x"] == [1.8, -0.6, 0.0]
    assert (result["forward"], result["backward"], result["in_place"]) == (1, 1, 1)
    assert result["max_abs_x"] == [2.6, 0.7, 0.9]
    assert result["episodic_return"] == [2.0, 2.0, -0.5]
    assert result["x_coverage"] == len({0, 1, 2, -1})  # floor(x) over every step of every rollout
    assert "xy_coverage" not in result


def test_a_robot_moving_in_x_and_y_also_counts_its_xy_cells_and_is_drawn_y_against_x():
    trajectories = [[rollout([0.1, 1.5, 1.7], [0.2, -0.5, 2.1])], [rollout([0.0, 0.2, 0.3], [0.1, 0.3, 0.9])]]
    result = robots.metrics(trajectories, [[0.0], [0.0]], planar=False)
    assert result["xy_coverage"] == len({(0, 0), (1, -1), (1, 2)})
    assert result["x_coverage"] == 2
    ax = robots.plot_positions(trajectories, planar=False, title="t")
    assert ax.get_xlabel() == "x position" and ax.get_ylabel() == "y position" and len(ax.lines) == 2
    np.testing.assert_array_equal(ax.lines[0].get_xdata(), [0.1, 1.5, 1.7])
    assert ax.lines[0].get_color() != ax.lines[1].get_color()  # a colour per skill
