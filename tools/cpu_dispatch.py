"""The SIMD kernels numpy and OpenBLAS run on this CPU, and the environment of a CPU without
AVX-512.

``python tools/cpu_dispatch.py`` prints this process's dispatch signature
(:func:`ppf_tma.core.cpu_dispatch.dispatch_signature`); ``--without-avx512`` prints the shell
``export`` line under which a new process here runs what a CPU with AVX2 but no AVX-512 runs
(nothing on a CPU without AVX-512), e.g. ``eval "$(python tools/cpu_dispatch.py
--without-avx512)"`` before a command whose output should be compared with such a machine's.
"""

from __future__ import annotations

import argparse
import shlex

from ppf_tma.core.cpu_dispatch import dispatch_signature, env_without_avx512


def main() -> None:
    """Print the signature, or the export line."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--without-avx512", action="store_true")
    args = parser.parse_args()
    if args.without_avx512:
        env = env_without_avx512()
        if env:
            print("export " + " ".join(f"{k}={shlex.quote(v)}" for k, v in env.items()))
        return
    print(dispatch_signature())


if __name__ == "__main__":
    main()
