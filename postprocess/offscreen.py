"""Off-screen rendering on a machine without a screen.

VTK's default render window on Linux talks to an X server, and without one it prints "bad X server
connection. DISPLAY=" before it falls back.  Where no display is set, :func:`pyvista` selects VTK's EGL
window (``VTK_DEFAULT_OPENGL_WINDOW``) when libEGL is installed, or its OSMesa window when libOSMesa is,
before VTK is imported; a choice the user made in the environment is kept.
"""
from __future__ import annotations

import ctypes.util
import os


def headless_window() -> str | None:
    """The VTK render window class for this machine's off-screen rendering, or None for VTK's default
    (a display is set, or neither EGL nor OSMesa is installed)."""
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return None
    if ctypes.util.find_library("EGL"):
        return "vtkEGLRenderWindow"
    if ctypes.util.find_library("OSMesa"):
        return "vtkOSOpenGLRenderWindow"
    return None


def pyvista():
    """The ``pyvista`` module, imported after the off-screen window is chosen (:func:`headless_window`)."""
    window = headless_window()
    if window is not None:
        os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", window)
    import pyvista as pv

    return pv
