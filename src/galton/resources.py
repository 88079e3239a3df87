"""What a request will cost, checked before anything is allocated or created."""

import os

from .errors import ConfigError

#: Most bins an exit histogram may have.
MAX_BINS = 100_000


def check_bin_width(bin_width, span, what):
    """Refuse a histogram bin width (m) that cuts ``span`` (m) into more than
    :data:`MAX_BINS` bins; ``what`` names the span in the message."""
    if bin_width is not None and span / bin_width > MAX_BINS:
        raise ConfigError("--bin-width", f"{bin_width:g} m", f"{span / bin_width:.3g} bins over {what}; "
                          f"at most {MAX_BINS}")


def memory_to_spare():
    """80 % of this machine's physical memory (bytes), leaving room for the analyses; None
    where the platform does not say."""
    try:
        return 0.8 * os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return None


def check_memory(key, value, needed_bytes):
    """Refuse (ConfigError naming ``key`` and ``value``) a request whose arrays would need
    ``needed_bytes`` (bytes), with the estimate and the limit."""
    limit = memory_to_spare()
    if limit is not None and needed_bytes > limit:
        raise ConfigError(key, value, f"needs about {needed_bytes / 2**30:.3g} GiB of memory, more than this "
                          f"machine's {limit / 2**30:.3g} GiB to spare")


def gpu_available():
    """Whether a CUDA GPU (or Numba's CUDA simulator) can run the GPU kernels here."""
    try:
        from numba import cuda

        return bool(cuda.is_available())
    except Exception:  # no driver, no toolkit, no numba-cuda: each raises its own kind
        return False


def check_gpu(key="dem.device"):
    """Refuse (ConfigError on ``key``) a GPU run where no GPU can be used."""
    if not gpu_available():
        raise ConfigError(key, "gpu", "no CUDA GPU is usable here (numba-cuda finds none; install galton[gpu] on a "
                          "machine with an NVIDIA driver); run on the cpu")
