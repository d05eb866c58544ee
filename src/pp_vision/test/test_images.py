"""Image encodings in and out of the detector: Bayer mosaics (ROS names vs OpenCV's codes),
mono8 luminance, rgb8, the message adapters, malformed images named by their field."""

import array

import cv2
import numpy as np
import pytest
from builtin_interfaces.msg import Time

from pp_vision.adapters import bgr_to_image_msg, image_from_msg
from pp_vision.detector import BallDetector
from pp_vision.images import BAYER_RB, BAYER_TO_BGR, ENCODINGS, from_bgr, to_bgr

BAYERS = sorted(BAYER_TO_BGR)
#: every OpenCV bilinear Bayer-to-BGR code, to show that only the mapped one fits
CV_CODES = {cv2.COLOR_BayerBG2BGR, cv2.COLOR_BayerGB2BGR, cv2.COLOR_BayerRG2BGR,
            cv2.COLOR_BayerGR2BGR}


def gradient(h=48, w=64):
    """A BGR image whose channels are linear in u and v (bilinear demosaicing is exact)."""
    v, u = np.mgrid[0:h, 0:w]
    return np.stack([40 + 2 * u, 90 + v, 220 - u - v], axis=2).astype(np.uint8)


def disc(centre, radius=6.0, shape=(120, 160), bg=(105, 52, 14), colour=(0, 115, 250),
         ss=8):
    """An antialiased disc (supersampled coverage) of `colour` on `bg`, BGR uint8."""
    h, w = shape
    sub = (np.arange(ss) + 0.5) / ss - 0.5
    ys = (np.arange(h)[:, None] + sub).reshape(-1)
    xs = (np.arange(w)[:, None] + sub).reshape(-1)
    inside = (xs[None, :] - centre[0]) ** 2 + (ys[:, None] - centre[1]) ** 2 <= radius ** 2
    a = inside.reshape(h, ss, w, ss).mean(axis=(1, 3))[:, :, None]
    img = np.asarray(bg, float) * (1 - a) + np.asarray(colour, float) * a
    return np.rint(img).astype(np.uint8)


def fields(data, encoding):
    """(data, width, height, encoding, step) of an unpadded image array."""
    return data.tobytes(), data.shape[1], data.shape[0], encoding, data.shape[1] * (
        3 if data.ndim == 3 else 1)


@pytest.mark.parametrize('encoding', BAYERS)
def test_bayer_mosaic_keeps_the_filtered_channel(encoding):
    img = gradient()
    m = from_bgr(img, encoding)
    assert m.shape == img.shape[:2] and m.dtype == np.uint8
    (rr, rc), (br, bc) = BAYER_RB[encoding]
    for r in range(2):
        for c in range(2):
            ch = 2 if (r, c) == (rr, rc) else 0 if (r, c) == (br, bc) else 1
            np.testing.assert_array_equal(m[r::2, c::2], img[r::2, c::2, ch])
    # the ROS name says where R sits: bayer_rggb8 has it at (0, 0)
    assert encoding[6:10][2 * rr + rc] == 'r' and encoding[6:10][2 * br + bc] == 'b'


@pytest.mark.parametrize('encoding', BAYERS)
def test_bayer_round_trip_uses_the_matching_opencv_code(encoding):
    img = gradient()
    out = to_bgr(*fields(from_bgr(img, encoding), encoding))
    assert out.shape == img.shape
    inner = (slice(2, -2), slice(2, -2))
    np.testing.assert_array_equal(out[inner], img[inner])
    # each of the three other OpenCV codes swaps R and B or misplaces G: far off
    mosaic = from_bgr(img, encoding)
    for code in CV_CODES - {BAYER_TO_BGR[encoding]}:
        wrong = cv2.cvtColor(mosaic, code)
        assert np.abs(wrong[inner].astype(int) - img[inner]).max() > 50


def test_rggb_is_opencvs_bayer_bg_as_in_cv_bridge():
    assert BAYER_TO_BGR['bayer_rggb8'] == cv2.COLOR_BayerBG2BGR
    assert BAYER_TO_BGR['bayer_bggr8'] == cv2.COLOR_BayerRG2BGR
    assert BAYER_TO_BGR['bayer_gbrg8'] == cv2.COLOR_BayerGR2BGR
    assert BAYER_TO_BGR['bayer_grbg8'] == cv2.COLOR_BayerGB2BGR


