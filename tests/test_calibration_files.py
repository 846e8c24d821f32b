"""The calibration files people have, written the way each tool writes them, read to the same K / D / model.

Also: every refusal is one line naming the problem, and the formats table of docs/cli.md lists exactly the
formats read here.
"""

from __future__ import annotations

import gzip
import json
import re
import textwrap
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from epipolar.errors import CalibrationError, InputError
from epipolar.geometry import rotation_from_axis_angle
from epipolar.io.calibration import load_camera, read_calibration
from epipolar.io.colmap_pixels import from_colmap_pixels
from epipolar.stereo.rig import load_rig

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = ROOT.parent / "shared" / "data"
K = np.array([[458.654, 0.0, 367.215], [0.0, 457.296, 248.375], [0.0, 0.0, 1.0]])
RADTAN = [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]
EQUI = [0.0034823, 0.0007150, -0.0020532, 0.0002029]
R_01 = rotation_from_axis_angle(np.radians([0.3, -0.8, 0.1]))
T_01 = np.array([-0.110074, 0.000399, -0.000853])


def _error(path, which=None) -> str:
    with pytest.raises(CalibrationError) as info:
        load_camera(path, which)
    message = str(info.value)
    assert "\n" not in message and "Traceback" not in message and "OpenCV(" not in message
    return message


def _text(path: Path, text: str) -> Path:
    path.write_text(textwrap.dedent(text).lstrip(), encoding="utf-8")
    return path


# ------------------------------------------------------------------------------------------- Kalibr
def _kalibr_camchain(model: str, coeffs, cameras: int = 2) -> dict:
    """A camchain as kalibr_calibrate_cameras writes it (yaml.dump of nested dicts and lists)."""
    chain = {}
    for i in range(cameras):
        entry = {
            "cam_overlaps": [j for j in range(cameras) if j != i],
            "camera_model": "pinhole",
            "distortion_coeffs": list(coeffs),
            "distortion_model": model,
            "intrinsics": [float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2])],
            "resolution": [752, 480],
            "rostopic": f"/cam{i}/image_raw",
        }
        if i:
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = R_01, T_01
            entry["T_cn_cnm1"] = T.tolist()
        chain[f"cam{i}"] = entry
    return chain


@pytest.mark.parametrize(
    ("model", "coeffs", "lens"), [("radtan", RADTAN, "pinhole"), ("equidistant", EQUI, "fisheye")]
)
def test_kalibr_camchain_cameras_and_rig(tmp_path, model, coeffs, lens):
    path = tmp_path / "camchain-imucam.yaml"
    path.write_text(yaml.dump(_kalibr_camchain(model, coeffs)))
    cam0, cam1 = load_camera(path), load_camera(f"{path}#cam1")
    np.testing.assert_allclose(cam0.K, K)
    np.testing.assert_allclose(cam1.dist, coeffs)
    assert cam0.model == cam1.model == lens and cam0.image_size == (752, 480) and cam0.name == "cam0"
    assert load_camera(path, "right") == cam1  # alias
    rig = load_rig(path)
    np.testing.assert_allclose(rig.R, R_01, atol=1e-12)
    np.testing.assert_allclose(rig.T, T_01, atol=1e-12)
    assert rig.model == lens


def test_kalibr_chain_of_three_composes_poses(tmp_path):
    path = tmp_path / "camchain.yaml"
    path.write_text(yaml.dump(_kalibr_camchain("radtan", RADTAN, 3)))
    rig = load_rig(f"{path}#cam0,cam2")
    np.testing.assert_allclose(rig.R, R_01 @ R_01, atol=1e-12)
    np.testing.assert_allclose(rig.T, R_01 @ T_01 + T_01, atol=1e-12)
    rig12 = load_rig(f"{path}#cam1,cam2")
    np.testing.assert_allclose(rig12.T, T_01, atol=1e-12)


def test_kalibr_refusals(tmp_path):
    chain = _kalibr_camchain("radtan", RADTAN)
    chain["cam0"]["camera_model"] = "omni"
    path = tmp_path / "omni.yaml"
    path.write_text(yaml.dump(chain))
    assert "cam0.camera_model: 'omni' is not supported" in _error(path)
    chain = _kalibr_camchain("fov", [0.9])
    path.write_text(yaml.dump(chain))
    assert "unsupported distortion model 'fov'" in _error(path)
    chain = _kalibr_camchain("radtan", RADTAN)
    chain["cam1"]["distortion_coefficients"] = chain["cam1"].pop("distortion_coeffs")
    path.write_text(yaml.dump(chain))
    assert "cam1.distortion_coefficients: unknown Kalibr key" in _error(path, "cam1")


