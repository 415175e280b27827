"""Bone lengths from the clip (core.skeleton.bone_lengths): the legs' jitter cap, the key triangle's
shape against a sliding chest track, the legs' left/right agreement."""

import numpy as np
from scipy.ndimage import gaussian_filter1d

from core.skeleton.bone_lengths import (LEG_AGREEMENT_LOG, agreeing_legs, clip_bone_lengths,
                               key_triangle_shape, length_jitter_px, table_lengths,
                               track_noise_px)
from core.skeleton.reconstruct import SolveOptions
from core.body import JOINT_INDEX
from core.sample import look_at_camera, project, run_motion, walk_motion, world_to_camera

LEGS = [JOINT_INDEX[name] for name in ("knee_l", "knee_r", "ankle_l", "ankle_r")]


def _sideways_run():
    """A seeded run seen from the side 9 m away, 1 px of seeded noise: (xy (F, 16, 2) px,
    true camera-space joints (F, 16, 3) m, focal px, principal point px)."""
    world = run_motion(90, fps=30.0, height_m=1.7, seed=11, heading_deg=90.0, speed_mps=3.0)
    centre = world[:, 3].mean(axis=0)
    camera = look_at_camera((centre[0], centre[1] - 9.0, 1.4), (centre[0], centre[1], 0.9),
                            focal_px=900.0, image_size=(960, 540))
    xy = project(world, camera) + np.random.default_rng(5).normal(0.0, 1.0, (90, 16, 2))
    return xy, world_to_camera(world, camera), 900.0, (479.5, 269.5)


def _leg_over_spine(lengths):
    return (lengths["thigh_l"] + lengths["shin_l"]) / lengths["spine"]


def test_the_legs_jitter_cap_keeps_a_runners_legs_long():
    """The swing of a runner's legs reads as 2.5-5 px of jitter on 1 px tracks; capped at the
    clip's median joint jitter, the legs' length against the spine comes within 5 % of the
    truth (3 % short; uncapped, 7 %)."""
    xy, truth, focal, centre = _sideways_run()
    raw, capped = track_noise_px(xy), length_jitter_px(xy)
    assert raw[LEGS].max() > 2.5 * np.median(raw)
    assert np.allclose(capped[LEGS], np.minimum(raw[LEGS], np.median(raw)))
    others = [j for j in range(16) if j not in LEGS]
    assert np.array_equal(capped[others], raw[others])
    assert np.array_equal(length_jitter_px(xy, leg_cap=False), raw)

    def length(a, b):
        return np.median(np.linalg.norm(truth[:, JOINT_INDEX[a]] - truth[:, JOINT_INDEX[b]],
                                        axis=1))
    true_ratio = (length("hip_l", "knee_l") + length("knee_l", "ankle_l")) / length("pelvis",
                                                                                    "chest")
    # the bounds on the lightly smoothed tracks, as core.skeleton.solve.solve measures them
    smooth = gaussian_filter1d(xy, SolveOptions().track_sigma_s * 30.0, axis=0, mode="nearest")
    ratios = []
    for noise in (raw, capped):
        lengths = clip_bone_lengths(smooth, np.ones((90, 16)), focal, centre, table_lengths(1.7),
                                    1.7, options=SolveOptions(), noise_px=noise)
        ratios.append(_leg_over_spine(lengths) / true_ratio)
    assert ratios[0] < 0.95
    assert 0.95 < ratios[1] < 1.05


def test_a_chest_track_sliding_up_does_not_widen_the_key_triangle():
    """A 90-frame walk facing the camera (0.5 px noise) whose chest track slides 60 % of the way
    up to the neck over frames 61-90: those frames' rise over spine leaves the clip's share,
    so they do not measure the width. Measured: clavicle 0.252 / 0.250 m and shoulder width
    0.367 / 0.367 m clean / slid; before the share test the slid track gave 0.386 / 0.693 m."""
    world = walk_motion(90, fps=30.0, height_m=1.75, speed_mps=1.0, heading_deg=0.0, seed=3)
    camera = look_at_camera((0.0, -6.0, 1.3), (0.0, 0.0, 0.9), focal_px=900.0,
                            image_size=(960, 540))
    clean = project(world, camera) + np.random.default_rng(1).normal(0.0, 0.5, (90, 16, 2))
    chest, neck = JOINT_INDEX["chest"], JOINT_INDEX["neck"]
    slid = clean.copy()
    share = 0.6 * np.clip((np.arange(90) - 60) / 30.0, 0.0, 1.0)[:, None]
    slid[:, chest] += share * (clean[:, neck] - clean[:, chest])
    table = table_lengths(1.75)
    clean_shape = np.array(key_triangle_shape(clean, table, 0.95))
    slid_shape = np.array(key_triangle_shape(slid, table, 0.95))
    assert np.allclose(slid_shape, clean_shape, rtol=0.03)


