"""The Device: a Pinocchio model of the exoskeleton, its adjustment axes and measurement chains."""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from exodesign._resources import urdf_dir
from exodesign.device.build_checks import check_arm, check_scopes
from exodesign.device.cache import DerivedGeometry, read_cache
from exodesign.device.chain import ArmChain
from exodesign.device.inverse import invert_chain
from exodesign.device.spec import SIDES, AdjustmentAxis, ArmSpec, DeviceSpec, Side, read_spec
from exodesign.device.urdf import JointInfo, captured_stderr_fd, one_dof_axis, urdf_joints
from exodesign.exceptions import DeviceError
from exodesign.reading import check_regular_file
from exodesign.typing import FloatArray

if TYPE_CHECKING:
    import pinocchio as pin

Setting = Mapping[str, float]

DEFAULT_DEVICE = "lucy_like.toml"
_BOUND_TOL = 1e-9


class PerSide(dict[Side, Any]):
    """Per-arm values of a device; asking for an arm it does not have is a named error."""

    def __init__(self, device_path: Path, items: Mapping[Side, Any]) -> None:
        super().__init__(items)
        self._device_path = device_path

    def __missing__(self, side: str) -> Any:
        have = " and ".join(self) + (" only" if len(self) == 1 else "")
        raise DeviceError(f"{self._device_path}: the device has no {side} arm (it has {have})")


