"""What several test modules share."""

import subprocess
import sys


def run_clapview(*args, env=None, cwd=None, timeout=600):
    """`python -m clapview ARGS` as a user runs it: exit code, stdout and stderr."""
    return subprocess.run([sys.executable, "-m", "clapview", *args], capture_output=True,
                          text=True, env=env, cwd=cwd, timeout=timeout)


def screenshot(display):
    """The whole screen of an X display (Xvfb) as an RGB array, through python-xlib."""
    import numpy as np
    from Xlib import X
    from Xlib import display as xdisplay

    connection = xdisplay.Display(display)
    try:
        root = connection.screen().root
        geometry = root.get_geometry()
        image = root.get_image(0, 0, geometry.width, geometry.height, X.ZPixmap, 0xFFFFFFFF)
        pixels = np.frombuffer(image.data, np.uint8).reshape(geometry.height, geometry.width, 4)
        return pixels[..., 2::-1].copy()  # BGRX -> RGB
    finally:
        connection.close()


def start_xvfb(popen=subprocess.Popen, size="1280x1024"):
    """A new Xvfb server on a display number it picks itself (-displayfd: no race with
    another test process choosing the same number). Returns (process, ":N")."""
    import os
    import select

    read_end, write_end = os.pipe()
    try:
        server = popen(["Xvfb", "-displayfd", str(write_end), "-screen", "0", f"{size}x24",
                        "-nolisten", "tcp"], stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL, pass_fds=(write_end,))
        os.close(write_end)
        write_end = None
        number = b""
        while not number.endswith(b"\n"):
            ready, _, _ = select.select([read_end], [], [], 30)
            chunk = os.read(read_end, 16) if ready else b""
            if not chunk:  # it exited, or said nothing for 30 s
                server.kill()
                server.wait()
                raise RuntimeError("Xvfb did not start")
            number += chunk
    finally:
        os.close(read_end)
        if write_end is not None:
            os.close(write_end)
    return server, f":{int(number)}"