# ---------------------------------------------------------------------------------------------- ROS
def test_ros2_topic_echo_dump_fisheye(tmp_path):
    # `ros2 topic echo --once /camera/camera_info > info.yaml` (Humble): block lists, trailing '---'
    k = "".join(f"- {v}\n" for v in K.ravel())
    d = "".join(f"- {v}\n" for v in EQUI)
    text = (
        "header:\n  stamp:\n    sec: 1700000000\n    nanosec: 5000\n  frame_id: fisheye_optical\n"
        "height: 480\nwidth: 752\ndistortion_model: equidistant\n"
        f"d:\n{d}k:\n{k}r:\n" + "".join(f"- {v}\n" for v in np.eye(3).ravel()) + "p:\n"
        + "".join(f"- {v}\n" for v in np.hstack([K, np.zeros((3, 1))]).ravel())
        + "binning_x: 0\nbinning_y: 0\nroi:\n  x_offset: 0\n  y_offset: 0\n  height: 0\n  width: 0\n"
        "  do_rectify: false\n---\n"
    )  # fmt: skip
    path = tmp_path / "info.yaml"
    path.write_text(text + text)  # two messages: the first is the camera
    cam = load_camera(path)
    assert cam.model == "fisheye" and cam.image_size == (752, 480)
    np.testing.assert_allclose(cam.K, K)
    np.testing.assert_allclose(cam.dist, EQUI)


def test_ros1_rostopic_echo_and_array_form(tmp_path):
    text = f"""
        header:
          seq: 12
          stamp:
            secs: 1
            nsecs: 2
          frame_id: "camera"
        height: 480
        width: 752
        distortion_model: "rational_polynomial"
        D: [-0.28, 0.07, 0.0002, 1.7e-05, 0.0, 0.01, 0.002, 0.0001]
        K: {K.ravel().tolist()}
        R: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
        P: {np.hstack([K, np.zeros((3, 1))]).ravel().tolist()}
        ---
    """
    cam = load_camera(_text(tmp_path / "ros1.yaml", text))
    assert cam.model == "pinhole" and cam.dist.shape == (8,)
    # some ros2 releases print float64[] fields as array('d', [...])
    text = "height: 480\nwidth: 752\ndistortion_model: plumb_bob\n"
    text += f"d: array('d', {RADTAN + [0.0]})\nk: {K.ravel().tolist()}\n"
    cam = load_camera(_text(tmp_path / "foxy.yaml", text))
    np.testing.assert_allclose(cam.dist, RADTAN + [0.0])


# ------------------------------------------------------------------------------------------- COLMAP
COLMAP_TEXT = """\
# Camera list with one line of data per camera:
#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]
# Number of cameras: 7
1 SIMPLE_PINHOLE 3072 2304 2559.81 1536 1152
2 PINHOLE 752 480 458.654 457.296 367.715 248.875
3 SIMPLE_RADIAL 3072 2304 2559.81 1536 1152 -0.0204997
4 RADIAL 1600 1200 1200.5 800.5 600.5 -0.03 0.004
5 OPENCV 752 480 458.654 457.296 367.715 248.875 -0.28340811 0.07395907 0.00019359 1.76187114e-05
6 OPENCV_FISHEYE 752 480 458.654 457.296 367.715 248.875 0.0034823 0.000715 -0.0020532 0.0002029
7 FULL_OPENCV 752 480 458.654 457.296 367.715 248.875 -0.28 0.07 0.0002 1.7e-05 0.001 0.1 0.02 0.003
"""


def test_colmap_cameras_txt_models_and_half_pixel_shift(tmp_path):
    path = tmp_path / "cameras.txt"
    path.write_text(COLMAP_TEXT)
    calib = read_calibration(path)
    assert calib.names == ["1", "2", "3", "4", "5", "6", "7"]
    pinhole = calib.camera("2")
    np.testing.assert_allclose(pinhole.K, K)  # 367.715 - 0.5 = 367.215
    assert pinhole.image_size == (752, 480) and not pinhole.has_distortion
    assert calib.camera("1").fx == calib.camera("1").fy == 2559.81 and calib.camera("1").cx == 1535.5
    np.testing.assert_allclose(calib.camera("3").dist, [-0.0204997, 0, 0, 0, 0])
    np.testing.assert_allclose(calib.camera("4").dist, [-0.03, 0.004, 0, 0, 0])
    np.testing.assert_allclose(calib.camera("5").dist, RADTAN)
    fisheye = load_camera(f"{path}#6")
    assert fisheye.model == "fisheye" and np.allclose(fisheye.dist, EQUI) and np.allclose(fisheye.K, K)
    assert calib.camera("7").dist.shape == (8,)
    assert from_colmap_pixels([0.5, 0.5]).tolist() == [0.0, 0.0]


