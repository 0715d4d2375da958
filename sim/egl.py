"""pybullet's EGL renderer plugin for the camera scene (``sim.renderer: egl``): OpenGL through EGL, on a GPU
where there is one (Mesa's llvmpipe on the CPU otherwise).

What the plugin needs that TinyRenderer does not, and what it does differently (measured with pybullet 3.2.7):

- it can bring the process down: it segfaults on visual shapes built from vertex lists
  (``createVisualShape(vertices=..., indices=...)``), so every mesh is written to an OBJ file
  (``write_obj``), and it calls ``exit(1)`` where EGL does not initialise ("failed to EGL with glad").
  ``egl_unavailable`` therefore loads it first in a subprocess, once per process, and ``load_egl_plugin``
  refuses with one ``ConfigError`` line naming ``sim.renderer`` when that failed;
- two clients with the plugin in one process draw each other's buffers (empty frames): one per process;
- it draws objects of zero alpha into the segmentation mask (its colour pass blends them away), so hidden
  terrain tiles are moved out of view rather than made transparent;
- it clears to a grey-blue where TinyRenderer leaves white: ``sim.scene`` paints the background white;
- its principal point is OpenGL's symmetric one: ``sim.scene`` shifts the projection to TinyRenderer's, which
  ``CameraConfig`` and perception use (the segmentation masks then agree on 99.8-100 % of the pixels);
- its own boxes interpolate the corners' normals across each face (a highlight and a dark ramp across a
  panel): the EGL scene's boxes are OBJ files with flat faces (``box_mesh``);
- it shades with a light model of its own: ``sim.conditions.light``'s colour and its ambient and diffuse
  coefficients are not applied (its ambient is fixed at 0.5) and faces toward the light get a specular
  highlight that ``specularColor`` and ``lightSpecularCoeff`` do not turn off. In the clean preset the snow is
  brighter (about 233 where TinyRenderer gives 195-200) and the panels darker (the red 133 where it gives 162).
  The geometry, the depth and the segmentation are the same; the colours are not.
"""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import functools
import importlib.util
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from autoski.foundation.schema import ConfigError
from sim.bullet import pb

RENDERER_KEY = "sim.renderer"
PROBE_TIMEOUT_S = 120.0

# loads the plugin in a fresh DIRECT client and draws one frame of a box from an OBJ file; exit code 0 and
# "ok" on stdout's last line when the box is in the segmentation mask
_PROBE = r"""
import importlib.util, os, sys, tempfile
import numpy as np
import pybullet as pb
spec = importlib.util.find_spec("eglRenderer")
if spec is None or spec.origin is None:
    print("no eglRenderer module in this pybullet"); sys.exit(3)
cid = pb.connect(pb.DIRECT)
plugin = pb.loadPlugin(spec.origin, "_eglRendererPlugin", physicsClientId=cid)
if plugin < 0:
    print("pybullet.loadPlugin returned %d" % plugin); sys.exit(4)
with tempfile.TemporaryDirectory() as tmp:
    path = os.path.join(tmp, "box.obj")
    with open(path, "w") as f:
        f.write("v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nf 1 2 3\nf 1 3 4\n")
    vs = pb.createVisualShape(pb.GEOM_MESH, fileName=path, rgbaColor=[1, 0, 0, 1], physicsClientId=cid)
    body = pb.createMultiBody(0.0, -1, vs, [0, 0, 0], physicsClientId=cid)
    view = pb.computeViewMatrix([0, 0, 3], [0, 0, 0], [0, 1, 0])
    proj = pb.computeProjectionMatrixFOV(60, 1.0, 0.1, 10.0)
    _, _, _, _, seg = pb.getCameraImage(8, 8, view, proj, renderer=pb.ER_BULLET_HARDWARE_OPENGL,
                                        physicsClientId=cid)
    seen = bool((np.asarray(seg).ravel() == body).any())
pb.disconnect(cid)
print("ok" if seen else "the plugin drew an empty frame")
sys.exit(0 if seen else 5)
"""


def _plugin_file() -> str | None:
    """The plugin's shared library (the ``eglRenderer`` module pybullet's wheel installs beside itself)."""
    spec = importlib.util.find_spec("eglRenderer")
    return spec.origin if spec is not None else None


@functools.cache
def _probe() -> tuple[str | None, str]:
    """(why EGL cannot be used here or None, the OpenGL renderer the plugin reported)."""
    if _plugin_file() is None:
        return "this pybullet has no eglRenderer plugin", ""
    try:
        proc = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True,
                              timeout=PROBE_TIMEOUT_S, check=False)
    except subprocess.TimeoutExpired:
        return f"loading the EGL plugin did not finish within {PROBE_TIMEOUT_S:g} s", ""
    except OSError as exc:
        return f"the EGL probe could not start: {exc}", ""
    gl = next((ln.split("=", 1)[1].strip() for ln in proc.stdout.splitlines() if ln.startswith("GL_RENDERER=")), "")
    if proc.returncode == 0:
        return None, gl
    lines = [ln.strip() for ln in (proc.stdout + "\n" + proc.stderr).splitlines() if ln.strip()]
    last = lines[-1] if lines else ""
    how = f"crashed (signal {-proc.returncode})" if proc.returncode < 0 else f"failed (exit code {proc.returncode})"
    return f"pybullet's EGL plugin {how}" + (f": {last}" if last else ""), gl


