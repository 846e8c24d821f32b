"""Diagnosis labels on real pairs with known answers from ../shared/data (skipped when absent)."""

import numpy as np
import pytest

from epipolar import analyze
from epipolar.camera import Camera
from epipolar.io.images import read_image_size


def test_suzanne_pure_rotation_is_panoramic(shared_data):
    folder = shared_data / "misc" / "opencv_two_view_misc"
    rows = [
        line
        for line in (folder / "blender_suzanne_gt_from_opencv_tutorial.txt").read_text().splitlines()
        if line.strip() and not line.startswith("#")
    ]
    K = np.array([float(v) for v in rows[0].split()]).reshape(3, 3)
    image1, image2 = folder / "Blender_Suzanne1.jpg", folder / "Blender_Suzanne2.jpg"
    camera = Camera(K=K, image_size=read_image_size(image1))
    d = analyze(image1, image2, camera).diagnosis
    assert d.configuration == "panoramic" and d.verdict == "unreliable", [r.message for r in d.failed]


@pytest.mark.parametrize(("a", "b"), [("graf1.png", "graf3.png"), ("box.png", "box_in_scene.png")])
def test_planar_opencv_pairs_are_planar(shared_data, a, b):
    folder = shared_data / "homography" / "opencv_planar_homography"
    d = analyze(folder / a, folder / b).diagnosis
    assert d.configuration == "planar_or_panoramic" and d.verdict == "unreliable"


@pytest.mark.parametrize("name", ["BruggeTower", "adam"])
def test_homogr_planar_pairs_with_a_few_matches_off_the_plane_are_planar(shared_data, name):
    # SIFT keeps 4-7 % of F's inliers off H here (too few points to be a second depth layer).
    folder = shared_data / "homography" / "homogr"
    a, b = (next(folder.glob(f"{name}{side}.*")) for side in "AB")
    d = analyze(a, b).diagnosis
    assert d.configuration == "planar_or_panoramic", d.reason("homography")


@pytest.mark.parametrize("name", ["castle", "valbonne", "corr"])
def test_kusvod2_non_planar_pairs_are_not_planar(shared_data, name):
    folder = shared_data / "fundamental" / "kusvod2"
    d = analyze(folder / f"{name}A.png", folder / f"{name}B.png").diagnosis
    assert d.configuration == "uncalibrated", d.reason("homography")


def test_fountain_wide_gap_with_wrong_model_is_not_reliable(shared_data):
    from epipolar.bench.datasets import relative_pose, strecha_images
    from epipolar.geometry import pose_error_deg

    images = strecha_images(shared_data / "pose" / "strecha_fountain-P11")
    a, b = images[6], images[10]
    result = analyze(a.path, b.path, a.camera, b.camera)
    R, t = relative_pose(a, b)
    error = 180.0 if result.pose is None else pose_error_deg(result.pose.R, result.pose.t, R, t)
    # Whatever the estimate, a pose this far off must not be called reliable.
    assert error < 5 or result.verdict != "reliable"
