"""Draws a :class:`~controller.view.scene.Scene` with viser (the only module importing viser).

viser (https://viser.studio, PyPI ``viser``) serves a three.js page and pushes scene updates
over a websocket from plain Python: meshes, frames, labels and a side panel of GUI elements.
It is maintained, pip-installable with no build step, and robotics users know it (pinocchio's
own ``ViserVisualizer``, mink and pyroki examples); meshcat was the other candidate, but its
Python server is less active and it has no GUI panel for the status and the bars.

The 3D view: the robot (visual meshes or link capsules), for each task frame its actual pose
(long axes) and its target (short axes, label ``target``), the obstacles (translucent red),
a ``FROZEN`` label over the robot when no state arrives. The panel: the status lines, one
velocity bar per joint against the cycle's box, the task scales and a legend.
"""

from __future__ import annotations

import html
from typing import Any

import numpy as np
import pinocchio as pin
import viser

from controller.view.elements import JointBar, Scene
from controller.view.scene import SceneModel

#: bar colours (CSS)
COLOR_TRACK, COLOR_BOX, COLOR_VALUE, COLOR_SATURATED = "#e3e3e3", "#9fd8a4", "#2f6fd6", "#d62f2f"
_BAR_W, _BAR_H = 220, 14

LEGEND = f"""**Legend**
- Robot: at the newest joint state heard on `<ns>/state/joints`.
- Frames (red x, green y, blue z): long axes = actual task frame; short axes + label
  *target* = its target (from `<ns>/target/<task>` and the YAML).
- Velocity bars (last command `<ns>/cmd/joint_velocity`, rad/s or m/s): grey = velocity
  limit range [-V, V]; green = this cycle's box; <span style="color:{COLOR_VALUE}">blue</span>
  = command; <span style="color:{COLOR_SATURATED}">red</span> = joint at a bound of the
  box (saturated).
- Scales: per priority level, 1 = task met in full.
- FROZEN: no joint state for more than the node's state timeout.
"""


def wxyz(rotation: np.ndarray) -> np.ndarray:
    """Quaternion (w, x, y, z) of a rotation matrix (viser's order)."""
    x, y, z, w = pin.Quaternion(np.asarray(rotation, dtype=float)).coeffs()
    return np.array([w, x, y, z])


def status_lines(scene: Scene) -> list[str]:
    """The status panel's lines (plain text with units); the browser test reads them."""
    if scene.status:
        fallback = scene.fallback or "none"
        lines = [f"Status: {scene.status} (method {scene.method or '-'}, fallback {fallback})"]
    else:
        lines = ["Status: no status received yet"]
    lines.append(f"Node: {'alive' if scene.node_alive else 'not seen'}"
                 + (f", started {scene.node_starts} time(s)" if scene.node_starts else ""))
    lines.append(f"Node rate: {scene.node_rate_hz:.0f} Hz; commands heard: "
                 f"{scene.command_rate_hz:.0f} /s")
    if scene.state_age_s < 0:
        lines.append("Joint state: none received")
    else:
        lines.append(f"Joint state age: {1e3 * scene.state_age_s:.0f} ms "
                     f"(timeout {1e3 * scene.state_timeout_s:.0f} ms)")
    if scene.frozen:
        lines.append("FROZEN: no joint state for more than the state timeout")
    if scene.detail:
        lines.append(f"Detail: {scene.detail}")
    lines.extend(scene.notes)
    return lines


def bar_html(bar: JointBar) -> str:
    """One joint's bar: an inline SVG on the [-V, V] scale with the box and the command."""
    v = bar.limit if np.isfinite(bar.limit) and bar.limit > 0 else max(abs(bar.lower),
                                                                        abs(bar.upper), 1.0)

    def x(value: float) -> float:
        return _BAR_W * (0.5 + 0.5 * float(np.clip(value / v, -1.0, 1.0)))

    lo, up, val, zero = x(bar.lower), x(bar.upper), x(bar.value), x(0.0)
    color = COLOR_SATURATED if bar.saturated else COLOR_VALUE
    svg = (f'<svg width="{_BAR_W}" height="{_BAR_H}">'
           f'<rect x="0" y="0" width="{_BAR_W}" height="{_BAR_H}" fill="{COLOR_TRACK}"/>'
           f'<rect x="{lo:.1f}" y="0" width="{max(up - lo, 1.0):.1f}" height="{_BAR_H}" '
           f'fill="{COLOR_BOX}"/>'
           f'<rect x="{min(val, zero):.1f}" y="3" width="{max(abs(val - zero), 1.5):.1f}" '
           f'height="{_BAR_H - 6}" fill="{color}"/>'
           f'<line x1="{zero:.1f}" y1="0" x2="{zero:.1f}" y2="{_BAR_H}" stroke="#555"/></svg>')
    flag = " SATURATED" if bar.saturated else ""
    return (f'<div style="font-size:11px;color:{COLOR_SATURATED if bar.saturated else "#222"}">'
            f"{html.escape(bar.joint)}: {bar.value:+.3f} {bar.unit} in [{bar.lower:+.3f}, "
            f"{bar.upper:+.3f}]{flag}</div>{svg}")


