"""Real images with ground truth from ../shared/data (skipped when the folder is absent)."""

import numpy as np

from epipolar import analyze
from epipolar.bench.datasets import relative_pose, strecha_images
from epipolar.geometry import pose_error_deg


def test_strecha_fountain_pair_0_1_pose_error_below_one_degree(shared_data):
    images = strecha_images(shared_data / "pose" / "strecha_fountain-P11")
    a, b = images[0], images[1]
    R_gt, t_gt = relative_pose(a, b)
    result = analyze(a.path, b.path, a.camera, b.camera)
    error = pose_error_deg(result.pose.R, result.pose.t, R_gt, t_gt)
    assert error < 1.0, error
    assert result.verdict == "reliable", [r.message for r in result.diagnosis.failed]


def test_strecha_relative_pose_convention(shared_data):
    # Camera centres from the .camera files: the GT translation must point from camera 2 to camera 1's
    # centre expressed in camera 2, i.e. t = -R C2 in camera-1 coordinates.
    images = strecha_images(shared_data / "pose" / "strecha_fountain-P11")
    a, b = images[0], images[2]
    R, t = relative_pose(a, b)
    c1 = -a.cam_from_world_R.T @ a.cam_from_world_t
    c2 = -b.cam_from_world_R.T @ b.cam_from_world_t
    assert np.allclose(R @ a.cam_from_world_R, b.cam_from_world_R)
    assert np.allclose(b.cam_from_world_R @ (c1 - c2), t, atol=1e-4)  # files keep 6 digits


def test_phototourism_identical_pair_is_degenerate(shared_data):
    folder = shared_data / "pose" / "superglue_phototourism_sample"
    pairs = [
        line.split()[:2] for line in (folder / "pairs_no_gt.txt").read_text().splitlines() if line.strip()
    ]
    same = [p for p in pairs if p[0] == p[1]]
    assert same, "the README says the last pair is one image twice"
    image = folder / "images" / same[0][0]
    result = analyze(image, image)
    assert result.diagnosis.configuration == "degenerate" and result.verdict == "unreliable"


def test_kitti_loader_gives_forward_motion_of_about_a_metre_per_frame(shared_data):
    from epipolar.bench.datasets import kitti_images, kitti_pairs

    root = shared_data / "pose" / "kitti_odometry_seq1"
    images = kitti_images(root)
    assert len(images) == 51 and images[0].camera.image_size == (1226, 370)
    R, t = relative_pose(images[0], images[1])
    # X_j = T_ij X_i: the camera moves forward, so scene points come closer (t_z < 0).
    assert 0.5 < np.linalg.norm(t) < 2.5 and t[2] < 0 and abs(t[2]) > 0.9 * np.linalg.norm(t)
    assert len(kitti_pairs(root)) == 39


def test_fountain_and_scannet_pair_lists(shared_data):
    from epipolar.bench.datasets import scannet_pairs, strecha_pairs

    assert len(strecha_pairs(shared_data / "pose" / "strecha_fountain-P11")) == 34
    pairs = scannet_pairs(shared_data / "pose" / "superglue_scannet_sample")
    assert len(pairs) == 15 and pairs[0].camera1.image_size == (1296, 968)
    for pair in pairs:
        assert np.allclose(pair.R @ pair.R.T, np.eye(3), atol=1e-4)
