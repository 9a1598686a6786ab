"""redctl view: node + simulator + viewer on loopback; the scene against pinocchio and the wire,
and the page in a real headless Chromium (Debian's ``chromium``), driven over its DevTools
protocol.

One node (in a thread), one simulator, one viewer and a recording client share a module
fixture: the recording client is the oracle of what was published (its own subscriptions),
and pinocchio, called here on its own model built from the URDF, is the oracle of the robot's
placements.
"""

from __future__ import annotations

import base64
import functools
import io
import itertools
import json
import os
import shutil
import subprocess
import tempfile
import threading
import time
import urllib.request
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

pytest.importorskip("viser", reason="the view extra (viser) is not installed")

from controller import models
from controller.config import load_config
from controller.node.cli_common import load_node_config
from controller.node.client import Background, NodeClient
from controller.node.node import ControlNode, NodeOptions
from controller.node.session import client_settings, free_tcp_port, node_settings
from controller.node.sim import simulator_for
from controller.node.wire import JointState
from controller.runtime import Controller
from controller.view.app import Viewer
from controller.view.elements import obstacles_from_config

ROOT = Path(__file__).resolve().parents[1]
DEMO = str(ROOT / "config" / "demo_panda_circle.yaml")
NS = f"test/view/{os.getpid()}"
RATE_HZ = 100.0  # the node and the simulator (the YAML says 500 Hz: less CPU for the test)
TARGET = (0.45, 0.05, 0.35)  # hand target [m, world]
TARGET_B = (0.3, -0.15, 0.5)  # the next one: the arm moves, joints hit the box
CHROMIUM = next((p for p in (shutil.which("chromium"), shutil.which("chromium-browser"))
                 if p), None)


def wait_until(predicate, timeout=20.0, poll=0.01):
    end = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > end:
            return False
        time.sleep(poll)
    return True


class StateRecorder:
    """The test's own subscriber of ``<ns>/state/joints``: stamp -> position."""

    def __init__(self, session):
        self.lock = threading.Lock()
        self.states: dict[int, np.ndarray] = {}
        self.newest = 0
        self.sub = session.declare_subscriber(f"{NS}/state/joints", self._on)

    def _on(self, sample):
        s = JointState.decode(sample.payload.to_bytes())
        with self.lock:
            self.states[s.stamp_ns] = s.position
            self.newest = max(self.newest, s.stamp_ns)


class SessionSpy:
    """A zenoh session that records which of its methods the viewer calls (read-only check)."""

    def __init__(self, session, calls=None):
        self._session, self.calls = session, calls if calls is not None else []

    def __getattr__(self, name):
        self.calls.append(name)
        attr = getattr(self._session, name)
        if name == "liveliness":  # its declare_token would publish: record what is used of it
            return lambda: SessionSpy(attr(), self.calls)
        return attr


def start_node(cfg, port):
    session = node_settings(port).open()
    node = ControlNode(Controller.from_config(cfg), session,
                       NodeOptions(namespace=NS, wire="zenoh-ext", status_every=1,
                                   switch_interval_s=None))  # the viewer and viser share the GIL
    return session, node, Background(node).start()


def stop_node(session, node, bg):
    bg.stop()
    node.close()
    session.close()


@pytest.fixture(scope="module")
def rig():
    port = free_tcp_port()
    cfg = load_node_config(DEMO, rate_hz=RATE_HZ)
    node = start_node(cfg, port)
    sessions = [client_settings(port).open() for _ in range(2)]
    s_sim, s_test = sessions
    # the YAML's 500 Hz: the viewer takes the node's rate from <ns>/config (its box depends on it)
    # the viewer shares the recorders' session: each sample reaches its subscribers together
    spy = SessionSpy(s_test)
    viewer = Viewer(load_config(DEMO), spy, namespace=NS, wire="zenoh-ext",
                    port=free_tcp_port())  # declared before the recorders: it hears first
    states = StateRecorder(s_test)
    client = NodeClient(s_test, NS)
    sim = simulator_for(cfg, s_sim, namespace=NS, wire="zenoh-ext")
    sim.clock.spin_s = 0.0
    sim_bg = Background(sim).start()
    rig = {"cfg": cfg, "port": port, "node": node, "viewer": viewer, "spy": spy, "states": states,
           "client": client, "sim": sim, "sim_bg": sim_bg, "s_sim": s_sim}
    try:
        assert wait_until(lambda: client.last_command() is not None), "no command from the node"
        client.send_target("hand", position=list(TARGET))
        yield rig
    finally:
        rig["sim_bg"].stop()
        rig["sim"].close()
        viewer.close()
        client.close()
        states.sub.undeclare()
        stop_node(*rig["node"])
        for s in sessions:
            s.close()