class Device:
    """A shoulder exoskeleton: Pinocchio model, adjustment axes, per-arm RRP measurement chain.

    Settings are mappings axis name → value in SI (m for sliders, rad for rotary adjustments);
    axes left out of a setting take their centred value.

    A spec with a current ``NAME.kinematics.json`` beside it (the packaged device's) takes the
    axes and chains Pinocchio derived from it from there (:mod:`exodesign.device.cache`), and
    builds the Pinocchio model (``model``, ``data``) only when something asks for it.
    """

    def __init__(self, spec: DeviceSpec, *, use_cache: bool = True) -> None:
        self.spec = spec
        self.name = spec.name
        self.path = spec.path
        self.urdf_path = spec.urdf
        self.l_init = spec.l_init
        self._model: pin.Model | None = None
        self._data: pin.Data | None = None
        if not spec.urdf.is_file():
            raise DeviceError(f"{spec.path}: URDF file {spec.urdf} does not exist")
        self.arms: dict[Side, ArmSpec] = dict(spec.arms)
        self.sides: tuple[Side, ...] = spec.sides
        """The arms the device has (``SIDES`` order): both, or one for a one-arm device."""
        cached = read_cache(spec) if use_cache else None
        if cached is not None:
            self._restore(cached)
            return
        import pinocchio as pin

        joints_doc = urdf_joints(spec.urdf)
        self._model = self._build_model()
        pin.forwardKinematics(self.model, self.data, pin.neutral(self.model))
        self.axes: tuple[AdjustmentAxis, ...] = self._build_axes(joints_doc)
        self._axis_index = {a.name: i for i, a in enumerate(self.axes)}
        self._axis_q = [self.model.joints[self.model.getJointId(a.joint)].idx_q for a in self.axes]
        self._axis_v = [self.model.joints[self.model.getJointId(a.joint)].idx_v for a in self.axes]
        self._chains: dict[Side, ArmChain] = {}
        self._reading_limits: dict[Side, dict[str, tuple[float, float]]] = {}
        self._kcf_frame_id: dict[Side, int] = {}
        for side in self.sides:
            check_arm(self, side, joints_doc)
        check_scopes(self)

    def _restore(self, cached: DerivedGeometry) -> None:
        """Take what a Pinocchio build derived from the cache (the model is built on demand)."""
        self.axes = cached.axes
        self._axis_index = {a.name: i for i, a in enumerate(self.axes)}
        self._axis_q = list(cached.axis_q)
        self._axis_v = list(cached.axis_v)
        self._chains = dict(cached.chains)
        self._reading_limits = {s: dict(v) for s, v in cached.reading_limits.items()}
        self._kcf_frame_id = dict(cached.kcf_frame_id)

    def _build_model(self) -> pin.Model:
        import pinocchio as pin

        try:
            with captured_stderr_fd() as parser_says:
                return pin.buildModelFromUrdf(str(self.urdf_path))
        except (RuntimeError, ValueError) as exc:
            why = next((ln for ln in parser_says if ln.startswith("Error:")), str(exc))
            raise DeviceError(f"{self.urdf_path}: Pinocchio cannot build a model "
                              f"({' '.join(why.split())})") from exc

    @property
    def model(self) -> pin.Model:
        """The Pinocchio model (built from the URDF when first asked for)."""
        if self._model is None:
            self._model = self._build_model()
        return self._model

    @property
    def data(self) -> pin.Data:
        """The Pinocchio data this device computes in (created with the model)."""
        if self._data is None:
            self._data = self.model.createData()
        return self._data

    # ------------------------------------------------------------------ loading
    @classmethod
    def load(cls, path: str | Path) -> Device:
        """Load a device from its spec (``.toml``) or its URDF (the spec beside it, same stem)."""
        p = Path(path)
        if p.suffix.lower() == ".urdf":
            p = p.with_suffix(".toml")
        if p.exists() and not p.is_file():
            try:
                check_regular_file(p)
            except OSError as exc:
                raise DeviceError(f"{path}: cannot read device spec ({exc})") from None
        if not p.is_file():
            raise DeviceError(f"{path}: no device spec file (expected a .toml spec, or a .urdf "
                              f"with a .toml of the same name beside it)")
        return cls(read_spec(p))

    @classmethod
    def default(cls) -> Device:
        """The packaged Lucy-like bilateral shoulder exoskeleton."""
        return cls.load(urdf_dir() / DEFAULT_DEVICE)

    def with_axes(self, axes: Sequence[AdjustmentAxis]) -> Device:
        """A copy of this device with other adjustment axes (ranges, steps, on-body flags).

        The axes must be the same joints, kinds and scopes in the same order (a what-if on
        the scales, not another device). The kinematics is the same Pinocchio model; ranges may
        lie outside its URDF limits (the KCF kinematics never checks them).

        Raises:
            DeviceError: axes that differ in name, joint, kind or scope.
        """
        new = tuple(axes)
        key = [(a.name, a.joint, a.kind, a.scope) for a in self.axes]
        if [(a.name, a.joint, a.kind, a.scope) for a in new] != key:
            raise DeviceError(f"{self.path}: with_axes needs the same axes (name, joint, kind, "
                              f"scope) in the same order")
        dev = copy.copy(self)
        dev.axes = new
        dev._data = None  # its own data, created with the (shared) model when first used
        return dev

    # ------------------------------------------------------------------ validation
    def _joint_names(self) -> list[str]:
        return [n for n in list(self.model.names)[1:]]

    def _joint_id(self, name: str, where: str) -> int:
        if not self.model.existJointName(name):
            raise DeviceError(f"{self.path}: {where}: unknown joint {name!r}; URDF joints are "
                              f"{', '.join(self._joint_names())}")
        return int(self.model.getJointId(name))

    def _build_axes(self, joints_doc: Mapping[str, JointInfo]) -> tuple[AdjustmentAxis, ...]:
        axes = []
        seen: set[str] = set()
        for i, raw in enumerate(self.spec.axes):
            where = f"[[axis]] #{i + 1}"
            for key in ("name", "joint", "scope"):
                if not isinstance(raw.get(key), str):
                    raise DeviceError(f"{self.path}: {where}: missing or non-string key {key!r}")
            name, joint, scope = raw["name"], raw["joint"], raw["scope"]
            where = f"axis {name!r}"
            if name in seen:
                raise DeviceError(f"{self.path}: {where}: defined twice")
            seen.add(name)
            if scope not in ("shared", "right", "left"):
                raise DeviceError(f"{self.path}: {where}: scope must be shared, right or left, "
                                  f"got {scope!r}")
            jid = self._joint_id(joint, where)
            kind, _ = one_dof_axis(self.model, self.data, jid)
            if kind == "other":
                raise DeviceError(f"{self.path}: {where}: joint {joint!r} is not a 1-DOF "
                                  f"prismatic or revolute joint")
            info = joints_doc.get(joint)
            if info is None or info.lower is None or info.upper is None:
                raise DeviceError(f"{self.path}: {where}: joint {joint!r} has no <limit lower=… "
                                  f"upper=…> in the URDF; the limits are the adjustment range")
            step_key = "step_mm" if kind == "prismatic" else "step_deg"
            wrong_key = "step_deg" if kind == "prismatic" else "step_mm"
            if wrong_key in raw:
                raise DeviceError(f"{self.path}: {where}: joint {joint!r} is {kind}, so its "
                                  f"scale step is {step_key}, not {wrong_key}")
            step_disp = raw.get(step_key, 0.0)
            if not isinstance(step_disp, int | float) or isinstance(step_disp, bool):
                raise DeviceError(f"{self.path}: {where}: {step_key} must be a number")
            on_body = raw.get("on_body", True)
            if not isinstance(on_body, bool):
                raise DeviceError(f"{self.path}: {where}: on_body must be true or false")
            scale = 1e3 if kind == "prismatic" else 180.0 / math.pi
            try:
                axes.append(AdjustmentAxis(
                    name=name, joint=joint, label=str(raw.get("label", name)),
                    positive=str(raw.get("positive", "positive")),
                    kind=kind,  # type: ignore[arg-type]
                    lower=info.lower, upper=info.upper, step=float(step_disp) / scale,
                    scope=scope, on_body=on_body))
            except DeviceError as exc:
                raise DeviceError(f"{self.path}: {exc}") from None
        return tuple(axes)

    # ------------------------------------------------------------------ settings
    @property
    def axis_names(self) -> tuple[str, ...]:
        """Names of the adjustment axes, in spec order."""
        return tuple(a.name for a in self.axes)

    def axis(self, name: str) -> AdjustmentAxis:
        """The adjustment axis called ``name``."""
        if name not in self._axis_index:
            raise DeviceError(f"unknown adjustment axis {name!r}; axes are "
                              f"{', '.join(self.axis_names)}")
        return self.axes[self._axis_index[name]]

    def axes_for(self, side: Side) -> tuple[AdjustmentAxis, ...]:
        """The axes that move ``side``'s KCF (shared ones included)."""
        return tuple(a for a in self.axes if a.serves(side))

    @property
    def lower(self) -> FloatArray:
        """Lower bounds of all axes (SI), in axis order."""
        return np.array([a.lower for a in self.axes])

    @property
    def upper(self) -> FloatArray:
        """Upper bounds of all axes (SI), in axis order."""
        return np.array([a.upper for a in self.axes])

    def centred_setting(self) -> dict[str, float]:
        """Every axis at the middle of its range (SI)."""
        return {a.name: a.centre for a in self.axes}

    def check_setting(self, setting: Setting | None = None) -> dict[str, float]:
        """A complete, validated setting: unknown names and out-of-range values are errors.

        Axes missing from ``setting`` take their centred value.
        """
        full = self.centred_setting()
        for name, value in (setting or {}).items():
            a = self.axis(name)
            v = float(value)
            if not math.isfinite(v):
                raise DeviceError(f"setting of axis {name!r} is not a finite number: {value!r}")
            if v < a.lower - _BOUND_TOL or v > a.upper + _BOUND_TOL:
                raise DeviceError(
                    f"setting of axis {name!r} = {a.to_display(v):g} {a.unit} is outside its "
                    f"range [{a.to_display(a.lower):g}, {a.to_display(a.upper):g}] {a.unit}")
            full[name] = v
        return full

    def setting_vector(self, setting: Setting | None = None) -> FloatArray:
        """A setting as a vector in axis order (SI), validated."""
        full = self.check_setting(setting)
        return np.array([full[a.name] for a in self.axes])

    def setting_from_vector(self, q: npt.ArrayLike) -> dict[str, float]:
        """A vector in axis order (SI) as a setting mapping."""
        qa = np.asarray(q, dtype=float).reshape(-1)
        if qa.shape != (len(self.axes),):
            raise DeviceError(f"setting vector must have {len(self.axes)} entries, got {qa.size}")
        return {a.name: float(v) for a, v in zip(self.axes, qa, strict=True)}

    def configuration(self, setting: Setting | None = None) -> FloatArray:
        """Pinocchio configuration ``q`` for a setting, measurement joints at zero."""
        return self._configuration_at(self.setting_vector(setting))

    def _configuration_at(self, q_axes: npt.ArrayLike) -> FloatArray:
        import pinocchio as pin

        q = pin.neutral(self.model).copy()
        q[self._axis_q] = np.asarray(q_axes, dtype=float).reshape(-1)
        return q

    # ------------------------------------------------------------------ KCF placement
    def kcf_pose(self, setting: Setting | None = None) -> dict[Side, pin.SE3]:
        """Pose of each arm's KCF in the torso frame at a setting."""
        import pinocchio as pin

        q = self.configuration(setting)
        pin.framesForwardKinematics(self.model, self.data, q)
        return PerSide(self.path, {s: pin.SE3(self.data.oMf[self._kcf_frame_id[s]])
                                   for s in self.sides})

    def kcf_origin(self, setting: Setting | None = None) -> dict[Side, FloatArray]:
        """Origin of each arm's KCF in the torso frame at a setting, m."""
        return PerSide(self.path, {s: pose.translation.copy()
                                   for s, pose in self.kcf_pose(setting).items()})

    def kcf_jacobian(self, setting: Setting | None = None) -> dict[Side, FloatArray]:
        """Jacobian (3, n_axes) of each KCF origin (torso frame, m) w.r.t. the setting vector."""
        return self.kcf_linearisation_at(self.setting_vector(setting))[1]

    def kcf_origin_at(self, q_axes: npt.ArrayLike) -> dict[Side, FloatArray]:
        """KCF origins (3,) m at a setting *vector* (axis order, SI), unchecked (see below)."""
        import pinocchio as pin

        pin.framesForwardKinematics(self.model, self.data, self._configuration_at(q_axes))
        return PerSide(self.path, {s: np.array(self.data.oMf[self._kcf_frame_id[s]].translation)
                                   for s in self.sides})

    def kcf_linearisation_at(self, q_axes: npt.ArrayLike
                             ) -> tuple[dict[Side, FloatArray], dict[Side, FloatArray]]:
        """KCF origins (3,) m and Jacobians (3, n_axes) at a setting *vector*, unchecked.

        ``q_axes`` is in axis order (SI) and may lie outside the ranges: an optimiser asking
        how far beyond a bound its optimum lies needs the kinematics there.
        """
        import pinocchio as pin

        q = self._configuration_at(q_axes)
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        origin, jac = {}, {}
        for s in self.sides:
            fid = self._kcf_frame_id[s]
            origin[s] = np.array(self.data.oMf[fid].translation)
            J = pin.getFrameJacobian(self.model, self.data, fid,
                                     pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            jac[s] = np.asarray(J[:3, self._axis_v]).copy()
        return PerSide(self.path, origin), PerSide(self.path, jac)

    @property
    def is_affine(self) -> bool:
        """True when every adjustment axis is prismatic: KCF origins are affine in the setting."""
        return all(a.kind == "prismatic" for a in self.axes)

    # ------------------------------------------------------------------ measurement chain
    def reading_limits(self, side: Side) -> dict[str, tuple[float, float]]:
        """Joint limits of the measurement joints (``phi``, ``theta`` rad; ``slide`` m)."""
        return dict(self._reading_limits[self.require_side(side)])

    def chain(self, side: Side) -> ArmChain:
        """The vectorised measurement chain of one arm."""
        return self._chains[self.require_side(side)]

    @property
    def is_bilateral(self) -> bool:
        """Whether the device has both arms."""
        return len(self.sides) == 2

    def _sides_text(self) -> str:
        return " and ".join(self.sides) + (" only" if len(self.sides) == 1 else "")

    def require_side(self, side: str) -> Side:
        """``side`` when the device has that arm.

        Raises:
            DeviceError: not right or left, or an arm the device does not have.
        """
        if side not in SIDES:
            raise DeviceError(f"side must be 'right' or 'left', got {side!r}")
        if side not in self.sides:
            raise DeviceError(f"{self.path}: the device has no {side} arm (it has "
                              f"{self._sides_text()})")
        return side

    def has_side(self, side: str) -> bool:
        """Whether the device has the arm ``side``."""
        return side in self.sides

    def _slide(self, d_l: npt.ArrayLike, l_init: float | None) -> FloatArray:
        d = np.asarray(d_l, dtype=float).reshape(-1)
        if l_init is not None:
            d = d + (float(l_init) - self.l_init)
        return d

    def contact_points(self, side: Side, phi: npt.ArrayLike, theta: npt.ArrayLike,
                       d_l: npt.ArrayLike, l_init: float | None = None) -> FloatArray:
        """Contact points (n, 3) in ``side``'s KCF, m, for readings in rad, rad, m.

        ``l_init`` (m) overrides the design initial length (a measured one, say).
        """
        ph, th = np.broadcast_arrays(np.asarray(phi, float).reshape(-1),
                                     np.asarray(theta, float).reshape(-1))
        d = np.broadcast_to(self._slide(d_l, l_init), ph.shape)
        return self.chain(side).points(ph, th, d)

    def contact_jacobian(self, side: Side, phi: npt.ArrayLike, theta: npt.ArrayLike,
                         d_l: npt.ArrayLike, l_init: float | None = None
                         ) -> tuple[FloatArray, FloatArray]:
        """Contact points (n, 3) and ∂p/∂(phi, theta, d_l) (n, 3, 3), KCF, SI."""
        ph, th = np.broadcast_arrays(np.asarray(phi, float).reshape(-1),
                                     np.asarray(theta, float).reshape(-1))
        d = np.broadcast_to(self._slide(d_l, l_init), ph.shape)
        return self.chain(side).points_and_jacobian(ph, th, d)

    def readings(self, side: Side, points: npt.ArrayLike, l_init: float | None = None, *,
                 within_limits: bool = True) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The readings ``(phi, theta, d_l)`` (rad, rad, m) at which the interface is at ``points``.

        Closed form for the geometry of docs/frames.md (axes intersecting at the KCF origin,
        interface on the link axis); Newton steps on the chain's Jacobian refine it for other
        geometry (:mod:`~exodesign.device.inverse`). The angles returned lie within the joint
        limits (whole turns removed); of two branches within them, the one with the smaller
        ``|phi|`` (for the geometry of docs/frames.md: ``|phi| <= 90 deg``, unless only the arm
        raised over the top is within the limits). The slide reading is not checked against
        its limits.

        Args:
            side: the arm.
            points: contact points (n, 3) in its KCF, m.
            l_init: the initial interface length, m (``None``: the device's).
            within_limits: refuse a point the angle limits exclude on every branch; ``False``
                returns the closest branch's readings instead (for a caller that reports it).

        Raises:
            DeviceError: a point the chain cannot reach, or (``within_limits``) one reached
                only outside the angle limits; the message names the sample (``point #i``)
                and the point in mm.
        """
        side = self.require_side(side)
        P = np.asarray(points, dtype=float).reshape(-1, 3)
        if not np.all(np.isfinite(P)):
            raise DeviceError(f"{side} arm: contact points must be finite numbers")
        sign = 1.0 if side == "right" else -1.0
        shift = 0.0 if l_init is None else float(l_init) - self.l_init
        guess = np.stack([
            np.arctan2(P[:, 1], np.hypot(P[:, 0], P[:, 2])),
            np.arctan2(P[:, 0], sign * P[:, 2]),
            np.linalg.norm(P, axis=1) - self.l_init - shift,
        ], axis=1)
        x = invert_chain(self.chain(side), self._reading_limits[side], P, guess, shift,
                         within_limits=within_limits, label=f"{side} arm")
        return x[:, 0].copy(), x[:, 1].copy(), x[:, 2].copy()

    def to_json(self) -> dict[str, Any]:
        """The device as the ``exodesign device --json`` object (mm, degrees)."""
        origins = self.kcf_origin()
        axes = []
        for a in self.axes:
            entry: dict[str, Any] = {
                "name": a.name, "joint": a.joint, "label": a.label, "positive": a.positive,
                "kind": a.kind, "unit": a.unit, "scope": a.scope,
                "lower_mm": a.to_display(a.lower), "upper_mm": a.to_display(a.upper),
                "step_mm": a.to_display(a.step), "on_body": a.on_body,
                "centre_mm": a.to_display(a.centre),
            }
            axes.append(entry)
        return {
            "name": self.name, "spec": str(self.path), "urdf": str(self.urdf_path),
            "axes": axes,
            "sides": list(self.sides),
            "kcf_origin_mm": {s: [round(float(v) * 1e3, 9) for v in origins[s]]
                              for s in self.sides},
            "l_init_mm": self.l_init * 1e3,
            "measurement": {s: {"theta": self.arms[s].theta, "phi": self.arms[s].phi,
                                "slide": self.arms[s].slide} for s in self.sides},
        }
