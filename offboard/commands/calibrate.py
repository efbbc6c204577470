"""`offboard calibrate FOLDER --board chessboard:COLSxROWS:SQUARE_M -o calib.yaml`: intrinsic
calibration from images of a board (COLSxROWS = inner corners, as cv2.findChessboardCorners
counts them; or charuco:COLSxROWS:SQUARE_M:MARKER_M[:DICT] with squares). Writes an OpenCV
calibration file (camera_matrix, distortion_coefficients, image_width, image_height) and
prints the RMS reprojection error. Exit 2: bad board, folder, or too few views.
"""

from __future__ import annotations

import argparse
import sys

HELP = "calibrate the camera from a folder of board images"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("folder", help="folder of board images (or a video file)")
    p.add_argument("--board", required=True, help="chessboard:COLSxROWS:SQUARE_M or charuco:COLSxROWS:SQUARE_M:MARKER_M[:DICT]")
    p.add_argument("-o", "--output", required=True, metavar="calib.yaml", help="calibration file to write (.yaml or .xml)")
    p.add_argument("--fisheye", action="store_true", help="fit OpenCV's fisheye (equidistant) model instead of radial-tangential")


def run(args) -> int:
    from offboard.vision.calibration import calibrate, parse_board, save_calibration
    from offboard.vision.sources import open_frames

    board = parse_board(args.board)
    frames = list(open_frames(args.folder))
    images = [f.image for f in frames if f.image is not None]
    if len(images) < len(frames):
        print(f"offboard calibrate: {len(frames) - len(images)} unreadable image(s) skipped", file=sys.stderr)
    cam, rms, used = calibrate(images, board, "fisheye" if args.fisheye else "pinhole")
    save_calibration(args.output, cam, rms)
    K = cam.camera_matrix
    print(f"board found in {used} of {len(images)} image(s); {cam.width_px}x{cam.height_px}")
    print(f"fx {K[0, 0]:.2f} fy {K[1, 1]:.2f} cx {K[0, 2]:.2f} cy {K[1, 2]:.2f} px; "
          f"distortion ({cam.model}) {', '.join(f'{d:.5f}' for d in cam.dist_coeffs)}")
    print(f"RMS reprojection error: {rms:.3f} px")
    print(f"wrote {args.output}")
    return 0
