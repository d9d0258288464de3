"""Process settings for frames drawn by Mesa's llvmpipe, the CPU rasterizer most of
clapview's users draw with (BENCHMARKS.md has what each bought on the 2-core test
machine). Harmless elsewhere: other drivers read neither. `configure_process()` must run before the
first GL context (a window's or a headless one) is made, since llvmpipe reads its
environment then.
"""

import ctypes
import os

# llvmpipe starts one rasterizer thread a CPU. With more threads than CPUs a frame's tiles
# are shared out in smaller portions, so a thread the host holds up delays less of the
# frame (the p99 it bought: BENCHMARKS.md, "Figures behind the code"); llvmpipe caps the
# count itself. An LP_NUM_THREADS already set is kept.
THREADS_PER_CPU = 4
# glibc maps allocations over 128 KiB afresh each time (the limit then rises as they are
# freed) and hands the top of its heap back to the kernel once 128 KiB of it is free, so
# the few MB llvmpipe allocates and frees every frame, and each frame read back for export
# (5 MB at 1280x1024), would be faulted in page by page every frame. With both limits
# raised they come from the heap and stay there for the next frame, which costs nothing
# until a frame needs it.
# The same through glibc's environment for the processes this one starts (the encoder,
# ffmpeg). The page faults and frame times: BENCHMARKS.md, "Figures behind the code".
MMAP_THRESHOLD_BYTES = 32 << 20  # glibc's largest
HEAP_KEPT_BYTES = 64 << 20
M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3  # glibc's mallopt parameter numbers
HEAP_ENVIRONMENT = {"MALLOC_MMAP_THRESHOLD_": str(MMAP_THRESHOLD_BYTES),
                    "MALLOC_TRIM_THRESHOLD_": str(HEAP_KEPT_BYTES)}


def configure_process():
    """Set the rasterizer's thread count (unless set), and have frames' memory come from
    the heap and stay there for the next frame, in this process (glibc's mallopt; nothing
    where the C library has none) and in those it starts (unless set)."""
    os.environ.setdefault("LP_NUM_THREADS", str(THREADS_PER_CPU * (os.cpu_count() or 1)))
    for name, value in HEAP_ENVIRONMENT.items():
        os.environ.setdefault(name, value)
    mallopt = getattr(ctypes.CDLL(None), "mallopt", None)
    if mallopt is not None:
        mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES)
        mallopt(M_TRIM_THRESHOLD, HEAP_KEPT_BYTES)
