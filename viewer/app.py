"""The episode viewer: a Viser app in the browser, bound to 127.0.0.1 unless told otherwise.

Newton's ViewerViser draws the rebuilt scene (UR5e, Hand-E, nut, bolt) at each recorded frame
and keeps its live plots of the reward terms and distances; the playback controls (play, pause,
speed, timeline, trial, camera framing), the threaded nut and bolt meshes and the markers for
target C and the separation height are viser's own. Newton's own panel (Pause / Step / Reset,
cloth, particle and spring toggles) drives a live simulation, which a replay does not have, so
the GUI is cleared before ours is built.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np

from warp_nutbolt.io.episode_file import read_episode
from warp_nutbolt.viewer.scene_from_episode import EpisodeScene

FRAMINGS = ("Nut and gripper", "Whole arm")
NUT_VIEW_OFFSET = np.array([0.16, -0.12, 0.08])
"""Camera from the nut [m]: close enough that the M16 nut fills a good part of the view."""
ARM_VIEW_OFFSET = np.array([0.9, -0.7, 0.55])
"""Camera from the bolt's base [m] for the whole UR5e."""


NEWTON_VIEW_WATCH_S = 10.0
"""How long after a browser connects its reported camera is watched for Newton's default view."""


THREADED_SHAPES = ("nut", "bolt_shank", "bolt_head")
"""Contact shapes the threaded meshes stand for: drawn both, they z-fight."""


def hide_contact_shapes(model, labels) -> None:
    """Clear the drawing flags of the shapes named `labels` in this display-only model (nothing
    simulates it: the viewer poses it from the episode's recorded body poses)."""
    import newton

    drawn = int(newton.ShapeFlags.VISIBLE) | int(newton.ShapeFlags.COLLIDE_SHAPES)
    flags = model.shape_flags.numpy()
    for i, label in enumerate(model.shape_label):
        if label in labels:
            flags[i] &= ~drawn
    model.shape_flags.assign(flags)


