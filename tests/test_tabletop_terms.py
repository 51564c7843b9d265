"""Hand-computed numbers for the tabletop schedule, reward terms, terminations and episode
results (pure functions; no simulation)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from pdc.envs import schedule as sch
from pdc.envs import tabletop_terms as tt
from pdc.envs.tabletop_episodes import EpisodeTracker, hand_group

J = 16


def _ctx(n=2, **over):
    """A context of ``n`` envs: both hands at their pre-grasps, object at the target."""
    ctx = {"before": np.ones(n, bool), "carry": np.zeros(n, bool), "after": np.zeros(n, bool),
           "hand_used": np.array([[False, True]] * n),
           "hand_pos": np.zeros((n, 2, J, 3)), "pre_pos": np.zeros((n, 2, J, 3)),
           "hand_quat": np.tile([1.0, 0, 0, 0], (n, 2, J, 1)),
           "pre_quat": np.tile([1.0, 0, 0, 0], (n, 2, J, 1)),
           "hand_vel": np.zeros((n, 2, J, 3)),
           "hand_dist": np.zeros((n, 2)), "hand_dist_prev": np.zeros((n, 2)),
           "obj_pos": np.zeros((n, 3)), "obj_rise": np.zeros(n), "obj_shift": np.zeros((n, 3)), "target_pos": np.zeros((n, 3)),
           "touch": np.zeros((n, 2), bool), "eye": np.zeros((n, 3)),
           "gaze": np.tile([1.0, 0, 0], (n, 1)), "head_z": np.full(n, 1.5),
           "touched": np.zeros(n, bool), "picked": np.ones(n, bool),
           "since_start": np.full(n, -10),
           "since_end": np.full(n, -70), "far_steps": np.zeros(n, np.int64)}
    ctx.update(over)
    return ctx


def test_schedule_phases_and_commands():
    step = np.array([0, 59, 60, 119, 120])
    before, carry, after = sch.phase_masks(step, np.full(5, 60), np.full(5, 120))
    assert before.tolist() == [True, True, False, False, False]
    assert carry.tolist() == [False, False, True, True, False]
    assert after.tolist() == [False, False, False, False, True]
    used = np.array([[True, False]] * 5)
    cmd = sch.hand_commands(step, np.full(5, 60), np.full(5, 120), used)
    assert cmd[:, 0].tolist() == [sch.READY, sch.READY, sch.GRASP, sch.GRASP, sch.IDLE]
    assert (cmd[:, 1] == sch.IDLE).all()
    assert sch.one_hot_commands(cmd[:1]).tolist() == [[0, 1, 0, 1, 0, 0]]


def test_future_contacts():
    fut = sch.future_contacts(np.array([57]), np.array([60]), np.array([62]),
                              np.array([[False, True]]), np.array([1, 2, 3, 4, 5, 6]))
    # steps 58..63: holding at 60 and 61 only, right hand only
    assert fut[0, :, 1].tolist() == [0, 0, 1, 1, 0, 0]
    assert (fut[0, :, 0] == 0).all()


def test_object_positions_fill_the_strip_uniformly():
    """10,000 draws in a region x [0.4, 1.0], y [-0.5, 0.5], strip depth 0.15, |y| <= 0.25:
    inside the strip, none piled on its edge, mean at its centre."""
    from pdc.envs.tabletop import object_xy
    xy = object_xy(np.random.default_rng(0), 10000, np.array([0.4, -0.5]), np.array([1.0, 0.5]),
                   0.15, 0.25)
    assert (xy[:, 0] >= 0.4).all() and (xy[:, 0] <= 0.55).all()
    assert (np.abs(xy[:, 1]) <= 0.25).all()
    assert (np.abs(xy[:, 1]) > 0.2499).sum() < 10  # uniform: ~2 of 10,000 this close
    assert xy.mean(axis=0) == pytest.approx([0.475, 0.0], abs=0.01)


def test_approach_progress_only_when_far_and_before_start():
    ctx = _ctx(hand_dist=np.array([[0.0, 0.5], [0.0, 0.1]]),
               hand_dist_prev=np.array([[0.0, 0.52], [0.0, 0.15]]))
    # env 0: right hand 0.5 m away, came 2 cm closer; env 1: within 0.2 m -> no approach term
    assert tt.approach(ctx, radius=0.2) == pytest.approx([0.02, 0.0])
    ctx["before"][:] = False
    assert tt.approach(ctx) == pytest.approx([0.0, 0.0])


def test_pregrasp_exact_value():
    hand = np.zeros((1, 2, J, 3))
    hand[0, 1, :, 0] = 0.1  # every right-hand joint 10 cm off: e_p = 0.01 m^2
    angle = 0.1  # every joint turned 0.1 rad about z: e_r = 0.01 rad^2
    q = np.tile([np.cos(angle / 2), 0, 0, np.sin(angle / 2)], (1, 2, J, 1))
    ctx = _ctx(1, hand_pos=hand, hand_quat=q, hand_dist=np.array([[0.0, 0.1]]))
    want = 0.5 * np.exp(-100 * 0.01) + 0.3 * np.exp(-100 * 0.01)
    assert tt.pregrasp(ctx) == pytest.approx([want])
    ctx["hand_dist"] = np.array([[0.0, 0.3]])  # farther than the radius: no pre-grasp term
    assert tt.pregrasp(ctx) == pytest.approx([0.0])


def test_pregrasp_averages_used_hands():
    hand = np.zeros((1, 2, J, 3))
    hand[0, 0, :, 0] = 0.1
    ctx = _ctx(1, hand_pos=hand, hand_used=np.array([[True, True]]),
               hand_dist=np.array([[0.1, 0.0]]))
    left = 0.5 * np.exp(-1.0) + 0.3
    assert tt.pregrasp(ctx) == pytest.approx([(left + 0.8) / 2])


def test_hold_pays_a_stopped_hand_at_its_pregrasp_not_one_sweeping_through():
    hand = np.zeros((2, 2, J, 3))
    hand[:, 1, :, 0] = 0.1  # both envs' right hands 10 cm off: e_p = 0.01 m^2
    vel = np.zeros((2, 2, J, 3))
    vel[1, 1, :, 1] = 0.5  # env 1's right hand moves at 0.5 m/s: e_v = 0.25 m^2/s^2
    ctx = _ctx(2, hand_pos=hand, hand_vel=vel, hand_dist=np.array([[0.0, 0.1]] * 2))
    still = np.exp(-100 * 0.01)
    assert tt.hold(ctx) == pytest.approx([still, still * np.exp(-10 * 0.25)])
    # pregrasp cannot tell the two apart
    assert tt.pregrasp(ctx)[0] == pytest.approx(tt.pregrasp(ctx)[1])
    vel[:, 0] = 9.0  # the unused hand's speed does not count
    assert tt.hold(ctx)[0] == pytest.approx(still)
    ctx["hand_dist"] = np.array([[0.0, 0.3]] * 2)  # beyond the radius
    assert tt.hold(ctx) == pytest.approx([0.0, 0.0])
    ctx["hand_dist"] = np.array([[0.0, 0.1]] * 2)
    ctx["before"][:] = False  # after contact start
    assert tt.hold(ctx) == pytest.approx([0.0, 0.0])


def test_wrist_pays_the_wrist_at_its_pregrasp_position_and_orientation():
    """The wrist alone: fingers pointing at the pre-grasp do not pay it, the wrist's own offset
    and rotation do (a soft rotation kernel, paying at 1 rad where pregrasp's pays nothing)."""
    hand = np.zeros((2, 2, J, 3))
    hand[:, 1, 0, 1] = 0.1  # both envs' right wrists 10 cm off sideways
    quat = np.tile([1.0, 0, 0, 0], (2, 2, J, 1))
    quat[1, 1, 0] = [np.cos(0.5), 0.0, 0.0, np.sin(0.5)]  # env 1's right wrist turned 1 rad
    ctx = _ctx(2, hand_pos=hand, hand_quat=quat, hand_dist=np.array([[0.0, 0.1]] * 2))
    pos = 0.5 * np.exp(-100 * 0.01)
    assert tt.wrist(ctx) == pytest.approx([pos + 0.5, pos + 0.5 * np.exp(-2.0)])
    # the fingers' offset does not count, the unused hand's wrist neither
    ctx["hand_pos"][:, 1, 1:, 0] = 0.3
    ctx["hand_pos"][:, 0, 0, 2] = 0.4
    assert tt.wrist(ctx) == pytest.approx([pos + 0.5, pos + 0.5 * np.exp(-2.0)])
    # pregrasp pays env 1's fingers' offset and its turned wrist (1 rad on 1 of 16 joints)
    e_pos = np.mean(np.sum(np.square(ctx["hand_pos"][1, 1]), axis=-1))
    assert tt.pregrasp(ctx, radius=0.5, k_pos=20.0)[1] == pytest.approx(
        0.5 * np.exp(-20 * e_pos) + 0.3 * np.exp(-100 / J))
    ctx["hand_dist"] = np.array([[0.0, 0.6]] * 2)  # beyond the radius
    assert tt.wrist(ctx) == pytest.approx([0.0, 0.0])
    ctx["hand_dist"] = np.array([[0.0, 0.1]] * 2)
    ctx["before"][:] = False  # after contact start
    assert tt.wrist(ctx) == pytest.approx([0.0, 0.0])


def test_arrive_pays_once_at_contact_start_by_the_used_hands_distance():
    """Only the contact-start step pays, by the used hands' mean distance there; the unused
    hand's distance does not count."""
    dist = np.array([[0.5, 0.1], [0.0, 0.05], [0.0, 0.0]])  # left unused in every env
    ctx = _ctx(3, hand_dist=dist, since_start=np.array([0, 0, -1]))
    assert tt.arrive(ctx) == pytest.approx([np.exp(-1.0), np.exp(-0.25), 0.0])
    assert tt.arrive(ctx, k_pos=400.0)[:2] == pytest.approx([np.exp(-4.0), np.exp(-1.0)])
    ctx["hand_used"] = np.array([[True, True]] * 3)
    assert tt.arrive(ctx)[0] == pytest.approx(np.exp(-100 * 0.3 ** 2))
    ctx["since_start"] = np.array([1, 5, -10])  # after (or long before) contact start
    assert (tt.arrive(ctx) == 0).all()


def test_undisturbed_pays_the_object_left_where_it_was_put_before_contact_start():
    shift = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.06, -0.08]])
    ctx = _ctx(3, obj_shift=shift)
    assert tt.undisturbed(ctx) == pytest.approx([1.0, np.exp(-1.0), np.exp(-1.0)])
    assert tt.undisturbed(ctx, k_pos=25.0)[1] == pytest.approx(np.exp(-0.25))
    ctx["before"][:] = False  # from contact start on the object is meant to move
    assert (tt.undisturbed(ctx) == 0).all()


