"""The one parameter set: paper defaults, dotted-key overrides, validation errors naming the key."""

import json
import re

import numpy as np
import pytest

from robust_core.errors import UserError
from robust_core.params import KC_MOVING, KC_STATIC, ParameterError, SimParams


def test_defaults_are_the_papers_static_scan_settings():
    p = SimParams().validate()
    # Fig. 8 (static) and Fig. 9 (moving) stiffness, delta_z 40 mm, g 30 mm, switch radius 3 mm
    assert KC_STATIC == (3000.0, 3000.0, 200.0, 150.0, 10.0, 150.0)
    assert KC_MOVING == (3000.0, 3000.0, 100.0, 150.0, 150.0, 150.0)
    assert p.impedance.Kc == KC_STATIC
    assert p.motion.delta_z_m == 0.040 and p.planning.g_m == 0.030 and p.motion.switch_radius_m == 0.003
    # images: 256 x 460 px over 38 x 70 mm (eq. 2's w and h), 20 Hz
    assert p.image.pixel_width_m == pytest.approx(0.038 / 256)
    assert p.image.pixel_height_m == pytest.approx(0.070 / 460)
    assert p.image.frame_rate_Hz == 20.0
    assert p.impedance.torque_rate_limit_Nm_per_s == 1000.0


def test_eq8_damping_by_hand():
    Kd = SimParams().impedance.Kd_eq8
    np.testing.assert_allclose(
        Kd, [2 * 3000**0.5, 2 * 3000**0.5, 2 * 200**0.5, 2 * 150**0.5, 2 * 10**0.5, 2 * 150**0.5]
    )
    assert Kd[2] == pytest.approx(28.2843, abs=1e-4)