def egl_unavailable() -> str | None:
    """Why the EGL renderer cannot be used in this process's environment, or None when it can: the plugin is
    loaded and one frame drawn in a subprocess (a crash there cannot take this process down). Once per
    process."""
    return _probe()[0]


def egl_gl_renderer() -> str:
    """The OpenGL renderer the plugin draws with here (e.g. a GPU's name, or Mesa's ``llvmpipe`` on the CPU);
    empty when unknown."""
    return _probe()[1]


def _refuse(reason: str) -> ConfigError:
    return ConfigError(RENDERER_KEY, "", f"egl is not available here ({reason}); use sim.renderer: tiny")


def require_egl() -> None:
    """``ConfigError`` (one line naming ``sim.renderer``) unless the EGL renderer works here (``egl_unavailable``:
    a command checks it before it writes anything)."""
    reason = egl_unavailable()
    if reason is not None:
        raise _refuse(reason)


_OPEN: set[int] = set()  # the clients of this process the plugin is loaded into


def load_egl_plugin(cid: int) -> int:
    """Load the EGL renderer into client ``cid``; its plugin id. ``ConfigError`` (one line naming
    ``sim.renderer``) when EGL does not work here, or when another client of this process has it: two EGL
    clients in one thread draw each other's buffers (empty frames, measured; the maintainers: one per process),
    so a second simulator with ``egl`` belongs in a process of its own. ``release_egl_plugin`` when it closes."""
    require_egl()
    _OPEN.intersection_update([c for c in _OPEN if pb.isConnected(c)])  # disconnected without release_egl_plugin
    if _OPEN:
        raise ConfigError(RENDERER_KEY, "", "egl draws one scene per process and another one is open here; close "
                                            "it or run this simulator in a process of its own")
    path = _plugin_file()
    assert path is not None
    with quiet_c_output():
        plugin = int(pb.loadPlugin(path, "_eglRendererPlugin", physicsClientId=cid))
    if plugin < 0:
        raise _refuse(f"pybullet.loadPlugin returned {plugin}")
    _OPEN.add(cid)
    return plugin


def release_egl_plugin(cid: int) -> None:
    """Client ``cid`` (disconnected) no longer holds the plugin."""
    _OPEN.discard(cid)


def _disconnect_open() -> None:
    """At exit: the clients never closed, disconnected quietly (the plugin's goodbye would follow the output)."""
    for cid in sorted(_OPEN):
        with quiet_c_output():
            if pb.isConnected(cid):
                pb.disconnect(cid)
    _OPEN.clear()


atexit.register(_disconnect_open)


_LIBC = ctypes.CDLL(None)


@contextlib.contextmanager
def quiet_c_output() -> Iterator[None]:
    """Send what C code writes to stdout and stderr meanwhile to /dev/null (flushing both sides' buffers, so
    that nothing of it comes out later and nothing written before is lost)."""
    sys.stdout.flush()
    sys.stderr.flush()
    _LIBC.fflush(None)
    saved = (os.dup(1), os.dup(2))
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        _LIBC.fflush(None)
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)


def write_obj(path: Path, vertices: NDArray[np.float64], triangles: NDArray[np.int32],
              uvs: NDArray[np.float64] | None = None) -> str:
    """A triangle mesh as a Wavefront OBJ file (vertices in the body frame, counter-clockwise triangles,
    texture coordinates per vertex when given); the path as a string."""
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3) + 1
    lines = [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in v.tolist()]
    if uvs is None:
        lines += [f"f {a} {b} {c}" for a, b, c in t.tolist()]
    else:
        lines += [f"vt {s:.9g} {q:.9g}" for s, q in np.asarray(uvs, dtype=np.float64).reshape(-1, 2).tolist()]
        lines += [f"f {a}/{a} {b}/{b} {c}/{c}" for a, b, c in t.tolist()]
    path.write_text("\n".join(lines) + "\n", encoding="ascii")
    return str(path)


def box_mesh(half_extents: tuple[float, float, float]) -> tuple[NDArray[np.float64], NDArray[np.int32]]:
    """A box as 24 vertices (4 per face, none shared: the OBJ loader's normals are then the faces', where EGL's
    own box interpolates corner normals across each face, a highlight and a dark ramp on a flat panel) and 12
    counter-clockwise triangles."""
    h = np.asarray(half_extents, dtype=np.float64)
    verts: list[NDArray[np.float64]] = []
    tris: list[int] = []
    for axis in range(3):
        u, w = (axis + 1) % 3, (axis + 2) % 3
        for sign in (1.0, -1.0):
            base = len(verts)
            for a, b in ((-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)):
                p = np.zeros(3)
                p[axis], p[u], p[w] = sign, a * sign, b  # flipping u on the negative face keeps the winding outward
                verts.append(p * h)
            tris += [base, base + 1, base + 2, base, base + 2, base + 3]
    return np.array(verts), np.array(tris, dtype=np.int32)