def test_colmap_refusals(tmp_path):
    path = tmp_path / "cameras.txt"
    path.write_text("1 THIN_PRISM_FISHEYE 752 480 1 2 3 4 5 6 7 8 9 10 11 12\n")
    assert "COLMAP model THIN_PRISM_FISHEYE is not supported" in _error(path)
    path.write_text("1 PINHOLE 752 480 458.6 457.3 367.7\n")
    assert "line 1 (camera 1) PINHOLE parameters: expected 4 numbers, got 3" in _error(path)
    path.write_text(COLMAP_TEXT)
    assert "no camera '9'" in _error(path, "9") and "1, 2, 3" in _error(path, "9")


# -------------------------------------------------------------------------------------------- KITTI
KITTI_P = {
    "P0": [718.856, 0, 607.1928, 0, 0, 718.856, 185.2157, 0, 0, 0, 1, 0],
    "P1": [718.856, 0, 607.1928, -386.1448, 0, 718.856, 185.2157, 0, 0, 0, 1, 0],
    "P2": [718.856, 0, 607.1928, 45.38225, 0, 718.856, 185.2157, -0.1130887, 0, 0, 1, 0.003779761],
    "P3": [718.856, 0, 607.1928, -337.2877, 0, 718.856, 185.2157, 2.369057, 0, 0, 1, 0.004915215],
}


@pytest.mark.parametrize("labelled", [True, False])
def test_kitti_odometry_calib_txt(tmp_path, labelled):
    rows = [
        (f"{key}: " if labelled else "") + " ".join(f"{v:.6e}" for v in values)
        for key, values in KITTI_P.items()
    ]
    if labelled:
        rows.append("Tr: " + " ".join(["0.0"] * 12))
    path = tmp_path / "calib.txt"
    path.write_text("\n".join(rows) + "\n")
    calib = read_calibration(path)
    assert calib.format == "kitti-odometry" and calib.names == ["P0", "P1", "P2", "P3"]
    cam = load_camera(f"{path}#P2")
    assert (cam.fx, cam.cx, cam.cy) == pytest.approx((718.856, 607.1928, 185.2157))
    assert load_camera(path, "1") == calib.camera("P1")
    R, T = calib.poses["P1"]
    np.testing.assert_allclose(T, [-386.1448 / 718.856, 0, 0], atol=1e-9)  # 0.537 m baseline
    np.testing.assert_allclose(R, np.eye(3))


KITTI_RAW = """\
calib_time: 09-Jan-2012 13:57:47
corner_dist: 9.950000e-02
S_00: 1.392000e+03 5.120000e+02
K_00: 9.842439e+02 0.000000e+00 6.900000e+02 0.000000e+00 9.808141e+02 2.331966e+02 0.000000e+00 0.000000e+00 1.000000e+00
D_00: -3.728755e-01 2.037299e-01 2.219027e-03 1.383707e-03 -7.233722e-02
R_00: 1.000000e+00 0.000000e+00 0.000000e+00 0.000000e+00 1.000000e+00 0.000000e+00 0.000000e+00 0.000000e+00 1.000000e+00
T_00: 2.573699e-16 -1.059758e-16 1.614870e-16
S_rect_00: 1.242000e+03 3.750000e+02
R_rect_00: 9.999239e-01 9.837760e-03 -7.445048e-03 -9.869795e-03 9.999421e-01 -4.278459e-03 7.402527e-03 4.351614e-03 9.999631e-01
P_rect_00: 7.215377e+02 0.000000e+00 6.095593e+02 0.000000e+00 0.000000e+00 7.215377e+02 1.728540e+02 0.000000e+00 0.000000e+00 0.000000e+00 1.000000e+00 0.000000e+00
S_01: 1.392000e+03 5.120000e+02
K_01: 9.895267e+02 0.000000e+00 7.020000e+02 0.000000e+00 9.878386e+02 2.455590e+02 0.000000e+00 0.000000e+00 1.000000e+00
D_01: -3.644661e-01 1.790019e-01 1.148107e-03 -6.298563e-04 -5.314062e-02
R_01: 9.993513e-01 1.860866e-02 -3.083487e-02 -1.887662e-02 9.997863e-01 -8.421873e-03 3.067156e-02 8.998467e-03 9.994890e-01
T_01: -5.370000e-01 4.822061e-03 -1.252488e-02
S_rect_01: 1.242000e+03 3.750000e+02
R_rect_01: 9.996878e-01 -8.976826e-03 2.331651e-02 8.876121e-03 9.999508e-01 4.418952e-03 -2.335503e-02 -4.210612e-03 9.997184e-01
P_rect_01: 7.215377e+02 0.000000e+00 6.095593e+02 -3.875744e+02 0.000000e+00 7.215377e+02 1.728540e+02 0.000000e+00 0.000000e+00 0.000000e+00 1.000000e+00 0.000000e+00
"""  # noqa: E501