def test_tool_transforms():
    t = SimParams().tool
    np.testing.assert_allclose(t.T_F_U[:3, 3], t.p_F_U_m)
    np.testing.assert_allclose(t.T_F_C[:3, 3], t.p_F_C_m)
    np.testing.assert_allclose(t.T_F_U[:3, :3], t.T_F_C[:3, :3])  # R_F_U = R_F_C (Section II.A)
    # the holder turns about z_F by mount_yaw: -105 deg takes x_F to (cos, sin, 0)(-105 deg)
    assert t.mount_yaw_rad == pytest.approx(np.radians(-105.0))
    c, s = np.cos(np.radians(-105.0)), np.sin(np.radians(-105.0))
    np.testing.assert_allclose(t.T_F_U[:3, :3] @ [1.0, 0.0, 0.0], [c, s, 0.0], atol=1e-15)
    np.testing.assert_allclose(t.T_F_U[:3, :3] @ [0.0, 0.0, 1.0], [0.0, 0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(SimParams().with_values({"tool.mount_yaw_rad": 0.0}).tool.T_F_C[:3, :3], np.eye(3))
    with pytest.raises(ParameterError, match="tool.mount_yaw_rad"):
        SimParams().with_values({"tool.mount_yaw_rad": float("nan")})


def test_with_values_coerces_and_leaves_the_original():
    base = SimParams()
    p = base.with_values(
        {
            "impedance.Kc": "1,2,3,4,5,6",
            "motion.delta_z_m": "0.08",
            "planning.min_normal_neighbours": "12",
            "contact.model": "hunt-crossley",
            "tool.p_F_U_m": [0.0, 0.0, 0.2],
        }
    )
    assert p.impedance.Kc == (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
    assert p.motion.delta_z_m == 0.08 and isinstance(p.motion.delta_z_m, float)
    assert p.planning.min_normal_neighbours == 12 and isinstance(p.planning.min_normal_neighbours, int)
    assert p.contact.model == "hunt-crossley" and p.tool.p_F_U_m == (0.0, 0.0, 0.2)
    assert base.impedance.Kc == KC_STATIC and base.motion.delta_z_m == 0.04
    assert p.flat()["motion.delta_z_m"] == 0.08


def test_kc_axis_keys_set_one_diagonal_entry():
    p = SimParams().with_values({"impedance.Kz": 100})
    assert p.impedance.Kc == (3000.0, 3000.0, 100.0, 150.0, 10.0, 150.0)


def test_json_round_trip():
    p = SimParams().with_values({"impedance.Kc": KC_MOVING, "motion.delta_z_m": 0.08})
    back = SimParams.from_dict(json.loads(p.to_json()))
    assert back == p


@pytest.mark.parametrize(
    "values, match",
    [
        ({"nope.x": 1}, "unknown parameter 'nope.x'"),
        ({"impedance": 1}, "unknown parameter 'impedance'"),
        ({"impedance.Kq": 1}, "unknown parameter 'impedance.Kq'; impedance has"),
        ({"impedance.Kc": "1,2,3"}, "impedance.Kc needs 6 values, got 3"),
        ({"impedance.Kc": "1,2,3,4,5,x"}, "impedance.Kc"),
        ({"impedance.Kc": [1, 2, 3, 4, 5, -6]}, "impedance.Kc must be >= 0"),
        ({"impedance.damping": "heavy"}, "impedance.damping must be 'eq8' or 'critical'"),
        ({"planning.g_m": 0}, "planning.g_m must be > 0"),
        ({"planning.g_m": "nan"}, "planning.g_m must be finite"),
        ({"planning.min_normal_neighbours": 2.5}, "planning.min_normal_neighbours must be an integer"),
        ({"planning.min_normal_neighbours": 2}, "planning.min_normal_neighbours must be >= 3"),
        ({"motion.switch_radius_m": "abc"}, "motion.switch_radius_m must be a number"),
        ({"contact.n_face_samples": 1}, "contact.n_face_samples must be >= 2"),
        ({"tool.mass_kg": -1}, "tool.mass_kg must be > 0"),
        ({"camera.noise_seed": -1}, "camera.noise_seed must be >= 0, got -1"),
        ({"camera.noise_seed": 2**31}, "camera.noise_seed must be <= 2147483647, got 2147483648"),
        ({"contact.n_face_samples": 4097}, "contact.n_face_samples must be <= 4096, got 4097"),
        ({"camera.noise_seed": 1.5}, "camera.noise_seed must be an integer, got 1.5"),
    ],
)
def test_bad_values_name_the_key(values, match):
    with pytest.raises(ParameterError, match=match.replace("(", r"\(").replace(")", r"\)")):
        SimParams().with_values(values)
    assert issubclass(ParameterError, UserError)


def test_a_flag_that_is_neither_true_nor_false_is_refused():
    from robust_core.params import _coerce

    assert _coerce("x.flag", False, "Yes") is True and _coerce("x.flag", True, " off ") is False
    with pytest.raises(ParameterError, match="x.flag must be true or false, got 'ture'"):
        _coerce("x.flag", False, "ture")  # was silently False


def test_camera_noise_seed_defaults_to_the_one_capture_and_takes_sweep_values():
    assert SimParams().camera.noise_seed == 0
    # a sweep axis hands floats, --set strings
    assert SimParams().with_values({"camera.noise_seed": 7.0}).camera.noise_seed == 7
    assert SimParams().with_values({"camera.noise_seed": "12"}).camera.noise_seed == 12
    assert (
        SimParams.from_dict(json.loads(SimParams().with_values({"camera.noise_seed": 3}).to_json())).camera.noise_seed
        == 3
    )


def _declared():
    """(key, field, its default, its declared domain) of every parameter, from the declarations."""
    import dataclasses

    from robust_core.params import field_domain

    p = SimParams()
    for g in dataclasses.fields(p):
        obj = getattr(p, g.name)
        for f in dataclasses.fields(obj):
            yield f"{g.name}.{f.name}", getattr(obj, f.name), field_domain(f)


def _outside(bound, open_, below: bool, integer: bool):
    """The nearest value the declaration excludes on that side of ``bound``."""
    if open_:
        return bound
    step = 1 if integer else max(abs(bound) * 1e-6, 1e-9)
    return bound - step if below else bound + step


@pytest.mark.parametrize("key, default, dom", list(_declared()), ids=[k for k, _, _ in _declared()])
def test_every_declared_range_is_enforced(key, default, dom):
    # iterates over the declarations: each min/max, choice set, tuple length and bool is refused
    # just outside, with the key in the message; no range is written a second time in validate()
    def refused(value):
        with pytest.raises(ParameterError, match=re.escape(key)):
            SimParams().with_values({key: value})

    integer = isinstance(default, int) and not isinstance(default, bool)
    width = len(default) if isinstance(default, tuple) else None
    as_value = (lambda x: [x] * width) if width else (lambda x: x)
    if "choices" in dom:
        refused("not-a-choice")
        return
    if isinstance(default, bool):
        refused(2)
        return
    if isinstance(default, str):
        return
    if width:
        refused(list(default) + [list(default)[0]])
    refused(as_value(float("inf")))
    for side, below in (("min", True), ("max", False)):
        if dom.get(side) is None:
            continue
        bound = dom[side]
        refused(as_value(_outside(bound, dom.get(f"{side}_open", False), below, integer)))
        if not dom.get(f"{side}_open", False) and key not in _CROSS_FIELD:
            SimParams().with_values({key: as_value(bound)})  # a closed bound itself is inside


_CROSS_FIELD = {"impedance.control_period_s"}
"""Keys whose bound value itself breaks a rule between fields (plant_step_s <= control_period_s)."""