@pytest.mark.parametrize('encoding', BAYERS + ['bgr8', 'rgb8'])
def test_ball_found_at_the_same_place_after_the_round_trip(encoding):
    img = disc((70.3, 50.6))
    ref = BallDetector().detect(img)
    out = to_bgr(*fields(from_bgr(img, encoding), encoding))
    d = BallDetector().detect(out)
    assert ref.found and d.found
    # bilinear demosaicing blurs the colour edge a little unevenly around the disc
    tol = 0.25 if encoding in BAYER_TO_BGR else 0.1
    assert np.hypot(d.u - 70.3, d.v - 50.6) < tol, (d.u, d.v)
    assert d.radius == pytest.approx(ref.radius, rel=0.1)


def test_mono8_is_the_luminance():
    img = gradient()
    m = from_bgr(img, 'mono8')
    lum = 0.114 * img[:, :, 0] + 0.587 * img[:, :, 1] + 0.299 * img[:, :, 2]
    assert m.shape == img.shape[:2]
    assert np.abs(m - lum).max() <= 1.0
    np.testing.assert_array_equal(to_bgr(*fields(m, 'mono8')), m)     # kept 2-D


def test_rgb8_reverses_the_channels():
    img = gradient()
    np.testing.assert_array_equal(from_bgr(img, 'rgb8'), img[:, :, ::-1])
    np.testing.assert_array_equal(to_bgr(*fields(from_bgr(img, 'rgb8'), 'rgb8')), img)
    np.testing.assert_array_equal(from_bgr(img, 'bgr8'), img)


@pytest.mark.parametrize('encoding', sorted(ENCODINGS))
def test_image_message_round_trip(encoding):
    img = gradient()
    msg = bgr_to_image_msg(img, Time(sec=7, nanosec=11), 'cam_left_optical', encoding)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (7, 11)
    assert msg.header.frame_id == 'cam_left_optical' and msg.encoding == encoding
    assert (msg.width, msg.height) == (64, 48)
    assert msg.step == 64 * ENCODINGS[encoding] and len(msg.data) == msg.step * msg.height
    out = image_from_msg(msg)
    if encoding == 'mono8':
        np.testing.assert_array_equal(out, from_bgr(img, 'mono8'))
    else:
        np.testing.assert_array_equal(out[2:-2, 2:-2], img[2:-2, 2:-2])


def test_bayer_rows_with_padding_and_other_buffers():
    m = from_bgr(gradient(), 'bayer_rggb8')
    padded = np.zeros((48, 70), np.uint8)
    padded[:, :64] = m
    out = to_bgr(padded.tobytes(), 64, 48, 'bayer_rggb8', 70)
    np.testing.assert_array_equal(out, to_bgr(*fields(m, 'bayer_rggb8')))
    buf = array.array('B', m.tobytes())             # what rclpy hands a subscriber
    np.testing.assert_array_equal(to_bgr(buf, 64, 48, 'bayer_rggb8', 64), out)


@pytest.mark.parametrize('kwargs, field', [
    (dict(encoding='bayer_rggb16'), 'encoding'),
    (dict(encoding='yuv422'), 'encoding'),
    (dict(encoding=''), 'encoding'),
    (dict(width=5, step=5, data=b'\0' * 20), 'width, height'),     # odd side
    (dict(height=3, data=b'\0' * 18), 'width, height'),
    (dict(data=b'\0' * 23), 'data'),                                # not step x height
    (dict(data=b'\0' * 25), 'data'),
    (dict(step=5), 'step'),                                         # less than the width
])
def test_malformed_bayer_fields_are_named(kwargs, field):
    args = dict(data=b'\0' * 24, width=6, height=4, encoding='bayer_rggb8', step=6)
    args.update(kwargs)
    with pytest.raises(ValueError, match=f'^{field}'):
        to_bgr(**args)


def test_image_from_msg_names_the_malformed_field():
    msg = bgr_to_image_msg(gradient(), Time(), 'cam', 'bayer_grbg8')
    msg.data = msg.data[:100]
    with pytest.raises(ValueError, match='^data'):
        image_from_msg(msg)
    msg = bgr_to_image_msg(gradient(), Time(), 'cam', 'mono8')
    msg.encoding = 'mono16'
    with pytest.raises(ValueError, match='^encoding'):
        image_from_msg(msg)


def test_from_bgr_refuses_what_no_camera_sends():
    with pytest.raises(ValueError, match='^encoding'):
        from_bgr(gradient(), 'bayer_rggb16')
    with pytest.raises(ValueError, match='^image'):
        from_bgr(gradient()[:, :, 0], 'mono8')                    # already mono
    with pytest.raises(ValueError, match='^image'):
        from_bgr(gradient(47, 64), 'bayer_bggr8')                 # odd height
    with pytest.raises(ValueError, match='^image'):
        from_bgr(gradient().astype(np.float32), 'bgr8')
