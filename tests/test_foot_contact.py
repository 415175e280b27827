"""Foot contact clean-up on a synthetic walk: planted feet stop sliding, nothing else moves."""

import numpy as np
import pytest

from core.retarget import foot_contact as fc
from core.retarget import maths as rt
from core.errors import VidmocapError
from core.body import JOINT_INDEX as J
from core.sample import walk_motion

FPS = 30.0
ANKLES = [J["ankle_l"], J["ankle_r"]]


def _planted_walk(rng=None, *, slide_m=0.0, noise_m=0.0):
    """A walk whose stance feet are truly planted, then made to slide: (joints, stance).

    core.sample's walk keeps the stance ankle on the floor but lets it slide; here each
    stance (the frames its ankle is within 1 mm of the floor) is held at its mid-stance point
    by two-bone IK (the knees follow, the hips do not move), then the ankle is pushed along the
    walking line by a ramp of ``slide_m`` over the stance plus seeded noise, the knee
    again following by IK. stance: (F, 2) bool, the planted frames. The slide goes backwards
    (+Y), as a foot slides under a body whose legs are too short or too long for its stride.
    """
    joints = walk_motion(120, fps=FPS, height_m=1.75, speed_mps=1.2)
    floor = joints[:, ANKLES, 2].min()
    on_floor = joints[:, ANKLES, 2] < floor + 1e-3
    # stances: runs of 6+ frames on the floor, less their first and last frame (the generator's
    # foot also touches down for a frame or two at full swing speed)
    stance = np.zeros_like(on_floor)
    for side in range(2):
        for first, last in fc.contact_runs(on_floor[:, side]):
            if last - first + 1 >= 6:
                stance[first + 1:last, side] = True
    out = joints.copy()
    for side, (hip, knee, ankle) in enumerate((("hip_l", "knee_l", "ankle_l"),
                                                ("hip_r", "knee_r", "ankle_r"))):
        target = joints[:, J[ankle]].copy()
        for first, last in fc.contact_runs(stance[:, side]):
            planted = joints[(first + last) // 2, J[ankle]]
            ramp = np.linspace(-0.5, 0.5, last - first + 1)[:, None] * [0.0, slide_m, 0.0]
            target[first:last + 1] = planted + ramp
        if rng is not None:
            target[:, :2] += rng.normal(scale=noise_m, size=(len(target), 2))
        out[:, J[knee]], out[:, J[ankle]] = fc.two_bone_ik(
            joints[:, J[hip]], joints[:, J[knee]], joints[:, J[ankle]], target)
    return out, stance


def _walk(rng=None, noise_m=0.0):
    joints, _stance = _planted_walk(rng, slide_m=0.03, noise_m=noise_m)
    return joints


def test_walk_drift_drops_below_1mm():
    """Stance feet that slide 2-3 cm each step: after clean-up each planted ankle stays within
    1 mm of where it landed (the bound; 0.0 measured), over the true stance frames; 7+ stances."""
    joints, stance = _planted_walk(slide_m=0.03)
    result = fc.clean_foot_contact(joints, FPS)
    before = fc.contact_drift(joints[:, ANKLES], stance)
    after = fc.contact_drift(result.ankles, stance)
    print("drift before (mm):", np.round(1000 * before, 1), "after:", np.round(1000 * after, 2))
    assert len(before) >= 7
    assert before.min() > 0.015
    assert after.max() < 0.001, after
    assert fc.sliding_speed(result.ankles, stance, FPS) < 0.02
    # most of every stance is found, and no swing frame is taken for a contact
    assert (result.contact & stance).sum() > 0.8 * stance.sum()
    assert not (result.contact & ~stance).any()


def test_only_knees_and_ankles_move_and_lengths_hold():
    joints = _walk()
    result = fc.clean_foot_contact(joints, FPS)
    moved = np.abs(result.joints - joints).max(axis=(0, 2)) > 0
    assert set(np.flatnonzero(moved)) <= {J["knee_l"], J["knee_r"], J["ankle_l"], J["ankle_r"]}
    for hip, knee, ankle in (("hip_l", "knee_l", "ankle_l"), ("hip_r", "knee_r", "ankle_r")):
        for a, b in ((hip, knee), (knee, ankle)):
            before = np.linalg.norm(joints[:, J[a]] - joints[:, J[b]], axis=1)
            after = np.linalg.norm(result.joints[:, J[a]] - result.joints[:, J[b]], axis=1)
            assert np.allclose(before, after, atol=1e-9)
    assert result.ankles[:, :, 2].min() >= result.floor_z - 1e-9


def test_noisy_walk_still_pinned(rng):
    """3 mm of ankle noise (seeded) on top of the slide: contacts still found, planted drift
    below 5 mm."""
    joints, stance = _planted_walk(rng, slide_m=0.03, noise_m=0.003)
    result = fc.clean_foot_contact(joints, FPS)
    assert len(fc.contact_runs(result.contact[:, 0])) >= 3
    assert (result.contact & stance).sum() > 0.7 * stance.sum()
    assert fc.contact_drift(result.ankles, stance).max() < 0.005


def test_floor_penetration_removed():
    joints = _walk()
    joints[40:50, J["ankle_l"], 2] -= 0.03           # the foot sinks 3 cm into the floor
    result = fc.clean_foot_contact(joints, FPS, floor_z=0.068)
    assert result.ankles[:, :, 2].min() >= 0.068 - 1e-9


def test_retarget_with_and_without_foot_contact():
    """The switch: with a leg cleaner the retargeted rig's planted feet hold still too."""
    from test_retarget import mixamo_like_rig
    from core.retarget.bone_mapping import auto_map
    rig = mixamo_like_rig(np.random.default_rng(3), scale=1.1, arm_drop_deg=40.0)
    mapping = auto_map(rig.names)
    joints = _walk()
    rest = rt.rest_joints(1.75)
    plain = rt.retarget(joints, rest, rig, mapping)
    clean = rt.retarget(joints, rest, rig, mapping, legs_cleaner=fc.leg_cleaner(FPS))
    feet = lambda r: rt.effector_positions(rig, mapping, r.pose)[:, 2:]  # noqa: E731
    hips_before, _ = rt.heads_tails_world(rig, plain.pose)
    hips_after, _ = rt.heads_tails_world(rig, clean.pose)
    root = plain.root
    assert np.allclose(hips_before[:, root], hips_after[:, root])
    wrists = lambda r: rt.effector_positions(rig, mapping, r.pose)[:, :2]  # noqa: E731
    assert np.allclose(wrists(plain), wrists(clean), atol=1e-9)
    detected = fc.clean_foot_contact(joints, FPS).contact
    assert fc.contact_drift(feet(plain), detected).mean() > 0.015
    assert fc.contact_drift(feet(clean), detected).max() < 0.01


def test_bad_input():
    with pytest.raises(VidmocapError, match="frames, 16, 3"):
        fc.clean_foot_contact(np.zeros((5, 15, 3)), FPS)
    joints = _walk()
    joints[3, J["ankle_l"], 0] = np.nan
    with pytest.raises(VidmocapError, match="NaN"):
        fc.clean_foot_contact(joints, FPS)


def _solve_like_walk(rng, *, noise_m=0.03, drift_m=0.10):
    """The planted walk with the ankles as our own solves give them: seeded noise of
    ``noise_m`` per axis on every frame and a slow drift of ``drift_m`` (one sine period over
    the clip, in x, y and z). Returns (joints, clean ankles (F, 2, 3), stance (F, 2))."""
    joints, stance = _planted_walk()
    clean = joints[:, ANKLES].copy()
    phase = np.linspace(0.0, 2.0 * np.pi, len(joints))[:, None]
    drift = drift_m * np.sin(phase + np.array([0.0, 1.0, 2.0]))            # (F, 3)
    noisy = joints.copy()
    noisy[:, ANKLES] += drift[:, None] + rng.normal(scale=noise_m, size=clean.shape)
    return noisy, clean, stance


def test_solve_like_noise_stances_found_and_pinned(rng):
    """3 cm per axis and frame on the ankles and a 10 cm drift, as core.skeleton.solve.solve
    gives on the walk clip, where the absolute thresholds find almost no stance: the relative
    test (the planted foot is the slower by far) finds >= 85 % of the stance frames (91-97 %
    measured over seeds 0-7), >= 80 % of its contact frames have the clean ankle within 1 cm
    of the floor (87-90 %), and during the true stances the drift drops from > 8 cm to
    < 4 cm per contact on average (94-115 mm -> 8-27 mm)."""
    joints, clean, stance = _solve_like_walk(rng)
    result = fc.clean_foot_contact(joints, FPS)
    on_floor = clean[:, :, 2] < clean[:, :, 2].min() + 0.01
    recall = (result.contact & stance).sum() / stance.sum()
    precision = (result.contact & on_floor).sum() / max(result.contact.sum(), 1)
    before = fc.contact_drift(joints[:, ANKLES], stance)
    after = fc.contact_drift(result.ankles, stance)
    print(f"recall {recall:.2f} precision {precision:.2f} drift before (mm) "
          f"{1000 * before.mean():.0f} after {1000 * after.mean():.0f}")
    assert recall >= 0.85
    assert precision >= 0.8
    assert before.mean() > 0.08
    assert after.mean() < 0.04
    moved = np.abs(result.joints - joints).max(axis=(0, 2)) > 0
    assert set(np.flatnonzero(moved)) <= {J["knee_l"], J["knee_r"], J["ankle_l"], J["ankle_r"]}