def test_kitti_raw_calib_cam_to_cam(tmp_path):
    path = tmp_path / "calib_cam_to_cam.txt"
    path.write_text(KITTI_RAW)
    calib = read_calibration(path)
    assert calib.format == "kitti-raw" and calib.names == ["00", "01", "rect_00", "rect_01"]
    raw = load_camera(path)
    assert raw.image_size == (1392, 512) and raw.dist.shape == (5,) and raw.fx == pytest.approx(984.2439)
    rect = load_camera(f"{path}#rect_01")
    assert rect.image_size == (1242, 375) and not rect.has_distortion and rect.cx == pytest.approx(609.5593)
    rig = load_rig(f"{path}#rect_00,rect_01")
    np.testing.assert_allclose(rig.R, np.eye(3), atol=1e-6)  # R_rect_00 is printed to 7 digits
    assert rig.T == pytest.approx([-387.5744 / 721.5377, 0, 0])
    raw_rig = load_rig(f"{path}#00,01")
    assert raw_rig.T[0] == pytest.approx(-0.537) and raw_rig.camera1.dist.shape == (5,)


# ---------------------------------------------------------------------------- OpenCV, gzip, UTF-16
def _opencv_camera_text(fmt: int, model: str | None = "fisheye", coeffs=EQUI, dist_key="D") -> str:
    storage = cv2.FileStorage("", cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_MEMORY | fmt)
    storage.write("K", K)
    storage.write(dist_key, np.array(coeffs, dtype=np.float64).reshape(1, -1))
    if model is not None:
        storage.write("distortion_model", model)
    storage.write("image_width", 752)
    storage.write("image_height", 480)
    return storage.releaseAndGetString()


def test_opencv_tutorial_output_with_its_fisheye_flag(tmp_path):
    # samples/cpp/tutorial_code/calib3d/camera_calibration writes fisheye_model 0 / 1
    path = tmp_path / "out_camera_data.xml"
    storage = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    storage.write("calibration_time", "Mon Dec 14 10:00:00 2026")
    storage.write("nr_of_frames", 25)
    storage.write("image_width", 752)
    storage.write("image_height", 480)
    storage.write("flags", 0)
    storage.write("fisheye_model", 1)
    storage.write("camera_matrix", K)
    storage.write("distortion_coefficients", np.array(EQUI).reshape(4, 1))
    storage.write("avg_reprojection_error", 0.21)
    storage.write("per_view_reprojection_errors", np.full((25, 1), 0.2))
    storage.release()
    cam = load_camera(path)
    assert cam.model == "fisheye" and np.allclose(cam.dist, EQUI) and cam.image_size == (752, 480)


def test_gzip_yaml_written_by_opencv(tmp_path):
    path = tmp_path / "fisheye.yml.gz"
    storage = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)  # OpenCV compresses '.gz' itself
    storage.write("camera_matrix", K)
    storage.write("distortion_model", "fisheye")
    storage.write("distortion_coefficients", np.array(EQUI).reshape(4, 1))
    storage.release()
    assert path.read_bytes()[:2] == b"\x1f\x8b"
    cam = load_camera(path)
    assert cam.model == "fisheye" and np.allclose(cam.K, K) and np.allclose(cam.dist, EQUI)
    (tmp_path / "bad.yml.gz").write_bytes(gzip.compress(b"%YAML:1.0\n")[:-6])
    assert "damaged gzip data" in _error(tmp_path / "bad.yml.gz")