@functools.lru_cache(maxsize=1)
def reference_model():
    """pinocchio's own Panda model and visual geometry from the URDF (fingers locked)."""
    urdf, share = str(models.urdf_path("panda")), str(models.data_root().parent)
    full = pin.buildModelFromUrdf(urdf)
    locked = [full.getJointId(n) for n in ("panda_finger_joint1", "panda_finger_joint2")]
    model = pin.buildReducedModel(full, locked, pin.neutral(full))
    return model, pin.buildGeomFromUrdf(model, urdf, pin.VISUAL, package_dirs=[share])


def reference_placements(q: np.ndarray) -> dict[str, np.ndarray]:
    """Visual geometry placements (and the hand frame) by pinocchio at ``q``."""
    model, geom = reference_model()
    data, gdata = model.createData(), pin.GeometryData(geom)
    pin.forwardKinematics(model, data, q)
    pin.updateGeometryPlacements(model, data, geom, gdata)
    out = {o.name: gdata.oMg[i].homogeneous for i, o in enumerate(geom.geometryObjects)}
    fid = model.getFrameId("panda_hand_tcp")
    pin.updateFramePlacements(model, data)
    out["panda_hand_tcp"] = data.oMf[fid].homogeneous
    return out


def test_scene_follows_states_and_commands(rig, record_steps):
    viewer, states, client = rig["viewer"], rig["states"], rig["client"]
    steps = record_steps(rig["node"][1])  # {seq: h}: the node's acceleration step per command
    period = rig["cfg"].dt
    assert wait_until(lambda: (s := viewer.step()).bars and s.q is not None and s.status
                      and any(f.role == "target" and np.allclose(f.position, TARGET)
                              for f in s.frames))
    client.send_target("hand", position=list(TARGET_B))
    ref_model, checked_saturation, saturated_seen = None, 0, 0
    for _ in range(12):
        with states.lock:
            newest_state = states.newest
        cmds, _ = client.snapshot()
        newest_seq = cmds[-1][1].seq
        time.sleep(0.005)  # the viewer's subscriber was declared first: it has them already
        scene = viewer.step()
        # within one update: the newest state and command published before it, or newer
        assert scene.state_stamp_ns >= newest_state
        assert scene.command_seq >= newest_seq
        stamp, seq = scene.state_stamp_ns, scene.command_seq
        assert wait_until(lambda s=stamp: s in states.states, 2.0)
        q = states.states[scene.state_stamp_ns]
        np.testing.assert_array_equal(scene.q, q)
        ref_model = reference_placements(q)
        assert set(scene.parts) == set(ref_model) - {"panda_hand_tcp"}
        for name, pose in scene.parts.items():
            np.testing.assert_allclose(pose, ref_model[name], atol=1e-12, err_msg=name)
        assert wait_until(lambda k=seq: any(c.seq == k for _, c in client.snapshot()[0]), 2.0)
        cmd = next(c for _, c in client.snapshot()[0] if c.seq == scene.command_seq)
        assert [b.value for b in scene.bars] == cmd.qdot.tolist()  # the bars: the last command
        assert [b.joint for b in scene.bars] == rig["cfg"].robot.joint_names
        for b in scene.bars:
            assert b.unit == "rad/s" and b.lower - 1e-9 <= b.value <= b.upper + 1e-9
            assert -b.limit <= b.lower <= b.upper <= b.limit
        same = [st for _, st in client.snapshot()[1] if st.seq == seq]  # the node's own word
        # the view recomputes the box at the full period; after a late cycle the node built it
        # at a shorter step h (not on the wire), a narrower box: compare where h was the period
        full_step = seq in steps and abs(steps[seq] - period) < 1e-12
        if scene.box_exact and same and full_step:
            assert [i for i, b in enumerate(scene.bars) if b.saturated] == list(same[0].saturated)
            checked_saturation += 1
            saturated_seen += bool(same[0].saturated)
    # the recomputed box saturates the joints the node said, moving to TARGET_B
    assert checked_saturation > 0 and saturated_seen > 0
    actual = next(f for f in scene.frames if f.role == "actual" and f.frame == "panda_hand_tcp")
    np.testing.assert_allclose(actual.position, ref_model["panda_hand_tcp"][:3, 3], atol=1e-12)
    assert wait_until(lambda: any(f.role == "target" and np.array_equal(f.position, TARGET_B)
                                  for f in viewer.step().frames))  # what the test sent
    target = next(f for f in viewer.scene.frames if f.role == "target")
    np.testing.assert_allclose(target.rotation, np.diag([1.0, -1.0, -1.0]), atol=1e-12)  # YAML
    statuses = {(s.status, s.method) for _, s in client.snapshot()[1]}
    assert (scene.status, scene.method) in statuses
    assert scene.node_alive and scene.node_starts == 1  # (FROZEN: its own test; a loaded
    # machine may starve the simulator past the 0.1 s timeout now and then)
    assert scene.command_rate_hz > 0 and scene.levels[0][0] == "hand_position"