def test_agreeing_legs_weighs_the_longer_side_by_the_sides_agreement():
    """Hand-computed: equal sides keep their length; sides one LEG_AGREEMENT_LOG apart keep
    exp(-1/2) of the log weight on the longer; far apart, the trunk's proportion (here the
    clip's trunk is 1.1 times the table's)."""
    table = table_lengths(1.75)
    lengths = {name: 1.1 * table[name] for name in ("head", "neck", "spine")}
    thigh, shin = table["thigh_l"], table["shin_l"]
    lengths.update(thigh_l=1.2 * thigh, thigh_r=1.2 * thigh,
                   shin_l=1.3 * shin, shin_r=1.3 * shin * np.exp(-LEG_AGREEMENT_LOG))
    legs = agreeing_legs(lengths, table)
    assert set(legs) == {"thigh_l", "thigh_r", "shin_l", "shin_r"}
    assert legs["thigh_l"] == legs["thigh_r"]
    assert np.isclose(legs["thigh_l"], 1.2 * thigh, rtol=1e-12)
    weight = np.exp(-0.5)
    assert np.isclose(legs["shin_l"], (1.3 * shin) ** weight * (1.1 * shin) ** (1 - weight))
    assert legs["shin_r"] == legs["shin_l"]
    lengths.update(thigh_r=0.6 * thigh)
    assert np.isclose(agreeing_legs(lengths, table)["thigh_l"], 1.1 * thigh, rtol=1e-9)


def test_a_knee_and_ankle_drifting_down_one_leg_do_not_shrink_the_body():
    """A 90-frame walk across the view, 0.5 px of noise, whose right knee and ankle tracks slide
    down the leg to 25 % past their joints over frames 31-90. The right leg's bounds grow, the
    stature's scale shrinks the body: without the agreement the spine comes out 0.906 of its
    length (thigh 1.104), with it 0.995 (thigh 1.010). Clean tracks: 1.000 either way."""
    world = walk_motion(90, fps=30.0, height_m=1.75, speed_mps=1.2, heading_deg=90.0, seed=3)
    centre = world[:, 3].mean(axis=0)
    camera = look_at_camera((centre[0] + 3.0, centre[1] - 7.0, 1.3), (centre[0], centre[1], 0.9),
                            focal_px=900.0, image_size=(960, 540))
    clean = project(world, camera) + np.random.default_rng(1).normal(0.0, 0.5, (90, 16, 2))
    truth = world_to_camera(world, camera)
    spine = np.median(np.linalg.norm(truth[:, JOINT_INDEX["chest"]]
                                     - truth[:, JOINT_INDEX["pelvis"]], axis=1))
    drifted = clean.copy()
    hip = clean[:, JOINT_INDEX["hip_r"]]
    slide = 0.25 * np.clip((np.arange(90) - 30) / 60.0, 0.0, 1.0)[:, None]
    for joint in ("knee_r", "ankle_r"):
        drifted[:, JOINT_INDEX[joint]] += slide * (clean[:, JOINT_INDEX[joint]] - hip)

    def spine_share(xy, agreement):
        smooth = gaussian_filter1d(xy, SolveOptions().track_sigma_s * 30.0, axis=0,
                                   mode="nearest")
        lengths = clip_bone_lengths(smooth, np.ones((90, 16)), 900.0, (479.5, 269.5),
                                    table_lengths(1.75), 1.75,
                                    options=SolveOptions(leg_agreement=agreement),
                                    noise_px=length_jitter_px(xy))
        return lengths["spine"] / spine
    assert abs(spine_share(clean, True) - 1.0) < 0.01
    assert abs(spine_share(clean, False) - 1.0) < 0.01
    assert spine_share(drifted, False) < 0.92
    assert abs(spine_share(drifted, True) - 1.0) < 0.02