class EpisodeViewer:
    def __init__(self, episode_path: Path, host: str = "127.0.0.1", port: int = 8080, verbose: bool = True):
        from newton.viewer import ViewerViser

        self.episode = ep = read_episode(episode_path)
        self.scene = EpisodeScene(ep)
        self.viewer = ViewerViser(host=host, port=port, label=f"warp_nutbolt: {Path(episode_path).name}", verbose=verbose)
        hide_contact_shapes(self.scene.model, THREADED_SHAPES)
        self.viewer.set_model(self.scene.model)
        self.server = self.viewer.server
        self.server.gui.reset()
        self.dt = ep.metadata["policy_dt"]
        self.trial, self.frame, self.playing, self.speed = 0, 0, False, 1.0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._build_gui()
        self._add_markers()
        self._add_threaded_meshes()
        self._frame_camera()
        self.show(0)

    @property
    def url(self) -> str:
        return f"http://{self.server.get_host()}:{self.server.get_port()}"

    def _build_gui(self) -> None:
        gui, ep = self.server.gui, self.episode
        self.play_button = gui.add_button("Play / pause")
        self.speed_slider = gui.add_slider("Speed", min=0.1, max=4.0, step=0.1, initial_value=1.0)
        self.timeline = gui.add_slider("Frame", min=0, max=ep.frames - 1, step=1, initial_value=0)
        self.trial_select = gui.add_dropdown("Trial", options=[str(k) for k in range(ep.trials)], initial_value="0")
        self.framing = gui.add_button_group("Frame", options=FRAMINGS)
        self.readout = gui.add_markdown("")

        @self.play_button.on_click
        def _(_event) -> None:
            if not self.playing and self.frame >= ep.frames - 1:
                self.show(0)  # Play at the end starts the episode again
            self.playing = not self.playing

        @self.framing.on_click
        def _(event) -> None:
            for client in self.server.get_clients().values():
                self._aim(client, event.target.value)

        @self.speed_slider.on_update
        def _(_event) -> None:
            self.speed = float(self.speed_slider.value)

        @self.timeline.on_update
        def _(_event) -> None:
            if int(self.timeline.value) != self.frame:
                self.show(int(self.timeline.value))

        @self.trial_select.on_update
        def _(_event) -> None:
            self.trial = int(self.trial_select.value)
            self.show(self.frame)

    def _add_markers(self) -> None:
        meta = self.episode.metadata
        origin = self.scene.origin
        target = np.asarray(meta["target"]) + origin
        self.server.scene.add_icosphere("/markers/target_C", radius=0.004, color=(230, 40, 40), position=tuple(target))
        bolt = np.asarray(self.scene.cfg.scene.bolt_position) + origin
        self.server.scene.add_box(
            "/markers/separation_height",
            dimensions=(0.06, 0.06, 0.0005),
            color=(40, 120, 230),
            opacity=0.35,
            position=(bolt[0], bolt[1], bolt[2] + meta["separation_height"]),
        )

    def _add_threaded_meshes(self) -> None:
        """The real threaded bolt (static) and nut (posed every frame), not just their contact shapes."""
        meshes = self.scene.scene.nut_meshes
        bolt = np.asarray(self.scene.cfg.scene.bolt_position) + self.scene.origin
        for name, color in (("bolt", (150, 150, 160)), ("nut", (200, 170, 60))):
            mesh = meshes[name]
            handle = self.server.scene.add_mesh_simple(
                f"/threaded/{name}", vertices=mesh.vertices.astype(np.float32), faces=mesh.triangles.reshape(-1, 3).astype(np.int32),
                color=color, position=tuple(bolt) if name == "bolt" else (0.0, 0.0, 0.0),
            )  # fmt: skip
            if name == "nut":
                self.nut_mesh = handle

    def _frame_camera(self) -> None:
        """Every browser starts on the gripper and the nut; the Frame buttons switch views.

        Newton's ViewerViser aims each new browser at its own default view from a connect
        callback of its own, which viser runs on another thread of its pool, so it can land
        before or after ours. Polling the camera once is not enough: viser's camera setters skip
        a value the server already holds, and a browser report still in flight can make the
        server hold ours while the browser goes on to Newton's view, so our aim is never sent.
        So for NEWTON_VIEW_WATCH_S after a browser connects, every camera it reports that shows
        Newton's view is aimed again; the server then holds Newton's view, so the aim is sent.
        viser's `initial_camera` becomes ours too, so "Reset View" returns to the nut; Newton's
        view is read from it before ours replaces it."""
        initial = self.server.initial_camera
        newton_view = (np.array(initial.position, dtype=float), np.array(initial.look_at, dtype=float))
        look_at, position = self._framing(FRAMINGS[0])
        initial.position, initial.look_at, initial.up = position, look_at, (0.0, 0.0, 1.0)

        def shows_newton_view(camera) -> bool:
            return np.allclose(camera.position, newton_view[0], atol=1e-4) and np.allclose(camera.look_at, newton_view[1], atol=1e-4)

        @self.server.on_client_connect
        def _(client) -> None:
            deadline = time.monotonic() + NEWTON_VIEW_WATCH_S

            @client.camera.on_update
            def _(camera) -> None:
                if time.monotonic() < deadline and shows_newton_view(camera):
                    self._aim(client, FRAMINGS[0])

            if shows_newton_view(client.camera):  # Newton's callback ran first and its view was reported
                self._aim(client, FRAMINGS[0])

    def _framing(self, framing: str) -> tuple[np.ndarray, np.ndarray]:
        """(look_at, position) of `framing` at the frame shown now."""
        nut = self.scene.world_poses(self.trial, self.frame)[self.episode.metadata["nut_body"], :3]
        bolt = np.asarray(self.scene.cfg.scene.bolt_position) + self.scene.origin
        if framing == FRAMINGS[0]:
            return nut, nut + NUT_VIEW_OFFSET
        return bolt + [0.0, 0.0, 0.15], bolt + ARM_VIEW_OFFSET

    def _aim(self, client, framing: str) -> None:
        look_at, position = self._framing(framing)
        with client.atomic():
            client.camera.position = tuple(float(x) for x in position)
            client.camera.look_at = tuple(float(x) for x in look_at)
            client.camera.up_direction = (0.0, 0.0, 1.0)

    def show(self, frame: int) -> None:
        """Draw (trial, frame), update the readout, the timeline and the plots."""
        ep = self.episode
        with self._lock:
            self.frame = frame = int(np.clip(frame, 0, ep.frames - 1))
            v = self.viewer
            t = float(ep["time"][frame])
            v.begin_frame(t)
            v.log_state(self.scene.pose(self.trial, frame))
            nut = self.scene.world_poses(self.trial, frame)[ep.metadata["nut_body"]]
            self.nut_mesh.position = tuple(float(x) for x in nut[:3])
            self.nut_mesh.wxyz = (float(nut[6]), float(nut[3]), float(nut[4]), float(nut[5]))  # Warp stores xyzw
            d = ep["distances"][self.trial, frame]
            for name, value in zip(ep.metadata["distance_names"], d):
                v.log_scalar(f"distance/{name}", float(value))
            if "reward_terms" in ep.arrays and frame > 0:
                for name, value in zip(ep.metadata["term_names"], ep["reward_terms"][self.trial, frame - 1]):
                    v.log_scalar(f"reward/{name}", float(value))
            v.end_frame()
            length = (ep.metadata.get("task_config") or {}).get("episode_length") or (ep.frames - 1)
            remaining = max(0.0, (length - frame) / length)
            self.readout.content = (
                f"t = {t:.2f} s, frame {frame} / {ep.frames - 1}, trial {self.trial}  \n"
                f"remaining time {remaining:.2f}, nut turns {ep['nut_turns'][self.trial, frame]:.3f}  \n"
                f"fingertip-nut xy {1000 * d[0]:.1f} mm, z {1000 * d[1]:.1f} mm, nut-target {1000 * d[2]:.1f} mm"
            )
            if int(self.timeline.value) != frame:
                self.timeline.value = frame

    def run(self, seconds: float | None = None) -> None:
        """Serve until `stop()` (or for `seconds`), advancing frames while playing."""
        end = None if seconds is None else time.monotonic() + seconds
        clock, carry = time.monotonic(), 0.0
        while not self._stop.is_set() and (end is None or time.monotonic() < end):
            now = time.monotonic()
            if self.playing:
                carry += (now - clock) * self.speed / self.dt
                steps = int(carry)
                if steps:
                    carry -= steps
                    nxt = self.frame + steps
                    if nxt >= self.episode.frames - 1:
                        nxt, self.playing = self.episode.frames - 1, False
                    self.show(nxt)
            clock = now
            time.sleep(0.02)

    def stop(self) -> None:
        self._stop.set()
        self.server.stop()