class ViserView:
    """The page of one viewer: builds the viser scene once, then :meth:`draw` moves it.

    Args:
        server: a running ``viser.ViserServer``.
        model: the scene model (its robot parts, frames and obstacles are added once).
        title: heading of the panel (the namespace).
    """

    def __init__(self, server: viser.ViserServer, model: SceneModel, *, title: str) -> None:
        self.server = server
        sc, gui = server.scene, server.gui
        sc.set_up_direction("+z")
        sc.configure_default_lights(cast_shadow=False)  # shadows double the render cost
        sc.configure_environment_map(hdri=None)  # its first render costs seconds in software GL
        gui.configure_theme(control_width="large", show_share_button=False)
        reach = model.reach
        sc.add_grid("/ground", width=2.0 * reach, height=2.0 * reach, cell_size=0.1,
                    section_size=0.5, shadow_opacity=0.0)
        look, size = model.view_center, model.view_size
        server.initial_camera.look_at = look
        server.initial_camera.position = look + size * np.array([1.5, 1.1, 0.8])
        server.initial_camera.up = (0.0, 0.0, 1.0)
        self._meshes = {p.name: sc.add_mesh_simple(f"/robot/{p.name}", p.vertices, p.faces,
                                                  color=p.color, cast_shadow=False,
                                                  receive_shadow=False, visible=False)
                        for p in model.parts}
        self._frames: dict[tuple[str, str], Any] = {}
        axes = float(np.clip(0.15 * size, 0.08, 0.3))  # frame axes length [m]
        for frame in model.task_frames:
            safe = frame.replace("/", "_")
            self._frames[(frame, "actual")] = sc.add_frame(
                f"/frames/{safe}/actual", axes_length=axes, axes_radius=0.05 * axes,
                visible=False)
            self._frames[(frame, "target")] = sc.add_frame(
                f"/frames/{safe}/target", axes_length=0.6 * axes, axes_radius=0.035 * axes,
                origin_color=(230, 60, 60), visible=False)
            sc.add_label(f"/frames/{safe}/target/label", "target",
                         position=(0.0, 0.0, 0.25 * axes))
        self._obstacles: dict[str, Any] = {}
        for ob in model.obstacles:
            if ob.shape == "sphere":
                handle = sc.add_icosphere(f"/obstacles/{ob.name}", radius=ob.radius,
                                          color=(220, 60, 60), opacity=0.4, position=ob.center)
            else:
                handle = sc.add_box(f"/obstacles/{ob.name}", color=(220, 60, 60),
                                    dimensions=ob.size, opacity=0.4, position=ob.center)
            x, y, z, w = ob.quaternion
            handle.wxyz = (w, x, y, z)
            self._obstacles[ob.name] = handle
        self._frozen = sc.add_label("/frozen", "FROZEN: no joint state",
                                    position=look + (0.0, 0.0, 0.7 * size), visible=True)
        gui.add_markdown(f"**redctl view** — `{title}`  \n{model.geometry_note}")
        self._status = gui.add_markdown("Status: waiting for the node")
        self._bars = gui.add_html("<div>no command yet</div>")
        self._scales = gui.add_markdown("")
        gui.add_markdown(LEGEND)
        self._last: dict[str, str] = {}

    def _set(self, key: str, handle: Any, text: str) -> None:
        if self._last.get(key) != text:  # only changed text goes over the websocket
            handle.content = text
            self._last[key] = text

    def draw(self, scene: Scene) -> None:
        """Move the robot and frames, and refresh the panel, to ``scene``."""
        with self.server.atomic():
            for name, pose in scene.parts.items():
                mesh = self._meshes[name]
                mesh.position, mesh.wxyz = pose[:3, 3], wxyz(pose[:3, :3])
                mesh.visible = True
            shown = set()
            for fp in scene.frames:
                handle = self._frames.get((fp.frame, fp.role))
                if handle is not None:
                    handle.position, handle.wxyz = fp.position, wxyz(fp.rotation)
                    handle.visible = True
                    shown.add((fp.frame, fp.role))
            for key, handle in self._frames.items():
                if key not in shown:
                    handle.visible = False
            for ob in scene.obstacles:  # streamed poses (<ns>/obstacle/<name>) move them
                handle = self._obstacles.get(ob.name)
                if handle is not None and ob.streamed:
                    x, y, z, w = ob.quaternion
                    handle.position, handle.wxyz = ob.center, (w, x, y, z)
            self._frozen.visible = scene.frozen
        self._set("status", self._status, "  \n".join(html.escape(s) for s in status_lines(scene)))
        bars = "".join(bar_html(b) for b in scene.bars) or "<div>no command yet</div>"
        if scene.bars and not scene.box_exact:
            bars += ("<div style='font-size:11px'>box: velocity limits only (the command's "
                     "state or previous command was not heard)</div>")
        self._set("bars", self._bars, "<div><b>Joint velocity command vs. the cycle's box"
                  "</b></div>" + bars)
        scales = ", ".join(f"{name} {s:.3f}" for name, s in scene.levels)
        self._set("scales", self._scales, f"**Task scales** (1 = met): {scales or '-'}")
