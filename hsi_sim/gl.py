"""Headless OpenGL backend choice for MuJoCo rendering.

MuJoCo reads ``MUJOCO_GL`` once, when ``mujoco`` is first imported, so :func:`select_backend`
runs from ``hsi_sim/__init__.py`` before any module imports mujoco. A user's own ``MUJOCO_GL``
always wins; otherwise EGL when its library is present, else OSMesa, else nothing (rendering
then fails with :class:`NoGLBackend`, which names the packages to install).
"""

from __future__ import annotations

import ctypes.util
import os
import subprocess
import sys

GL_PACKAGES = "libegl1 libegl-mesa0 libgl1-mesa-dri libosmesa6"


class NoGLBackend(RuntimeError):
    """No working OpenGL backend for offscreen rendering."""


def _has_library(name: str) -> bool:
    return ctypes.util.find_library(name) is not None


def select_backend() -> str | None:
    """Set ``MUJOCO_GL`` (egl, else osmesa) unless the user set it; return the value in effect."""
    if os.environ.get("MUJOCO_GL"):
        return os.environ["MUJOCO_GL"]
    if sys.platform.startswith("linux"):
        for backend, lib in (("egl", "EGL"), ("osmesa", "OSMesa")):
            if _has_library(lib):
                os.environ["MUJOCO_GL"] = backend
                return backend
    return None


def current_backend() -> str | None:
    """The backend MuJoCo uses in this process (``MUJOCO_GL``), or None when unset."""
    return os.environ.get("MUJOCO_GL") or None


def ensure_context_class() -> None:
    """Make MuJoCo's renderer use the chosen headless backend even when ``mujoco`` was imported
    before ``hsi_sim`` (then MuJoCo read no MUJOCO_GL and picked GLFW, which needs a display)."""
    backend = current_backend()
    if backend not in ("egl", "osmesa"):
        return
    try:
        from mujoco.rendering.classic import gl_context
    except ImportError:
        return
    current = getattr(gl_context, "GLContext", None)
    if current is not None and current.__module__.startswith(f"mujoco.{backend}"):
        return
    if backend == "egl":
        from mujoco.egl import GLContext
    else:
        os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
        from mujoco.osmesa import GLContext
    gl_context.GLContext = GLContext


def revive_egl_display() -> None:
    """Initialize MuJoCo's EGL display again when another library in this process terminated it.

    MuJoCo's EGL backend initializes one display per process (``mujoco.egl.EGL_DISPLAY``) and keeps
    it; VTK's off-screen EGL window (pyvista, ``hsi-sim inspect``) calls eglTerminate on the same
    display when it closes, after which every new MuJoCo renderer fails with EGL_NOT_INITIALIZED.
    eglInitialize of an initialized display does nothing, of a terminated one restores it."""
    if current_backend() != "egl" or "mujoco.egl" not in sys.modules:
        return
    display = getattr(sys.modules["mujoco.egl"], "EGL_DISPLAY", None)
    if display is None:
        return
    try:
        from OpenGL import EGL

        EGL.eglInitialize(display, None, None)
    except Exception:  # noqa: BLE001 - the renderer's own error says what is wrong
        pass


def probe(backend: str, timeout: float = 30.0) -> tuple[bool, str]:
    """Try to open a 64x64 offscreen context with ``backend`` in a fresh process: (works, message)."""
    code = ("import mujoco; m = mujoco.MjModel.from_xml_string('<mujoco/>'); "
            "r = mujoco.Renderer(m, 64, 64); r.close(); print('ok')")
    env = dict(os.environ, MUJOCO_GL=backend)
    if backend == "osmesa":
        env["PYOPENGL_PLATFORM"] = "osmesa"
    try:
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return False, "timed out"
    if out.returncode == 0 and "ok" in out.stdout:
        return True, "ok"
    lines = (out.stderr or out.stdout).strip().splitlines()
    return False, lines[-1] if lines else f"exit code {out.returncode}"


def no_backend_message(detail: str = "") -> str:
    """One line saying that offscreen OpenGL is missing and how to get it."""
    tried = current_backend() or "none found"
    tail = f" ({detail})" if detail else ""
    return (f"no working OpenGL backend for offscreen rendering (MUJOCO_GL={tried}){tail}; "
            f"install {GL_PACKAGES} (apt-get) or set MUJOCO_GL=egl|osmesa")
