"""Event sequences replayed against the pure label state model."""
from __future__ import annotations

import numpy as np
import pytest

from annotator import state as S


def _st():
    return S.initial_state((400, 300), (200, 100))


def click(side, x, y):
    return {"type": "click", "side": side, "x": x, "y": y}


def test_alternating_clicks_make_points_in_either_order():
    st = S.replay(_st(), [click("A", 10.5, 20.25), click("B", 5.0, 6.0), click("B", 7.0, 8.0), click("A", 1.0, 2.0)])
    np.testing.assert_array_equal(st.array(), [[10.5, 20.25, 5.0, 6.0], [1.0, 2.0, 7.0, 8.0]])
    assert st.ids().tolist() == [0, 1] and st.pending is None


def test_same_side_click_replaces_pending_and_cancel_drops_it():
    st = S.replay(_st(), [click("A", 1, 1), click("A", 2, 2)])
    assert st.pending == ("A", 2.0, 2.0) and not st.points
    st = S.apply(st, {"type": "cancel"})
    assert st.pending is None and not st.undo_stack
    st = S.replay(st, [click("A", 3, 3), {"type": "undo"}])  # undo with a pending point only cancels it
    assert st.pending is None and not st.points


def test_clicks_are_clamped_into_the_image():
    st = S.replay(_st(), [click("A", -5, 500), click("B", 1000, -1)])
    np.testing.assert_array_equal(st.array(), [[0, 300, 200, 0]])


def test_undo_redo_move_nudge_delete():
    st = S.replay(_st(), [click("A", 10, 10), click("B", 20, 20), click("A", 30, 30), click("B", 40, 40)])
    st = S.apply(st, {"type": "move", "point_id": 0, "side": "B", "x": 21.5, "y": 22.5})
    st = S.apply(st, {"type": "nudge", "point_id": 1, "side": "A", "dx": 0.25, "dy": -0.5})
    st = S.apply(st, {"type": "delete", "point_id": 0})
    np.testing.assert_array_equal(st.array(), [[30.25, 29.5, 40, 40]])
    st = S.apply(st, {"type": "undo"})
    np.testing.assert_array_equal(st.array(), [[10, 10, 21.5, 22.5], [30.25, 29.5, 40, 40]])
    st = S.replay(st, [{"type": "undo"}, {"type": "undo"}])
    np.testing.assert_array_equal(st.array(), [[10, 10, 20, 20], [30, 30, 40, 40]])
    st = S.replay(st, [{"type": "redo"}] * 5)  # extra redos do nothing
    np.testing.assert_array_equal(st.array(), [[30.25, 29.5, 40, 40]])
    # a new change clears the redo stack
    st = S.replay(st, [{"type": "undo"}, click("A", 1, 1), click("B", 1, 1), {"type": "redo"}])
    assert st.ids().tolist() == [0, 1, 2] and not st.redo_stack
    # ids are never reused after undo
    st = S.replay(st, [{"type": "delete", "point_id": 2}, click("A", 5, 5), click("B", 5, 5)])
    assert st.ids().tolist() == [0, 1, 3]


def test_stale_events_leave_state_alone_and_bad_events_raise():
    st = S.replay(_st(), [click("A", 1, 1), click("B", 1, 1)])
    for ev in ({"type": "delete", "point_id": 9}, {"type": "move", "point_id": 9, "side": "A", "x": 1, "y": 1},
               {"type": "select", "point_id": 9, "side": "A"}, {"type": "redo"}):
        assert S.apply(st, ev).points == st.points
    for ev in ({"type": "explode"}, {"type": "click", "side": "C", "x": 1, "y": 1},
               {"type": "click", "side": "A", "x": float("nan"), "y": 1}, {"type": "delete", "point_id": "0"},
               {"type": "set_status", "status": "finished"}):
        with pytest.raises(S.EventError):
            S.apply(st, ev)


def test_delete_clears_selection_and_status_is_undoable():
    st = S.replay(_st(), [click("A", 1, 1), click("B", 1, 1), {"type": "select", "point_id": 0, "side": "A"}])
    assert st.selected == (0, "A")
    st = S.apply(st, {"type": "delete", "point_id": 0})
    assert st.selected is None
    st = S.replay(st, [{"type": "set_status", "status": "done"}])
    assert st.status == "done"
    assert S.apply(st, {"type": "undo"}).status == "in_progress"


def test_start_with_points_sets_baseline_and_replay_is_deterministic():
    base = {"type": "start", "size_A": [400, 300], "size_B": [200, 100],
            "points": [{"id": 4, "xA": 1.0, "yA": 2.0, "xB": 3.0, "yB": 4.0}], "status": "done"}
    evs = [base, click("A", 5, 5), click("B", 6, 6), {"type": "start", "size_A": [400, 300], "size_B": [200, 100]},
           {"type": "undo"}]
    a, b = S.replay(_st(), evs), S.replay(_st(), evs)
    assert a == b and a.ids().tolist() == [4] and a.status == "done"
    # a plain start keeps the undo history of earlier sessions
    assert S.apply(a, {"type": "redo"}).ids().tolist() == [4, 5]


def test_undo_history_is_bounded():
    st = _st()
    for k in range(S.MAX_UNDO + 10):
        st = S.replay(st, [click("A", 1, 1), click("B", 1, 1)])
    assert len(st.undo_stack) == S.MAX_UNDO


def test_nearest_point():
    st = S.replay(_st(), [click("A", 10, 10), click("B", 50, 50), click("A", 12, 10), click("B", 90, 90)])
    assert S.nearest_point(st, "A", 11.9, 10, 5) == 1
    assert S.nearest_point(st, "B", 70, 70, 5) is None