def test_grasp_pays_the_correct_hand_holding_and_lifting_while_carrying():
    ctx = _ctx(4, carry=np.ones(4, bool), before=np.zeros(4, bool),
               touch=np.array([[False, True], [False, True], [True, False], [False, True]]),
               obj_rise=np.array([0.0, 0.025, 0.3, 0.1]))
    # held on the table, half-way up, the wrong hand, lifted past lift_height
    assert tt.grasp(ctx) == pytest.approx([0.5, 0.75, 0.0, 1.0])
    ctx["hand_used"][3] = True  # both hands asked for, one holding: nothing
    assert tt.grasp(ctx)[3] == 0.0
    ctx["carry"][:] = False  # before or after the carry: nothing
    assert tt.grasp(ctx) == pytest.approx([0.0] * 4)


def test_one_term_function_serves_two_entries_with_its_own_params():
    """A reward entry may name the function it uses (``term``): a coarse and a fine kernel of
    the pre-grasp distance, each logged under its own name; an unknown ``term`` is refused by
    name."""
    from pdc.envs.terms import TermConfig, combine
    hand = np.zeros((1, 2, J, 3))
    hand[0, 1, :, 0] = 0.1
    ctx = _ctx(1, hand_pos=hand, hand_dist=np.array([[0.0, 0.1]]))
    config = {"pregrasp": TermConfig(1.0, {"radius": 0.5, "k_pos": 20.0}),
              "pregrasp_fine": TermConfig(2.0, {"radius": 0.2, "k_pos": 200.0, "w_rot": 0.0},
                                          term="pregrasp")}
    total, parts = combine(tt.REWARD_TERMS, config, ctx)
    coarse = 0.5 * np.exp(-20 * 0.01) + 0.3
    fine = 2.0 * 0.5 * np.exp(-200 * 0.01)
    assert parts["pregrasp"] == pytest.approx([coarse])
    assert parts["pregrasp_fine"] == pytest.approx([fine])
    assert total == pytest.approx([coarse + fine])
    with pytest.raises(ValueError, match=r"pregrasp_fine \(term: pregrasp_typo\)"):
        combine(tt.REWARD_TERMS, {"pregrasp_fine": TermConfig(term="pregrasp_typo")}, ctx)