@pytest.mark.parametrize("encoding", ["utf-16", "utf-16-le"])
def test_utf16_xml_and_yaml(tmp_path, encoding):
    xml = _opencv_camera_text(cv2.FILE_STORAGE_FORMAT_XML)
    xml = xml.replace('<?xml version="1.0"?>', '<?xml version="1.0" encoding="UTF-16"?>')
    path = tmp_path / "camera.xml"
    path.write_bytes(xml.encode(encoding))  # what Windows tools save
    cam = load_camera(path)
    assert cam.model == "fisheye" and np.allclose(cam.dist, EQUI) and cam.image_size == (752, 480)
    path = tmp_path / "camera.yml"
    path.write_bytes(
        _opencv_camera_text(cv2.FILE_STORAGE_FORMAT_YAML, "plumb_bob", RADTAN + [0.0]).encode(encoding)
    )
    assert load_camera(path).dist.shape == (5,)


def test_opencv_json_with_a_model_and_scalar_coefficients(tmp_path):
    path = tmp_path / "fish.json"
    path.write_text(_opencv_camera_text(cv2.FILE_STORAGE_FORMAT_JSON))
    assert load_camera(path).model == "fisheye"
    path.write_text(
        json.dumps({"fx": 458.654, "fy": 457.296, "cx": 367.215, "cy": 248.375, "k1": -0.28, "p2": 1e-5})
    )
    np.testing.assert_allclose(load_camera(path).dist, [-0.28, 0, 0, 1e-5, 0])
    fisheye = {"fx": 458.654, "fy": 457.296, "cx": 367.215, "cy": 248.375, "model": "fisheye", "k1": 0.003}
    path.write_text(json.dumps(fisheye))
    assert load_camera(path).dist.tolist() == [0.003, 0, 0, 0]


def test_bare_four_coefficients_are_ambiguous(tmp_path):
    for fmt, suffix in ((cv2.FILE_STORAGE_FORMAT_YAML, ".yml"), (cv2.FILE_STORAGE_FORMAT_JSON, ".json")):
        path = tmp_path / f"four{suffix}"
        path.write_text(_opencv_camera_text(fmt, None))
        message = _error(path)
        assert "4 distortion coefficients without a model are ambiguous" in message
        assert "distortion_model: equidistant" in message and "pad to 5" in message
    path = tmp_path / "plain.json"
    path.write_text(json.dumps({"K": K.tolist(), "dist": RADTAN}))
    assert "ambiguous" in _error(path)


@pytest.mark.parametrize("key", ["dist_coeff", "distortion", "distortion_coeffs", "DistCoeffs", "kc"])
def test_unknown_distortion_keys_are_refused_by_name(tmp_path, key):
    path = tmp_path / "cam.yml"
    path.write_text(
        _opencv_camera_text(cv2.FILE_STORAGE_FORMAT_YAML, "plumb_bob", RADTAN + [0.0], dist_key=key)
    )
    message = _error(path)
    assert f"key '{key}' looks like distortion but is not a key epipolar reads" in message
    path = tmp_path / "cam.json"
    path.write_text(json.dumps({"fx": 400, "fy": 400, "cx": 320, "cy": 240, key: RADTAN + [0.0]}))
    assert f"key '{key}'" in _error(path)


def test_unknown_model_name_is_refused(tmp_path):
    path = tmp_path / "cam.yml"
    path.write_text(_opencv_camera_text(cv2.FILE_STORAGE_FORMAT_YAML, "omnidirectional"))
    assert "unsupported distortion model 'omnidirectional'" in _error(path)


def test_save_camera_and_rig_carry_the_model(tmp_path):
    from epipolar.camera import Camera
    from epipolar.io.calibration import save_camera, save_camera_json
    from epipolar.stereo.rig import StereoRig, ros_camera_info, save_rig

    cam = Camera(K, EQUI, (752, 480), "fish", "fisheye")
    assert load_camera(save_camera(cam, tmp_path / "fish.yml")) == cam
    assert load_camera(save_camera_json(cam, tmp_path / "fish.json")) == cam
    four = Camera(K, RADTAN, (752, 480), "radtan")  # a pinhole with 4 coefficients, marked as such
    assert load_camera(save_camera(four, tmp_path / "radtan.yml")) == four
    rig = StereoRig(cam, Camera(K, EQUI, (752, 480), "right", "fisheye"), R_01, T_01, 0.2)
    back = load_rig(save_rig(rig, tmp_path / "rig.yaml"))
    assert back.model == "fisheye" and np.allclose(back.T, T_01)
    assert ros_camera_info(cam, "fish")["distortion_model"] == "equidistant"
    with pytest.raises(CalibrationError, match="must share one lens model"):
        StereoRig(cam, four, R_01, T_01)


