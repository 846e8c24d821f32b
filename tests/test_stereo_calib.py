"""Rig calibration on rendered chessboard / ChArUco views with known K and pose; rectification checks."""

from __future__ import annotations

import glob
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from epipolar.camera import Camera
from epipolar.errors import CalibrationError, InputError
from epipolar.geometry import rotation_from_axis_angle as _rodrigues
from epipolar.stereo.calibrate import (
    Board,
    Views,
    calibrate_camera,
    calibrate_stereo,
    detect_board,
    detect_views,
)
from epipolar.stereo.rectify import (
    RectificationError,
    Rectifier,
    check_pair_size,
    check_rectified,
    homography_distortion,
    rectify_uncalibrated,
)
from epipolar.stereo.rig import StereoRig, load_rig, ros_camera_info, save_rig


def rotation_from_axis_angle(axis, angle):
    return _rodrigues(np.asarray(axis, dtype=np.float64) * angle)


K_TRUE = np.array([[600.0, 0, 320.0], [0, 600.0, 240.0], [0, 0, 1]])
SIZE = (640, 480)
BOARD = Board(9, 6, 0.025)
R_RIG = rotation_from_axis_angle(np.array([0.0, 1.0, 0.0]), np.radians(2.0))
T_RIG = np.array([-0.1, 0.002, 0.001])  # cam2_from_cam1, metres


def _chessboard_texture(board: Board, px: int = 40) -> tuple[np.ndarray, np.ndarray]:
    """White-margined chessboard image and the 3x3 map from its pixels to board coordinates (m)."""
    squares_x, squares_y = board.cols + 1, board.rows + 1
    texture = np.full(((squares_y + 2) * px, (squares_x + 2) * px), 255, np.uint8)
    for i in range(squares_x):
        for j in range(squares_y):
            if (i + j) % 2 == 0:
                texture[(j + 1) * px : (j + 2) * px, (i + 1) * px : (i + 2) * px] = 0
    # The first inner corner is the pixel edge at 2 * px, i.e. pixel-centre coordinate 2 * px - 0.5.
    s = board.square / px
    to_board = np.array([[s, 0, (0.5 - 2 * px) * s], [0, s, (0.5 - 2 * px) * s], [0, 0, 1]])
    return texture, to_board


def _render(texture, to_board, K, R, t, size=SIZE):
    H = K @ np.column_stack([R[:, 0], R[:, 1], t]) @ to_board
    image = cv2.warpPerspective(texture, H, size, flags=cv2.INTER_AREA, borderValue=160)
    return cv2.GaussianBlur(image, (0, 0), 0.6)


def _board_poses(count: int, seed: int, distance: float = 0.55):
    rng = np.random.default_rng(seed)
    centre = np.array([4 * BOARD.square, 2.5 * BOARD.square, 0.0])
    for _ in range(count):
        axis = rng.normal(size=3)
        axis[2] *= 0.3
        R = rotation_from_axis_angle(axis / np.linalg.norm(axis), np.radians(rng.uniform(10, 30)))
        target = np.array(
            [rng.uniform(-0.04, 0.04), rng.uniform(-0.03, 0.03), distance + rng.uniform(-0.05, 0.1)]
        )
        yield R, target - R @ centre


def _views(images, paths):
    detections = [detect_board(image, BOARD) for image in images]
    return Views(paths, detections, SIZE)


@pytest.fixture(scope="module")
def rendered_rig(tmp_path_factory):
    texture, to_board = _chessboard_texture(BOARD)
    lefts, rights = [], []
    for R, t in _board_poses(10, seed=3):
        lefts.append(_render(texture, to_board, K_TRUE, R, t))
        rights.append(_render(texture, to_board, K_TRUE, R_RIG @ R, R_RIG @ t + T_RIG))
    folder = tmp_path_factory.mktemp("boards")
    left_paths, right_paths = [], []
    for i, (a, b) in enumerate(zip(lefts, rights, strict=True)):
        left_paths.append(folder / f"left{i:02d}.png")
        right_paths.append(folder / f"right{i:02d}.png")
        cv2.imwrite(str(left_paths[-1]), a)
        cv2.imwrite(str(right_paths[-1]), b)
    return folder, lefts, rights, left_paths, right_paths


