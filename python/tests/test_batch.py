"""`sweep.Batch`: (n × p) parameter rows → (n × m) metrics in one batch; bad rows are statuses."""

import numpy as np
import pytest

import sweep

from conftest import SHORT

BASE = {"operating.torque": 150}
PATHS = ["controller.slip_rpm", "operating.speed_rpm"]


def test_shapes_and_metric_names(tmp_path):
    b = sweep.Batch(BASE, scenario=SHORT, paths=PATHS, backend="cpu")
    x = np.array([[0, 1100], [20, 1250], [40, 1400], [60, 1250], [80, 1600]], dtype=float)
    y = b.evaluate(x)
    assert y.shape == (5, len(b.metric_names)) and y.dtype == np.float64
    assert b.paths == PATHS
    # The metric columns are metrics.csv's, in its order.
    frame = sweep.run(
        {"sweep": {"name": "one", "scenario": "steady", "step": 1e-4}, "axes": {"controller.slip_rpm": [10]}},
        out=tmp_path / "one", backend="cpu",
    )
    assert b.metric_names == frame.columns[frame.columns.index("status") + 1 :]
    assert np.isfinite(y).all()
    # Each row ran its own parameters: its setpoint, and a mean slip that follows it (after 0.5 s
    # of settling the controller is within 10 rpm of it).
    assert np.array_equal(y[:, b.column("slip_req_rpm")], x[:, 0])
    slip = y[:, b.column("slip_mean_rpm")]
    assert np.all(np.abs(slip - x[:, 0]) < 10.0), slip
    # A ramp has one block of metrics per window.
    ramp = sweep.Batch(BASE, scenario="ramp", paths=PATHS, backend="cpu")
    # 31 metrics and 16 order levels (4 locations × the default orders 1, 2, 4, 6) per window.
    assert len(ramp.metric_names) == 70 * 47 and ramp.metric_names[47] == "w1.revolutions"


def test_an_invalid_row_gets_nan_and_a_status_and_the_batch_survives():
    b = sweep.Batch(BASE, scenario=SHORT, paths=PATHS, backend="cpu")
    x = np.array([[20, 1250], [-5, 1250], [40, 1400], [20, np.nan]])
    y, status, reason = b.evaluate(x, return_status=True)
    assert list(status) == ["completed", "infeasible", "completed", "infeasible"]
    assert np.isnan(y[1]).all() and np.isnan(y[3]).all()
    assert np.isfinite(y[[0, 2]]).all()
    assert "controller.slip_rpm" in reason[1] and "-5" in reason[1]
    assert "operating.speed_rpm" in reason[3]
    assert reason[0] == ""
    # The good rows are what they are alone.
    assert np.array_equal(b.evaluate(x[[0, 2]]), y[[0, 2]])


def test_a_bad_path_raises_value_error_naming_it():
    with pytest.raises(ValueError, match=r"`damper\.k1_nm_per_dg`.*damper\.k1_nm_per_deg"):
        sweep.Batch(BASE, paths=["controller.slip_rpm", "damper.k1_nm_per_dg"])
    with pytest.raises(ValueError, match="engine.wot_speed_rpm"):
        sweep.Batch(BASE, paths=["engine.wot_speed_rpm"])
    b = sweep.Batch(BASE, scenario=SHORT, paths=PATHS, backend="cpu")
    with pytest.raises(ValueError, match=r"\(n × 2\)"):
        b.evaluate(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="no metric"):
        b.column("fuel")


def test_a_batch_of_1000_rows_equals_1000_point_calls():
    rng = np.random.default_rng(2011)
    n = 1000
    x = np.column_stack(
        [rng.uniform(0, 80, n), rng.uniform(1000, 1600, n), rng.uniform(60, 200, n)]
    )
    paths = PATHS + ["operating.torque"]
    b = sweep.Batch({}, scenario=SHORT, paths=paths, backend="cpu")
    y, status, _ = b.evaluate(x, return_status=True)
    names = b.metric_names
    counts = {s: int((status == s).sum()) for s in set(status)}
    # Full load is 160–215 N m over these speeds: most rows complete, some have no equilibrium.
    assert counts.get("completed", 0) > 700 and counts.get("infeasible", 0) > 0, counts
    for k in range(n):
        p = sweep.point(dict(zip(paths, x[k])), scenario=SHORT, backend="cpu")
        assert p["status"]["status"] == status[k], k
        if status[k] == "completed":
            # `point` gives the order levels as one list, `Batch` as the columns that follow.
            w = p["windows"][0]
            scalars = names.index("level_engine_o1_db")  # the metrics before the order levels
            assert [w[m] for m in names[:scalars]] + w["order_levels_db"] == list(y[k]), k
        else:
            assert np.isnan(y[k]).all(), k