def test_object_needs_the_correct_hand():
    ctx = _ctx(2, carry=np.ones(2, bool), before=np.zeros(2, bool),
               obj_pos=np.array([[0.0, 0, 0], [0.0, 0, 0]]),
               target_pos=np.array([[0.2, 0, 0], [0.2, 0, 0]]),
               touch=np.array([[False, True], [True, False]]))  # right used: env 1 wrong hand
    assert tt.object_(ctx, k=5.0) == pytest.approx([np.exp(-1.0), 0.0])
    ctx["carry"][:] = False
    assert tt.object_(ctx) == pytest.approx([0.0, 0.0])


def test_release_and_look_at():
    ctx = _ctx(2, after=np.ones(2, bool), before=np.zeros(2, bool),
               touch=np.array([[False, False], [True, False]]))
    assert tt.release(ctx) == pytest.approx([1.0, 0.0])
    # only after a pick-up: an object touched and never lifted pays nothing for letting go
    ctx["picked"] = np.array([False, False])
    assert tt.release(ctx) == pytest.approx([0.0, 0.0])
    # look-at: gaze +x; target straight ahead -> 1; at 90 degrees -> 0; behind -> 1 - sqrt(2)
    ctx = _ctx(3, obj_pos=np.array([[2.0, 0, 0], [0, 3.0, 0], [-1.0, 0, 0]]))
    assert tt.look_at(ctx) == pytest.approx([1.0, 0.0, 1 - np.sqrt(2)])
    # after contact start it looks at the marker, not the object
    ctx = _ctx(1, before=np.zeros(1, bool), obj_pos=np.array([[0, 1.0, 0]]),
               target_pos=np.array([[1.0, 0, 0]]))
    assert tt.look_at(ctx) == pytest.approx([1.0])


