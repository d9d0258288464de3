"""The one place a GL context is made: a window's, or a headless one through EGL or OSMesa.

Headless, `auto` tries EGL (Mesa's llvmpipe where there is no GPU), then OSMesa (Mesa's
off-screen library: a machine without libEGL), then GLX where $DISPLAY is set. glcontext,
moderngl's own loader, has no OSMesa backend on Linux, so the OSMesa context is made here
through ctypes and handed to moderngl (`moderngl.init_context` with a loader that resolves
GL's functions by OSMesaGetProcAddress). Mesa dropped OSMesa in release 25.1: there the
library is missing and `auto` goes on to the next backend.
"""

import ctypes
import os

import moderngl

from clapview.errors import ClapviewError
from clapview.render import llvmpipe

BACKENDS = ("auto", "egl", "osmesa")
BACKEND_VARIABLE = "CLAPVIEW_GL_BACKEND"  # read where --gl-backend is not given

# osmesa.h
OSMESA_FORMAT, OSMESA_DEPTH_BITS, OSMESA_STENCIL_BITS, OSMESA_ACCUM_BITS = 0x22, 0x30, 0x31, 0x32
OSMESA_PROFILE, OSMESA_CORE_PROFILE = 0x33, 0x34
OSMESA_CONTEXT_MAJOR_VERSION, OSMESA_CONTEXT_MINOR_VERSION = 0x36, 0x37
GL_RGBA, GL_UNSIGNED_BYTE = 0x1908, 0x1401
OSMESA_LIBRARIES = ("libOSMesa.so.8", "libOSMesa.so.6")  # Debian 12's libosmesa6 has both


def chosen_backend(backend=None):
    """--gl-backend, else $CLAPVIEW_GL_BACKEND, else auto."""
    backend = backend or os.environ.get(BACKEND_VARIABLE) or "auto"
    if backend not in BACKENDS:
        raise ClapviewError(f"the GL backend is one of {', '.join(BACKENDS)}, not {backend!r} "
                            f"(from --gl-backend or ${BACKEND_VARIABLE})")
    return backend


def create_context(window=False, backend=None):
    """The current window's context, or a headless one by `backend` (chosen_backend)."""
    if window:  # Window ran llvmpipe.configure_process() before glfw made this context
        return moderngl.create_context(require=330)
    llvmpipe.configure_process()
    backend = chosen_backend(backend)
    names = {"egl": ["egl"], "osmesa": ["osmesa"]}.get(backend, ["egl", "osmesa"])
    if backend == "auto" and os.environ.get("DISPLAY"):
        names.append("glx")
    problems = []
    for name in names:
        try:
            return {"egl": _egl, "osmesa": _osmesa, "glx": _glx}[name]()
        except Exception as error:  # glcontext raises bare Exceptions with the driver's text
            text = str(error).strip()
            problems.append(f"{name}: {text.splitlines()[0] if text else repr(error)}")
    raise ClapviewError(
        "no OpenGL 3.3 context could be created (" + "; ".join(problems) + "); install "
        "Mesa's EGL and drivers (Debian: libegl1 libgl1-mesa-dri) or its OSMesa "
        "(libosmesa6), or run under a display")


def _egl():
    return moderngl.create_context(require=330, standalone=True, backend="egl")


def _glx():
    return moderngl.create_context(require=330, standalone=True)


def _osmesa():
    loader = OSMesaLoader()
    try:
        moderngl.init_context(loader=loader)
        ctx = moderngl.get_context()
    except BaseException:
        loader.release()
        raise
    if ctx.version_code < 330:
        ctx.release()
        raise RuntimeError(f"OSMesa offers OpenGL {ctx.version_code}, not 3.3")
    return ctx


class OSMesaLoader:
    """An OSMesa core-profile context made current on a 1x1 buffer of its own (the
    renderer draws into framebuffers it makes), and GL's functions resolved through it,
    as moderngl.init_context asks of a loader."""

    def __init__(self):
        for name in OSMESA_LIBRARIES:
            try:
                self.library = ctypes.CDLL(name)
                break
            except OSError:
                continue
        else:
            raise RuntimeError("libOSMesa is not installed (Debian 12: apt-get install "
                               "libosmesa6; Mesa 25.1 and later have no OSMesa)")
        lib = self.library
        lib.OSMesaCreateContextAttribs.restype = ctypes.c_void_p
        lib.OSMesaCreateContextAttribs.argtypes = [ctypes.POINTER(ctypes.c_int), ctypes.c_void_p]
        lib.OSMesaMakeCurrent.restype = ctypes.c_ubyte
        lib.OSMesaMakeCurrent.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_uint,
                                          ctypes.c_int, ctypes.c_int]
        lib.OSMesaGetProcAddress.restype = ctypes.c_void_p
        lib.OSMesaGetProcAddress.argtypes = [ctypes.c_char_p]
        lib.OSMesaDestroyContext.argtypes = [ctypes.c_void_p]
        attributes = [OSMESA_FORMAT, GL_RGBA, OSMESA_DEPTH_BITS, 24, OSMESA_STENCIL_BITS, 0,
                      OSMESA_ACCUM_BITS, 0, OSMESA_PROFILE, OSMESA_CORE_PROFILE,
                      OSMESA_CONTEXT_MAJOR_VERSION, 3, OSMESA_CONTEXT_MINOR_VERSION, 3, 0]
        self.context = lib.OSMesaCreateContextAttribs(
            (ctypes.c_int * len(attributes))(*attributes), None)
        if not self.context:
            raise RuntimeError("OSMesa could not make an OpenGL 3.3 core context")
        self.buffer = ctypes.create_string_buffer(4)
        self._make_current()

    def _make_current(self):
        if not self.library.OSMesaMakeCurrent(self.context, self.buffer, GL_UNSIGNED_BYTE, 1, 1):
            raise RuntimeError("OSMesa could not make its context current")

    def load_opengl_function(self, name):
        return self.library.OSMesaGetProcAddress(name.encode()) or 0

    def __enter__(self):
        self._make_current()

    def __exit__(self, *exc):
        pass

    def release(self):
        if self.context:
            self.library.OSMesaDestroyContext(self.context)
            self.context = None