class DevTools:
    """A minimal Chrome DevTools Protocol client over the page's websocket."""

    def __init__(self, ws_url):
        from websockets.sync.client import connect  # a dependency of viser

        self.ws = connect(ws_url, max_size=None, open_timeout=20)
        self.next_id = 0

    def call(self, method, **params):
        self.next_id += 1
        self.ws.send(json.dumps({"id": self.next_id, "method": method, "params": params}))
        while True:
            msg = json.loads(self.ws.recv(timeout=30))
            if msg.get("id") == self.next_id:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg["result"]

    def evaluate(self, expression):
        return self.call("Runtime.evaluate", expression=expression,
                         returnByValue=True)["result"].get("value")

    def screenshot(self) -> np.ndarray:
        import matplotlib.image

        png = base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])
        return matplotlib.image.imread(io.BytesIO(png), format="png"), png


@pytest.fixture
def chromium():
    if CHROMIUM is None:
        pytest.skip("no chromium binary on PATH (Debian: apt-get install chromium)")
    port = free_tcp_port()
    profile = tempfile.mkdtemp(prefix="redctl-view-chromium-")
    proc = subprocess.Popen(
        [CHROMIUM, "--headless", "--no-sandbox", "--use-angle=swiftshader",
         "--enable-unsafe-swiftshader", "--disable-gpu-sandbox", "--no-first-run",
         f"--remote-debugging-port={port}", f"--user-data-dir={profile}",
         "--window-size=1000,620", "about:blank"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        def page_url():
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=2) as r:
                    pages = [t for t in json.load(r) if t.get("type") == "page"]
                return pages[0]["webSocketDebuggerUrl"] if pages else None
            except OSError:
                return None
        assert wait_until(lambda: page_url() is not None, 30.0, 0.1), "chromium did not start"
        tools = DevTools(page_url())
        yield tools
        tools.ws.close()
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        shutil.rmtree(profile, ignore_errors=True)


def test_page_in_headless_chromium(rig, chromium):
    viewer, client = rig["viewer"], rig["client"]
    stop = threading.Event()
    viewer.period = 0.1  # 10 page updates per second: less rendering for the software GL
    loop = threading.Thread(target=viewer.run, kwargs={"stop": stop}, daemon=True)
    loop.start()
    try:
        chromium.call("Page.enable")
        chromium.call("Page.navigate", url=viewer.url)
        text = lambda: chromium.evaluate("document.body ? document.body.innerText : ''") or ""
        assert wait_until(lambda: "Status: " in text() and "panda_joint7" in text(), 40.0, 0.2), \
            f"the page did not show the status: {text()[:500]!r}"
        shown = next(line for line in text().splitlines() if line.startswith("Status: "))
        statuses = {(s.status, s.method) for _, s in client.snapshot()[1]}
        assert any(shown.startswith(f"Status: {st} (method {m},") for st, m in statuses), \
            (shown, statuses)
        assert "rad/s" in text() and "Legend" in text()
        # close the "software WebGL" notice, then the 3D canvas must show the robot
        chromium.evaluate("document.querySelectorAll('.mantine-Notification-closeButton')"
                          ".forEach(b => b.click())")
        assert chromium.evaluate("document.querySelectorAll('canvas').length") >= 1

        def canvas_variance():
            image, png = chromium.screenshot()
            canvas = image[:, : image.shape[1] // 2, :3]  # the left half: 3D view, no panel
            return float(canvas.mean(axis=2).var()), png
        assert wait_until(lambda: canvas_variance()[0] > 1e-3, 30.0, 0.3), canvas_variance()[0]
        if os.environ.get("REDCTL_VIEW_SCREENSHOT"):  # keep one for docs/img
            time.sleep(1.0)
            Path(os.environ["REDCTL_VIEW_SCREENSHOT"]).write_bytes(chromium.screenshot()[1])
    finally:
        stop.set()
        loop.join(5)


def test_frozen_and_node_restart(rig):
    viewer, cfg = rig["viewer"], rig["cfg"]
    rig["sim_bg"].stop()  # no more states
    rig["sim"].close()
    assert wait_until(lambda: viewer.step().frozen, 10.0)
    scene = viewer.scene
    assert scene.state_age_s > scene.state_timeout_s == cfg.node.state_timeout
    # the node stops and starts again on the same endpoint; the viewer keeps listening
    stop_node(*rig["node"])
    assert wait_until(lambda: not viewer.step().node_alive, 10.0)
    last_seq = viewer.scene.command_seq
    rig["node"] = start_node(cfg, rig["port"])
    rig["sim"] = simulator_for(cfg, rig["s_sim"], namespace=NS, wire="zenoh-ext")
    rig["sim"].clock.spin_s = 0.0
    rig["sim_bg"] = Background(rig["sim"]).start()
    assert wait_until(lambda: (s := viewer.step()).node_starts == 2 and not s.frozen
                      and s.command_seq >= 0 and s.command_seq < last_seq and s.bars, 20.0)
    scene, client = viewer.scene, rig["client"]
    key = (scene.command_seq, scene.command_stamp_ns)  # seq starts again at 0: the stamp too
    assert wait_until(lambda: any((c.seq, c.stamp_ns) == key for _, c in client.snapshot()[0]))
    cmd = next(c for _, c in client.snapshot()[0] if (c.seq, c.stamp_ns) == key)
    assert [b.value for b in scene.bars] == cmd.qdot.tolist()
    # read-only all along: subscribers, a liveliness subscriber and config queries, nothing else
    assert set(rig["spy"].calls) == {"declare_subscriber", "liveliness", "get"}, rig["spy"].calls


def test_demo_view_option_serves_the_page(rig):
    import argparse

    from controller.node import cli_demo
    from controller.node.demo import _start_view

    parser = argparse.ArgumentParser()
    cli_demo.add_arguments(parser)
    assert parser.parse_args(["--view"]).view == 8080 and parser.parse_args([]).view is None
    assert parser.parse_args(["--view", "8123"]).view == 8123
    # what run_demo does with it: a viewer thread on the demo's session
    port, out = free_tcp_port(), io.StringIO()
    stop_view = _start_view(rig["cfg"], rig["s_sim"], NS, "zenoh-ext", port, out)
    try:
        def page():
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=2) as r:
                    return r.status == 200 and b"<html" in r.read(4096).lower()
            except OSError:
                return False
        line = f"view on http://127.0.0.1:{port}/"
        assert wait_until(lambda: line in out.getvalue(), 30.0, 0.05)  # printed once built
        assert page()
    finally:
        stop_view()


def test_obstacles_hook():
    raw = {"obstacles": [{"name": "ball", "type": "sphere", "center": [0.5, 0, 0.3], "radius": 0.1},
                         {"name": "table", "type": "box", "center": [0, 0, -0.05],
                          "size": [1, 1, 0.1]},
                         {"name": "odd", "type": "cone", "center": [0, 0, 0]}]}
    obstacles, notes = obstacles_from_config(raw)
    assert [(o.name, o.shape) for o in obstacles] == [("ball", "sphere"), ("table", "box")]
    assert obstacles[0].radius == 0.1 and obstacles[1].size == (1.0, 1.0, 0.1)
    assert len(notes) == 1 and "obstacles[2]" in notes[0] and "cone" in notes[0]
    assert obstacles_from_config({}) == ((), [])


def test_cli_view_refuses_bad_options(capsys):
    from controller.cli import main

    assert main(["view", DEMO, "--port", "0"]) == 2
    err = capsys.readouterr().err
    assert "redctl view: error" in err and "--port" in err and "1..65535" in err
    assert main(["view", DEMO, "--update-hz", "-1"]) == 2
    assert "--update-hz" in capsys.readouterr().err


def test_dh_robot_gets_one_capsule_per_link_between_joint_origins():
    from controller.view.geometry import part_placements, robot_parts

    cfg = load_config(str(ROOT / "config" / "seed" / "ex3_4r.yaml"))
    parts, note = robot_parts(cfg)
    assert "capsules" in note and all(p.kind == "capsule" for p in parts)
    model = cfg.robot.model
    q = np.random.default_rng(3).uniform(-1.0, 1.0, model.nq)
    data = model.createData()
    pin.forwardKinematics(model, data, q)  # pinocchio's own pass, not the robot's
    pin.updateFramePlacements(model, data)
    origins = [data.oMi[j].translation for j in range(model.njoints)]
    origins.append(data.oMf[model.getFrameId(cfg.robot.default_frame)].translation)
    cfg.robot.update(q)
    poses = part_placements(cfg.robot.data, parts)
    ends = []
    for part in parts:
        v = part.vertices.astype(float)
        r = float(np.hypot(v[:, 0], v[:, 1]).max())
        half = 0.5 * (v[:, 2].max() - v[:, 2].min()) - r
        pose = poses[part.name]
        ends.append([pose[:3, :3] @ [0, 0, s * half] + pose[:3, 3] for s in (-1.0, 1.0)])
    # every link capsule joins two consecutive points of the chain world -> joints -> ee
    segments = [(a, b) for a, b in itertools.pairwise(origins) if np.linalg.norm(b - a) > 1e-9]
    assert len(ends) == len(segments)
    for (a, b), (lo, hi) in zip(segments, ends):
        np.testing.assert_allclose(lo, a, atol=1e-6)
        np.testing.assert_allclose(hi, b, atol=1e-6)
    # the page of a DH robot builds and draws (a state fed by hand, no node)
    import contextlib

    import viser

    from controller.view.feed import FeedUpdate
    from controller.view.render import ViserView
    from controller.view.scene import SceneModel

    model_v = SceneModel(cfg)
    scene = model_v.update(FeedUpdate(states=[JointState(1, q)]))
    assert scene.q == tuple(q) and not scene.bars and scene.status == ""
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=free_tcp_port(), verbose=False)
    try:
        ViserView(server, model_v, title="dh").draw(scene)
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()