def test_terminations():
    ctx = _ctx(3, since_start=np.array([14, 15, 15]), touched=np.array([False, False, True]))
    assert tt.no_contact(ctx, grace_steps=15).tolist() == [False, True, False]
    ctx = _ctx(2, since_end=np.array([15, 15]), touch=np.array([[True, False], [False, False]]))
    assert tt.late_contact(ctx, grace_steps=15).tolist() == [True, False]
    ctx = _ctx(2, far_steps=np.array([60, 61]), head_z=np.array([0.5, 1.0]))
    assert tt.far_from_marker(ctx, max_steps=60).tolist() == [False, True]
    assert tt.fallen(ctx, min_head_height=0.6).tolist() == [True, False]
    with pytest.raises(ValueError, match="unknown termination"):
        tt.terminations({"nope": {}}, ctx)


def test_episode_success_and_epos():
    tr = EpisodeTracker(2)
    tr.start(np.arange(2), np.array([0.8, 0.8]))
    used = np.array([[False, True], [True, True]])
    # env 0: picked (right hand, lifted 10 cm) 0.1 m from the marker, later released
    carry = _ctx(2, before=np.zeros(2, bool), carry=np.ones(2, bool), hand_used=used,
                 obj_pos=np.array([[0, 0, 0.9], [0, 0, 0.8]]),
                 target_pos=np.array([[0.1, 0, 0.9], [0, 0, 1.2]]),
                 touch=np.array([[False, True], [True, True]]))
    tr.update(carry, np.array([60, 60]), 60, 0.05, 0.25)
    tr.update(carry, np.array([61, 61]), 60, 0.05, 0.25)
    end = _ctx(2, before=np.zeros(2, bool), after=np.ones(2, bool), hand_used=used,
               touch=np.zeros((2, 2), bool))
    tr.update(end, np.array([150, 150]), 60, 0.05, 0.25)
    out = tr.finish(np.arange(2), np.array([True, True]), used)
    assert out["success"].tolist() == [1.0, 0.0]  # env 1 never lifted it
    assert out["epos_mm"][0] == pytest.approx(100.0)
    assert torch.isnan(out["epos_mm"][1])
    assert out["success_right"][0] == 1.0 and torch.isnan(out["success_left"]).all()
    assert hand_group(used).tolist() == ["right", "both"]


def _record(hands: str, distance: float, closest: float | None = None) -> dict:
    """One evaluation episode's record (``EpisodeTracker.records``): nothing picked up."""
    return {"success": 0.0, "picked": 0.0, "epos_mm": float("nan"), "hands": hands,
            "pregrasp_distance_m": distance,
            "min_pregrasp_distance_m": distance if closest is None else closest, "object": "cube"}


def test_metrics_json_is_strict(tmp_path):
    """An undefined metric (E_pos with no pick-up, a hand group with no episode) is written as
    null, not NaN, so DVC and strict JSON readers accept the file."""
    import json

    from pdc.eval.tabletop import summarize
    from pdc.io import write_json
    summary = summarize([_record("right", 0.4, 0.3)])
    assert summary["success_right"] == 0.0 and np.isnan(summary["success_left"])
    write_json(tmp_path / "m.json", summary)
    text = (tmp_path / "m.json").read_text()
    assert "NaN" not in text
    back = json.loads(text)
    assert back["epos_mm"] is None and back["per_object"]["cube"]["episodes"] == 1


def test_the_summary_splits_the_distance_by_commanded_hand():
    """``pregrasp_distance_<hand>_m``: the mean distance at contact start of the episodes of each
    hand group, so a policy that learned to bring one hand only shows it (the mini oracle
    through the mini prior: left 0.30 m, right 0.54; docs/tabletop.md)."""
    from pdc.eval.tabletop import summarize
    summary = summarize([_record("left", 0.2), _record("left", 0.4), _record("right", 0.5)])
    assert summary["pregrasp_distance_left_m"] == pytest.approx(0.3)
    assert summary["pregrasp_distance_right_m"] == pytest.approx(0.5)
    assert np.isnan(summary["pregrasp_distance_both_m"])
    assert summary["pregrasp_distance_m"] == pytest.approx(1.1 / 3)
