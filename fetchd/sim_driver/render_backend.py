"""Which pybullet renderer draws the camera: the tiny CPU renderer, or the EGL plugin.

Rendering is what bounds the simulator's speed: at 640×480 the tiny renderer
costs ~85–120 ms a frame on the 2-core development machine, so a 5 Hz camera
alone takes half a wall second per sim second. pybullet's EGL renderer plugin
draws the same scene through OpenGL; headless, with no GPU, Mesa's llvmpipe
software rasteriser runs it, several times faster (``bench/sim_speed.py``
prints both in one run). It needs ``libEGL.so.1`` and Mesa's drivers
(Debian/Ubuntu: ``libegl1`` and ``libgl1-mesa-dri``).

The two are not pixel-identical, which is why the choice is ``sim.renderer``
and not silent:

* **Geometry**: the same scene and the same depth (to the depth buffer's
  precision) once each renderer's pixel convention is accounted for — the tiny
  renderer samples at pixel *corners*, OpenGL at pixel *centres*
  (:attr:`Renderer.sample_x` / ``sample_y``, which the projection matrix takes).
* **Shading**: the plugin uses pybullet's OpenGL3 shading (its own specular
  highlights and light fall-off), and the sky is its clear colour
  (lavender-grey) instead of white. Colour statistics change, so a detector's
  recall measured on one renderer is not that of the other.

The plugin hooks visual-shape creation, so it must be loaded *before* the
world's bodies are (:meth:`Renderer.attach` right after connecting); bodies
loaded before it are invisible to it.
"""

from __future__ import annotations

import logging
import pkgutil
from dataclasses import dataclass

import pybullet as p

from ..errors import DriverUnavailable
from .schema import RENDERERS

log = logging.getLogger(__name__)

EGL_PACKAGES = "libegl1 libgl1-mesa-dri"


@dataclass(frozen=True)
class Renderer:
    """A renderer choice: the pybullet flag, where it samples a pixel, and how to attach it."""

    name: str
    flag: int
    #: where pixel (i, j) (j from the top) is sampled: NDC x = 2(i + sample_x)/w − 1 and
    #: y = 1 − 2(j + sample_y)/h; 0.5 is the pixel's centre
    sample_x: float
    sample_y: float

    def attach(self, cid: int) -> int | None:
        """Load what this renderer needs into client ``cid`` (before any body); the plugin id."""
        if self.name != "egl":
            return None
        loader = pkgutil.get_loader("eglRenderer")
        if loader is None:
            raise DriverUnavailable("driver 'sim': sim.renderer = 'egl' needs pybullet's eglRenderer "
                                    "module, which this pybullet build lacks; use sim.renderer = 'tiny'")
        plugin = p.loadPlugin(loader.get_filename(), "_eglRendererPlugin", physicsClientId=cid)
        if plugin < 0:
            raise DriverUnavailable(
                f"driver 'sim': pybullet's EGL renderer plugin did not load (no usable EGL display); "
                f"install {EGL_PACKAGES} (apt) or use sim.renderer = 'tiny'")
        log.info("sim: camera renders through pybullet's EGL plugin (id %d)", plugin)
        return plugin

    @staticmethod
    def detach(cid: int, plugin: int | None) -> None:
        """Unload a plugin :meth:`attach` loaded (before the client disconnects)."""
        if plugin is not None:
            p.unloadPlugin(plugin, physicsClientId=cid)


def renderer(name: str) -> Renderer:
    """The :class:`Renderer` called ``name`` (one of :data:`RENDERERS`)."""
    if name == "tiny":
        return Renderer("tiny", p.ER_TINY_RENDERER, 0.0, 1.0)
    if name == "egl":
        return Renderer("egl", p.ER_BULLET_HARDWARE_OPENGL, 0.5, 0.5)
    raise ValueError(f"unknown sim renderer {name!r}; allowed: {', '.join(RENDERERS)}")
