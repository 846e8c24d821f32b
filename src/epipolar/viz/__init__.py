"""Pictures of results (BGR uint8 images, ready for ``cv2.imwrite``)."""

from epipolar.viz.stereo import draw_disparity, draw_rectified_pair

__all__ = ["draw_disparity", "draw_rectified_pair"]