def _angle_deg(R):
    return np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1)))


def test_stereo_calibration_recovers_the_rig(rendered_rig):
    folder, lefts, rights, left_paths, right_paths = rendered_rig
    rig = calibrate_stereo(detect_views(left_paths, BOARD), detect_views(right_paths, BOARD))
    assert rig.rms < 0.3
    for camera in (rig.camera1, rig.camera2):
        np.testing.assert_allclose(camera.K, K_TRUE, rtol=0.005, atol=1.5)
    assert _angle_deg(rig.R @ R_RIG.T) < 0.2
    assert np.linalg.norm(rig.T - T_RIG) < 0.02 * np.linalg.norm(T_RIG)
    assert rig.info["rejected"] == {}
    # E and F are consistent with the pose: corners satisfy x2^T F x1 ~ 0.
    d1, d2 = detect_board(lefts[0], BOARD), detect_board(rights[0], BOARD)
    x1 = np.hstack([d1.image_points, np.ones((len(d1.ids), 1))])
    x2 = np.hstack([d2.image_points, np.ones((len(d2.ids), 1))])
    lines = x1 @ rig.F.T
    distance = np.abs(np.sum(lines * x2, axis=1)) / np.hypot(lines[:, 0], lines[:, 1])
    assert np.median(distance) < 0.2
    # After rectification the same corners sit on the same rows.
    rect = rig.rectification()
    r1 = cv2.undistortPoints(
        d1.image_points[:, None], rig.camera1.K, rig.camera1.dist, R=rect["R1"], P=rect["P1"]
    )
    r2 = cv2.undistortPoints(
        d2.image_points[:, None], rig.camera2.K, rig.camera2.dist, R=rect["R2"], P=rect["P2"]
    )
    assert np.median(np.abs(r1[:, 0, 1] - r2[:, 0, 1])) < 0.1


def test_a_mismatched_pair_is_rejected(rendered_rig):
    folder, lefts, rights, left_paths, right_paths = rendered_rig
    # Pair 4's right image is swapped for pair 5's: fine for each camera alone, wrong for the rig.
    swapped = list(right_paths)
    swapped[4] = right_paths[5]
    rig = calibrate_stereo(detect_views(left_paths, BOARD), detect_views(swapped, BOARD))
    assert list(rig.info["rejected"]) == [left_paths[4].name]
    assert "stereo" in rig.info["rejected"][left_paths[4].name]
    assert rig.rms < 0.3