def test_streamed_obstacle_poses_move_the_drawn_obstacles():
    """Poses on ``<ns>/obstacle/<name>`` (what a perception node sends the node) move the
    drawn obstacle, the last one stays; an unknown name is counted; the page draws them."""
    import contextlib

    import viser

    from controller.node.keys import Keys
    from controller.node.wire import ObstaclePose
    from controller.view.feed import ViewFeed
    from controller.view.render import ViserView
    from controller.view.scene import SceneModel

    cfg = load_node_config(str(ROOT / "config" / "demo_panda_obstacle.yaml"), rate_hz=100.0)
    model_v = SceneModel(cfg)
    (ball,) = [ob for ob in model_v.obstacles if ob.name == "ball"]
    assert ball.center == (0.5, 0.35, 0.15) and not ball.streamed  # the YAML's pose first
    ns, port = f"{NS}/obstacles", free_tcp_port()
    wire = cfg.node.get("wire", "zenoh-ext")
    with node_settings(port).open() as sender, client_settings(port).open() as viewer_session:
        feed = ViewFeed(viewer_session, ns, wire=wire, n=cfg.robot.n)
        keys = Keys(ns)
        half = np.sqrt(0.5)
        poses = [((0.45, 0.3, 0.2), (0.0, 0.0, 0.0, 1.0)), ((0.4, 0.25, 0.25), (0.0, 0.0, half, half))]

        def sent_and_seen(msg: ObstaclePose) -> bool:
            sender.put(keys.obstacle("ball"), msg.encode(wire))
            sender.put(keys.obstacle("ghost"), msg.encode(wire))
            model_v.ingest(feed.poll())
            return any(o.center == tuple(msg.position) for o in model_v.obstacles)

        for i, (position, quat) in enumerate(poses):
            msg = ObstaclePose(1 + i, np.array(position), np.array(quat))
            assert wait_until(functools.partial(sent_and_seen, msg), timeout=10.0, poll=0.02)
        scene = model_v.scene()
        (ball,) = [ob for ob in scene.obstacles if ob.name == "ball"]
        assert ball.streamed and ball.center == poses[-1][0]
        np.testing.assert_allclose(ball.quaternion, poses[-1][1], atol=1e-12)
        assert any(note.startswith("undecodable or refused samples") and "obstacle" in note
                   for note in scene.notes)  # "ghost" is no configured obstacle
        assert model_v.scene().obstacles == scene.obstacles  # no stream: the last pose stays
        feed.close()
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=free_tcp_port(), verbose=False)
    try:
        view = ViserView(server, model_v, title="obstacles")
        view.draw(scene)
        handle = view._obstacles["ball"]
        np.testing.assert_allclose(handle.position, poses[-1][0], atol=1e-12)
        np.testing.assert_allclose(handle.wxyz, (half, 0.0, 0.0, half), atol=1e-12)
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()