# ------------------------------------------------------------------- Middlebury and CLI selection
def test_middlebury_calib_through_load_camera(shared_data):
    path = shared_data / "stereo" / "middlebury2014_Q_motorcycle" / "calib.txt"
    if not path.is_file():
        pytest.skip("Motorcycle calib.txt not in ../shared/data")
    calib = read_calibration(path)
    assert calib.format == "middlebury" and calib.names == ["cam0", "cam1"]
    right = load_camera(f"{path}#right")
    assert right.cx > calib.camera("cam0").cx and right == calib.camera("cam1")


def test_stereo_file_on_the_command_line_names_its_camera(tmp_path):
    from epipolar.cli.common import load_cameras

    path = tmp_path / "camchain.yaml"
    path.write_text(yaml.dump(_kalibr_camchain("equidistant", EQUI)))
    with pytest.raises(InputError) as info:
        load_cameras(path, None, None, None)
    message = str(info.value)
    assert message.startswith("--camera:") and "holds 2 cameras (cam0, cam1)" in message
    assert f"--camera {path}#cam0" in message and f"--camera2 {path}#cam1" in message
    with pytest.raises(InputError, match=re.escape(f"--camera2 {path}#cam1")):
        load_cameras(path, None, path, None)
    left, right = load_cameras(path, None, Path(f"{path}#right"), None)
    assert (left.name, right.name) == ("cam0", "cam1")
    only_left = load_cameras(Path(f"{path}#cam0"), None, None, None)
    assert only_left[0].name == "cam0" and only_left[1] is None


def test_cli_refusal_is_one_line_exit_2(tmp_path):
    from typer.testing import CliRunner

    from epipolar.cli import app

    path = tmp_path / "camchain.yaml"
    path.write_text(yaml.dump(_kalibr_camchain("radtan", RADTAN)))
    image = tmp_path / "a.png"
    cv2.imwrite(str(image), np.full((480, 752), 128, np.uint8))
    result = CliRunner().invoke(app, ["analyze", str(image), str(image), "--camera", str(path)])
    assert result.exit_code == 2
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and "holds 2 cameras" in lines[0]


# ------------------------------------------------------------------------------- the docs table
FORMAT_FILES = {
    "opencv": lambda d: (d / "o.yml", _opencv_camera_text(cv2.FILE_STORAGE_FORMAT_YAML)),
    "json": lambda d: (d / "j.json", json.dumps({"K": K.tolist(), "dist": [], "image_size": [752, 480]})),
    "ros": lambda d: (d / "r.yaml", f"width: 752\nheight: 480\nd: []\nk: {K.ravel().tolist()}\n"),
    "kalibr": lambda d: (d / "k.yaml", yaml.dump(_kalibr_camchain("radtan", RADTAN))),
    "kitti-odometry": lambda d: (d / "calib.txt", "P0: " + " ".join(map(str, KITTI_P["P0"])) + "\n"),
    "kitti-raw": lambda d: (d / "calib_cam_to_cam.txt", KITTI_RAW),
    "colmap": lambda d: (d / "cameras.txt", COLMAP_TEXT),
    "middlebury": lambda d: (d / "calib.txt", "cam0=[700 0 300; 0 700 200; 0 0 1]\n"
                             "cam1=[700 0 310; 0 700 200; 0 0 1]\n"
                             "doffs=10\nbaseline=193.0\nwidth=640\nheight=480\nndisp=256\n"),
}  # fmt: skip


def test_docs_formats_table_lists_every_format_read(tmp_path):
    read = set()
    for kind, make in FORMAT_FILES.items():
        folder = tmp_path / kind
        folder.mkdir()
        path, text = make(folder)
        path.write_text(text)
        assert read_calibration(path).format == kind
        read.add(kind)
    docs = (ROOT / "docs" / "cli.md").read_text(encoding="utf-8")
    table = docs[docs.index("<!-- calibration-formats -->") : docs.index("<!-- /calibration-formats -->")]
    listed = set(re.findall(r"^\| `([a-z-]+)` \|", table, re.MULTILINE))
    assert listed == read
