"""The positioning-accuracy experiment of Fig. 7: localise the 20 shafts of the gelatin phantom
in US images, map them to B with eq. (2) and compare with the fabricated positions.

Protocol: one image per column of shafts (4 columns x 5 shafts = 20 points), the probe on the
block's top face, image plane across the shafts (x_U along x_B, z_U down), at a different y per
column so the points spread through the block. Each error is the distance between the shaft
centre found in the image and mapped by eq. (2) with the *reported* flange pose and the
*calibrated* T_F_U, and the true shaft axis point in the *true* image plane.

Error sources (each a parameter with a documented default; the paper's error is "cumulative:
robot positioning, robot-to-probe calibration, image reconstruction parameters and in-image
localisation"):

- robot pose noise: the reported flange pose differs from the true one by a random translation
  (sigma per axis, default 0.3 mm) and rotation (default 0.05 deg per axis), fresh per image;
  the Panda's repeatability is +-0.1 mm, its absolute accuracy a few tenths of a millimetre;
- probe calibration error: T_F_U used for eq. (2) is the *calibrated* one, one per experiment.
  ``calibration='foundation'`` (default): the system calibration of robust_core.robot.calibration,
  simulated afresh with the experiment's seed, as Section II.A does it: the probe origin p_F_U
  from a pivot calibration, the orientation R_F_U = R_F_C from the hand-eye calibration
  (cv2.calibrateHandEye, Tsai). ``calibration='sigma'``: a random offset of
  ``calib_error_m`` / ``calib_error_rad`` per axis (0.5 mm, 0.3 deg: typical of US probe
  calibration). A given ``T_F_U_est`` overrides both;
- speed of sound: the scanner assumes 1540 m/s, a gelatin-water phantom carries ~1520 m/s
  (default), so depths are displayed 1.3 % too deep;
- in-image localisation: the centroid of each anechoic disc found by thresholding the smoothed
  image (:func:`find_shafts`), on the simulated speckle.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from .errors import UserError
from .geometry.frames import inv_T, make_T, pixel_to_base
from .imaging.ultrasound import SPEED_OF_SOUND_M_PER_S, BModeSimulator, get_settings
from .paper_values import PAPER
from .params import ImageParams, ToolParams
from .scene.phantom import GelatinPhantom, gelatin_phantom

_PAPER_ERR = PAPER["positioning_error_mm"]

__all__ = [
    "AccuracyParams",
    "AccuracyResult",
    "shaft_scan_poses",
    "find_shafts",
    "run_accuracy",
    "run_accuracy_repeats",
    "calibrated_T_F_U",
    "perturb",
]


@dataclass(frozen=True)
class AccuracyParams:
    """Error sources of the accuracy experiment (defaults: module doc)."""

    pose_noise_m: float = 3e-4
    """Robot pose noise, translation, sigma per axis (m)."""
    pose_noise_rad: float = float(np.deg2rad(0.05))
    """Robot pose noise, rotation, sigma per axis (rad)."""
    calib_error_m: float = 5e-4
    """Probe calibration error of T_F_U, translation, sigma per axis (m)."""
    calib_error_rad: float = float(np.deg2rad(0.3))
    """Probe calibration error of T_F_U, rotation, sigma per axis (rad)."""
    speed_of_sound_m_per_s: float = 1520.0
    """True speed of sound in the gelatin (the scanner assumes SPEED_OF_SOUND_M_PER_S)."""
    calibration: str = "foundation"
    """'foundation' (pivot + hand-eye of robust_core.robot.calibration), 'sigma' (calib_error_*) or
    'none' (T_F_U exact)."""
    seed: int = 0
    settings: str = "setting1"
    press_m: float = 5e-4
    """How far the probe face sits below the gelatin's top (keeps the whole face in contact)."""

    def validate(self) -> "AccuracyParams":
        for name in ("pose_noise_m", "pose_noise_rad", "calib_error_m", "calib_error_rad"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise UserError(f"accuracy parameter {name} must be >= 0, got {v!r}")
        if not (np.isfinite(self.speed_of_sound_m_per_s) and self.speed_of_sound_m_per_s > 0):
            raise UserError(
                f"accuracy parameter speed_of_sound_m_per_s must be > 0, got {self.speed_of_sound_m_per_s!r}"
            )
        if self.calibration not in ("foundation", "sigma", "none"):
            raise UserError(
                f"accuracy parameter calibration must be 'foundation', 'sigma' or 'none', got {self.calibration!r}"
            )
        get_settings(self.settings)
        return self

    @classmethod
    def ideal(cls, **kw) -> "AccuracyParams":
        """No pose noise, no calibration error, matched speed of sound (``kw`` overrides)."""
        base = dict(
            pose_noise_m=0.0,
            pose_noise_rad=0.0,
            calib_error_m=0.0,
            calib_error_rad=0.0,
            calibration="none",
            speed_of_sound_m_per_s=SPEED_OF_SOUND_M_PER_S,
        )
        base.update(kw)
        return cls(**base)


@dataclass
class AccuracyResult:
    errors_m: np.ndarray
    """(n,) Euclidean error of each localised shaft (m)."""
    found_B_m: np.ndarray
    """(n, 3) localised shaft centres in B (m)."""
    truth_B_m: np.ndarray
    """(n, 3) true shaft axis points in the true image planes (m)."""
    n_expected: int
    images: list = field(default_factory=list)
    """The B-mode images, one per pose."""

    @property
    def mean_error_m(self) -> float:
        return float(np.mean(self.errors_m))

    @property
    def std_error_m(self) -> float:
        return float(np.std(self.errors_m, ddof=1)) if self.errors_m.size > 1 else 0.0

    def summary(self) -> dict:
        return {
            "mean_error_mm": self.mean_error_m * 1e3,
            "std_error_mm": self.std_error_m * 1e3,
            "max_error_mm": float(np.max(self.errors_m)) * 1e3,
            "n_points": int(self.errors_m.size),
            "n_expected": self.n_expected,
            "paper_mean_error_mm": _PAPER_ERR.value,
            "paper_std_error_mm": _PAPER_ERR.spread,
        }


def perturb(T: np.ndarray, sigma_m: float, sigma_rad: float, rng: np.random.Generator) -> np.ndarray:
    """T composed with a random rigid motion in its own frame (Gaussian per axis)."""
    dR = Rotation.from_rotvec(rng.normal(0.0, sigma_rad, 3)).as_matrix() if sigma_rad > 0 else np.eye(3)
    dp = rng.normal(0.0, sigma_m, 3) if sigma_m > 0 else np.zeros(3)
    return T @ make_T(dR, dp)


def shaft_scan_poses(phantom: GelatinPhantom, T_F_U: np.ndarray, press_m: float = 5e-4) -> tuple[np.ndarray, list]:
    """(4, 4, 4) true flange poses, one above each column of 5 shafts, and the shaft indices
    each image should show. The probe looks straight down, x_U = +x_B."""
    cy = phantom.centre_xy_m[1]
    ys = cy + np.array([-0.03, -0.01, 0.01, 0.03])
    R = np.diag([1.0, -1.0, -1.0])
    poses, groups = [], []
    for i in range(4):
        idx = list(range(5 * i, 5 * i + 5))
        x = float(np.mean(phantom.shafts_xz_m[idx, 0]))
        T_B_U = make_T(R, [x, ys[i], phantom.top_z_m - press_m])
        poses.append(T_B_U @ inv_T(T_F_U))
        groups.append(idx)
    return np.stack(poses), groups


def find_shafts(
    img: np.ndarray, image: ImageParams = ImageParams(), diameter_m: float = 0.005, smooth_px: float = 3.0
) -> np.ndarray:
    """(k, 2) centres (column, row), in pixels, of the anechoic discs in a B-mode image:
    Gaussian smoothing, a threshold at 40 % of each row's median grey (the background brightens
    or darkens with depth when TGC and the medium's attenuation differ), connected components
    whose area is 40-160 % of the disc's and whose box is roughly square, area centroids."""
    g = cv2.GaussianBlur(img.astype(np.float32), (0, 0), smooth_px)
    valid = img.any(axis=0)
    if not valid.any():
        return np.zeros((0, 2))
    med = np.median(g[:, valid], axis=1, keepdims=True)
    dark = ((g < 0.4 * med) & valid[None, :]).astype(np.uint8)
    n, lab, stats, cent = cv2.connectedComponentsWithStats(dark, connectivity=8)
    area0 = np.pi * (diameter_m / 2) ** 2 / (image.pixel_width_m * image.pixel_height_m)
    out = []
    for k in range(1, n):
        x, y, w, h, a = stats[k]
        if not (0.4 * area0 <= a <= 1.6 * area0):
            continue
        wm, hm = w * image.pixel_width_m, h * image.pixel_height_m
        if not (0.6 < wm / hm < 1.6) or x == 0 or y == 0 or x + w >= img.shape[1] or y + h >= img.shape[0]:
            continue
        out.append(cent[k])
    return np.array(out, dtype=float).reshape(-1, 2)


def calibrated_T_F_U(params: AccuracyParams, tool: ToolParams, rng: np.random.Generator) -> np.ndarray:
    """The T_F_U eq. (2) uses: see AccuracyParams.calibration."""
    T_F_U = tool.T_F_U
    if params.calibration == "none":
        return T_F_U.copy()
    if params.calibration == "sigma":
        return perturb(T_F_U, params.calib_error_m, params.calib_error_rad, rng)
    from .robot.calibration import calibrate_hand_eye, pivot_calibration, simulate_hand_eye_data, simulate_pivot_data

    he = simulate_hand_eye_data(tool, seed=params.seed)
    T_F_C_est = calibrate_hand_eye(he.T_B_F, he.T_C_T)
    T_B_F_piv, _ = simulate_pivot_data(tool, seed=params.seed + 1000)
    p_est = pivot_calibration(T_B_F_piv).p_F_U
    # R_F_U = R_F_C (Section II.A): the probe inherits the camera's calibrated orientation,
    # expressed relative to the true mounting so that only the calibration error enters
    R_err = tool.T_F_C[:3, :3].T @ T_F_C_est[:3, :3]
    return make_T(T_F_U[:3, :3] @ R_err, p_est)


def _axis_in_plane(phantom: GelatinPhantom, i: int, T_B_U: np.ndarray) -> np.ndarray:
    """Where shaft i's axis (a line along y_B) crosses the true image plane (normal y_U)."""
    n, o = T_B_U[:3, 1], T_B_U[:3, 3]
    sx, sz = phantom.shafts_xz_m[i]
    if abs(n[1]) < 1e-9:
        raise UserError("accuracy: image plane parallel to the shafts")
    y = o[1] - (n[0] * (sx - o[0]) + n[2] * (sz - o[2])) / n[1]
    return phantom.shaft_points_B(y)[i]


def run_accuracy(
    params: AccuracyParams = AccuracyParams(),
    phantom: GelatinPhantom | None = None,
    tool: ToolParams = ToolParams(),
    image: ImageParams = ImageParams(),
    T_F_U_est: np.ndarray | None = None,
) -> AccuracyResult:
    """Run the Fig. 7 experiment; see the module doc for the error model."""
    params.validate()
    phantom = gelatin_phantom() if phantom is None else phantom
    rng = np.random.default_rng(params.seed)
    T_F_U = tool.T_F_U
    if T_F_U_est is None:
        T_F_U_est = calibrated_T_F_U(params, tool, rng)
    poses, groups = shaft_scan_poses(phantom, T_F_U, params.press_m)
    # the scanner maps echo time to depth with 1540 m/s: displayed depth d' = d c0 / c_true,
    # so rows are formed at true depths scaled by c_true / c0
    render = replace(image, depth_m=image.depth_m * params.speed_of_sound_m_per_s / SPEED_OF_SOUND_M_PER_S)
    settings = get_settings(params.settings)
    sim = BModeSimulator(phantom, replace(settings, seed=settings.seed + params.seed), render)
    found, truth, imgs = [], [], []
    for T_true, idx in zip(poses, groups):
        T_B_U = T_true @ T_F_U
        img = sim.frame(T_B_U)
        imgs.append(img)
        T_meas = perturb(T_true, params.pose_noise_m, params.pose_noise_rad, rng)
        cr = find_shafts(img, image, phantom.diameter_m)
        if cr.size == 0:
            continue
        p = pixel_to_base(
            T_meas, T_F_U_est, cr[:, 0], cr[:, 1], image.pixel_width_m, image.pixel_height_m, image.width_m
        )
        true_pts = np.stack([_axis_in_plane(phantom, i, T_B_U) for i in idx])
        # associate detections with shafts in the image (bookkeeping, not measurement): where
        # each true shaft appears, by the true pose and the displayed-depth scale
        p_U = (true_pts - T_B_U[:3, 3]) @ T_B_U[:3, :3]
        c_true = (p_U[:, 0] + image.width_m / 2) / image.pixel_width_m
        r_true = p_U[:, 2] / render.pixel_height_m
        d = np.hypot(cr[:, None, 0] - c_true[None, :], cr[:, None, 1] - r_true[None, :])
        radius_px = phantom.diameter_m / 2 / image.pixel_width_m
        used = set()
        for j in np.argsort(d.min(axis=1)):
            i = int(np.argmin(d[j]))
            if d[j, i] < radius_px and i not in used:
                used.add(i)
                found.append(p[j])
                truth.append(true_pts[i])
    if not found:
        raise UserError("accuracy: no shaft was found in the images")
    found_a, truth_a = np.array(found), np.array(truth)
    return AccuracyResult(
        errors_m=np.linalg.norm(found_a - truth_a, axis=1),
        found_B_m=found_a,
        truth_B_m=truth_a,
        n_expected=sum(len(g) for g in groups),
        images=imgs,
    )


def run_accuracy_repeats(params: AccuracyParams = AccuracyParams(), repeats: int = 10, **kw) -> dict:
    """The experiment repeated with seeds seed .. seed+repeats-1 (a fresh calibration error and
    fresh pose noise each time: different days, different calibrations); errors pooled."""
    if repeats < 1:
        raise UserError(f"accuracy: repeats must be >= 1, got {repeats}")
    runs = [run_accuracy(replace(params, seed=params.seed + k), **kw) for k in range(repeats)]
    err = np.concatenate([r.errors_m for r in runs])
    return {
        "mean_error_mm": float(np.mean(err)) * 1e3,
        "std_error_mm": float(np.std(err, ddof=1)) * 1e3 if err.size > 1 else 0.0,
        "max_error_mm": float(np.max(err)) * 1e3,
        "n_points": int(err.size),
        "n_expected": int(sum(r.n_expected for r in runs)),
        "repeats": repeats,
        "per_repeat_mean_error_mm": [r.mean_error_m * 1e3 for r in runs],
        "paper_mean_error_mm": _PAPER_ERR.value,
        "paper_std_error_mm": _PAPER_ERR.spread,
        "params": {k: (float(v) if isinstance(v, float) else v) for k, v in params.__dict__.items()},
    }