def test_rig_file_is_read_by_opencv(rendered_rig, tmp_path):
    folder, lefts, rights, left_paths, right_paths = rendered_rig
    rig = calibrate_stereo(detect_views(left_paths, BOARD), detect_views(right_paths, BOARD))
    path = save_rig(rig, tmp_path / "rig.yaml")
    storage = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    for key, expected in (
        ("K1", rig.camera1.K),
        ("K2", rig.camera2.K),
        ("R", rig.R),
        ("E", rig.E),
        ("F", rig.F),
    ):
        np.testing.assert_allclose(storage.getNode(key).mat(), expected, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(storage.getNode("T").mat().ravel(), rig.T)
    for key, shape in (
        ("D1", (1, 5)),
        ("R1", (3, 3)),
        ("R2", (3, 3)),
        ("P1", (3, 4)),
        ("P2", (3, 4)),
        ("Q", (4, 4)),
    ):
        assert storage.getNode(key).mat().shape == shape, key
    assert int(storage.getNode("image_width").real()) == 640
    assert storage.getNode("rms").real() == pytest.approx(rig.rms)
    assert storage.getNode("per_view_errors").mat().shape == (10, 2)
    storage.release()
    back = load_rig(path)
    np.testing.assert_allclose(back.T, rig.T)
    assert back.image_size == SIZE and back.rms == pytest.approx(rig.rms)
    info = ros_camera_info(back.camera2, "right", back.rectification()["R2"], back.rectification()["P2"])
    document = yaml.safe_load(yaml.safe_dump(info))
    assert document["image_width"] == 640 and len(document["projection_matrix"]["data"]) == 12
    assert document["distortion_model"] == "plumb_bob"


def test_mono_calibration_and_bad_views(rendered_rig):
    folder, lefts, rights, left_paths, right_paths = rendered_rig
    blank = np.full((480, 640), 128, np.uint8)
    images = lefts[:6] + [blank]
    result = calibrate_camera(_views(images, left_paths[:6] + [folder / "blank.png"]))
    np.testing.assert_allclose(result.camera.K, K_TRUE, rtol=0.01, atol=3)
    assert result.not_found == ["blank.png"]
    with pytest.raises(CalibrationError, match="2 usable views, at least 3"):
        calibrate_camera(_views(lefts[:2], left_paths[:2]))
    cv2.imwrite(str(folder / "blank.png"), blank)
    with pytest.raises(CalibrationError, match=r"any of the 2 images tried.*--board 6x9"):
        detect_views([folder / "blank.png", folder / "blank.png"], BOARD)
    with pytest.raises(InputError, match="left images"):
        calibrate_stereo(detect_views(left_paths[:4], BOARD), detect_views(right_paths[:3], BOARD))


def test_charuco_board_calibrates():
    board = Board(7, 5, 0.04, "charuco", marker=0.03)
    texture = board.charuco().generateImage((7 * 80, 5 * 80), marginSize=40)
    # generateImage fits 64 px squares into the 480 x 320 inner area, centred: x from 56, y from 40.
    s = board.square / 64
    to_board = np.array([[s, 0, (0.5 - 56) * s], [0, s, (0.5 - 40) * s], [0, 0, 1]])
    rng = np.random.default_rng(7)
    images = []
    for _ in range(10):
        axis = rng.normal(size=3)
        R = rotation_from_axis_angle(axis / np.linalg.norm(axis), np.radians(rng.uniform(10, 25)))
        t = np.array([0.0, 0.0, 0.6]) - R @ np.array([3.5 * 0.04, 2.5 * 0.04, 0])
        images.append(_render(texture, to_board, K_TRUE, R, t))
    detections = [detect_board(image, board) for image in images]
    assert all(d is not None and len(d.ids) == 24 for d in detections)
    # ChArUco corners are the inner chessboard corners: their board coordinates are multiples of a square.
    ratios = detections[0].object_points[:, :2] / board.square
    np.testing.assert_allclose(ratios, np.round(ratios), atol=1e-6)
    result = calibrate_camera(Views([Path(f"c{i}.png") for i in range(10)], detections, SIZE))
    assert result.rms < 0.3
    # 24 corners a view constrain the principal point less than a 54-corner chessboard does.
    np.testing.assert_allclose(result.camera.K, K_TRUE, rtol=0.01, atol=6)


def test_rectification_check_on_rendered_pairs():
    from test_stereo import render_rectified

    left, right, _ = render_rectified(lambda x, y: np.full_like(x, 25.0), seed=8)
    good = check_rectified(left, right)
    assert good.ok and good.median_abs_dy_px < 0.3
    shifted = np.roll(right, 6, axis=0)
    bad = check_rectified(left, shifted)
    assert not bad.ok and bad.median_abs_dy_px > 4 and "wrong rig" in bad.reasons[0]
    swapped = check_rectified(right, left)
    assert not swapped.ok and any("swapped" in r for r in swapped.reasons)


def test_rectifier_reuses_maps_and_checks_size():
    camera = Camera(K_TRUE, np.array([-0.1, 0.01, 0, 0, 0]), SIZE)
    rig = StereoRig(camera, camera, R_RIG, T_RIG)
    rectifier = Rectifier(rig)
    image = np.zeros((480, 640), np.uint8)
    a, b = rectifier.rectify(image, image)
    assert a.shape == image.shape and rectifier.map1[0].shape[:2] == (480, 640)
    with pytest.raises(CalibrationError, match=r"640x480.*1280x960.*--scale-rig"):
        check_pair_size(np.zeros((960, 1280)), np.zeros((960, 1280)), rig)
    with pytest.raises(CalibrationError, match="different aspect"):
        check_pair_size(np.zeros((480, 700)), np.zeros((480, 700)), rig)
    scaled = rig.scaled(1280, 960)
    assert scaled.image_size == (1280, 960) and scaled.camera1.fx == pytest.approx(1200)
    with pytest.raises(InputError, match="right"):
        check_pair_size(np.zeros((480, 640)), np.zeros((480, 600)))


def test_uncalibrated_rectification_from_f(rendered_pair):
    from epipolar.estimation.fits import fit_fundamental
    from epipolar.features import detect, match
    from epipolar.io.images import to_gray

    pair = rendered_pair
    f1, f2 = detect(to_gray(pair.image1), "sift", 3000), detect(to_gray(pair.image2), "sift", 3000)
    matches = match(f1, f2)
    fit = fit_fundamental(matches.pts1, matches.pts2, threshold=1.0)
    inl = fit.inliers
    result = rectify_uncalibrated(pair.image1, pair.image2, fit.matrix, matches.pts1[inl], matches.pts2[inl])
    assert result.check["median_abs_dy_px"] < 0.5
    assert set(result.distortion) == {"left", "right"}
    assert result.left.shape == pair.image1.shape


def test_uncalibrated_refuses_an_epipole_inside_the_image():
    rng = np.random.default_rng(0)
    points = np.column_stack([rng.uniform(-1, 1, 50), rng.uniform(-1, 1, 50), rng.uniform(4, 8, 50)])
    forward = np.array([0.0, 0.0, -0.5])  # camera 2 moved forward: epipole at the principal point
    x1 = (points / points[:, 2:]) @ K_TRUE.T
    p2 = points + forward
    x2 = (p2 / p2[:, 2:]) @ K_TRUE.T
    tx = np.array([[0, -forward[2], forward[1]], [forward[2], 0, -forward[0]], [-forward[1], forward[0], 0]])
    K_inv = np.linalg.inv(K_TRUE)
    F = K_inv.T @ tx @ K_inv
    image = np.zeros((480, 640), np.uint8)
    with pytest.raises(RectificationError, match=r"epipole of the left image is at \(320, 240\), inside"):
        rectify_uncalibrated(image, image, F, x1[:, :2], x2[:, :2])


def test_homography_distortion_measures():
    identity = homography_distortion(np.eye(3), 640, 480)
    assert identity == pytest.approx({"shear_deg": 0.0, "aspect": 1.0, "area_ratio": 1.0})
    shear = np.array([[1.0, 0.3, 0], [0, 1, 0], [0, 0, 1]])
    assert homography_distortion(shear, 640, 480)["shear_deg"] == pytest.approx(
        np.degrees(np.arctan(0.3)), abs=0.1
    )
    assert homography_distortion(np.diag([2.0, 1.0, 1.0]), 640, 480)["area_ratio"] == pytest.approx(2.0)


def test_opencv_chessboard_set_targets(shared_data):
    folder = shared_data / "calib" / "opencv_stereo_chessboard"
    left = detect_views(sorted(glob.glob(str(folder / "left*.jpg"))), BOARD)
    right = detect_views(sorted(glob.glob(str(folder / "right*.jpg"))), BOARD)
    rig = calibrate_stereo(left, right)
    assert rig.rms < 0.5
    reference = cv2.FileStorage(str(folder / "left_intrinsics.yml"), cv2.FILE_STORAGE_READ)
    K_ref = reference.getNode("camera_matrix").mat()
    reference.release()
    K = rig.camera1.K
    for i, j in ((0, 0), (1, 1), (0, 2), (1, 2)):
        assert abs(K[i, j] - K_ref[i, j]) < 0.01 * K_ref[i, j], (i, j)
    from epipolar.bench.stereo import rectified_corner_dy

    assert np.median(rectified_corner_dy(rig, left, right)) < 0.3
